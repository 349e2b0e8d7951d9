"""Restart policy (injected times) and the supervisor on real processes (no ROS graph: readiness not checked)."""

from __future__ import annotations

import io
import json
import signal
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

from uav_team_bringup.planner import Endpoint, ProcessSpec
from uav_team_bringup.supervision import RestartPolicy, describe_exit
from uav_team_bringup.supervisor import Supervisor
from uav_team_bringup.teamfile import Supervision

SUP = Supervision(backoff_initial=0.2, backoff_max=1.0, max_restarts=3, stable_after=5.0, stop_grace=1.0)


def test_back_off_doubles_up_to_its_cap_and_gives_up_after_max_restarts_in_a_row():
    p = RestartPolicy(SUP)
    delays = [p.on_exit(-9, 0.5) for _ in range(4)]
    assert [d.action for d in delays] == ["restart", "restart", "restart", "give_up"]
    assert [d.delay for d in delays[:3]] == [0.2, 0.4, 0.8]
    assert "3 restarts in a row" in delays[3].reason
    p = RestartPolicy(Supervision(backoff_initial=1.0, backoff_max=3.0, max_restarts=10))
    assert [p.on_exit(1, 0.0).delay for _ in range(4)] == [1.0, 2.0, 3.0, 3.0]


def test_a_process_that_stayed_up_starts_the_back_off_again():
    p = RestartPolicy(SUP)
    for _ in range(3):
        assert p.on_exit(-9, 0.1).action == "restart"
    d = p.on_exit(-9, 60.0)  # up long enough: a new failure, not the fourth in a row
    assert d.action == "restart" and d.delay == 0.2 and p.restarts == 4


def test_a_refused_configuration_is_fatal_and_a_no_restart_process_is_given_up():
    assert RestartPolicy(SUP).on_exit(2, 1.0).action == "fatal"
    assert RestartPolicy(SUP, restartable=False).on_exit(-9, 1.0).action == "give_up"
    assert RestartPolicy(Supervision(restart=False)).on_exit(1, 1.0).action == "give_up"
    assert describe_exit(-9) == "killed by SIGKILL" and describe_exit(3) == "exit status 3"


def _py(code: str) -> tuple[str, ...]:
    return (sys.executable, "-c", code)


def _events(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines()]


def test_a_dying_member_is_restarted_and_the_clock_process_ends_the_team_with_its_status(tmp_path):
    marker = tmp_path / "runs"
    member = ProcessSpec(
        "member",
        _py(f"import time\nopen({str(marker)!r}, 'a').write('x')\ntime.sleep(0.3)\nraise SystemExit(1)"),
        "level2",
    )
    steady = ProcessSpec("steady", _py("import time\ntime.sleep(60)"), "level1")
    clock = ProcessSpec("sim", _py("import time\ntime.sleep(2.5)\nraise SystemExit(0)"), "sim", stage=1,
                        restart=False, ends_team=True)  # fmt: skip
    out = io.StringIO()
    sup = Supervisor([member, steady, clock], SUP, tmp_path / "logs", tmp_path / "ev.jsonl", out=out)
    t0 = time.monotonic()
    rc = sup.run()
    assert rc == 0, out.getvalue()
    assert time.monotonic() - t0 < 10.0
    ev = _events(tmp_path / "ev.jsonl")
    kinds = [(e["event"], e.get("name")) for e in ev]
    # stage 0 first, then the clock once the team is ready
    assert kinds.index(("team_listens", None)) < kinds.index(("started", "sim"))
    died = [e for e in ev if e["event"] == "died" and e["name"] == "member"]
    assert len(died) >= 2 and died[0]["delay"] == 0.2 and died[1]["delay"] == 0.4
    assert len(marker.read_text()) >= 2  # it really ran again
    assert ("ended", "sim") in kinds
    for m in sup.members:  # every process is gone after the run
        assert m.proc is not None and m.proc.poll() is not None


def test_death_is_detected_within_a_poll_and_sigterm_stops_every_group(tmp_path):
    victim = ProcessSpec("victim", _py("import time\ntime.sleep(60)"), "level1")
    clock = ProcessSpec("sim", _py("import time\ntime.sleep(60)"), "sim", stage=1, restart=False, ends_team=True)
    sup = Supervisor([victim, clock], SUP, tmp_path / "logs", tmp_path / "ev.jsonl", out=io.StringIO())
    result: dict = {}
    th = threading.Thread(target=lambda: result.update(rc=sup._run()))
    th.start()
    deadline = time.monotonic() + 10.0
    while not (sup.members[1].proc and sup.members[0].proc) and time.monotonic() < deadline:
        time.sleep(0.05)
    pid = sup.members[0].proc.pid
    killed = time.time()
    sup.members[0].proc.send_signal(signal.SIGKILL)
    while not any(e["event"] == "rejoined" or e["event"] == "ready" and e["t"] > killed
                  for e in _events(tmp_path / "ev.jsonl")) and time.monotonic() < deadline:  # fmt: skip
        time.sleep(0.05)
    sup.stop_signal = signal.SIGTERM
    th.join(10.0)
    sup.stop_all()
    ev = _events(tmp_path / "ev.jsonl")
    died = next(e for e in ev if e["event"] == "died")
    assert died["returncode"] == -9 and died["t"] - killed < 1.0  # polled every 0.1 s
    restarted = [e for e in ev if e["event"] == "started" and e["name"] == "victim"]
    assert len(restarted) == 2 and restarted[1]["pid"] != pid
    assert result["rc"] == 128 + signal.SIGTERM
    assert all(m.proc.poll() is not None for m in sup.members)


