"""Lockstep determinism of the simulator core (issue 3): same scenario + seed -> bit-identical runs.

A mixed team - JSBSim zagi_mav fixed wing, JSBSim f450 multirotor, and the
kinematic unicycle, point mass and 4th-order chain - in a steady wind, with GPS
noise, scheduled faults (GPS bias, stuck aileron, GPS noise increase, GPS loss)
and setpoints that change mode during the run, is stepped the way sim_bridge
steps it in lockstep (setpoints applied at 20 Hz control ticks, scheduled
events after each step, GPS fixes at 10 Hz). Every state array of every step is
compared with np.array_equal: twice in this process, and once more in a fresh
interpreter with another PYTHONHASHSEED (no dependence on str hashing, set
order or process-wide JSBSim state). A different seed must change the noisy
part (the GPS fixes), so the comparison can fail. The same team again in
Dryden turbulence (sigma_w = TURBULENCE): bit-identical too, in this process and
in the fresh one, and then a different seed changes the trajectories as well.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uav_sim_bridge.models.setpoint_modes import (
    MODE_HEADING_ALT_SPEED,
    MODE_POSITION,
    MODE_TAKEOFF,
    MODE_VELOCITY,
    Setpoint,
)
from uav_sim_bridge.scenario import FaultEvent, GeodeticOrigin, Scenario, TargetSpec, VehicleSpec
from uav_sim_bridge.sim_core import Periodic, TeamSimulator

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
PHYSICS_RATE, CONTROL_RATE, GPS_RATE = 120.0, 20.0, 10.0
DURATION = 8.0  # s of simulated time
TURBULENCE = 1.5  # m/s, sigma_w of the turbulent variant (MIL-F-8785C "moderate")
NAN3 = (math.nan, math.nan, math.nan)


def team_scenario(seed: int, turbulence: float = 0.0) -> Scenario:
    vehicles = (
        VehicleSpec("fw", "zagi_mav", (0.0, 0.0, 100.0), 0.0, 15.0),
        VehicleSpec("mr", "f450", (200.0, 0.0, 0.0), math.pi / 2, 0.0),
        VehicleSpec("uni", "unicycle", (0.0, 300.0, 80.0), math.pi, 15.0),
        VehicleSpec("pm", "point_mass", (-200.0, 0.0, 50.0), 0.0, 0.0),
        VehicleSpec("ch", "chain4", (0.0, -200.0, 60.0), 0.0, 0.0),
    )
    events = (
        FaultEvent(2.0, "fw", "gps_bias", 5.0),
        FaultEvent(3.0, "mr", "sensor_noise", 4.0),
        FaultEvent(4.0, "fw", "surface_stuck", 0.2, 2.0),
        FaultEvent(5.0, "uni", "gps_loss", 0.0, 1.0),
    )
    target = TargetSpec("t1", (0.0, 0.0, 0.0), (1.0, 0.5, 0.0))
    wind = (3.0, -1.0, 0.0)
    return Scenario(
        "determinism", "<test>", ORIGIN, seed, DURATION, vehicles, (target,), wind, "", events, turbulence=turbulence
    )


def control(vid: str, t: float) -> Setpoint:
    """The setpoint a controller answers the tick at time t with (changes mode during the run)."""
    if vid == "fw":
        return Setpoint(MODE_HEADING_ALT_SPEED, yaw=0.0 if t < 1.0 else 0.8, altitude=110.0, airspeed=16.0)
    if vid == "mr":
        if t < 4.0:
            return Setpoint(MODE_TAKEOFF, position=(math.nan, math.nan, 20.0))
        return Setpoint(MODE_POSITION, position=(220.0, 30.0, 20.0))
    if vid == "uni":
        return Setpoint(MODE_HEADING_ALT_SPEED, yaw=math.pi - 0.1 * t, yaw_rate=-0.1, altitude=85.0, airspeed=15.0)
    if vid == "pm":
        return Setpoint(MODE_POSITION, position=(-150.0, 50.0, 60.0))
    return Setpoint(MODE_VELOCITY, velocity=(2.0, 1.0, 0.5) if t < 3.0 else (-1.0, 2.0, 0.0))


def run(seed: int = 7, turbulence: float = 0.0) -> dict[str, np.ndarray]:
    """Step the team through DURATION s; every state, command and fix of every step as arrays."""
    sim = TeamSimulator(team_scenario(seed, turbulence), PHYSICS_RATE)
    tick, gps = Periodic(CONTROL_RATE, PHYSICS_RATE), Periodic(GPS_RATE, PHYSICS_RATE)
    tick.due(0)  # as sim_bridge: ticks are answered from t = 1/lockstep_rate on
    rows: dict[str, list] = {k: [] for k in ("t", "state", "throttle", "gps_t", "gps", "faults")}
    while sim.t < DURATION - 1e-9:
        ended = sim.step()
        started = sim.start_due_events()
        rows["faults"] += [(sim.t, f.onset, f.end, f.magnitude, 1.0) for f in started]
        rows["faults"] += [(sim.t, f.onset, f.end, f.magnitude, 0.0) for f in ended]
        states = sim.states()
        rows["t"].append(sim.t)
        rows["state"].append(
            [
                np.concatenate((s.position, s.velocity, s.rpy, s.body_rates, (s.airspeed, s.lat, s.lon, s.alt_msl)))
                for s in states.values()
            ]
        )
        rows["throttle"].append([sim.autopilots[v].throttle for v in states])
        if gps.due(sim.k):
            rows["gps_t"].append(sim.t)
            fixes = [sim.gps_fix(v, s) for v, s in states.items()]
            rows["gps"].append([(f.lat, f.lon, f.alt, *f.position) for f in fixes])
        if tick.due(sim.k):
            for v in sim.vehicles:
                assert sim.set_setpoint(v, control(v, sim.t)) == "", v
    assert list(states) == ["fw", "mr", "uni", "pm", "ch"]
    return {k: np.array(v, dtype=float) for k, v in rows.items()}


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    return run()


@pytest.fixture(scope="module")
def turbulent() -> dict[str, np.ndarray]:
    return run(turbulence=TURBULENCE)


def assert_bit_identical(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape, k
        # equal_nan: a lost GPS fix is NaN in both runs; every other number must be the same float64.
        assert np.array_equal(a[k], b[k], equal_nan=True), f"{k} differs: max |diff| {np.nanmax(np.abs(a[k] - b[k]))}"


def test_the_team_actually_flies_the_setpoints_and_the_faults(reference):
    s, n = reference["state"], len(reference["t"])
    assert n == int(DURATION * PHYSICS_RATE)
    assert s[-1, 1, 2] > 10.0  # the multirotor took off (z)
    assert abs(s[-1, 0, 8] - s[0, 0, 8]) > 0.1  # the fixed wing turned (yaw, rad)
    assert np.all(np.isfinite(s))
    assert len(reference["faults"]) == 4 + 2  # four scheduled faults started, the two with a duration ended
    gps = reference["gps"]
    assert np.isnan(gps[:, 2, 0]).any() and np.isfinite(gps[:, 2, 0]).any()  # uni's GPS lost, then back


def test_two_runs_of_the_same_scenario_and_seed_are_bit_identical(reference):
    assert_bit_identical(reference, run())


def test_a_fresh_process_with_another_hash_seed_gives_the_same_bits(reference, turbulent, tmp_path):
    out, out_turbulent = tmp_path / "run.npz", tmp_path / "turbulent.npz"
    here = Path(__file__).resolve().parent
    repo = here.parents[2]
    path = [str(here), str(repo / "uav_sim_bridge"), str(repo / "uav_team_msgs")]
    code = (
        "import sys, numpy as np\n"
        f"sys.path[:0] = {path!r}\n"
        "import test_lockstep_determinism as t\n"
        f"np.savez({str(out)!r}, **t.run())\n"
        f"np.savez({str(out_turbulent)!r}, **t.run(turbulence=t.TURBULENCE))\n"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=300)
    with np.load(out) as z:
        assert_bit_identical(reference, {k: z[k] for k in z.files})
    with np.load(out_turbulent) as z:
        assert_bit_identical(turbulent, {k: z[k] for k in z.files})


def test_another_seed_changes_the_noise_and_nothing_else(reference):
    other = run(seed=8)
    assert not np.array_equal(reference["gps"], other["gps"], equal_nan=True)
    assert np.nanmax(np.abs(reference["gps"][..., 3:] - other["gps"][..., 3:])) > 0.5  # m: a different noise draw
    # No stochastic physics in this scenario (steady wind, no turbulence): the truth is seed-independent.
    assert np.array_equal(reference["state"], other["state"])


def test_turbulent_runs_are_bit_identical_and_the_gusts_move_every_vehicle_with_wind(reference, turbulent):
    assert_bit_identical(turbulent, run(turbulence=TURBULENCE))
    s, calm = turbulent["state"], reference["state"]
    assert np.all(np.isfinite(s))
    moved = [float(np.abs(s[:, i, :6] - calm[:, i, :6]).max()) for i in range(5)]  # position, velocity
    assert all(m > 0.05 for m in moved[:4]), moved  # fw, mr, uni, pm fly in the gusts
    assert moved[4] == 0.0, moved  # the chain has no wind, hence no turbulence


def test_another_seed_in_turbulence_changes_the_trajectories(turbulent):
    other = run(seed=8, turbulence=TURBULENCE)
    diff = [float(np.abs(turbulent["state"][:, i, :3] - other["state"][:, i, :3]).max()) for i in range(4)]
    assert all(d > 0.01 for d in diff), diff  # m: other gusts, other paths


def test_jsbsim_random_generators_are_seeded_from_the_scenario_seed():
    a, b = TeamSimulator(team_scenario(7)), TeamSimulator(team_scenario(8))
    seeds = [[sim.vehicles[v].aircraft.fdm["simulation/randomseed"] for v in ("fw", "mr")] for sim in (a, b)]
    assert seeds[0] == [a.vehicle_seed("fw") % 2**31, a.vehicle_seed("mr") % 2**31]
    assert seeds[0][0] != seeds[0][1] and seeds[0] != seeds[1]
