#!/usr/bin/env python3
"""Identify the FDI energy model of the Zagi MAV and judge the engine-out detector on JSBSim flights.

1. Flies one JSBSim Zagi (the simulator core, no ROS) for ``--seconds`` of
   manoeuvring flight: every 8 s a new random airspeed (12-20 m/s), altitude
   (70-130 m) and yaw rate (0, +-0.3, +-0.5 rad/s) command, all three stepped
   at once.  Fits the energy-balance model of
   ``uav_level2_formation.fdi.detectors`` by least squares,
       de/dt = a u^2 V + b V^3 + c n^2 / V,
   and prints the coefficients next to the shipped defaults.
2. Runs the shipped ``FaultDetector`` (defaults) over a fresh manoeuvring
   flight with climb-rate noise 0.1 m/s (the sensing agent's default) and
   counts false alarms.
3. Injects an engine out at 4 times x 4 yaw rates and prints the detection
   latencies (simulated time).

Usage::

    source scripts/env.sh; python scripts/experiments/fdi_identify.py [--seconds 600] [--seed 1] [--out DIR]

Writes ``summary.json`` into ``--out`` (default ``results/experiments/fdi/``).
Exit code 0 when it ran.  Runtime: about a minute per 600 s of flight.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from uav_level2_formation.fdi.detectors import ENGINE_OUT, FaultDetector, FdiConfig
from uav_sim_bridge.models.types import HeadingAltSpeedCommand
from uav_sim_bridge.scenario import load_scenario
from uav_sim_bridge.sim_core import TeamSimulator

ROOT = Path(__file__).resolve().parents[2]

PHYSICS = 120  # Hz
SCENARIO = ROOT / "tests" / "data" / "pair.yaml"


def manoeuvres(seed: int):
    """Command schedule: a new (airspeed, altitude, yaw rate) every 8 s, stepped at once."""
    rng = np.random.default_rng(seed)
    cmds: dict[int, tuple[float, float, float]] = {}

    def at(t: float) -> tuple[float, float, float]:
        k = int(t // 8)
        if k not in cmds:
            cmds[k] = (
                float(rng.choice([12.0, 15.0, 18.0, 20.0])),
                float(rng.choice([70.0, 100.0, 130.0])),
                float(rng.choice([0.0, 0.3, -0.3, 0.5, -0.5])),
            )
        return cmds[k]

    return at


def fly(seconds: float, schedule, detector: FaultDetector | None = None, fault_at: float | None = None, seed: int = 0):
    """Fly uav1 of the pair scenario; feed the detector as the ROS stack does (50 Hz state, 5 Hz status, 10 Hz checks).

    Returns (alarms, samples) with samples = rows of (edot, throttle, airspeed, roll) at 20 Hz.
    """
    rng = np.random.default_rng(seed)
    sim = TeamSimulator(load_scenario(SCENARIO), physics_rate=PHYSICS)
    yaw, alarms, rows, prev_e = math.pi / 2, [], [], None
    for k in range(int(PHYSICS * seconds)):
        speed, alt, yaw_rate = schedule(k / PHYSICS)
        if k % 6 == 0:
            yaw += yaw_rate * 0.05
            sim.set_command("uav1", HeadingAltSpeedCommand(yaw, yaw_rate, alt, speed))
        if fault_at is not None and k == int(fault_at * PHYSICS):
            sim.inject_fault("uav1", "engine_out")
        sim.step()
        s, thr = sim.states()["uav1"], sim.vehicles["uav1"].throttle
        if k % 6 == 0:
            e = 0.5 * s.airspeed**2 + 9.80665 * s.position[2]
            if prev_e is not None:
                rows.append(((e - prev_e) / 0.05, thr, s.airspeed, s.rpy[0]))
            prev_e = e
        if detector is None:
            continue
        if k % 2 == 0:
            detector.on_state(
                sim.t, s.airspeed, s.velocity[2] + rng.normal(0, 0.1), roll=s.rpy[0] + rng.normal(0, 0.01)
            )
        if k % 24 == 0:
            detector.on_status(sim.t, thr)
        if k % 12 == 0:
            alarms += [d for d in detector.check(sim.t) if d.fault == ENGINE_OUT and d.active]
    return alarms, np.array(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "experiments" / "fdi")
    a = ap.parse_args()
    if not a.seconds > 10:
        ap.error("--seconds must be > 10")

    _, rows = fly(a.seconds, manoeuvres(a.seed))
    edot, thr, v, roll = rows.T
    x = np.column_stack([thr**2 * v, v**3, 1.0 / np.cos(roll) ** 2 / v])
    coef, *_ = np.linalg.lstsq(x, edot, rcond=None)
    d = FdiConfig()
    print(
        f"identified a={coef[0]:.4g} b={coef[1]:.4g} c={coef[2]:.4g}   shipped a={d.thrust_power} b={d.speed_power} c={d.load_power}"
    )

    det = FaultDetector()
    false_alarms, _ = fly(a.seconds, manoeuvres(a.seed + 1), det, seed=a.seed)
    print(
        f"manoeuvring nominal flight, {a.seconds:g} s: {len(false_alarms)} false alarms {[round(x.t, 1) for x in false_alarms]}"
    )

    lat = []
    for tf in (3.0, 7.0, 12.0, 20.0):
        for yr in (0.0, 0.2, -0.4, 0.6):
            al, _ = fly(tf + 5.0, lambda t, yr=yr: (15.0, 100.0, yr), FaultDetector(), fault_at=tf, seed=a.seed)
            lat.append(al[0].t - tf if al and al[0].t >= tf else math.inf)
    print(f"engine-out detection latency over {len(lat)} cases: median {np.median(lat):.2f} s, max {max(lat):.2f} s")

    a.out.mkdir(parents=True, exist_ok=True)
    summary = {
        "identified": dict(zip(("thrust_power", "speed_power", "load_power"), map(float, coef), strict=True)),
        "false_alarms": len(false_alarms),
        "nominal_seconds": a.seconds,
        "latency_s": {"median": float(np.median(lat)), "max": float(max(lat)), "all": [float(x) for x in lat]},
    }
    (a.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wrote {a.out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
