"""The simulator's checkpoints (uav_sim_bridge/checkpoint.py): round trip, resumed flight, hostile files."""

from __future__ import annotations

import json
import math
import random
import time
from pathlib import Path

import numpy as np
import pytest

from uav_sim_bridge import checkpoint as C
from uav_sim_bridge.models.setpoint_modes import MODE_HOLD, MODE_POSITION, Setpoint
from uav_sim_bridge.scenario import load_scenario
from uav_sim_bridge.sim_core import TeamSimulator

DATA = Path(__file__).resolve().parents[2] / "data"
RATE = 120.0


def _pair():
    return load_scenario(DATA / "pair.yaml")


def _unicycles(tmp_path: Path):
    text = (DATA / "pair.yaml").read_text().replace("model: zagi_mav", "model: unicycle")
    f = tmp_path / "pair_unicycle.yaml"
    f.write_text(text)
    return load_scenario(f)


def _hovering(tmp_path: Path):
    text = (DATA / "pair.yaml").read_text().replace("model: zagi_mav", "model: f450", 1)
    text = text.replace("model: zagi_mav", "model: point_mass").replace("100.0]", "30.0]")
    f = tmp_path / "pair_hover.yaml"
    f.write_text(text)
    return load_scenario(f)


def _flown(sc, seconds: float = 5.0) -> TeamSimulator:
    sim = TeamSimulator(sc, RATE)
    sim.set_setpoint("uav1", Setpoint(MODE_POSITION, position=(0.0, 200.0, 120.0)))
    sim.set_wind((2.0, -1.0, 0.0))
    for _ in range(int(seconds * RATE)):
        sim.step()
    return sim


def _run_to(sims, k: int) -> None:
    for s in sims:
        while s.k < k:
            s.step()


@pytest.mark.parametrize("which", ["zagi_mav", "unicycle", "f450 + point_mass"])
def test_a_resumed_simulator_flies_on_as_the_one_it_was_taken_from(tmp_path, which):
    sc = {"zagi_mav": _pair, "unicycle": _unicycles, "f450 + point_mass": _hovering}[which](
        *(() if which == "zagi_mav" else (tmp_path,))
    )
    a = _flown(sc)
    a.inject_fault("uav2", "gps_bias", 5.0, 30.0)
    cp = C.capture(a, time.time())
    path = C.write(tmp_path / "cp.json", cp)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # the temporary file was renamed
    back = C.read(path, sc, RATE)
    assert C.to_dict(back) == C.to_dict(cp)  # the round trip keeps every field (NaN as null)
    b = TeamSimulator(sc, RATE)
    lines = C.restore(b, back)
    assert b.k == a.k and b.t == pytest.approx(5.0)  # simulated time resumes at the checkpoint's
    assert len(lines) == 2 and all("restored to 0.00 m" in x for x in lines), lines
    assert [(f.fault, f.onset, f.end) for f in b.active_faults("uav2")] == [("gps_bias", 5.0, 35.0)]
    assert b.autopilots["uav1"].mode == MODE_POSITION and np.allclose(b.wind, (2.0, -1.0, 0.0))
    assert all(b.autopilots[v].armed == a.autopilots[v].armed for v in a.vehicles)
    worst = 0.0
    for k in (1, 120, 600):  # 5 s on: the same flight
        _run_to((a, b), cp.step + k)
        sa, sb = a.states(), b.states()
        worst = max(worst, *(float(np.linalg.norm(sa[v].position - sb[v].position)) for v in sa))
    print(f"{which}: largest position difference 5 s after the resume: {worst * 1000:.1f} mm")
    assert worst < 0.05  # JSBSim's multi-step integrators restart at the resume: mm, not m


