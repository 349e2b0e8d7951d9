"""Local situation awareness core: CV Kalman tracking, association, confirmation and deletion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from uav_level1_vehicle.core.detections import DetectorModel, WorldObjects, detect
from uav_level2_formation.situation.cpa import assess, closest_approach_sigma
from uav_level2_formation.situation.tracker import MultiTargetTracker, Scan, TrackerConfig, process_noise, transition

T = 0.1  # s, scan period (the simulator's ground truth, hence the detector, runs at 10 Hz)
SIGMA = 1.0  # m, detector position noise per axis (the sensing agent's default)
VEHICLE = 3


def scan_of(t, positions, sigma=SIGMA, origin=(0.0, 0.0, 100.0), max_range=2000.0, labels=None, classes=None):
    z = np.asarray(positions, dtype=float).reshape(-1, 3)
    m = len(z)
    return Scan(
        t=t,
        positions=z,
        position_covariances=np.repeat((sigma**2 * np.eye(3))[None], m, axis=0),
        classes=np.full(m, VEHICLE, dtype=int) if classes is None else np.asarray(classes, dtype=int),
        labels=tuple(labels) if labels is not None else ("",) * m,
        origin=None if origin is None else np.asarray(origin, dtype=float),
        max_range=max_range,
    )


def steady_state_position_sigma(q: float, sigma: float, dt: float) -> float:
    """Per-axis position sigma of the CV filter after its update, at steady state (discrete Riccati)."""
    f = np.array([[1.0, dt], [0.0, 1.0]])
    qq = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    h = np.array([[1.0, 0.0]])
    pp = solve_discrete_are(f.T, h.T, qq, np.array([[sigma**2]]))
    k = pp @ h.T / (h @ pp @ h.T + sigma**2)
    return math.sqrt(((np.eye(2) - k @ h) @ pp)[0, 0])


def crossing(t):
    """Own vehicle east at 15 m/s from (0, 0, 100); a target north at 15 m/s from (600, -450, 100).

    Closed form: r0 = (600, -450, 0), w = (-15, 15, 0): t* = -(r0 . w) / |w|^2 = 35 s,
    d* = |r0 + w t*| = |(75, 75, 0)| = 106.07 m.
    """
    own = np.array([15.0 * t, 0.0, 100.0]), np.array([15.0, 0.0, 0.0])
    tgt = np.array([600.0, -450.0 + 15.0 * t, 100.0]), np.array([0.0, 15.0, 0.0])
    return own, tgt


def test_the_model_matrices_are_the_cwna_model():
    f, q = transition(0.5), process_noise(0.5, 2.0)
    assert f[0, 3] == 0.5 and f[3, 3] == 1.0 and f[3, 0] == 0.0
    assert q[0, 0] == pytest.approx(2.0 * 0.5**3 / 3) and q[0, 3] == pytest.approx(2.0 * 0.5**2 / 2)
    assert q[3, 3] == pytest.approx(2.0 * 0.5) and np.all(np.linalg.eigvalsh(q) >= -1e-15)


def test_a_constant_velocity_crossing_target_is_tracked_within_the_filters_steady_state_error():
    """Bound: with Q and R at least the true ones (the target has no acceleration: true Q = 0), the
    filter's covariance upper-bounds its actual error covariance, so the RMS 3-D position error is at
    most sqrt(3) x the steady-state per-axis sigma of the discrete Riccati equation (0.88 m for
    q = 2 m^2/s^3, sigma = 1 m, T = 0.1 s). The samples are correlated over about a second, i.e.
    about 50 independent ones in 50 s: the RMS is allowed 50 % above that, which is still below the
    raw measurement's RMS error (sqrt(3) sigma = 1.73 m) - the filter must beat the raw detections.
    """
    rng = np.random.default_rng(1)
    trk = MultiTargetTracker()
    bound = 1.5 * math.sqrt(3.0) * steady_state_position_sigma(trk.config.accel_psd, SIGMA, T)
    assert bound < math.sqrt(3.0) * SIGMA
    pos_err, vel_err = [], []
    for k in range(600):
        t = k * T
        (own, _), (p, v) = crossing(t)
        trk.update(scan_of(t, p + rng.normal(0.0, SIGMA, 3), origin=own))
        tracks = trk.tracks(t)
        if t >= 5.0:  # after convergence of the velocity (initial sigma 20 m/s)
            assert len(tracks) == 1, [tr.number for tr in tracks]
            pos_err.append(np.linalg.norm(tracks[0].state[:3] - p))
            vel_err.append(np.linalg.norm(tracks[0].state[3:] - v))
    rms = math.sqrt(np.mean(np.square(pos_err)))
    assert rms < bound, (rms, bound)
    assert math.sqrt(np.mean(np.square(vel_err))) < 1.5  # m/s (steady-state sigma 1.1 m/s per axis)
    assert len(trk) == 1 and trk.tracks(59.9)[0].number == 1  # one track all along, never re-born


def test_closest_approach_of_a_tracked_crossing_target_matches_the_closed_form():
    """t* and d* from the track agree with the closed form (35 s, 106.07 m) within their own
    linearised uncertainty (normalised errors: mean square <= 2, every one < 4 sigma), and the
    uncertainty itself shrinks to metres and fractions of a second as the approach nears."""
    rng = np.random.default_rng(2)
    trk = MultiTargetTracker()
    t_star, d_star = 35.0, math.hypot(75.0, 75.0)
    norm_sq, final = [], None
    for k in range(341):
        t = k * T
        (own, vo), (p, _) = crossing(t)
        trk.update(scan_of(t, p + rng.normal(0.0, SIGMA, 3), origin=own))
        if t >= 10.0 and k % 5 == 0:
            tr = trk.tracks(t)[0]
            a = assess(own, vo, tr.state[:3][None], tr.state[3:][None])
            st, sd = closest_approach_sigma(tr.state[:3] - own, tr.state[3:] - vo, tr.covariance)
            et, ed = a.times[0] - (t_star - t), a.distances[0] - d_star
            assert abs(et) < 4 * st and abs(ed) < 4 * sd, (t, et, st, ed, sd)
            norm_sq += [(et / st) ** 2, (ed / sd) ** 2]
            final = (et, st, ed, sd)
    assert np.mean(norm_sq) <= 2.0, np.mean(norm_sq)
    et, st, ed, sd = final  # 1 s before the closest approach
    assert sd < 3.0 and st < 0.5 and abs(ed) < 5.0 and abs(et) < 0.5, final


def test_false_alarms_never_become_confirmed_tracks():
    """The detector model at one false alarm in every scan (uniform in its 150-m sphere) and no
    miss: 2000 scans (200 s) give exactly one confirmed track, the real vehicle."""
    rng = np.random.default_rng(3)
    model = DetectorModel(max_range=150.0, miss_probability=0.0, false_alarm_probability=1.0, position_sigma=SIGMA)
    trk = MultiTargetTracker()
    false_alarms, confirmed_counts = 0, []
    for k in range(2000):
        t = k * T
        own = np.array([0.0, 0.0, 100.0])
        other = np.array([[80.0 * math.cos(0.05 * t), 80.0 * math.sin(0.05 * t), 100.0]])
        world = WorldObjects(("uav2",), np.array([VEHICLE]), other, np.zeros((1, 3)), np.zeros(1))
        d = detect(own, 0.0, own, world, model, rng)
        false_alarms += int(d.false_alarm.sum())
        trk.update(
            Scan(t, d.positions, np.repeat(np.eye(3)[None], len(d), 0), d.classes, d.ids, origin=own, max_range=150.0)
        )
        confirmed_counts.append(len(trk.tracks(t)))
    assert false_alarms == 2000
    assert max(confirmed_counts[10:]) == 1 and min(confirmed_counts[10:]) == 1
    assert trk.tracks(199.9)[0].label == "uav2"


def test_a_confirmed_track_is_deleted_after_the_configured_consecutive_misses():
    cfg = TrackerConfig(delete_misses=4)
    trk = MultiTargetTracker(cfg)
    p = np.array([50.0, 0.0, 100.0])
    for k in range(20):
        trk.update(scan_of(k * T, p))
    assert len(trk.tracks(1.9)) == 1
    for j in range(cfg.delete_misses):
        assert len(trk) == 1, f"deleted after {j} misses"
        trk.update(scan_of((20 + j) * T, np.zeros((0, 3))))  # in range, not detected
    assert len(trk) == 0


def test_a_track_outside_the_sensor_range_is_not_missed_but_coasts_out():
    trk = MultiTargetTracker(TrackerConfig(delete_misses=2, max_coast=1.0))
    p = np.array([140.0, 0.0, 100.0])
    for k in range(10):
        trk.update(scan_of(k * T, p, max_range=150.0))
    for k in range(10, 19):  # the own vehicle has moved away: the object is beyond range
        trk.update(scan_of(k * T, np.zeros((0, 3)), origin=(-100.0, 0.0, 100.0), max_range=150.0))
    assert len(trk) == 1  # 9 empty scans but none covered it
    trk.update(scan_of(2.1, np.zeros((0, 3)), origin=(-100.0, 0.0, 100.0), max_range=150.0))
    assert len(trk) == 0  # 1.2 s > max_coast without an update


def test_a_tentative_track_needs_m_of_n_hits():
    trk = MultiTargetTracker(TrackerConfig(confirm_hits=3, confirm_window=5))
    p = np.array([30.0, 0.0, 100.0])
    trk.update(scan_of(0.0, p))
    trk.update(scan_of(0.1, p))
    assert len(trk) == 1 and not trk.tracks(0.1)  # 2 hits: tentative, not published
    trk.update(scan_of(0.2, p))
    assert len(trk.tracks(0.2)) == 1


def test_two_crossing_targets_keep_their_tracks_through_the_crossing():
    """Two vehicles crossing at right angles 20 m apart at closest: association by gating and
    assignment keeps each track on its object (labels are names only, never used to associate)."""
    rng = np.random.default_rng(4)
    trk = MultiTargetTracker()
    for k in range(400):
        t = k * T
        a = np.array([-300.0 + 15.0 * t, 0.0, 100.0])
        b = np.array([0.0, -300.0 + 15.0 * t + 20.0, 100.0])
        z = np.vstack([a, b]) + rng.normal(0.0, SIGMA, (2, 3))
        order = rng.permutation(2)  # the detector lists them in any order
        trk.update(scan_of(t, z[order], labels=np.array(["a", "b"])[order]))
        if t > 3.0:
            tr = {x.number: x for x in trk.tracks(t)}
            assert sorted(tr) == [1, 2], sorted(tr)
            assert np.linalg.norm(tr[1].state[:3] - a) < 5.0 and np.linalg.norm(tr[2].state[:3] - b) < 5.0, t


def test_a_late_scan_updates_the_existing_track_instead_of_starting_another():
    trk = MultiTargetTracker()
    v = np.array([15.0, 0.0, 0.0])
    for k in range(50):
        t = k * T
        trk.update(scan_of(t, np.array([15.0 * t, 0.0, 100.0])))
    # A neighbour table stamped 60 ms before the last detector scan, with the vehicle's own report.
    t = 4.9 - 0.06
    late = Scan(
        t=t,
        positions=np.array([[15.0 * t, 0.0, 100.0]]),
        position_covariances=np.eye(3)[None] * 4.0,
        classes=np.array([VEHICLE]),
        labels=("uav2",),
        velocities=v[None],
        velocity_covariances=np.eye(3)[None] * 0.25,
        identified=True,
    )
    trk.update(late)
    assert len(trk) == 1 and trk.tracks(4.9)[0].label == "uav2"
    assert trk.ident == ["uav2"]


def test_a_neighbour_report_and_detections_of_the_same_vehicle_are_one_track():
    rng = np.random.default_rng(5)
    trk = MultiTargetTracker()
    for k in range(100):
        t = k * T
        p = np.array([100.0 - 10.0 * t, 50.0, 100.0])
        trk.update(scan_of(t, p + rng.normal(0.0, SIGMA, 3)))
        if k % 2 == 0:
            rep = p + rng.normal(0.0, 1.0, 3)
            trk.update(
                Scan(
                    t + 0.05,
                    rep[None],
                    np.eye(3)[None] * 4.0,
                    np.array([VEHICLE]),
                    ("uav2",),
                    velocities=np.array([[-10.0, 0.0, 0.0]]),
                    velocity_covariances=np.eye(3)[None] * 0.25,
                    identified=True,
                )
            )
    tracks = trk.tracks(9.95)
    assert len(trk) == 1 and len(tracks) == 1 and tracks[0].label == "uav2"
    assert np.linalg.norm(tracks[0].state[3:] - [-10.0, 0.0, 0.0]) < 0.5


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"confirm_hits": 6, "confirm_window": 5}, "confirm_hits <= confirm_window"),
        ({"accel_psd": 0.0}, "accel_psd"),
        ({"gate_probability": 1.0}, "gate_probability"),
        ({"delete_misses": 0}, "delete_misses"),
    ],
)
def test_an_inconsistent_configuration_is_refused_with_the_reason(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MultiTargetTracker(TrackerConfig(**kwargs))


def test_a_measurement_just_outside_the_gate_of_a_track_starts_no_duplicate():
    """An error the model did not foresee (here 5 sigma of the innovation) is neither associated
    nor allowed to start a second track of the same object; a far one starts a new track."""
    trk = MultiTargetTracker()
    p = np.array([50.0, 0.0, 100.0])
    for k in range(50):
        trk.update(scan_of(k * T, p, sigma=0.5))
    tr = trk.tracks(4.9)[0]
    s = tr.covariance[:3, :3] + (0.5**2 + trk.config.min_position_sigma**2) * np.eye(3)
    off = 5.0 * math.sqrt(s[0, 0] + 0.25 * T**2)  # d2 ~ 25: beyond the 16.3 gate, inside 4 x gate
    trk.update(scan_of(5.0, p + [off, 0.0, 0.0], sigma=0.5))
    assert len(trk) == 1 and trk.misses == [1]
    trk.update(scan_of(5.1, p + [30.0, 0.0, 0.0], sigma=0.5))
    assert len(trk) == 2


def test_hostile_measurements_are_refused_and_the_rest_used():
    """A covariance of 1e300 raised LinAlgError and killed every vehicle's level 2 (issue 12)."""
    import math

    from uav_level2_formation.situation.tracker import MultiTargetTracker, Scan

    rng = np.random.default_rng(4)
    bads = [
        ("cov", lambda c, p: c.__setitem__((0, 0), 1e300)),
        ("cov", lambda c, p: c.__setitem__((0, 1), 5.0)),  # asymmetric
        ("cov", lambda c, p: c.__setitem__((2, 2), -4.0)),  # indefinite
        ("cov", lambda c, p: c.__setitem__((1, 1), math.inf)),
        ("pos", lambda c, p: p.__setitem__(0, 1e30)),
        ("pos", lambda c, p: p.__setitem__(2, math.nan)),
    ]
    for trial in range(60):
        tr = MultiTargetTracker()
        for k in range(5):
            pos = np.array([[0.0, 0.0, 50.0], [100.0, 0.0, 50.0], [0.0, 100.0, 50.0]]) + rng.normal(0, 0.5, (3, 3))
            cov = np.repeat(np.eye(3)[None], 3, axis=0)
            j = int(rng.integers(0, 3))
            _, spoil = bads[(trial + k) % len(bads)]
            spoil(cov[j], pos[j])
            refused = tr.update(Scan(t=0.1 * (k + 1), positions=pos, position_covariances=cov, labels=("a", "b", "c")))
            assert len(refused) == 1 and "abc"[j] in refused[0]
        assert tr.rejected_measurements == 5
        for view in tr.tracks(0.5, confirmed_only=False):
            assert np.all(np.isfinite(view.state)) and np.all(np.isfinite(view.covariance))
