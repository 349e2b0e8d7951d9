#!/usr/bin/env python3
"""Simulator benchmark: how fast the physics, the ROS bridge and the whole spine run.

Prints one table (and writes it as JSON with --json):
  raw        TeamSimulator core alone (JSBSim + autopilots, no ROS): real-time factor
  bridge     sim_bridge node at an unbounded real-time factor (ROS publishing, no subscribers)
  ratio      bridge / raw  (target >= 0.5 at N = 10)
  spine      full stack in lockstep (sim_bridge + level1/level2 stacks + mission planning):
             real-time factor of the run after start-up (targets >= 10 at N = 10, >= 2 at N = 25)
Each figure is the simulated time divided by the wall time of the stepping loop. On a
machine shared with other jobs the wall figures follow the load; the table also gives
simulated seconds per CPU second of the process (raw: this one; bridge: the node's own,
DDS threads included), whose ratio does not depend on the load.
raw and bridge are measured for --bridge-sizes (default N = 1, 10, 50), the spine for
--spine-sizes (default N = 5, 10, 25), all in one run (about 4 minutes here).
Run after `source scripts/env.sh`:

    python scripts/bench_sim.py [--bridge-sizes 1 10 50] [--spine-sizes 5 10 25] [--seconds 30] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def write_team(n: int, seconds: float, d: Path) -> tuple[Path, Path]:
    """A scenario with n MAVs on a ring 2R-6R from a target, and the bearing-circle mission."""
    rng = np.random.default_rng(n)
    lines = [
        f"name: bench{n}",
        "origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}",
        f"duration: {seconds}",
        "targets:\n  - {id: t1, position: [0.0, 0.0, 0.0]}",
        "vehicles:",
    ]
    for i in range(n):
        a = 2 * math.pi * i / n
        r = rng.uniform(200, 600)
        lines.append(
            f"  - {{id: uav{i + 1}, model: zagi_mav, position: [{r * math.cos(a):.1f}, {r * math.sin(a):.1f}, "
            f"{100 + 5 * (i % 4):.1f}], yaw_deg: {rng.uniform(-180, 180):.1f}, airspeed: 15.0}}"
        )
    scen = d / f"bench{n}.yaml"
    scen.write_text("\n".join(lines) + "\n")
    ids = ", ".join(f"uav{i + 1}" for i in range(n))
    mission = d / f"bench{n}_mission.yaml"
    mission.write_text(
        f"mission_id: bench{n}\nvehicles: [{ids}]\ntargets:\n  - {{id: t1, position: [0.0, 0.0, 0.0]}}\n"
        "tasks:\n  - id: orbit\n    type: track_target\n    target: t1\n"
        "    formation: {law: bearing_circular, radius: 100.0, rho: 2.0, altitude: 100.0, airspeed: 15.0}\n"
    )
    return scen, mission


def bench_raw(scen: Path, seconds: float) -> tuple[float, float]:
    """(real-time factor, simulated s per CPU s) of the core stepping alone."""
    from uav_sim_bridge.scenario import load_scenario
    from uav_sim_bridge.sim_core import TeamSimulator

    sim = TeamSimulator(load_scenario(scen))
    steps = int(seconds * sim.physics_rate)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        sim.step()
    return sim.t / (time.perf_counter() - t0), sim.t / (time.process_time() - c0)


_RTF = re.compile(r"simulated in ([0-9.]+) s of wall time \(real-time factor ([0-9.]+)\)")
_CPU = re.compile(r"\(([0-9.]+) simulated s per CPU s\)")


def _sim_rtf(log: str) -> float:
    m = _RTF.search(log)
    if not m:
        raise RuntimeError(f"no final real-time factor in the simulator's log:\n{log[-2000:]}")
    return float(m.group(2))


def _sim_cpu(log: str) -> float:
    m = _CPU.search(log)
    return float(m.group(1)) if m else math.nan


def bench_bridge(scen: Path, env: dict) -> tuple[float, float]:
    out = subprocess.run(
        [
            "ros2",
            "run",
            "uav_sim_bridge",
            "sim_bridge",
            "--ros-args",
            "-p",
            f"scenario_file:={scen}",
            "-p",
            "real_time_factor:=1000.0",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    return _sim_rtf(out.stdout + out.stderr), _sim_cpu(out.stdout + out.stderr)


def bench_spine(scen: Path, mission: Path, env: dict, logs: Path) -> float:
    out = subprocess.run(
        ["bash", str(REPO / "scripts" / "start_team.sh"), str(scen), str(mission), "--lockstep", "--logs", str(logs)],
        capture_output=True,
        text=True,
        env=env,
        timeout=1800,
    )
    return _sim_rtf(out.stdout + out.stderr)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bridge-sizes", type=int, nargs="*", default=[1, 10, 50], help="team sizes N of raw and bridge")
    ap.add_argument("--spine-sizes", type=int, nargs="*", default=[5, 10, 25], help="team sizes N of the spine")
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per measurement")
    ap.add_argument("--no-spine", action="store_true", help="skip the full-stack measurement")
    ap.add_argument("--json", type=Path, help="also write the table as JSON")
    opts = ap.parse_args(argv)
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(60 + os.getpid() % 30))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    rows = []
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="bench_sim_") as tmp:
        d = Path(tmp)
        spine_sizes = [] if opts.no_spine else opts.spine_sizes
        for n in sorted(set(opts.bridge_sizes) | set(spine_sizes)):
            scen, mission = write_team(n, opts.seconds, d)
            raw = bridge = spine = raw_cpu = bridge_cpu = math.nan
            if n in opts.bridge_sizes:
                raw, raw_cpu = bench_raw(scen, opts.seconds)
                bridge, bridge_cpu = bench_bridge(scen, env)
            if n in spine_sizes:
                spine = bench_spine(scen, mission, env, d / f"logs{n}")
            rows.append(
                {
                    "n": n,
                    "raw_rtf": raw,
                    "bridge_rtf": bridge,
                    "bridge_over_raw": bridge / raw,
                    "raw_sim_s_per_cpu_s": raw_cpu,
                    "bridge_sim_s_per_cpu_s": bridge_cpu,
                    "bridge_over_raw_cpu": bridge_cpu / raw_cpu,
                    "spine_lockstep_rtf": spine,
                }
            )
            print(f"  measured N={n} ({time.monotonic() - start:.0f} s)", file=sys.stderr, flush=True)
    print(f"\nsimulator benchmark: {opts.seconds:g} s simulated per figure, {os.cpu_count()} cores\n")
    print("|  N | raw RTF | bridge RTF | bridge/raw | spine lockstep RTF | raw sim/CPU | bridge sim/CPU | CPU ratio |")
    print("|---:|--------:|-----------:|-----------:|-------------------:|------------:|---------------:|----------:|")

    def cell(x: float, width: int, digits: int) -> str:
        return f"{'-':>{width}}" if math.isnan(x) else f"{x:{width}.{digits}f}"

    for r in rows:
        print(
            f"| {r['n']:2d} | {cell(r['raw_rtf'], 7, 1)} | {cell(r['bridge_rtf'], 10, 1)} "
            f"| {cell(r['bridge_over_raw'], 10, 2)} | {cell(r['spine_lockstep_rtf'], 18, 2)} "
            f"| {cell(r['raw_sim_s_per_cpu_s'], 11, 1)} | {cell(r['bridge_sim_s_per_cpu_s'], 14, 1)} "
            f"| {cell(r['bridge_over_raw_cpu'], 9, 2)} |"
        )
    print(f"\nwall time of the benchmark: {time.monotonic() - start:.0f} s")
    targets = [
        ("bridge/raw >= 0.5 at N = 10", 10, "bridge_over_raw", 0.5),
        ("spine lockstep RTF >= 10 at N = 10", 10, "spine_lockstep_rtf", 10.0),
        ("spine lockstep RTF >= 2 at N = 25", 25, "spine_lockstep_rtf", 2.0),
    ]
    print()
    for label, n, key, bound in targets:
        r = next((r for r in rows if r["n"] == n), None)
        verdict = (
            "not measured"
            if r is None or math.isnan(r[key])
            else ("met" if r[key] >= bound else f"NOT met ({r[key]:.2f})")
        )
        print(f"- {label}: {verdict}")
    if opts.json:
        opts.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
