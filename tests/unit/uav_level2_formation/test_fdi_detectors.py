"""FDI residuals: detection times, no alarms on noisy nominal data, clearing; the energy model on JSBSim flights."""

import math
from pathlib import Path

import numpy as np
import pytest

from uav_level2_formation.fdi.detectors import ENGINE_OUT, GPS_LOSS, HEARTBEAT_LOSS, FaultDetector, FdiConfig


def fly(det, t0, t1, rng, airspeed=15.0, roll=lambda t: 0.0, throttle=lambda t: 0.6, engine=True, status=True):
    """Feed 50 Hz states whose energy rate follows the detector's model (minus the thrust term with the engine out),
    5 Hz status, checks at 10 Hz; return the detections."""
    out = []
    for k in range(int(round(t0 * 50)), int(round(t1 * 50))):
        t = k / 50
        edot = det.expected_energy_rate(airspeed, throttle(t), roll(t))
        if not engine:
            edot -= det.cfg.thrust_power * throttle(t) ** 2 * airspeed
        det.on_state(t, airspeed, edot / 9.80665 + rng.normal(0, 0.1), roll=roll(t) + rng.normal(0, 0.01))
        if status and k % 10 == 0:
            det.on_status(t, throttle(t))
        if k % 5 == 0:
            out += det.check(t)
    return out


def test_noisy_nominal_flight_raises_no_alarm_in_turns_and_full_throttle():
    det, rng = FaultDetector(), np.random.default_rng(0)
    found = fly(
        det, 0, 600, rng,
        roll=lambda t: math.radians(30) * math.sin(t / 7),
        throttle=lambda t: 1.0 if (t // 20) % 2 else 0.3,
    )  # fmt: skip
    assert found == []


def test_engine_out_is_detected_within_two_seconds_and_clears_when_thrust_returns():
    det, rng = FaultDetector(), np.random.default_rng(1)
    assert fly(det, 0, 30, rng) == []
    # engine out at t = 30: the autopilot opens the throttle within 0.5 s
    found = fly(det, 30, 40, rng, throttle=lambda t: min(1.0, 0.6 + (t - 30)), engine=False)
    d = next(x for x in found if x.fault == ENGINE_OUT)
    assert d.active and d.t - 30.0 <= 2.0 and d.residual < det.cfg.engine_residual
    found = fly(det, 40, 45, rng)
    assert [(x.fault, x.active) for x in found] == [(ENGINE_OUT, False)]


def test_heartbeat_and_gps_losses_are_detected_and_cleared():
    det, rng = FaultDetector(FdiConfig(heartbeat_timeout=2.0, gps_timeout=2.0)), np.random.default_rng(2)
    fly(det, 0, 10, rng)
    found = fly(det, 10, 15, rng, status=False)
    hb = next(x for x in found if x.fault == HEARTBEAT_LOSS)
    assert hb.active and hb.t - hb.onset > 2.0 and hb.t - 10.0 <= 3.0
    found = fly(det, 15, 16, rng)
    assert any(x.fault == HEARTBEAT_LOSS and not x.active for x in found)
    gps = next(x for x in det.check(16.0 + 2.1) if x.fault == GPS_LOSS)  # no state at all since t = 16
    assert gps.active
    det2 = FaultDetector()
    det2.on_status(0.0, 0.6)
    det2.on_state(0.0, 15.0, 0.0, gps_valid=False)
    assert [x.fault for x in det2.check(0.1)] == [GPS_LOSS]  # a dead-reckoned estimate is flagged at once


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="thrust_power"):
        FaultDetector(FdiConfig(thrust_power=0.0))
    with pytest.raises(ValueError, match="engine_residual"):
        FaultDetector(FdiConfig(engine_residual=3.0))
    with pytest.raises(ValueError, match="energy_tau"):
        FaultDetector(FdiConfig(energy_tau=math.nan))


def _jsbsim_flight(seconds, schedule, fault_at=None, seed=0):
    """One JSBSim Zagi fed to the shipped detector the way the stack does (50 Hz state, 5 Hz status, 10 Hz checks)."""
    from uav_sim_bridge.models.types import HeadingAltSpeedCommand
    from uav_sim_bridge.scenario import load_scenario
    from uav_sim_bridge.sim_core import TeamSimulator

    rng, det = np.random.default_rng(seed), FaultDetector()
    sim = TeamSimulator(load_scenario(Path(__file__).parents[2] / "data" / "pair.yaml"))  # uav1: Zagi at 100 m, 15 m/s
    yaw, alarms = math.pi / 2, []
    for k in range(int(120 * seconds)):
        speed, alt, yaw_rate = schedule(k / 120)
        if k % 6 == 0:
            yaw += yaw_rate * 0.05
            sim.set_command("uav1", HeadingAltSpeedCommand(yaw, yaw_rate, alt, speed))
        if fault_at is not None and k == int(fault_at * 120):
            sim.inject_fault("uav1", "engine_out")
        sim.step()
        s = sim.states()["uav1"]
        if k % 2 == 0:
            det.on_state(sim.t, s.airspeed, s.velocity[2] + rng.normal(0, 0.1), roll=s.rpy[0] + rng.normal(0, 0.01))
        if k % 24 == 0:
            det.on_status(sim.t, sim.vehicles["uav1"].throttle)
        if k % 12 == 0:
            alarms += [d.t for d in det.check(sim.t) if d.fault == ENGINE_OUT and d.active]
    return alarms


def test_jsbsim_manoeuvres_raise_no_alarm_and_an_engine_out_is_found_within_two_seconds():
    rng = np.random.default_rng(4)
    steps = [
        (rng.choice([12.0, 15.0, 20.0]), rng.choice([70.0, 100.0, 130.0]), rng.choice([0.0, 0.5, -0.5]))
        for _ in range(12)
    ]
    assert _jsbsim_flight(96.0, lambda t: steps[int(t // 8)]) == []  # speed, altitude and yaw-rate steps at once
    for t_fault, yaw_rate in ((5.0, 0.0), (9.0, -0.4)):
        alarms = _jsbsim_flight(t_fault + 4.0, lambda t, r=yaw_rate: (15.0, 100.0, r), fault_at=t_fault)
        assert alarms and t_fault < alarms[0] <= t_fault + 2.0, (t_fault, yaw_rate, alarms)
