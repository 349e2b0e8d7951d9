"""The supervisor: the thin shell that runs a planned team.

1. Writes each spec's files, starts every stage-0 process in its own process
   group (``setsid``; ``setpriv --pdeathsig TERM`` so that a supervisor killed
   with SIGKILL still takes its children down), each logging to
   ``<logs>/<name>.log``.
2. Waits until the team listens: every readiness endpoint of every stage-0
   spec exists in the ROS graph (bounded by ``supervision.ready_timeout``).
3. Starts the simulator (stage 1). It checkpoints its state (planner.SIM_CHECKPOINT
   under the run directory); a simulator that dies (killed, crashed: any exit
   but status 0 and 2) is restarted like any other process, with its
   ``restart_argv`` (``resume:=true``): it goes on from its last checkpoint.
4. Supervises: every 0.1 s each process is polled; a death is logged with its
   cause, and the process is restarted after the policy's back-off
   (`supervision.RestartPolicy`). A restarted process has *rejoined* when each
   of its readiness topics has an endpoint that did not exist when it died
   (the dead process's endpoints linger in the graph until DDS expires them).
5. Ends when the simulator ends cleanly, or dies when it cannot be restarted
   (its exit status is the team's), when a
   critical process cannot be kept running (status 1), or on SIGINT / SIGTERM
   (every group gets SIGTERM, then SIGKILL after ``stop_grace``; status 130 /
   143).

Every event is printed as ``[team HH:MM:SS.mmm] ...`` and, with an events file,
appended to it as one JSON object per line (wall time ``t``, monotonic ``mono``).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from uav_team_bringup.planner import PUBLISHERS, ProcessSpec
from uav_team_bringup.supervision import CONFIG_REFUSED, Decision, RestartPolicy, describe_exit
from uav_team_bringup.teamfile import Supervision

POLL = 0.1  # s between polls of the processes (detection within this plus the loop's own work)


@dataclass
class Member:
    spec: ProcessSpec
    policy: RestartPolicy
    log: Path
    proc: subprocess.Popen | None = None
    started: float = 0.0  # monotonic
    ready: bool = False
    restart_at: float | None = None
    died_at: float = 0.0
    ghosts: set[bytes] = field(default_factory=set)  # endpoint gids present when it died
    gone: bool = False  # given up


class EventLog:
    def __init__(self, out: TextIO, events: Path | None) -> None:
        self.out = out
        self.events = events.open("a", buffering=1) if events else None

    def __call__(self, event: str, text: str, **data: Any) -> None:
        now = time.time()
        stamp = time.strftime("%H:%M:%S", time.localtime(now)) + f".{int(now * 1000) % 1000:03d}"
        print(f"[team {stamp}] {text}", file=self.out, flush=True)
        if self.events:
            self.events.write(json.dumps({"t": now, "mono": time.monotonic(), "event": event, **data}) + "\n")

    def close(self) -> None:
        if self.events:
            self.events.close()


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Supervisor:
    def __init__(
        self,
        specs: Sequence[ProcessSpec],
        sup: Supervision,
        logs: Path,
        events: Path | None = None,
        out: TextIO = sys.stdout,
        graph: Any = None,
    ) -> None:
        self.sup = sup
        self.logs = Path(logs)
        self.logs.mkdir(parents=True, exist_ok=True)
        self.log = EventLog(out, events)
        self.members = [
            Member(s, RestartPolicy(sup, s.restart), self.logs / f"{s.name}.log") for s in specs
        ]  # fmt: skip
        self.graph = graph  # an rclpy node (count / info by topic); None = readiness is not checked
        self.stop_signal = 0
        self._pdeathsig = ["setpriv", "--pdeathsig", "TERM"] if shutil.which("setpriv") else []

    # -- processes ------------------------------------------------------------------
    def start(self, m: Member) -> None:
        for path, text in m.spec.files.items():
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(text)
        argv = m.spec.restart_argv if (m.policy.restarts and m.spec.restart_argv) else m.spec.argv
        fh = m.log.open("a")
        fh.write(f"===== {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(argv)}\n")
        fh.flush()
        m.proc = subprocess.Popen(
            [*self._pdeathsig, *argv],
            stdout=fh,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        fh.close()
        m.started = time.monotonic()
        m.ready = False  # set (and logged: ready / rejoined) by the next supervision pass
        m.restart_at = None
        self.log("started", f"{m.spec.name}: started (pid {m.proc.pid})", name=m.spec.name, pid=m.proc.pid)

    def _endpoints(self, m: Member, topic: str, kind: str) -> list:
        g = self.graph
        infos = (
            g.get_publishers_info_by_topic(topic) if kind == PUBLISHERS else g.get_subscriptions_info_by_topic(topic)
        )
        if m.spec.level in ("level1", "level2"):  # per-vehicle agents live in the vehicle's namespace
            ns = "/" + topic.strip("/").split("/")[0]
            infos = [i for i in infos if i.node_namespace == ns]
        return infos

    def is_ready(self, m: Member) -> bool:
        if m.ready or self.graph is None or not m.spec.ready:
            return True
        for e in m.spec.ready:
            if not any(bytes(i.endpoint_gid) not in m.ghosts for i in self._endpoints(m, e.topic, e.kind)):
                return False
        return True

    def missing(self, m: Member) -> list[str]:
        out = []
        for e in m.spec.ready:
            if not any(bytes(i.endpoint_gid) not in m.ghosts for i in self._endpoints(m, e.topic, e.kind)):
                out.append(f"{e.topic} ({e.kind})")
        return out

    def stop_all(self) -> None:
        live = [m for m in self.members if m.proc is not None and m.proc.poll() is None]
        for m in reversed(live):
            try:
                os.killpg(m.proc.pid, signal.SIGTERM)  # type: ignore[union-attr]
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + self.sup.stop_grace
        for m in live:
            left = max(0.0, deadline - time.monotonic())
            try:
                m.proc.wait(timeout=left)  # type: ignore[union-attr]
            except subprocess.TimeoutExpired:
                pass
        for m in self.members:
            if m.proc is None:
                continue
            pg = m.proc.pid
            if group_alive(pg):
                self.log("killed", f"{m.spec.name}: still running after {self.sup.stop_grace:g} s: SIGKILL")
                try:
                    os.killpg(pg, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            try:
                m.proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                pass

    # -- supervision ------------------------------------------------------------------
    def _on_exit(self, m: Member, now: float) -> Decision | None:
        """Handle a member whose process has exited; None when the team goes on."""
        assert m.proc is not None
        rc = m.proc.returncode
        up = now - m.started
        # the group may still hold children of the dead process
        try:
            os.killpg(m.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        m.died_at = now
        m.ready = False
        if self.graph is not None:
            m.ghosts = {
                bytes(i.endpoint_gid) for e in m.spec.ready for i in self._endpoints(m, e.topic, e.kind)
            }  # fmt: skip
        # The simulator: its clean exit (0) or a refused configuration (2: e.g. a checkpoint it cannot resume from)
        # ends the run with its status; it is restarted (resuming) after a crash only if restartable.
        if m.spec.ends_team and (rc in (0, CONFIG_REFUSED) or not m.policy.restartable):
            self.log(
                "ended", f"{m.spec.name}: ended ({describe_exit(rc)}) after {up:.1f} s: the team stops",
                name=m.spec.name, returncode=rc, up=up,
            )  # fmt: skip
            return Decision("end")
        d = m.policy.on_exit(rc, up)
        tail = ""
        try:
            lines = m.log.read_text(errors="replace").strip().splitlines()
            tail = lines[-1][:200] if lines else ""
        except OSError:
            pass
        text = f"{m.spec.name}: died ({describe_exit(rc)}) after {up:.1f} s up"
        if d.action == "restart":
            m.restart_at = now + d.delay
            self.log(
                "died", f"{text}; restart {m.policy.restarts} in {d.delay:g} s (last line: {tail!r})",
                name=m.spec.name, returncode=rc, up=up, delay=d.delay, restarts=m.policy.restarts,
            )  # fmt: skip
            return None
        m.gone = True
        self.log(
            "give_up", f"{text}; {d.reason} (log {m.log}; last line: {tail!r})",
            name=m.spec.name, returncode=rc, up=up, reason=d.reason,
        )  # fmt: skip
        if d.action == "fatal" or m.spec.critical:
            return Decision("fatal", reason=f"{m.spec.name}: {d.reason}")
        return None

    def step(self, now: float) -> Decision | None:
        """One supervision pass over every member."""
        for m in self.members:
            if m.gone:
                continue
            if m.proc is not None and m.proc.poll() is not None and m.restart_at is None:
                d = self._on_exit(m, now)
                if d is not None:
                    return d
                continue
            if m.restart_at is not None and now >= m.restart_at:
                self.start(m)
                continue
            if m.proc is not None and m.proc.poll() is None and not m.ready and self.is_ready(m):
                m.ready = True
                if m.policy.restarts:
                    self.log(
                        "rejoined",
                        f"{m.spec.name}: rejoined {now - m.died_at:.1f} s after it died "
                        f"({now - m.started:.1f} s after its restart)",
                        name=m.spec.name, since_death=now - m.died_at, since_restart=now - m.started,
                    )  # fmt: skip
                else:
                    self.log("ready", f"{m.spec.name}: ready after {now - m.started:.1f} s", name=m.spec.name)
        return None

    def _sleep(self) -> None:
        time.sleep(POLL)

    def run(self) -> int:
        """Start, wait until the team listens, start the simulator, supervise; the team's exit status."""
        old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

        def on_signal(sig: int, _frame: Any) -> None:
            self.stop_signal = sig

        for s in old:
            signal.signal(s, on_signal)
        try:
            return self._run()
        finally:
            self.stop_all()
            for s, h in old.items():
                signal.signal(s, h)
            self.log.close()

    def _run(self) -> int:
        stage0 = [m for m in self.members if m.spec.stage == 0]
        stage1 = [m for m in self.members if m.spec.stage == 1]
        for m in stage0:
            self.start(m)
        t0 = time.monotonic()
        while True:
            if self.stop_signal:
                return self._stopped()
            d = self.step(time.monotonic())
            if d is not None:
                return self._end(d)
            if all(m.ready or m.gone for m in stage0):
                break
            if time.monotonic() - t0 > self.sup.ready_timeout:
                waiting = {m.spec.name: self.missing(m) for m in stage0 if not m.ready}
                self.log(
                    "not_ready",
                    f"the team did not listen within {self.sup.ready_timeout:g} s: still waiting for {waiting}",
                )
                return 1
            self._sleep()
        self.log(
            "team_listens", f"the team listens ({time.monotonic() - t0:.1f} s): starting the simulator",
            wait=time.monotonic() - t0,
        )  # fmt: skip
        for m in stage1:
            self.start(m)
        while True:
            if self.stop_signal:
                return self._stopped()
            d = self.step(time.monotonic())
            if d is not None:
                return self._end(d)
            if not any(m.proc is not None and not m.gone for m in self.members):
                return 0
            self._sleep()

    def _end(self, d: Decision) -> int:
        if d.action == "end":
            sim = next(m for m in self.members if m.spec.ends_team and m.proc is not None and m.proc.poll() is not None)
            rc = sim.proc.returncode  # type: ignore[union-attr]
            for m in self.members:
                if m is not sim and not m.gone and (m.proc is None or m.proc.poll() is not None):
                    self.log("warning", f"{m.spec.name}: was not running when the team ended; see {m.log}")
            return rc if rc is not None and rc >= 0 else 1
        self.log("fatal", f"stopping the team: {d.reason}")
        return 1

    def _stopped(self) -> int:
        name = signal.Signals(self.stop_signal).name
        self.log("stop", f"{name}: stopping every process")
        return 128 + self.stop_signal


def wait_ready(specs: Sequence[ProcessSpec], graph: Any, timeout: float, out: TextIO = sys.stdout) -> int:
    """Start nothing; wait until every stage-0 spec's readiness endpoints exist (0), or `timeout` s (1)."""
    sup = Supervisor([s for s in specs if s.stage == 0], Supervision(ready_timeout=timeout), Path("/tmp"), out=out)
    sup.graph = graph
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if all(sup.is_ready(m) for m in sup.members):
            sup.log("team_listens", f"the team listens ({time.monotonic() - t0:.1f} s)")
            return 0
        time.sleep(POLL)
    waiting = {m.spec.name: sup.missing(m) for m in sup.members if not sup.is_ready(m)}
    sup.log("not_ready", f"the team did not listen within {timeout:g} s: still waiting for {waiting}")
    return 1
