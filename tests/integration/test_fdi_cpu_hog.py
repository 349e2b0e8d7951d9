"""FDI on a nominal real-time flight with both cores saturated by another process: no false FaultReport.

Two `python -c 'while 1: pass'` processes (killed at teardown) hog both cores while a pair team flies
its formation in real time through the bring-up. No fault is injected: every active FaultReport is a
false alarm (issue 12: engine-out blips of 0.2-0.6 s removed healthy vehicles for good on a loaded
machine). fdi_agent must run meanwhile (its /diagnostics timing status is received) and say when it
does not trust its evidence.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from helpers.ros_harness import DATA, start_team


@pytest.fixture
def cpu_hogs():
    hogs = [subprocess.Popen([sys.executable, "-c", "while 1: pass"], start_new_session=True) for _ in range(2)]
    yield hogs
    for p in hogs:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(10)


@pytest.mark.scenario
def test_no_false_fault_report_with_both_cores_hogged(launcher, probe, cpu_hogs):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport, TaskStatus

    ids = ("uav1", "uav2")
    faults = {v: probe.subscribe(FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), names.EVENT_QOS) for v in ids}
    diag = probe.subscribe(DiagnosticArray, names.DIAGNOSTICS, names.COMMAND_QOS)
    status = {
        v: probe.subscribe(TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), names.COMMAND_QOS) for v in ids
    }
    start_team(launcher, "default", "--scenario", str(DATA / "pair.yaml"), "--mission", str(DATA / "pair_mission.yaml"))
    probe.spin_until(
        lambda: all(any(m.current_order == "follow_guidance" for m in status[v]) for v in ids),
        240.0,
        "both vehicles flying the formation (with both cores hogged)",
    )
    probe.spin_for(90.0)  # nominal formation flight under the hog
    assert all(p.poll() is None for p in cpu_hogs), "a CPU hog ended early"
    timing = [st for m in diag for st in m.status if st.name.endswith("/fdi_agent/timing")]
    degraded = sum(1 for st in timing if st.level != DiagnosticStatus.OK)
    false = [(v, f.fault, f.description) for v in ids for f in faults[v] if f.active]
    print(f"{len(timing)} FDI timing statuses, {degraded} degraded; {len(false)} false FaultReports")
    assert timing, "fdi_agent published no timing status: FDI did not run"
    assert false == [], false
