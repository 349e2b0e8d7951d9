"""core/markers.py: the live view's scene - every object drawn once, ids stable, gone markers deleted."""

from __future__ import annotations

import math
import random

import pytest

from uav_level3_planning.core.markers import (
    CUBE,
    CYLINDER,
    LINE_LIST,
    LINE_STRIP,
    STALE,
    MarkerBook,
    RingView,
    RouteView,
    SceneConfig,
    TargetView,
    TrackView,
    VehicleView,
    ZoneView,
    build_scene,
    ring_center,
)


def _by(scene, ns):
    return {m.key: m for m in scene if m.ns == ns}


def test_every_object_is_drawn_in_its_namespace():
    vehicles = [VehicleView("uav1", 10, 20, 50, 0.5, 15.0, True, 9.5), VehicleView("uav2", -5, 0, 40, 0, 0, False, 9.9)]
    tracks = [TrackView("t1", 100, 100, 0, 2.0, 3)]
    routes = [RouteView("uav1", "survey_a", ((0, 0, 50), (100, 0, 50), (100, 50, 50)))]
    zones = [
        ZoneView("nf1", "no_fly", ((0, 0), (10, 0), (10, 10)), floor=0, ceiling=100),
        ZoneView("hz1", "hazard", center=(50, 50), radius=20, floor=0, ceiling=80),
        ZoneView("b1", "building", ((200, 200), (220, 200), (220, 230), (200, 230)), floor=0, ceiling=40),
    ]
    targets = [TargetView("t1", 98, 101)]
    rings = [RingView("orbit_t1", "t1", (100, 100), 100.0, 60.0)]
    scene = build_scene(10.0, vehicles, tracks, routes, zones, targets, rings)
    assert set(_by(scene, "vehicles")) == {"uav1", "uav2"}
    assert _by(scene, "vehicles")["uav1"].type == CUBE
    assert _by(scene, "vehicles")["uav1"].yaw == 0.5
    assert "GPS lost" in _by(scene, "vehicle_labels")["uav2"].text
    assert set(_by(scene, "tracks")) == {"t1"} and _by(scene, "tracks")["t1"].scale[0] == pytest.approx(4.0)
    r = _by(scene, "routes")["uav1/survey_a"]
    assert r.type == LINE_STRIP and r.points == [(0, 0, 50), (100, 0, 50), (100, 50, 50)]
    assert r.color == _by(scene, "vehicles")["uav1"].color  # a route has its vehicle's colour
    z = _by(scene, "zones")
    assert {"nf1/floor", "nf1/ceiling", "hz1"} == set(z)
    assert z["nf1/floor"].points[0] == z["nf1/floor"].points[-1]  # a closed outline
    assert z["hz1"].type == CYLINDER and z["hz1"].scale == (40, 40, 80)
    b = _by(scene, "buildings")["b1"]
    assert b.type == LINE_LIST and len(b.points) % 2 == 0
    assert {p[2] for p in b.points} == {0, 40}  # floor and roof
    assert set(_by(scene, "targets")) == {"t1"}
    ring = _by(scene, "formation")["orbit_t1"]
    assert all(math.hypot(x - 100, y - 100) == pytest.approx(100.0) and zz == 60 for x, y, zz in ring.points)


def test_a_vehicle_without_fresh_state_is_grey_and_labelled_stale():
    cfg = SceneConfig(stale_after=2.0)
    v = VehicleView("uav1", 0, 0, 10, 0, 5.0, True, stamp=100.0)
    fresh = build_scene(101.9, [v], cfg=cfg)
    old = build_scene(102.5, [v], cfg=cfg)
    assert _by(fresh, "vehicles")["uav1"].color != STALE
    assert _by(old, "vehicles")["uav1"].color == STALE and "stale" in _by(old, "vehicle_labels")["uav1"].text


def test_non_finite_inputs_are_left_out_not_drawn_at_the_origin():
    nan = math.nan
    scene = build_scene(
        0.0,
        [VehicleView("uav1", nan, 0, 0, 0), VehicleView("uav2", 1, 2, 3, 0)],
        [TrackView("t1", 0, nan, 0, 1.0)],
        [RouteView("uav2", "r", ((0, 0, 0), (nan, 1, 1)))],  # one finite point is no line
        [ZoneView("z", "hazard", center=(0, 0), radius=nan), ZoneView("p", "no_fly", ((0, 0), (1, nan), (2, 2)))],
        [TargetView("g", math.inf, 0)],
        [RingView("f", "t1", (0, 0), -5.0)],
    )
    assert {(m.ns, m.key) for m in scene} == {("vehicles", "uav2"), ("vehicle_labels", "uav2")}