def test_a_checkpoint_of_another_scenario_seed_vehicle_set_or_rate_is_refused_with_the_reason(tmp_path):
    sc = _pair()
    path = C.write(tmp_path / "cp.json", C.capture(_flown(sc, 0.5), 1.0))
    other = _unicycles(tmp_path)
    with pytest.raises(C.CheckpointError, match="vehicle set"):
        C.read(path, other, RATE)
    d = json.loads(path.read_text())
    for key, value, reason in (
        ("name", "circle5", "scenario 'circle5', not 'pair'"),
        ("seed", 4, "seed 4"),
        ("origin", [47.0, 8.0, 488.0], "origin"),
    ):
        bad = json.loads(json.dumps(d))
        bad["scenario"][key] = value
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(C.CheckpointError, match=reason) as err:
            C.read(tmp_path / "bad.json", sc, RATE)
        assert "refused" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(C.CheckpointError, match="physics rate of 120 Hz"):
        C.read(path, sc, 240.0)
    with pytest.raises(C.CheckpointError, match="refused"):
        C.restore(TeamSimulator(other, RATE), C.read(path))


def _valid(tmp_path: Path) -> dict:
    path = C.write(tmp_path / "cp.json", C.capture(_flown(_pair(), 0.5), 1.0))
    return json.loads(path.read_text())


def _set(d: dict, keys: tuple, value) -> dict:
    d = json.loads(json.dumps(d))
    node = d
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value
    return d


HOSTILE = [
    (("vehicles", 0, "position"), [1e30, 0.0, 100.0], "vehicles[0].position[0]"),
    (("vehicles", 0, "position"), [0.0, 0.0, -5000.0], "vehicles[0].position[2]"),
    (("vehicles", 0, "velocity"), [150.0, 150.0, 0.0], "vehicles[0].velocity"),
    (("vehicles", 0, "airspeed"), -3.0, "vehicles[0].airspeed"),
    (("vehicles", 0, "rpy"), [10.0, 0.0, 0.0], "vehicles[0].rpy[0] (roll)"),
    (("vehicles", 0, "body_rates"), [0.0, 1e9, 0.0], "vehicles[0].body_rates[1]"),
    (("vehicles", 0, "surfaces"), [0.0, 0.0, 0.0, 2.0], "throttle"),
    (("vehicles", 0, "internals", "_i_speed"), 1e300, "vehicles[0].internals._i_speed"),
    (("vehicles", 0, "model"), "chain4", "cannot be resumed"),
    (("vehicles", 0, "model"), "f450", "vehicles[0].internals.controller._s.armed: missing"),
    (("vehicles", 0, "id"), "../etc", "vehicles[0].id"),
    (("vehicles", 0, "setpoint", "mode"), 77, "vehicles[0].setpoint.mode"),
    (("vehicles", 0, "phase"), "flying", "vehicles[0].phase"),
    (("vehicles", 0, "spawned"), "yes", "vehicles[0].spawned"),
    (("vehicles", 0, "command"), [0.0, 0.0, None, 15.0, None], "neither an altitude nor a climb rate"),
    (("vehicles", 0, "extra_key"), 1, "vehicles[0].extra_key"),
    (("wind",), [100.0, 0.0, 0.0], "wind[0]"),
    (("turbulence",), -1.0, "turbulence"),
    (("step",), -1, "step"),
    (("step",), 10**30, "step"),
    (("t",), 99.0, "does not match step"),
    (("physics_rate",), "fast", "physics_rate"),
    (("format",), "something else", "not a simulator checkpoint"),
    (("version",), 99, "version 99"),
    (
        ("faults",),
        [{"vehicle_id": "uav1", "fault": "melt", "magnitude": 0, "onset": 0, "end": None, "cleared": False}],
        "faults[0].fault",
    ),  # fmt: skip
    (("targets", 0, "velocity"), [1e6, 0.0, 0.0], "targets[0].velocity[0]"),
    (("vehicles",), {"not": "a list"}, "vehicles: expected a list"),
    (("scenario",), [], "scenario: expected an object"),
]


