"""Integration-test harness: real nodes as processes, a test-side rclpy node.

- `Launcher` starts ``ros2 run <pkg> <exe> --ros-args ...`` in its own process
  group (setsid), logs each process to a file, and stops every group with
  SIGTERM (then SIGKILL) at teardown.
- `TestNode` is a test-side rclpy node: subscribe, wait for messages, graph
  and services with bounded timeouts. It spins only inside its wait calls, so
  nothing runs behind a test's back.
- Every wait has a timeout and says what it was waiting for when it expires.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile


@dataclass
class NodeProcess:
    name: str
    cmd: list[str]
    log: Path
    proc: subprocess.Popen
    pgid: int = field(init=False)
    stop_grace: float = 5.0  # s between SIGTERM and SIGKILL at teardown
    child_logs: Path | None = None  # a supervisor's directory of per-process logs (for the report)

    def __post_init__(self) -> None:
        self.pgid = self.proc.pid  # start_new_session=True: the child leads its own group

    def output(self) -> str:
        try:
            return self.log.read_text(errors="replace")
        except OSError:
            return ""

    def alive(self) -> bool:
        return group_alive(self.pgid)

    def wait(self, timeout: float) -> int:
        """Wait for the process to exit by itself; its exit code."""
        return self.proc.wait(timeout=timeout)

    def stop(self, grace: float = 5.0) -> None:
        """SIGTERM the whole group; SIGKILL whatever is left after `grace` seconds."""
        for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, 2.0)):
            try:
                os.killpg(self.pgid, sig)
            except ProcessLookupError:
                break
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline and group_alive(self.pgid):
                try:
                    self.proc.wait(timeout=0.05)
                except subprocess.TimeoutExpired:
                    pass
            if not group_alive(self.pgid):
                break
        try:
            self.proc.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            pass


def group_alive(pgid: int) -> bool:
    """True while any process of the group exists (zombies of our own children excluded)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # killpg(0) succeeds on zombies too; look for a live member.
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        parts = stat[stat.rindex(")") + 2 :].split()
        state, pg = parts[0], int(parts[2])
        if pg == pgid and state != "Z":
            return True
    return False


class Launcher:
    """Starts node processes for one test and stops them all at the end."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: list[NodeProcess] = []

    def run(self, pkg: str, exe: str, *ros_args: str, args: tuple[str, ...] = (), name: str = "") -> NodeProcess:
        """``ros2 run pkg exe [args] --ros-args [ros_args]`` in a new process group."""
        cmd = ["ros2", "run", pkg, exe, *args]
        if ros_args:
            cmd += ["--ros-args", *ros_args]
        label = name or f"{exe}-{len(self.procs)}"
        log = self.log_dir / f"{label}.log"
        fh = log.open("w")
        proc = subprocess.Popen(
            cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
        )
        fh.close()
        p = NodeProcess(label, cmd, log, proc)
        self.procs.append(p)
        return p

    def stop_all(self) -> None:
        for p in reversed(self.procs):
            p.stop(p.stop_grace)

    def report(self) -> str:
        """Every process's command, exit status and output (for a failing test)."""
        out = []
        for p in self.procs:
            rc = p.proc.poll()
            out.append(f"===== {p.name}: {' '.join(p.cmd)} (exit {rc})\n{p.output()[-6000:]}")
            for f in sorted(p.child_logs.glob("*.log")) if p.child_logs else ():
                out.append(f"----- {p.name}/{f.name}\n{f.read_text(errors='replace')[-3000:]}")
        return "\n".join(out)


DATA = Path(__file__).resolve().parents[1] / "data"


def wait_until_team_listens(probe: TestNode, vehicles: list[str], timeout: float = 180.0) -> None:
    """Every vehicle's level-2 agents listen (a subscriber on formation/command and mission/task).

    For tests that start level 2 without the bring-up (which waits for this, and more, itself before it starts
    the simulator).
    """
    from uav_team_common import names

    def ready() -> bool:
        n = probe.node
        return all(
            n.count_subscribers(names.vehicle_topic(v, names.FORMATION_COMMAND)) >= 1
            and n.count_subscribers(names.vehicle_topic(v, names.MISSION_TASK)) >= 1
            for v in vehicles
        )

    probe.spin_until(ready, timeout, f"the level-2 agents of {', '.join(vehicles)} to listen")


def start_team(launcher: Launcher, teamfile: str | Path = "default", *options: str, name: str = "team") -> NodeProcess:
    """A whole team through the bring-up: ``ros2 run uav_team_bringup team TEAMFILE [options]``.

    The supervisor starts every process of the team file (each logs to <launcher logs>/<name>/<process>.log),
    waits until the team listens, then starts the simulator; it writes its events (started, ready, died,
    rejoined, ...) as JSON lines to <launcher logs>/<name>/events.jsonl. At teardown the launcher's SIGTERM
    makes it stop every process it started.
    """
    logs = launcher.log_dir / name
    args = (str(teamfile), "--logs", str(logs), "--events", str(logs / "events.jsonl"), *options)
    p = launcher.run("uav_team_bringup", "team", args=args, name=name)
    p.stop_grace = 15.0  # the supervisor's own stop_grace (5 s) for its processes, and margin
    p.child_logs = logs
    return p


def wait_until_simulating(team: NodeProcess, timeout: float = 300.0) -> None:
    """Until the team's simulator publishes /clock (the supervisor's "ready" event of sim): the team listens and
    the simulation runs. Raises with the supervisor's output if the team ends or `timeout` s pass first."""
    deadline = time.monotonic() + timeout
    while not any(e["event"] == "ready" and e.get("name") == "sim" for e in team_events(team)):
        if team.proc.poll() is not None:
            raise RuntimeError(f"the team ended (status {team.proc.returncode}) before simulating:\n{team.output()}")
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout:g} s waiting for the team to simulate:\n{team.output()}")
        time.sleep(0.1)


