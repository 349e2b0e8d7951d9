#!/usr/bin/env python3
"""Simulator benchmark: how fast the physics, the ROS bridge and the whole spine run.

Prints one table (and writes it as JSON with --json):
  raw        TeamSimulator core alone (JSBSim + autopilots, no ROS): real-time factor
  bridge     sim_bridge node at an unbounded real-time factor (ROS publishing, no subscribers)
  ratio      bridge / raw  (target >= 0.5 at N = 10)
  spine      full stack in lockstep (scripts/start_team.sh --lockstep: sim_bridge + network emulator +
             level-1/2 stacks + mission planning): real-time factor of the steady stepping (targets
             >= 10 at N = 10, >= 2 at N = 25)
Every figure is simulated time / wall time of the stepping, measured the same way for every N:
  raw     the stepping loop in this process: --seconds simulated, or less if --raw-wall s of wall time
          ran out first (the RTF of what ran);
  bridge  the node's own figure (from its first step to its end, start-up excluded): --seconds simulated,
          or, when --bridge-wall s of wall time (start-up included) ran out first, its last progress
          report (the same figure over what ran, every 10 s of wall time);
  spine   /clock as this process receives it: from the first /clock at or after --warmup s simulated
          (the processes are up, the lockstep is running and the mission has reached every vehicle)
          to the last one when the run stops: after --spine-wall s of wall time, or --spine-seconds
          simulated, whichever comes first.
On a machine shared with other jobs the wall figures follow the load; the table also gives
simulated seconds per CPU second of the process (raw: this one; bridge: the node's own, DDS threads
included), whose ratio does not depend on the load. raw and bridge are measured for --bridge-sizes
(default N = 1, 10, 50) one after the other (never in parallel: on 2 cores that would distort both),
the spine for --spine-sizes (default N = 5, 10, 25); the total wall time is printed (about 2 minutes
here; every stage has a wall-time bound, so it always finishes). A figure that could not be measured (a
loaded machine) is listed with the reason under NOT MEASURED / PARTIAL, and the exit status stays 0 unless
--strict. Run after `source scripts/env.sh`:

    python scripts/bench_sim.py [--bridge-sizes 1 10 50] [--spine-sizes 5 10 25] [--seconds 10] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


class BenchError(RuntimeError):
    """A figure could not be measured; the message says which and why."""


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


def bench_raw(scen: Path, seconds: float, wall_budget: float) -> tuple[float, float]:
    """(real-time factor, simulated s per CPU s) of the core stepping alone, over what ran."""
    from uav_sim_bridge.scenario import load_scenario
    from uav_sim_bridge.sim_core import TeamSimulator

    sim = TeamSimulator(load_scenario(scen))
    steps = int(seconds * sim.physics_rate)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        sim.step()
        if k % 20 == 19 and time.perf_counter() - t0 > wall_budget:
            break
    return sim.t / (time.perf_counter() - t0), sim.t / (time.process_time() - c0)


_FINAL = re.compile(
    r"duration [0-9.e+-]+ s reached: ([0-9.]+) s simulated in ([0-9.]+) s of wall time \(real-time factor ([0-9.]+)\)"
)
_CPU = re.compile(r"\(([0-9.]+) simulated s per CPU s\)")
_PROGRESS = re.compile(r"t = ([0-9.]+) s, real-time factor ([0-9.]+)")
_MISSED = "lockstep: no setpoint"


def _stop(proc: subprocess.Popen, grace: float = 15.0) -> None:
    """Ctrl-C to the process group (start_team.sh stops its stacks on it), then SIGKILL if it lingers."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _run_until(cmd: list[str], env: dict, log: Path, done, wall_budget: float) -> bool:
    """Run cmd (its own process group, output to log) until it ends, done() is true or the budget is spent;
    True if it ended by itself."""
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        t0 = time.monotonic()
        try:
            while proc.poll() is None and time.monotonic() - t0 < wall_budget and not done():
                time.sleep(0.1)
            ended = proc.poll() is not None
        finally:
            _stop(proc)
    return ended


def bench_bridge(scen: Path, env: dict, log: Path, wall_budget: float) -> tuple[float, float]:
    """(real-time factor, simulated s per CPU s) of the unpaced node, as it reports them."""
    cmd = ["ros2", "run", "uav_sim_bridge", "sim_bridge", "--ros-args"]
    cmd += ["-p", f"scenario_file:={scen}", "-p", "real_time_factor:=1000.0"]
    _run_until(cmd, env, log, lambda: False, wall_budget)
    text = log.read_text(errors="replace")
    m = _FINAL.search(text)
    if m:  # its own figure: simulated / wall time from its first step to the end (the printed times are rounded)
        cpu = _CPU.search(text)
        return float(m.group(3)), float(cpu.group(1)) if cpu else math.nan
    progress = _PROGRESS.findall(text)
    if not progress:
        raise BenchError(f"bridge: no real-time factor in the node's log within {wall_budget:g} s:\n{text[-2000:]}")
    return float(progress[-1][1]), math.nan  # its own figure over what ran; the CPU figure comes at the end only


