"""Containment in a real multi-vehicle process: a failing callback never takes down another agent.

One process hosts, with `run_stack` as level2_stack does, the level-2 FDI agent and local situation
awareness of two vehicles, and a test double agent that fails (numpy LinAlgError) on every
DetectionArray labelled "poison" and publishes a heartbeat. The test sends poisonous detections to
/uav1 (labelled ones, and one with a 1e300 covariance entry, the input that used to kill level2_stack)
and checks: the process lives; every agent of both vehicles goes on publishing (FDI's /diagnostics of
uav1 and uav2, both heartbeats, uav1's included); the failure is logged once with the input that caused
it; /diagnostics carries one status per hosted agent, WARN with the count and the last error for
/uav1/poisoned_agent, OK for the others.
"""

from __future__ import annotations

import subprocess
import sys
import time

HOST = '''
import numpy as np
from rclpy.node import Node
from std_msgs.msg import UInt32
from uav_level2_formation.nodes.fdi_agent import FdiAgent
from uav_level2_formation.nodes.local_situation_awareness_agent import LocalSituationAwarenessAgent
from uav_team_common import names
from uav_team_common.runtime import run_stack
from uav_team_msgs.msg import DetectionArray


class PoisonedAgent(Node):
    """Test double: a detections callback that fails on a labelled input; a heartbeat at 5 Hz."""

    def __init__(self, namespace):
        super().__init__("poisoned_agent", namespace=namespace)
        self.beats = 0
        self.pub = self.create_publisher(UInt32, "poisoned_agent/heartbeat", 10)
        self.create_subscription(DetectionArray, names.DETECTIONS, self._on_detections, names.SENSOR_QOS)
        self.create_timer(0.2, self._beat)

    def _on_detections(self, msg):
        if msg.detections and msg.detections[0].object_id == "poison":
            np.linalg.cholesky(-np.eye(3))  # LinAlgError: Matrix is not positive definite

    def _beat(self):
        self.beats += 1
        self.pub.publish(UInt32(data=self.beats))


raise SystemExit(run_stack("contained_stack", [FdiAgent, LocalSituationAwarenessAgent, PoisonedAgent]))
'''

VEHICLES = ("uav1", "uav2")
AGENTS = ("fdi_agent", "local_situation_awareness_agent", "poisoned_agent")


def _detections(vid: str, label: str, cov: float):
    from uav_team_msgs.msg import Detection, DetectionArray

    d = Detection(object_class=Detection.CLASS_VEHICLE, object_id=label, range=50.0, confidence=0.9)
    d.position.x, d.position.y, d.position.z = 50.0, 0.0, 100.0
    d.position_covariance = [cov, 0.0, 0.0, 0.0, cov, 0.0, 0.0, 0.0, cov]
    m = DetectionArray(vehicle_id=vid, sensor_range=150.0, detections=[d])
    m.header.frame_id = "map"
    return m


def test_a_failing_callback_is_contained_logged_once_counted_and_reported(launcher, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import UInt32

    from helpers.ros_harness import NodeProcess
    from uav_team_common import names
    from uav_team_msgs.msg import DetectionArray

    host = tmp_path / "contained_stack.py"
    host.write_text(HOST)
    log = launcher.log_dir / "contained_stack.log"
    cmd = [sys.executable, str(host), "--vehicles", ",".join(VEHICLES), "--ros-args", "-p", "use_sim_time:=false"]
    with log.open("w") as fh:
        proc = subprocess.Popen(
            cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
        )
    stack = NodeProcess("contained_stack", cmd, log, proc)
    launcher.procs.append(stack)

    diags = probe.subscribe(DiagnosticArray, names.DIAGNOSTICS, names.COMMAND_QOS)
    beats = {v: probe.subscribe(UInt32, f"/{v}/poisoned_agent/heartbeat", names.COMMAND_QOS) for v in VEHICLES}
    pub = probe.node.create_publisher(DetectionArray, "/uav1/sensing/detections", names.SENSOR_QOS)
    readers = 2  # local situation awareness and the test double of uav1
    probe.spin_until(
        lambda: all(beats.values()) and pub.get_subscription_count() >= readers,
        90.0,
        "the hosted agents' heartbeats and the readers of /uav1/sensing/detections",
    )

    sent = 0
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:  # 5 s of poison at 10 Hz, and the 1e300 covariance entry
        pub.publish(_detections("uav1", "poison", 1.0))
        pub.publish(_detections("uav1", "uav2", 1e300))
        sent += 1
        probe.spin_for(0.1)
    assert stack.alive(), f"the process died on a poisonous input:\n{stack.output()[-3000:]}"

    def hosting_status() -> dict:
        """The newest /diagnostics array of the hosting layer (one status per agent), by agent name."""
        for d in reversed(diags):
            st = {s.name: s for s in d.status}
            if "/uav1/poisoned_agent" in st:
                return st
        return {}

    def reported() -> bool:
        st = hosting_status().get("/uav1/poisoned_agent")
        return st is not None and st.level == b"\x01"

    probe.spin_until(reported, 10.0, "a WARN status of /uav1/poisoned_agent on /diagnostics")
    # Everything goes on after the poison: heartbeats of both vehicles (the failing agent's too) and FDI.
    n_beats = {v: len(b) for v, b in beats.items()}
    n_diag = len(diags)
    probe.spin_until(
        lambda: all(len(beats[v]) >= n_beats[v] + 5 for v in VEHICLES),
        15.0,
        "five more heartbeats from each vehicle's hosted agent after the poison",
    )

    def fdi_alive() -> bool:
        fdi = {s.hardware_id for d in diags[n_diag:] for s in d.status if "/fdi_agent/" in s.name}
        return set(VEHICLES) <= fdi

    probe.spin_until(fdi_alive, 15.0, "FDI diagnostics of uav1 and uav2 after the poison")
    assert stack.alive()

    st = hosting_status()
    assert set(st) == {f"/{v}/{a}" for v in VEHICLES for a in AGENTS}, sorted(st)
    bad = st["/uav1/poisoned_agent"]
    values = {kv.key: kv.value for kv in bad.values}
    assert "LinAlgError" in bad.message and int(values["errors in _on_detections"]) >= sent // 2, values
    assert "poison" in values["last input"]
    for name, s in st.items():
        if name != "/uav1/poisoned_agent":
            assert s.level == b"\x00", f"{name}: {s.message}"
    out = stack.output()
    failures = [ln for ln in out.splitlines() if "callback _on_detections failed" in ln]
    assert len(failures) == 1, failures  # logged once, however often it failed
    assert "LinAlgError" in failures[0] and "poison" in failures[0] and "uav1.poisoned_agent" in failures[0]