@pytest.mark.parametrize("keys,value,field", HOSTILE, ids=[h[2] for h in HOSTILE])
def test_a_hostile_field_is_refused_with_one_line_naming_it(tmp_path, keys, value, field):
    (tmp_path / "bad.json").write_text(json.dumps(_set(_valid(tmp_path), keys, value)))
    with pytest.raises(C.CheckpointError) as err:
        C.read(tmp_path / "bad.json", _pair(), RATE)
    msg = str(err.value)
    assert field in msg and "\n" not in msg and len(msg) < 500, msg


@pytest.mark.parametrize(
    "content,reason",
    [
        (b"", "not valid JSON"),
        (b"{", "not valid JSON"),
        (b'{"t": NaN}', "not a number JSON allows"),
        (b'{"format": 1, "format": 2}', "duplicate key"),
        (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
        (b"\xff\xfe garbage", "not UTF-8"),
        (b"[]", "<top level>: expected an object"),
        (b'{"format": "uav_sim_bridge checkpoint"}', "version: missing"),
    ],
)
def test_a_file_that_is_no_checkpoint_is_refused_without_a_crash(tmp_path, content, reason):
    (tmp_path / "bad.json").write_bytes(content)
    with pytest.raises(C.CheckpointError, match=reason):
        C.read(tmp_path / "bad.json", _pair(), RATE)


def test_a_huge_file_a_directory_and_a_missing_file_are_refused(tmp_path):
    big = tmp_path / "big.json"
    with big.open("wb") as fh:
        fh.truncate(C.MAX_FILE_BYTES + 1)
    with pytest.raises(C.CheckpointError, match="more than"):
        C.read(big)
    with pytest.raises(C.CheckpointError, match="not a regular file"):
        C.read(tmp_path)
    with pytest.raises(C.CheckpointError, match="cannot read it"):
        C.read(tmp_path / "none.json")


def test_random_mutations_of_a_checkpoint_are_read_or_refused_never_a_crash(tmp_path):
    """The claim 'a hostile file never crashes the reader' over random single-field mutations (seeded)."""
    valid = _valid(tmp_path)
    paths = []

    def walk(node, keys=()):
        if isinstance(node, dict):
            for k, v in node.items():
                yield from walk(v, (*keys, k))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                yield from walk(v, (*keys, i))
        yield keys

    paths = [p for p in walk(valid) if p]
    values = [None, True, -1, 0, 1e308, -1e308, 1e30, "x", "", [], {}, [1, 2], {"a": 1}, 2**70, -0.0, 3.5, "NaN"]
    rng = random.Random(12)
    outcomes = {"read": 0, "refused": 0}
    for _ in range(400):
        keys = rng.choice(paths)
        d = _set(valid, keys, rng.choice(values))
        try:
            C.parse(json.dumps(d), "mutated")
            outcomes["read"] += 1
        except C.CheckpointError as exc:
            assert "\n" not in str(exc)
            outcomes["refused"] += 1
    print(f"400 random mutations: {outcomes}")
    assert outcomes["refused"] > 200  # most mutations are out of range or of the wrong type


def test_the_write_is_atomic_an_old_checkpoint_survives_a_failed_write(tmp_path):
    sc = _pair()
    path = C.write(tmp_path / "cp.json", C.capture(_flown(sc, 0.5), 1.0))
    before = path.read_bytes()
    bad = C.capture(_flown(sc, 0.5), math.nan)  # NaN wall time: json refuses it (allow_nan=False)
    with pytest.raises(ValueError):
        C.write(path, bad)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["cp.json"]


def test_a_parked_vehicle_and_a_hold_are_resumed(tmp_path):
    sc = _unicycles(tmp_path)
    a = _flown(sc, 0.2)
    a.set_setpoint("uav2", Setpoint(MODE_HOLD))
    for _ in range(24):
        a.step()
    b = TeamSimulator(sc, RATE)
    C.restore(b, C.read(C.write(tmp_path / "cp.json", C.capture(a, 1.0)), sc, RATE))
    assert b.autopilots["uav2"].mode == MODE_HOLD
    assert b.autopilots["uav2"]._center == a.autopilots["uav2"]._center


def test_after_a_resume_an_answer_stamped_after_the_simulated_time_keeps_its_sender_alive_but_answers_no_tick():
    """Lockstep re-handshake: a controller's setpoint sent before the simulator resumed (simulated time went back)."""
    from uav_sim_bridge.lockstep import LockstepMembers

    wall = [0.0]
    m = LockstepMembers(4.0, lambda: wall[0])
    m.add("uav1")
    resumed = 20.0  # the checkpoint's time; the controller's clock was at 20.65 s when the simulator died
    assert m.answer("uav1", 20.65, sim_time=resumed) == ""
    assert m.stale == 1 and m.waiting_for(resumed + 0.05) == ["uav1"]  # the tick at 20.05 s still waits for it
    wall[0] = 3.9
    m.answer("uav1", 20.7, sim_time=resumed)
    wall[0] = 6.0
    assert m.check(resumed + 0.05) == []  # heard 2.1 s ago: alive, not dropped
    m.answer("uav1", 20.05, sim_time=20.05)  # the answer of this time line
    assert m.waiting_for(20.05) == [] and m.stale == 2


def test_vehicles_spawned_and_removed_at_run_time_are_resumed_as_they_were(tmp_path):
    from uav_sim_bridge.scenario import VehicleSpec

    sc = _pair()
    a = _flown(sc, 0.5)
    a.add_vehicle(VehicleSpec("uav3", "zagi_mav", (0.0, -200.0, 90.0), 0.5, 16.0))
    a.remove_vehicle("uav2")
    for _ in range(60):
        a.step()
    cp = C.read(C.write(tmp_path / "cp.json", C.capture(a, 1.0)), sc, RATE)
    assert [(v.id, v.spawned) for v in cp.vehicles] == [("uav1", False), ("uav3", True)]
    b = TeamSimulator(sc, RATE)
    C.restore(b, cp)
    assert list(b.vehicles) == ["uav1", "uav3"]
    _run_to((a, b), cp.step + 240)
    sa, sb = a.states(), b.states()
    assert all(float(np.linalg.norm(sa[v].position - sb[v].position)) < 0.05 for v in sa)


def test_a_landed_multirotor_is_resumed_on_the_ground_and_a_hovering_one_in_the_air(tmp_path):
    text = (DATA / "pair.yaml").read_text().replace("model: zagi_mav", "model: f450")
    text = text.replace("[-300.0, 0.0, 100.0]", "[-300.0, 0.0, 0.0]").replace(
        "[300.0, 0.0, 100.0]", "[300.0, 0.0, 20.0]"
    )
    (tmp_path / "f450s.yaml").write_text(text)
    sc = load_scenario(tmp_path / "f450s.yaml")
    a = TeamSimulator(sc, RATE)
    for _ in range(240):
        a.step()
    cp = C.read(C.write(tmp_path / "cp.json", C.capture(a, 1.0)), sc, RATE)
    b = TeamSimulator(sc, RATE)
    C.restore(b, cp)
    _run_to((a, b), cp.step + 240)
    sa, sb = a.states(), b.states()
    assert not b.autopilots["uav1"].armed and b.autopilots["uav2"].armed
    assert abs(float(sb["uav1"].position[2]) - float(sa["uav1"].position[2])) < 0.01  # on its gear
    assert float(np.linalg.norm(sa["uav2"].position - sb["uav2"].position)) < 0.05  # hovering on


MR_HOSTILE = [
    (("mr_command", "mode"), "fly", "mr_command.mode"),
    (("mr_command", "position"), [1e30, 0.0, 10.0], "mr_command.position[0]"),
    (("mr_command", "speed"), -1.0, "mr_command.speed"),
    (("internals", "controller._s.mode"), "warp", "controller._s.mode"),
    (("internals", "_last_motors"), [0.5, 0.5, 0.5], "_last_motors: expected 4 entries"),
    (("internals", "controller._s.vel_int"), [1e300, 0.0, 0.0], "controller._s.vel_int[0]"),
    (("command",), [0.0, 0.0, 10.0, 5.0, None], "a hovering model flies mr_command"),
]


@pytest.mark.parametrize("keys,value,field", MR_HOSTILE, ids=[h[2] for h in MR_HOSTILE])
def test_a_hostile_multirotor_field_is_refused_naming_it(tmp_path, keys, value, field):
    sc = _hovering(tmp_path)
    d = json.loads(C.write(tmp_path / "cp.json", C.capture(_flown(sc, 0.5), 1.0)).read_text())
    (tmp_path / "bad.json").write_text(json.dumps(_set(d, ("vehicles", 0, *keys), value)))
    with pytest.raises(C.CheckpointError) as err:
        C.read(tmp_path / "bad.json", sc, RATE)
    assert field in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_random_campaign_a_resumed_simulator_flies_on_as_the_original(tmp_path):
    """The claim over its range: any resumable model, setpoint mode, wind, fault and checkpoint time (seeded)."""
    from uav_sim_bridge.models.setpoint_modes import MODE_HEADING_ALT_SPEED, MODE_RETURN, MODE_VELOCITY

    models = ("zagi_mav", "unicycle", "f450", "point_mass")
    failures, worst = [], 0.0
    trials = 16  # 60 (seeds 0-59) once: 60/60, worst 41.6 mm
    for seed in range(trials):
        rng = random.Random(seed)
        m1, m2 = rng.choice(models), rng.choice(models)
        text = (DATA / "pair.yaml").read_text().replace("model: zagi_mav", f"model: {m1}", 1)
        text = text.replace("model: zagi_mav", f"model: {m2}").replace("100.0]", f"{rng.uniform(20, 150):.1f}]")
        f = tmp_path / f"campaign_{seed}.yaml"
        f.write_text(text)
        sc = load_scenario(f)
        a = TeamSimulator(sc, RATE)
        a.set_wind((rng.uniform(-5, 5), rng.uniform(-5, 5), 0.0))
        for vid in ("uav1", "uav2"):
            mode = rng.choice((MODE_POSITION, MODE_HOLD, MODE_VELOCITY, MODE_HEADING_ALT_SPEED, MODE_RETURN))
            sp = {
                MODE_POSITION: Setpoint(mode, position=(rng.uniform(-300, 300), rng.uniform(-300, 300), 60.0)),
                MODE_VELOCITY: Setpoint(mode, velocity=(rng.uniform(-8, 8), rng.uniform(-8, 8), 0.0)),
                MODE_HEADING_ALT_SPEED: Setpoint(mode, yaw=rng.uniform(-3, 3), altitude=80.0, airspeed=14.0),
            }.get(mode, Setpoint(mode))
            assert a.set_setpoint(vid, sp) == "", (seed, vid, sp)
        if rng.random() < 0.5:
            a.inject_fault("uav1", rng.choice(("gps_bias", "sensor_noise", "gps_loss")), 3.0, rng.uniform(0, 5))
        for _ in range(int(rng.uniform(0.5, 4.0) * RATE)):
            a.step()
        b = TeamSimulator(sc, RATE)
        C.restore(b, C.read(C.write(tmp_path / "cp.json", C.capture(a, 1.0)), sc, RATE))
        k0 = a.k
        _run_to((a, b), k0 + int(2 * RATE))
        sa, sb = a.states(), b.states()
        d = max(float(np.linalg.norm(sa[v].position - sb[v].position)) for v in sa)
        worst = max(worst, d)
        same_faults = [(x.fault, x.end) for x in a.active_faults("uav1")] == [
            (x.fault, x.end) for x in b.active_faults("uav1")
        ]
        if d > 0.05 or not same_faults:
            failures.append((seed, m1, m2, round(d, 3), same_faults))
    print(
        f"{trials - len(failures)}/{trials} resumed within 5 cm 2 s on (worst {worst * 1000:.1f} mm); failing: {failures}"
    )
    assert not failures