class ClockWatch:
    """/clock as received by this process: (wall time of arrival, simulated time) pairs."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        from uav_sim_bridge import names

        rclpy.init()
        self._rclpy = rclpy
        self.node = rclpy.create_node("bench_sim_clock")
        self.samples: list[tuple[float, float]] = []
        self._lock = threading.Lock()
        self.node.create_subscription(Clock, names.CLOCK, self._on_clock, names.CLOCK_QOS)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self._rclpy.ok():
                self.ex.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass

    def _on_clock(self, m) -> None:
        with self._lock:
            self.samples.append((time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9))

    def take(self) -> list[tuple[float, float]]:
        with self._lock:
            out, self.samples = self.samples, []
        return out

    def close(self) -> None:
        self._rclpy.try_shutdown()
        self.thread.join(timeout=2.0)


def bench_spine(scen: Path, mission: Path, env: dict, logs: Path, clock: ClockWatch, opts) -> dict:
    """Real-time factor of the steady lockstep stepping (see the module doc) and what it was measured over."""
    logs.mkdir(parents=True, exist_ok=True)
    clock.take()
    samples: list[tuple[float, float]] = []
    start: list[tuple[float, float]] = []

    def done() -> bool:
        samples.extend(clock.take())
        if not start:
            start.extend(next(([s] for s in samples if s[1] >= opts.warmup - 1e-9), []))
        return bool(start) and (
            samples[-1][0] - start[0][0] >= opts.spine_wall or samples[-1][1] >= opts.warmup + opts.spine_seconds
        )

    cmd = ["bash", str(REPO / "scripts" / "start_team.sh"), str(scen), str(mission), "--lockstep"]
    cmd += ["--logs", str(logs)]
    _run_until(cmd, env, logs / "team.log", done, opts.spine_start + opts.spine_wall)
    samples.extend(clock.take())
    log = (logs / "team.log").read_text(errors="replace")
    partial = ""
    if not start:
        stepping = [s for s in samples if s[1] > 0.0]
        if len(stepping) < 2:
            raise BenchError(
                f"spine: /clock never reached the warm-up ({opts.warmup:g} s simulated) within {opts.spine_start:g} s "
                f"of start-up (last /clock {samples[-1][1] if samples else 'none'}); logs in {logs}:\n{log[-800:]}"
            )
        # under load the warm-up may not be reached: the figure over what ran, start-up stepping included
        start.append(stepping[0])
        partial = f"warm-up ({opts.warmup:g} s) not reached within {opts.spine_start:g} s: measured from t = {start[0][1]:.2f} s"
    w0, t0 = start[0]
    w1, t1 = max(samples)  # the last arrival (a stalled lockstep re-publishes the same time: it counts as wall)
    if t1 - t0 <= 0.0 or w1 - w0 < 1.0:
        raise BenchError(f"spine: no stepping after the warm-up (t {t0:g} -> {t1:g} s); logs in {logs}")
    return {
        "rtf": (t1 - t0) / (w1 - w0),
        "simulated": t1 - t0,
        "wall": w1 - w0,
        "from_t": t0,
        "timeouts_logged": log.count(_MISSED),
        "partial": partial,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bridge-sizes", type=int, nargs="*", default=[1, 10, 50], help="team sizes N of raw and bridge")
    ap.add_argument("--spine-sizes", type=int, nargs="*", default=[5, 10, 25], help="team sizes N of the spine")
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per raw / bridge measurement")
    ap.add_argument("--raw-wall", type=float, default=15.0, help="wall-time budget of one raw measurement, s")
    ap.add_argument("--bridge-wall", type=float, default=60.0, help="wall-time budget of one bridge run, s")
    ap.add_argument("--warmup", type=float, default=2.0, help="spine: simulated s before the measurement starts")
    ap.add_argument("--spine-wall", type=float, default=25.0, help="spine: wall s of stepping measured at most")
    ap.add_argument("--spine-seconds", type=float, default=60.0, help="spine: simulated s measured at most")
    ap.add_argument("--spine-start", type=float, default=90.0, help="spine: wall s the start-up may take at most")
    ap.add_argument("--no-spine", action="store_true", help="skip the full-stack measurement")
    ap.add_argument("--json", type=Path, help="also write the table as JSON")
    ap.add_argument("--strict", action="store_true", help="exit 1 when a figure could not be measured")
    opts = ap.parse_args(argv)
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(60 + os.getpid() % 30))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.update(ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"], ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    spine_sizes = [] if opts.no_spine else opts.spine_sizes
    sizes = sorted(set(opts.bridge_sizes) | set(spine_sizes))
    nan = math.nan
    rows = {
        n: {"n": n, "raw_rtf": nan, "bridge_rtf": nan, "bridge_over_raw": nan, "raw_sim_s_per_cpu_s": nan,
            "bridge_sim_s_per_cpu_s": nan, "bridge_over_raw_cpu": nan, "spine_lockstep_rtf": nan}
        for n in sizes
    }  # fmt: skip
    errors: list[str] = []
    start = time.monotonic()

    def note(what: str) -> None:
        print(f"  [{time.monotonic() - start:5.0f} s] {what}", file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory(prefix="bench_sim_") as tmp:
        d = Path(tmp)
        teams = {n: write_team(n, opts.seconds, d) for n in opts.bridge_sizes}
        for n in opts.bridge_sizes:  # one at a time: in parallel on 2 cores they would slow each other
            r = rows[n]
            r["raw_rtf"], r["raw_sim_s_per_cpu_s"] = bench_raw(teams[n][0], opts.seconds, opts.raw_wall)
            note(f"raw N={n}: RTF {r['raw_rtf']:.2f}")
        for n in opts.bridge_sizes:
            r = rows[n]
            try:
                r["bridge_rtf"], r["bridge_sim_s_per_cpu_s"] = bench_bridge(
                    teams[n][0], env, d / f"bridge{n}.log", opts.bridge_wall
                )
            except BenchError as exc:
                errors.append(f"N={n}: {exc}")
            r["bridge_over_raw"] = r["bridge_rtf"] / r["raw_rtf"]
            r["bridge_over_raw_cpu"] = r["bridge_sim_s_per_cpu_s"] / r["raw_sim_s_per_cpu_s"]
            note(f"bridge N={n}: RTF {r['bridge_rtf']:.2f}")
        if spine_sizes:
            clock = ClockWatch()
            try:
                for n in spine_sizes:
                    (d / f"spine{n}").mkdir()
                    scen, mission = write_team(n, opts.warmup + opts.spine_seconds + 1.0, d / f"spine{n}")
                    try:
                        sp = bench_spine(scen, mission, env, d / f"spine{n}", clock, opts)
                    except BenchError as exc:
                        errors.append(f"N={n}: {exc}")
                        note(f"spine N={n}: FAILED")
                        continue
                    rows[n]["spine_lockstep_rtf"] = sp["rtf"]
                    rows[n]["spine_measured"] = sp
                    if sp["partial"]:
                        errors.append(f"N={n}: spine {sp['partial']} (a start-up figure, not the steady one)")
                    note(
                        f"spine N={n}: RTF {sp['rtf']:.3f} ({sp['simulated']:.2f} s simulated from t = "
                        f"{sp['from_t']:.2f} s in {sp['wall']:.1f} s of wall time; lockstep time-out warnings "
                        f"in the log: {sp['timeouts_logged']})"
                    )
            finally:
                clock.close()
    total = time.monotonic() - start
    print(
        f"\nsimulator benchmark: raw / bridge {opts.seconds:g} s simulated per figure (at most {opts.raw_wall:g} / "
        f"{opts.bridge_wall:g} s of wall time); spine from t = {opts.warmup:g} s for {opts.spine_wall:g} s of wall "
        f"time at most; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}\n"
    )
    print("|  N | raw RTF | bridge RTF | bridge/raw | spine lockstep RTF | raw sim/CPU | bridge sim/CPU | CPU ratio |")
    print("|---:|--------:|-----------:|-----------:|-------------------:|------------:|---------------:|----------:|")

    def cell(x: float, width: int, digits: int) -> str:
        return f"{'-':>{width}}" if math.isnan(x) else f"{x:{width}.{digits}f}"

    for r in rows.values():
        print(
            f"| {r['n']:2d} | {cell(r['raw_rtf'], 7, 1)} | {cell(r['bridge_rtf'], 10, 1)} "
            f"| {cell(r['bridge_over_raw'], 10, 2)} | {cell(r['spine_lockstep_rtf'], 18, 2)} "
            f"| {cell(r['raw_sim_s_per_cpu_s'], 11, 1)} | {cell(r['bridge_sim_s_per_cpu_s'], 14, 1)} "
            f"| {cell(r['bridge_over_raw_cpu'], 9, 2)} |"
        )
    print(f"\nwall time of the benchmark: {total:.0f} s")
    targets = [
        ("bridge/raw >= 0.5 at N = 10", 10, "bridge_over_raw", 0.5),
        ("spine lockstep RTF >= 10 at N = 10", 10, "spine_lockstep_rtf", 10.0),
        ("spine lockstep RTF >= 2 at N = 25", 25, "spine_lockstep_rtf", 2.0),
    ]
    print()
    for label, n, key, bound in targets:
        r = rows.get(n)
        verdict = (
            "not measured"
            if r is None or math.isnan(r[key])
            else ("met" if r[key] >= bound else f"NOT met ({r[key]:.2f})")
        )
        print(f"- {label}: {verdict}")
    if opts.json:
        opts.json.write_text(json.dumps(list(rows.values()), indent=2))
    for n in opts.bridge_sizes:
        if math.isnan(rows[n]["raw_rtf"]) or math.isnan(rows[n]["bridge_rtf"]):
            errors.append(f"N={n}: raw or bridge not measured")
    for n in spine_sizes:
        if math.isnan(rows[n]["spine_lockstep_rtf"]):
            errors.append(f"N={n}: spine not measured")
    if errors:  # a loaded machine is a fact to report, not a failure: the benchmark always finishes
        print("\nNOT MEASURED / PARTIAL:\n" + "\n".join(f"  {e}" for e in sorted(set(errors))))
        return 1 if opts.strict else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
