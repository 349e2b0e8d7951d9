"""FDI residuals: detection times, no alarms on noisy nominal data, clearing; the energy model on JSBSim flights."""

import math
from pathlib import Path

import numpy as np
import pytest

from uav_level2_formation.fdi.detectors import (
    COMM_LOSS,
    ENGINE_OUT,
    GPS_BIAS,
    GPS_LOSS,
    HEADING_ALT_SPEED,
    HEARTBEAT_LOSS,
    SURFACE_STUCK,
    FaultDetector,
    FdiConfig,
)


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


def test_the_engine_check_is_off_for_a_multirotor_and_on_for_a_fixed_wing():
    # A hover at 0 m/s with throttle 0.6 is far outside the fixed-wing energy model: on a multirotor (named by
    # AutopilotStatus.vehicle_model) the engine-out check must not run; on a fixed wing the same data is an alarm.
    for fixed_wing, expect in ((False, []), (True, [ENGINE_OUT])):
        det, rng = FaultDetector(), np.random.default_rng(3)
        det.on_status(0.0, 0.6, fixed_wing)
        found = fly(det, 0, 20, rng, engine=False)
        assert sorted({x.fault for x in found if x.active}) == expect, fixed_wing
        assert det.residuals(20.0)[ENGINE_OUT][2] is fixed_wing  # "evaluated" in /diagnostics


def test_heartbeat_and_gps_losses_are_detected_and_cleared():
    det, rng = FaultDetector(FdiConfig(heartbeat_timeout=2.0, gps_timeout=2.0)), np.random.default_rng(2)
    fly(det, 0, 10, rng)
    found = fly(det, 10, 15, rng, status=False)
    hb = next(x for x in found if x.fault == HEARTBEAT_LOSS)
    assert hb.active and hb.t - hb.onset > 2.0 and hb.t - 10.0 <= 3.0
    found = fly(det, 15, 16, rng)
    assert any(x.fault == HEARTBEAT_LOSS and not x.active for x in found)
    checks = [x for k in range(1, 22) for x in det.check(16.0 + 0.1 * k)]  # the 10 Hz loop, no state since t = 16
    gps = next(x for x in checks if x.fault == GPS_LOSS)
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


# --- stuck control surface ------------------------------------------------------------------------------------------


def _jsbsim_lateral(seconds, schedule, fault_at=None, stuck=0.0, seed=0, fixed_wing=True):
    """uav1 (JSBSim Zagi) flown the way vehicle control flies guidance: the yaw setpoint integrates the commanded
    turn rate (clipped to the bank limit) and is re-seeded when it leads by more than 30 deg; the detector gets the
    setpoints, 50 Hz noisy states, 5 Hz status. Returns (detections [(t, fault, active)], max |bank residual|)."""
    from uav_sim_bridge.models.types import HeadingAltSpeedCommand
    from uav_sim_bridge.scenario import load_scenario
    from uav_sim_bridge.sim_core import TeamSimulator

    rng, det = np.random.default_rng(seed), FaultDetector()
    sim = TeamSimulator(load_scenario(Path(__file__).parents[2] / "data" / "pair.yaml"))
    yaw, out, worst = math.pi / 2, [], 0.0
    for k in range(int(120 * seconds)):
        speed, alt, yaw_rate = schedule(k / 120)
        if k % 6 == 0:
            s = sim.states()["uav1"]
            w_max = 9.80665 * math.tan(math.radians(30.0)) / speed
            yaw_rate = min(max(yaw_rate, -w_max), w_max)
            if abs(math.remainder(yaw - s.rpy[2], 2 * math.pi)) > math.radians(30.0):
                yaw = float(s.rpy[2])
            yaw = math.remainder(yaw + yaw_rate * 0.05, 2 * math.pi)
            sim.set_command("uav1", HeadingAltSpeedCommand(yaw, yaw_rate, alt, speed))
            assert det.on_setpoint(sim.t, HEADING_ALT_SPEED, yaw, yaw_rate, alt) == ""
        if fault_at is not None and k == int(fault_at * 120):
            sim.inject_fault("uav1", "surface_stuck", magnitude=stuck)
        sim.step()
        s = sim.states()["uav1"]
        if k % 2 == 0:
            v = s.velocity + rng.normal(0, 0.1, 3)
            det.on_state(
                sim.t, s.airspeed + rng.normal(0, 0.1), v[2], roll=s.rpy[0] + rng.normal(0, 0.01),
                yaw=s.rpy[2] + rng.normal(0, 0.0087), position=s.position, velocity=v,
            )  # fmt: skip
        if k % 24 == 0:
            det.on_status(sim.t, sim.vehicles["uav1"].throttle, fixed_wing=fixed_wing)
        if k % 12 == 0:
            out += [(d.t, d.fault, d.active) for d in det.check(sim.t)]
            worst = max(worst, abs(det.surface.residual))
    return out, worst