class FakeGraph:
    """The ROS graph as the supervisor queries it: endpoints per topic, each with a gid and a namespace."""

    def __init__(self) -> None:
        self.subs: dict[str, list] = {}

    def add(self, topic: str, gid: bytes) -> None:
        ns = "/" + topic.strip("/").split("/")[0]
        self.subs.setdefault(topic, []).append(SimpleNamespace(endpoint_gid=gid, node_namespace=ns))

    def get_subscriptions_info_by_topic(self, topic: str) -> list:
        return list(self.subs.get(topic, []))

    def get_publishers_info_by_topic(self, topic: str) -> list:
        return []


def test_a_restarted_member_rejoins_only_when_a_new_endpoint_appears_not_on_its_ghosts(tmp_path):
    g = FakeGraph()
    g.add("/uav1/formation/command", b"old")
    spec = ProcessSpec("level2", _py("import time\ntime.sleep(60)"), "level2", ("uav1",),
                       (Endpoint("subscribers", "/uav1/formation/command"),))  # fmt: skip
    sup = Supervisor([spec], SUP, tmp_path / "logs", tmp_path / "ev.jsonl", out=io.StringIO(), graph=g)
    m = sup.members[0]
    try:
        sup.start(m)
        sup.step(time.monotonic())
        assert m.ready
        m.proc.kill()
        m.proc.wait(5.0)
        sup.step(time.monotonic())  # died: the old endpoint is a ghost now
        assert m.restart_at is not None and m.ghosts == {b"old"}
        time.sleep(0.25)
        sup.step(time.monotonic())  # restarted
        for _ in range(3):
            sup.step(time.monotonic())
        assert not m.ready  # the ghost does not count
        g.add("/uav1/formation/command", b"new")
        sup.step(time.monotonic())
        assert m.ready
        assert [e["event"] for e in _events(tmp_path / "ev.jsonl")][-1] == "rejoined"
    finally:
        sup.stop_all()


def test_a_critical_member_that_cannot_be_kept_running_stops_the_team(tmp_path):
    bad = ProcessSpec(
        "bad", _py("raise SystemExit(2)"), "level1", ("uav1",), (Endpoint("subscribers", "/uav1/guidance/command"),)
    )  # refuses its configuration; fmt: skip
    clock = ProcessSpec("sim", _py("import time\ntime.sleep(60)"), "sim", stage=1, restart=False, ends_team=True)
    out = io.StringIO()
    rc = Supervisor([bad, clock], SUP, tmp_path / "logs", out=out, graph=FakeGraph()).run()
    assert rc == 1 and "refused its configuration" in out.getvalue()
    assert "sim: started" not in out.getvalue()  # the simulator never ran


def test_a_crashed_restartable_clock_is_restarted_with_its_restart_argv_and_its_clean_exit_ends_the_team(tmp_path):
    """The simulator with checkpoints: killed, it is started again with restart_argv (resume); exit 0 ends the run."""
    marker = tmp_path / "argv"
    first = _py(f"import os, sys, time\nopen({str(marker)!r}, 'a').write('first\\n')\nos.kill(os.getpid(), 9)")
    again = _py(f"import sys\nopen({str(marker)!r}, 'a').write('resume\\n')\nraise SystemExit(0)")
    clock = ProcessSpec("sim", first, "sim", stage=1, restart=True, ends_team=True, restart_argv=again)
    out = io.StringIO()
    sup = Supervisor([clock], SUP, tmp_path / "logs", tmp_path / "ev.jsonl", out=out)
    rc = sup.run()
    assert rc == 0, out.getvalue()
    assert marker.read_text().splitlines() == ["first", "resume"]
    kinds = [(e["event"], e.get("returncode")) for e in _events(tmp_path / "ev.jsonl")]
    assert ("died", -9) in kinds and kinds[-1] == ("ended", 0), kinds


def test_a_clock_that_refuses_its_configuration_on_a_restart_ends_the_team_with_status_2(tmp_path):
    first = _py("import os\nos.kill(os.getpid(), 9)")
    again = _py("raise SystemExit(2)")  # e.g. a checkpoint it cannot resume from
    clock = ProcessSpec("sim", first, "sim", stage=1, restart=True, ends_team=True, restart_argv=again)
    out = io.StringIO()
    assert Supervisor([clock], SUP, tmp_path / "logs", tmp_path / "ev.jsonl", out=out).run() == 2, out.getvalue()