def team_events(team: NodeProcess) -> list[dict]:
    """The supervision events a `start_team` supervisor has written so far."""
    import json

    f = (team.child_logs or Path("/nonexistent")) / "events.jsonl"
    try:
        lines = f.read_text().splitlines()
    except OSError:
        return []
    return [json.loads(x) for x in lines if x.strip().endswith("}")]


def team_output(launcher: Launcher, process: str, team: str = "team") -> str:
    """The log so far of one process (e.g. "level1") of the `start_team` supervisor named `team`."""
    try:
        return (launcher.log_dir / team / f"{process}.log").read_text(errors="replace")
    except OSError:
        return ""


def start_pair_team(
    launcher: Launcher,
    real_time_factor: float = 1.0,
    mission: str = "pair_mission.yaml",
    *options: str,
    network: bool = False,
    scenario: str | Path = DATA / "pair.yaml",
) -> NodeProcess:
    """The two-MAV test team (tests/data/pair*.yaml) through the bring-up: level-1/2 stacks, mission planning of
    `mission` (and the network emulator with `network`), then the simulator in real time at `real_time_factor`.
    Returns once the simulator runs (the team's start-up, slow on a loaded machine, is not part of a test's waits).
    """
    team = start_team(
        launcher, "default", "--scenario", str(scenario), "--mission", str(DATA / mission),
        "--rtf", repr(real_time_factor), "--set", f"levels.network={'true' if network else 'false'}", *options,
    )  # fmt: skip
    wait_until_simulating(team)
    return team


class TestNode:
    """A test-side rclpy node that waits with bounded timeouts."""

    def __init__(self, name: str = "pytest_probe") -> None:
        if not rclpy.ok():
            rclpy.init()
        self.node: Node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()

    def spin_until(self, cond: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def spin_until_progressing(
        self, cond: Callable[[], bool], progress: Callable[[], float], stall: float, cap: float, what: str
    ) -> None:
        """Spin until `cond`, as long as `progress()` (e.g. simulated time) keeps increasing.

        Fails when `progress` has not increased for `stall` s of wall time (the run is stuck), or after `cap` s in
        all (keep it below the test's own timeout). A lockstep run on a loaded machine is slow, not stuck: a fixed
        wall bound for the whole run would fail it for the load, this fails it for not advancing."""
        t0 = time.monotonic()
        last, last_t = progress(), t0
        while not cond():
            now = time.monotonic()
            p = progress()
            if p > last:
                last, last_t = p, now
            if now - last_t > stall:
                raise TimeoutError(f"{what}: no progress for {stall:g} s of wall time (stuck at {last:g})")
            if now - t0 > cap:
                raise TimeoutError(f"timed out after {cap:g} s waiting for {what} (progress {last:g})")
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for a while (collecting, not waiting on a condition)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def subscribe(self, msg_type: Any, topic: str, qos: QoSProfile, keep: int = 100000) -> list:
        """Subscribe; returns the (growing) list of received messages."""
        box: list = []

        def cb(m: Any) -> None:
            box.append(m)
            if len(box) > keep:
                del box[0]

        self.node.create_subscription(msg_type, topic, cb, qos)
        return box

    def wait_for_message(
        self, msg_type: Any, topic: str, qos: QoSProfile, timeout: float, where: Callable[[Any], bool] | None = None
    ) -> Any:
        box = self.subscribe(msg_type, topic, qos)
        ok = where or (lambda m: True)
        self.spin_until(lambda: any(ok(m) for m in box), timeout, f"a message on {topic}")
        return next(m for m in box if ok(m))

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 30.0, attempt: float = 20.0) -> Any:
        """Call a service once it is available; its response.

        A response is lost when the server answers before it has matched this client's response
        reader: the server logs "failed to send response (timeout): client will not receive
        response" (rmw_fastrtps) and the client waits for ever. It happens right after a client is
        made, most often on a loaded machine (CI run of 2026-12-22: two SITL tests' first order).
        So the request is sent again from a new client when no answer came within `attempt` s, until
        `timeout`: a server may then run a request twice (orders and parameter sets are idempotent)."""
        deadline = time.monotonic() + timeout
        while True:
            cli = self.node.create_client(srv_type, name)
            try:
                self.spin_until(cli.service_is_ready, max(deadline - time.monotonic(), 0.1), f"service {name}")
                fut = cli.call_async(request)
                left = deadline - time.monotonic()
                try:
                    self.spin_until(fut.done, max(min(attempt, left), 0.1), f"the answer of {name}")
                    return fut.result()
                except TimeoutError:
                    if attempt >= left:
                        raise
            finally:
                self.node.destroy_client(cli)

    def node_names(self) -> set[str]:
        """Fully qualified names of every node in the graph."""
        return {(ns.rstrip("/") + "/" + n) for n, ns in self.node.get_node_names_and_namespaces()}

    def wait_for_nodes(self, fq_names: set[str], timeout: float) -> None:
        self.spin_until(lambda: fq_names <= self.node_names(), timeout, f"nodes {sorted(fq_names - self.node_names())}")

    def endpoints(self, fq_name: str) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
        """(publishers, subscribers) of a node: {topic: [types]}."""
        ns, _, name = fq_name.rpartition("/")
        ns = ns or "/"
        pubs = dict(self.node.get_publisher_names_and_types_by_node(name, ns))
        subs = dict(self.node.get_subscriber_names_and_types_by_node(name, ns))
        return pubs, subs

    def services(self, fq_name: str) -> dict[str, list[str]]:
        ns, _, name = fq_name.rpartition("/")
        return dict(self.node.get_service_names_and_types_by_node(name, ns or "/"))