@pytest.mark.parametrize("seed", [4, 6])
def test_jsbsim_turn_speed_and_altitude_steps_raise_no_alarm_at_all(seed):
    rng = np.random.default_rng(seed)  # seed 6 holds the hardest case seen: a full roll reversal at 12 m/s
    steps = [
        (rng.choice([12.0, 15.0, 20.0]), rng.choice([70.0, 100.0, 130.0]), rng.choice([0.0, 0.5, -0.5, 0.2, -0.2]))
        for _ in range(40)
    ]
    found, worst = _jsbsim_lateral(300.0, lambda t: steps[int(t // 8)], seed=seed)
    assert found == [], found
    assert worst < FdiConfig().surface_residual * 1.6  # the residual is evaluated (not vacuously quiet)


@pytest.mark.parametrize(
    "stuck, turn",
    [(0.0, 0.2), (0.0, -0.3), (0.3, 0.0), (-0.2, 0.0), (0.05, 0.1)],
    ids=["neutral-left-turn", "neutral-right-turn", "right-roll", "left-roll", "slight-in-a-turn"],
)
def test_a_stuck_aileron_is_identified_within_six_seconds_and_not_as_an_engine_out(stuck, turn):
    found, _ = _jsbsim_lateral(20.0, lambda t: (15.0, 100.0, turn if t > 10.0 else 0.0), fault_at=10.0, stuck=stuck)
    first = [(t, f) for t, f, a in found if a]
    assert first and first[0][1] == SURFACE_STUCK and 10.0 < first[0][0] <= 16.0, found
    assert ENGINE_OUT not in {f for _, f in first}, found


def test_the_surface_check_is_off_for_a_vehicle_that_is_not_a_fixed_wing():
    found, worst = _jsbsim_lateral(20.0, lambda t: (15.0, 100.0, 0.2), fault_at=5.0, stuck=0.0, fixed_wing=False)
    assert not any(f == SURFACE_STUCK for _, f, _ in found) and worst == 0.0


# --- GPS bias (through the sensing core: GPS fixes propagated with the INS velocity) ----------------------------------


def _gps_flight(t0, t1, det, est, rng, bias=lambda t: (0.0, 0.0), sigma=1.0):
    """A 15 m/s circle (radius 100 m) at 100 m; 10 Hz fixes with sigma noise plus bias(t), 50 Hz INS; the sensing
    core's estimate is fed to the detector; checks at 10 Hz. Returns the detections."""
    from uav_level1_vehicle.core.estimate import GpsFix, RawState

    out = []
    for k in range(int(round(t0 * 50)), int(round(t1 * 50))):
        t, w = k / 50, 0.15
        p = np.array([100 * math.cos(w * t), 100 * math.sin(w * t), 100.0])
        v = np.array([-15 * math.sin(w * t), 15 * math.cos(w * t), 0.0])
        if k % 5 == 0:
            b = bias(t)
            est.on_gps(GpsFix(t, p + np.array([b[0], b[1], 0.0]) + rng.normal(0, sigma, 3) * [1, 1, 2], True, 1.0))
        q = np.array([0.0, 0.0, math.sin((w * t + math.pi / 2) / 2), math.cos((w * t + math.pi / 2) / 2)])
        e = est.on_raw(RawState(t, p, v, q, np.zeros(3), math.nan))
        det.on_state(t, 15.0, e.velocity[2], e.gps_valid, yaw=e.yaw, position=e.position, velocity=e.velocity)
        det.on_status(t, 0.5)
        if k % 5 == 0:
            out += det.check(t)
    return out


def _sensing(seed):
    from uav_level1_vehicle.core.estimate import EstimatorConfig, StateEstimator

    return StateEstimator(EstimatorConfig(), np.random.default_rng(seed))


def test_gps_noise_raises_no_bias_alarm_in_ten_minutes_and_a_20_m_jump_is_found_within_one_second():
    rng = np.random.default_rng(7)
    det, est = FaultDetector(FdiConfig(engine_residual=-1e4)), _sensing(7)  # (the energy model is not flown here)
    assert _gps_flight(0, 600, det, est, rng) == []
    assert det.gps_bias.residual < 0.3 * det.cfg.gps_bias_threshold
    jump = (20.0 / math.sqrt(2), 20.0 / math.sqrt(2))  # what /sim/inject_fault gps_bias 20 does: north-east
    found = _gps_flight(600, 620, det, est, rng, bias=lambda t: jump)
    d = next(x for x in found if x.fault == GPS_BIAS)
    assert d.active and 600.0 < d.t <= 601.0 and d.residual > d.threshold, d
    assert [x.fault for x in found] == [GPS_BIAS]  # and nothing else: the bias is latched, not cleared
    found = _gps_flight(620, 640, det, est, rng)  # the receiver is right again: the step back clears it
    assert [(x.fault, x.active) for x in found] == [(GPS_BIAS, False)]


def test_a_bias_below_the_threshold_and_a_gps_loss_are_not_a_bias():
    rng = np.random.default_rng(8)
    det, est = FaultDetector(FdiConfig(engine_residual=-1e4)), _sensing(8)
    found = _gps_flight(0, 60, det, est, rng, bias=lambda t: (4.0, 0.0) if t > 30 else (0.0, 0.0))
    assert found == []


def test_tenfold_gps_noise_is_flagged_as_a_gps_fault():
    rng = np.random.default_rng(9)
    det, est = FaultDetector(FdiConfig(engine_residual=-1e4)), _sensing(9)
    _gps_flight(0, 60, det, est, rng)
    found = _gps_flight(60, 90, det, est, rng, sigma=10.0)
    assert any(x.fault == GPS_BIAS and x.active for x in found)


# --- comm loss ------------------------------------------------------------------------------------------------------


def test_comm_loss_once_neighbours_were_heard_and_never_for_a_lone_vehicle():
    det = FaultDetector()
    for k in range(100):  # alone: empty tables
        det.on_neighbors(k * 0.1, [])
        assert det.check(k * 0.1) == []
    found = []
    for k in range(100, 400):  # 10 Hz tables; broadcasts heard with ages 0..0.3 s; the link dies at t = 20
        t = k * 0.1
        ages = [0.1 * (k % 3), 0.05] if t < 20.0 else [a for a in (t - 20.0, t - 19.95) if a < 2.0]
        det.on_neighbors(t, ages)
        found += det.check(t)
    d = found[0]
    assert d.fault == COMM_LOSS and d.active and 23.0 <= d.t <= 23.2 and d.onset == pytest.approx(20.0, abs=0.06)
    det.on_neighbors(40.0, [0.02])
    assert [(x.fault, x.active) for x in det.check(40.0)] == [(COMM_LOSS, False)]


# --- garbage in -----------------------------------------------------------------------------------------------------


def test_non_finite_inputs_are_rejected_with_a_reason_and_change_nothing():
    det = FaultDetector()
    det.on_status(0.0, 0.6)
    det.on_state(0.0, 15.0, 0.0, yaw=0.0, position=(0, 0, 100), velocity=(15, 0, 0))
    assert "non-finite" in det.on_state(0.02, math.nan, 0.0)
    assert "non-finite position" in det.on_state(0.02, 15.0, 0.0, position=(math.inf, 0, 0), velocity=(15, 0, 0))
    assert "negative airspeed" in det.on_state(0.02, -3.0, 0.0)
    assert "yaw nan" in det.on_setpoint(0.02, HEADING_ALT_SPEED, math.nan, 0.0)
    assert "non-finite stamp" in det.on_status(math.nan, 0.5)
    assert "non-finite stamp" in det.on_neighbors(math.inf, [0.1])
    det.on_neighbors(0.02, [math.nan, -1.0])
    assert det.rejected == {"state": 3, "setpoint": 1, "status": 1, "neighbors": 2}
    assert det.check(0.05) == [] and det.energy_residual == 0.0 and det.gps_bias.residual == 0.0
    assert det.residuals(0.05)[COMM_LOSS][2] is False  # no neighbour was ever heard


def test_bad_lateral_and_gps_bias_configuration_is_refused():
    with pytest.raises(ValueError, match="max_bank"):
        FaultDetector(FdiConfig(max_bank=math.radians(95)))
    with pytest.raises(ValueError, match="gps_bias_baseline_tau"):
        FaultDetector(FdiConfig(gps_bias_tau=5.0, gps_bias_baseline_tau=10.0))
    with pytest.raises(ValueError, match="comm_timeout"):
        FaultDetector(FdiConfig(comm_timeout=-1.0))
