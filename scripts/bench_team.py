#!/usr/bin/env python3
"""Team benchmark: the full three-level stack in lockstep, what it costs and which rates it holds.

For each team size N (--sizes, default 5 10) a scenario of N zagi_mav on a ring about a target and the
bearing-circle mission are written to a temp dir, and the team is started as the demo starts it:
``scripts/start_team.sh SCEN MISSION --lockstep --level3-stack`` (sim_bridge, network_emulator,
level1_stack, level2_stack, level3_stack; the recorder with --record). After --warmup s simulated the
benchmark measures --sim-seconds simulated (or what ran within --wall-limit s of wall time) and prints:

- per process (from /proc: every process the team started, grouped by the executable it runs) and per
  vehicle: CPU-s per simulated second, RSS;
- each loop's achieved rate in simulated time for --probe-vehicles vehicles spread over the team
  (distinct header stamps per simulated s): sim/odom, state, formation/command, guidance/command,
  autopilot/setpoint, against the contract (ARCHITECTURE 3.3: state 50 Hz = odometry, setpoints 20 Hz,
  formation & avoidance 10 Hz);
- odometry -> setpoint latency within a tick: wall time from the sending of the newest odometry stamped
  at or before a tick T (and sent before the setpoint) to the sending of the setpoint stamped T (median, p99; the middleware's source
  timestamps, so this probe's own lag does not count), and the age in simulated time of the guidance a
  setpoint was computed with (newest guidance/command sent before it: the chain through formation and
  avoidance);
- the real-time factor of the measured window, lockstep ticks that timed out, the machine load.

Exit status 1 if a contract rate is not held (achieved < --rate-tolerance x nominal) or a figure could not be
measured (said which and why); the benchmark always finishes within its wall limits. The probe is a
rclpy process of its own too (its CPU is printed apart). Run after `source scripts/env.sh`:

    python scripts/bench_team.py [--sizes 5 10 25 50] [--sim-seconds 20] [--json out.json] [--record]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
from bench_sim import write_team  # noqa: E402  (the same team as bench_sim's spine)

CLK_TCK = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")
#: contract rates (ARCHITECTURE 3.3), Hz
CONTRACT = {"odom": 50.0, "state": 50.0, "formation": 10.0, "guidance": 10.0, "setpoint": 20.0}
#: process kinds, by a word of their command line (first match wins)
KINDS = (
    "network_emulator",
    "recorder",
    "level1_stack",
    "level2_stack",
    "level3_stack",
    "mission_planning_agent",
    "sim_bridge",  # last: "uav_sim_bridge" is in the command line of the package's other executables
)


# --- /proc -----------------------------------------------------------------------------------------------
def _proc_table() -> dict[int, tuple[int, str, float, int]]:
    """pid -> (ppid, cmdline, CPU s (user + system, all threads), RSS bytes)."""
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                stat = f.read()
            with open(f"/proc/{d}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        rest = stat[stat.rfind(")") + 2 :].split()
        # rest[0] = state (field 3); ppid field 4; utime 14, stime 15; rss 24
        out[int(d)] = (int(rest[1]), cmd, (int(rest[11]) + int(rest[12])) / CLK_TCK, int(rest[21]) * PAGE)
    return out


def team_usage(root: int) -> dict[str, dict[str, float]]:
    """CPU s and RSS of every live process below `root`, summed per kind (a process of no known kind
    counts as its nearest ancestor's kind, e.g. the python that a ``ros2 run`` shim starts)."""
    table = _proc_table()
    children: dict[int, list[int]] = defaultdict(list)
    for pid, (ppid, *_rest) in table.items():
        children[ppid].append(pid)
    usage: dict[str, dict[str, float]] = defaultdict(lambda: {"cpu": 0.0, "rss": 0.0, "procs": 0})
    stack = [(root, "launcher")]
    while stack:
        pid, kind = stack.pop()
        if pid not in table:
            continue
        _, cmd, cpu, rss = table[pid]
        kind = next((k for k in KINDS if k in cmd), kind)
        u = usage[kind]
        u["cpu"] += cpu
        u["rss"] += rss
        u["procs"] += 1
        stack.extend((c, kind) for c in children.get(pid, []))
    return dict(usage)


def self_cpu() -> float:
    t = os.times()
    return t.user + t.system


# --- the probe -------------------------------------------------------------------------------------------
class Probe:
    """This process's view of the team: /clock and the probed vehicles' loops (wall arrival, stamp)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        from uav_team_common import names

        rclpy.init()
        self._rclpy = rclpy
        self.node = rclpy.create_node("bench_team_probe")
        self.lock = threading.Lock()
        self.clock: list[tuple[float, float]] = []  # (wall, sim)
        self.events: dict[tuple[str, str], list[tuple[float, float]]] = defaultdict(list)  # (vid, loop) -> ...
        self.subs = []
        self.node.create_subscription(Clock, names.CLOCK, self._on_clock, names.CLOCK_QOS)
        self.recording = False
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def watch(self, vehicles: list[str]) -> None:
        from nav_msgs.msg import Odometry
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from uav_team_common import names
        from uav_team_msgs.msg import AutopilotSetpoint, GuidanceCommand, VehicleState

        # best effort, but deep: the probe counts what was published, not what a depth-1 reader kept
        deep = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        topics = {
            "odom": (Odometry, names.SIM_ODOM, deep),
            "state": (VehicleState, names.STATE, deep),
            "formation": (GuidanceCommand, names.FORMATION_COMMAND, names.COMMAND_QOS),
            "guidance": (GuidanceCommand, names.GUIDANCE_COMMAND, names.COMMAND_QOS),
            "setpoint": (AutopilotSetpoint, names.AUTOPILOT_SETPOINT, names.COMMAND_QOS),
        }
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.subs = []
        with self.lock:
            self.events.clear()
        for v in vehicles:
            for loop, (typ, rel, qos) in topics.items():
                self.subs.append(
                    self.node.create_subscription(
                        typ, names.vehicle_topic(v, rel), lambda m, info, k=(v, loop): self._on(k, m, info), qos
                    )
                )

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self._rclpy.ok():
                self.ex.spin_once(timeout_sec=0.1)
        except (ExternalShutdownException, Exception):  # noqa: BLE001 - shutdown while waiting
            pass

    def _on_clock(self, m) -> None:
        with self.lock:
            self.clock.append((time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9))

    def _on(self, key: tuple[str, str], m, info) -> None:
        if not self.recording:
            return
        st = m.header.stamp
        # the publisher's send time (system clock, from the middleware): independent of this probe's lag
        src = info["source_timestamp"] * 1e-9 if isinstance(info, dict) else time.time()
        with self.lock:
            self.events[key].append((src, st.sec + st.nanosec * 1e-9))

    def sim_time(self) -> tuple[float, float] | None:
        with self.lock:
            return self.clock[-1] if self.clock else None

    def snapshot(self) -> dict[tuple[str, str], list[tuple[float, float]]]:
        with self.lock:
            return {k: list(v) for k, v in self.events.items()}

    def reset_clock(self) -> None:
        with self.lock:
            self.clock.clear()

    def close(self) -> None:
        self._rclpy.try_shutdown()
        self.thread.join(timeout=2.0)


def loop_figures(ev: dict, vehicles: list[str], t0: float, t1: float) -> dict:
    """Achieved rates (distinct stamps in [t0, t1) per simulated s), latency and guidance age."""
    span = t1 - t0
    rates: dict[str, list[float]] = defaultdict(list)
    lat: list[float] = []
    age: list[float] = []
    for v in vehicles:
        for loop in CONTRACT:
            stamps = {s for _, s in ev.get((v, loop), []) if t0 <= s < t1}
            rates[loop].append(len(stamps) / span if span > 0 else math.nan)
        odom = sorted(ev.get((v, "odom"), []), key=lambda e: e[1])
        o_stamps = np.array([s for _, s in odom])
        o_wall = np.array([w for w, _ in odom])
        guid = ev.get((v, "guidance"), [])
        g_wall = np.array([w for w, _ in guid])
        g_stamp = np.array([s for _, s in guid])
        seen = set()
        for w, s in ev.get((v, "setpoint"), []):
            if not (t0 <= s < t1) or s in seen:
                continue
            seen.add(s)  # the first arrival of a tick's setpoint (a resend is no new tick)
            if o_stamps.size:  # the newest odometry stamped at or before the tick and sent before the setpoint
                ok = (o_stamps <= s + 1e-6) & (o_wall <= w)
                if ok.any():
                    i = int(np.argmax(np.where(ok, o_wall, -np.inf)))
                    if s - o_stamps[i] < 0.05:
                        lat.append(w - o_wall[i])
            if g_wall.size:
                before = g_wall <= w
                if before.any():
                    age.append(s - g_stamp[before].max())
    q = lambda x, p: float(np.percentile(x, p)) if len(x) else math.nan  # noqa: E731
    return {
        "rates": {k: {"min": min(r), "median": float(np.median(r))} for k, r in rates.items() if r},
        "latency_ms": {"median": 1e3 * q(lat, 50), "p99": 1e3 * q(lat, 99), "samples": len(lat)},
        "guidance_age_ms": {"median": 1e3 * q(age, 50), "p99": 1e3 * q(age, 99), "samples": len(age)},
    }


# --- one team --------------------------------------------------------------------------------------------
def _stop(proc: subprocess.Popen, grace: float = 30.0) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=grace)
        except ProcessLookupError:
            return
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def bench_one(n: int, d: Path, probe: Probe, env: dict, opts) -> dict:
    d.mkdir(parents=True, exist_ok=True)
    scen, mission = write_team(n, opts.warmup + opts.sim_seconds + 5.0, d)
    k = min(n, opts.probe_vehicles)
    vehicles = [f"uav{1 + round(i * (n - 1) / max(k - 1, 1))}" for i in range(k)] if k > 1 else ["uav1"]
    probe.watch(vehicles)
    probe.reset_clock()
    cmd = ["bash", str(REPO / "scripts" / "start_team.sh"), str(scen), str(mission), "--lockstep", "--level3-stack"]
    cmd += ["--logs", str(d / "logs")]
    if opts.record:
        cmd += ["--mcap", str(d / "rec.mcap")]
    if opts.sets:  # team-file overrides (e.g. levels.level2.shards=per_vehicle), after start_team.sh's --
        cmd += ["--", *(a for kv in opts.sets for a in ("--set", kv))]
    res: dict = {"n": n, "probed": vehicles, "errors": []}
    with open(d / "team.log", "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        try:
            w_start = time.monotonic()
            while proc.poll() is None and time.monotonic() - w_start < opts.start_limit:
                st = probe.sim_time()
                if st and st[1] >= opts.warmup:
                    break
                time.sleep(0.05)
            st = probe.sim_time()
            if not st or st[1] <= 0.0 or proc.poll() is not None:
                res["errors"].append(
                    f"N={n}: /clock never advanced within {opts.start_limit:g} s of start-up "
                    f"(last: {st[1] if st else 'none'}); logs in {d}"
                )
                return res
            if st[1] < opts.warmup:  # under load: measure what runs from here, flagged
                res["errors"].append(
                    f"N={n}: partial: the warm-up ({opts.warmup:g} s simulated) was not reached within "
                    f"{opts.start_limit:g} s; measured from t = {st[1]:.2f} s (start-up transients included)"
                )
            res["startup_wall"] = time.monotonic() - w_start
            u0, c0, (w0, t0) = team_usage(proc.pid), self_cpu(), st
            probe.recording = True
            load0 = os.getloadavg()
            while proc.poll() is None and time.monotonic() - w0 < opts.wall_limit:
                st = probe.sim_time()
                if st[1] >= t0 + opts.sim_seconds:
                    break
                time.sleep(0.05)
            w1, t1 = probe.sim_time()
            u1, c1 = team_usage(proc.pid), self_cpu()
            probe.recording = False
            load1 = os.getloadavg()
        finally:
            _stop(proc)
    sim = t1 - t0
    res.update(sim_seconds=sim, wall=w1 - w0, rtf=sim / max(w1 - w0, 1e-9), from_t=t0, load=[load0, load1])
    if sim <= 0.5:
        res["errors"].append(f"N={n}: only {sim:.2f} s simulated in {w1 - w0:.0f} s of wall time; logs in {d}")
        return res
    if sim < opts.sim_seconds - 0.1:
        res["errors"].append(
            f"N={n}: wall limit {opts.wall_limit:g} s reached after {sim:.1f} of {opts.sim_seconds:g} s simulated"
        )
    procs = {}
    for kind, a in u1.items():
        b = u0.get(kind, {"cpu": 0.0})
        procs[kind] = {"cpu_per_sim_s": (a["cpu"] - b["cpu"]) / sim, "rss_mb": a["rss"] / 2**20, "procs": a["procs"]}
    res["procs"] = procs
    team_cpu = sum(p["cpu_per_sim_s"] for k, p in procs.items() if k != "launcher")
    res["team_cpu_per_sim_s"] = team_cpu
    res["cpu_per_vehicle"] = team_cpu / n
    res["rss_mb"] = sum(p["rss_mb"] for p in procs.values())
    res["probe_cpu_per_sim_s"] = (c1 - c0) / sim
    res.update(loop_figures(probe.snapshot(), vehicles, t0, t0 + sim))
    logs = "".join(p.read_text(errors="replace") for p in [d / "team.log", *sorted((d / "logs").glob("*.log"))])
    res["ticks_timed_out"] = logs.count("lockstep: no setpoint")
    res["callback_errors_logged"] = logs.count("Traceback")
    for loop, nominal in CONTRACT.items():
        r = res["rates"].get(loop)
        if r is None or not r["min"] >= opts.rate_tolerance * nominal:
            got = "nothing" if r is None else f"{r['min']:.1f} Hz (slowest probed vehicle)"
            res["errors"].append(f"N={n}: {loop} rate not held: {got} of {nominal:g} Hz")
    return res


def print_result(r: dict) -> None:
    print(f"\n## N = {r['n']}")
    if "procs" not in r:
        print("not measured: " + "; ".join(r["errors"]))
        return
    la = r["load"]
    print(
        f"{r['sim_seconds']:.1f} s simulated from t = {r['from_t']:.1f} s in {r['wall']:.1f} s of wall time: "
        f"real-time factor {r['rtf']:.3f}; start-up {r['startup_wall']:.0f} s; lockstep ticks timed out "
        f"{r['ticks_timed_out']}; load average {la[0][0]:.1f} -> {la[1][0]:.1f} ({os.cpu_count()} cores)"
    )
    print("\n| process | procs | CPU-s / sim s | per vehicle | RSS MB |")
    print("|---|--:|--:|--:|--:|")
    for kind, p in sorted(r["procs"].items()):
        print(
            f"| {kind} | {p['procs']} | {p['cpu_per_sim_s']:.3f} | {p['cpu_per_sim_s'] / r['n']:.4f} "
            f"| {p['rss_mb']:.0f} |"
        )
    print(
        f"| **team** (launcher excluded) | | **{r['team_cpu_per_sim_s']:.3f}** | **{r['cpu_per_vehicle']:.4f}** "
        f"| {r['rss_mb']:.0f} |"
    )
    print(f"| (probe, this process) | 1 | {r['probe_cpu_per_sim_s']:.3f} | | |")
    print(f"\nloops of {', '.join(r['probed'])} (Hz in simulated time; slowest / median vehicle):")
    for loop, nominal in CONTRACT.items():
        x = r["rates"].get(loop)
        got = "nothing received" if x is None else f"{x['min']:.1f} / {x['median']:.1f}"
        print(f"  {loop:10s} {got:>22s}  (contract {nominal:g})")
    lat, age = r["latency_ms"], r["guidance_age_ms"]
    print(
        f"odometry -> setpoint within a tick: median {lat['median']:.1f} ms, p99 {lat['p99']:.1f} ms "
        f"({lat['samples']} ticks)\nguidance age at the setpoint (simulated): median {age['median']:.0f} ms, "
        f"p99 {age['p99']:.0f} ms"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[5, 10], help="team sizes N")
    ap.add_argument("--sim-seconds", type=float, default=20.0, help="simulated s measured per team")
    ap.add_argument("--warmup", type=float, default=5.0, help="simulated s before the measurement starts")
    ap.add_argument("--wall-limit", type=float, default=300.0, help="wall s the measurement may take at most")
    ap.add_argument("--start-limit", type=float, default=180.0, help="wall s start-up and warm-up may take")
    ap.add_argument("--probe-vehicles", type=int, default=5, help="vehicles whose loops are probed")
    ap.add_argument("--rate-tolerance", type=float, default=0.9, help="a rate is held at >= this x nominal")
    ap.add_argument("--record", action="store_true", help="also run the recorder (start_team.sh --mcap)")
    ap.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a team-file override for the bring-up, e.g. levels.level2.shards=per_vehicle (repeatable)",
    )
    ap.add_argument("--json", type=Path, help="also write the results as JSON")
    ap.add_argument("--keep", type=Path, help="keep scenarios and logs in this directory")
    opts = ap.parse_args(argv)
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(60 + os.getpid() % 30))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.update(ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"], ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    started = time.monotonic()
    results = []
    probe = Probe()
    try:
        with tempfile.TemporaryDirectory(prefix="bench_team_") as tmp:
            base = opts.keep or Path(tmp)
            for n in opts.sizes:
                r = bench_one(n, base / f"team{n}", probe, env, opts)
                print_result(r)
                results.append(r)
                sys.stdout.flush()
    finally:
        probe.close()
    print(f"\nwall time of the benchmark: {time.monotonic() - started:.0f} s; load now {os.getloadavg()}")
    if opts.json:
        opts.json.write_text(json.dumps(results, indent=2, default=str))
    errors = [e for r in results for e in r["errors"]]
    if errors:
        print("\nNOT HELD / NOT MEASURED:\n" + "\n".join(f"  {e}" for e in errors), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