def test_ids_are_stable_and_gone_markers_are_deleted():
    book = MarkerBook()
    a = [VehicleView("uav1", 0, 0, 0, 0, stamp=0), VehicleView("uav2", 5, 0, 0, 0, stamp=0)]
    m1, gone1 = book.assign(build_scene(0.0, a))
    ids1 = {(m.ns, m.key): m.id for m in m1}
    assert gone1 == []
    assert len({(m.ns, m.id) for m in m1}) == len(m1)  # unique within a namespace
    m2, gone2 = book.assign(build_scene(0.0, a[1:]))  # uav1 left the picture
    assert {(m.ns, m.key): m.id for m in m2} == {k: v for k, v in ids1.items() if k[1] == "uav2"}
    assert sorted(gone2) == sorted(
        [("vehicles", ids1[("vehicles", "uav1")]), ("vehicle_labels", ids1[("vehicle_labels", "uav1")])]
    )
    m3, gone3 = book.assign(build_scene(0.0, a))  # and came back: same id as before
    assert {(m.ns, m.key): m.id for m in m3} == ids1 and gone3 == []


def test_duplicate_keys_are_refused():
    with pytest.raises(ValueError, match="uav1"):
        MarkerBook().assign(build_scene(0.0, [VehicleView("uav1", 0, 0, 0, 0), VehicleView("uav1", 1, 0, 0, 0)]))


def test_vehicle_colours_stick_to_the_vehicle():
    colors: dict[str, int] = {}
    s1 = build_scene(0.0, [VehicleView("uav2", 0, 0, 0, 0), VehicleView("uav1", 1, 0, 0, 0)], colors=colors)
    s2 = build_scene(0.0, [VehicleView("uav1", 1, 0, 0, 0)], colors=colors)
    assert _by(s1, "vehicles")["uav1"].color == _by(s2, "vehicles")["uav1"].color
    assert _by(s1, "vehicles")["uav1"].color != _by(s1, "vehicles")["uav2"].color


def test_ring_is_centred_on_the_fused_track_when_there_is_one():
    tracks = [TrackView("t1", 40, 50, 0, 1.0), TrackView("t2", math.nan, 0, 0, 1.0)]
    assert ring_center((0, 0), "t1", tracks) == (40, 50)
    assert ring_center((7, 8), "t2", tracks) == (7, 8)  # not finite: the planned centre
    assert ring_center((7, 8), "", tracks) == (7, 8)


def test_random_scenes_draw_each_valid_object_exactly_once():
    """Campaign: 300 random scenes (0-12 vehicles, 0-6 tracks, zones, routes, some non-finite values)."""
    rng = random.Random(15)
    failures = []
    for seed in range(300):
        rng.seed(seed)

        def val():
            return rng.choice([math.nan, math.inf]) if rng.random() < 0.05 else rng.uniform(-2000, 2000)

        vs = [VehicleView(f"uav{i}", val(), val(), rng.uniform(0, 200), rng.uniform(-3.2, 3.2), stamp=rng.uniform(0, 10))
              for i in range(rng.randint(0, 12))]  # fmt: skip
        ts = [TrackView(f"t{i}", val(), val(), 0.0, rng.uniform(0, 50)) for i in range(rng.randint(0, 6))]
        zs = [ZoneView(f"z{i}", rng.choice(["no_fly", "hazard", "building"]), center=(val(), val()),
                       radius=rng.uniform(1, 100), ceiling=rng.uniform(1, 200)) for i in range(rng.randint(0, 5))]  # fmt: skip
        scene = build_scene(10.0, vs, ts, (), zs)
        try:
            _, _ = MarkerBook().assign(scene)
            ok_v = {v.vehicle_id for v in vs if all(math.isfinite(c) for c in (v.x, v.y))}
            assert set(_by(scene, "vehicles")) == ok_v
            ok_t = {t.track_id for t in ts if math.isfinite(t.x) and math.isfinite(t.y)}
            assert set(_by(scene, "tracks")) == ok_t
            ok_z = {z.zone_id for z in zs if all(math.isfinite(c) for c in z.center)}
            assert set(_by(scene, "zones")) | set(_by(scene, "buildings")) == ok_z
            assert all(all(math.isfinite(c) for p in m.points for c in p) for m in scene)
            assert all(all(math.isfinite(c) for c in m.position) for m in scene)
        except AssertionError as e:  # pragma: no cover - reported with the seed
            failures.append((seed, str(e)[:200]))
    assert not failures, f"{len(failures)}/300 scenes failed, seeds {[s for s, _ in failures][:10]}: {failures[:2]}"


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="stale_after"):
        SceneConfig(stale_after=0.0).validate()
    with pytest.raises(ValueError, match="ring_segments"):
        SceneConfig(ring_segments=3).validate()
