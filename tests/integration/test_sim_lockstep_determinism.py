"""sim_bridge in lockstep, run twice on the same scenario and seed: bit-identical ground truth (issue 3).

The test process plays every vehicle's controller over ROS, as vehicle_control
does: it answers each lockstep tick on /clock with one AutopilotSetpoint per
vehicle stamped with the tick, the setpoint a fixed function of the tick time
(modes change during the run). The scenario is a mixed team (JSBSim zagi_mav and
f450, unicycle, point mass, 4th-order chain) in a steady wind, with GPS noise
and scheduled faults. The two runs differ in everything a deterministic
simulator must not care about: process timing, the order in which the
vehicles' answers arrive (reversed in the second run), and extra setpoints
between ticks (the second controller also answers every non-tick /clock with
the setpoint it flies). Each run writes its ground truth and GPS fixes at full
precision (record_dir -> ground_truth.npz), and every array must be equal.
"""

from __future__ import annotations

import math
import re

import numpy as np

SCENARIO = """
name: lockstep_determinism
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
seed: 11
duration: 20.0
wind: [3.0, -1.0, 0.0]
targets:
  - {id: t1, position: [0.0, 0.0, 0.0], velocity: [1.0, 0.5, 0.0]}
vehicles:
  - {id: fw, model: zagi_mav, position: [0.0, 0.0, 100.0], yaw: 0.0, airspeed: 15.0}
  - {id: mr, model: f450, position: [200.0, 0.0, 0.0], yaw: 1.5708}
  - {id: uni, model: unicycle, position: [0.0, 300.0, 80.0], yaw: 3.1416, airspeed: 15.0}
  - {id: pm, model: point_mass, position: [-200.0, 0.0, 50.0], yaw: 0.0}
  - {id: ch, model: chain4, position: [0.0, -200.0, 60.0], yaw: 0.0}
events:
  - {t: 2.0, vehicle: fw, fault: gps_bias, magnitude: 5.0}
  - {t: 3.0, vehicle: mr, fault: sensor_noise, magnitude: 4.0}
  - {t: 4.0, vehicle: fw, fault: surface_stuck, magnitude: 0.2, duration: 2.0}
  - {t: 5.0, vehicle: uni, fault: gps_loss, duration: 1.0}
"""
IDS = ("fw", "mr", "uni", "pm", "ch")
PHYSICS_RATE, LOCKSTEP_RATE = 120, 20
STEPS_PER_TICK = PHYSICS_RATE // LOCKSTEP_RATE
NAN = math.nan


def setpoint_fields(vid: str, t: float) -> dict:
    """What the controller of `vid` commands at tick time t (AutopilotSetpoint.MODE_* values)."""
    if vid == "fw":
        return {"mode": 1, "yaw": 0.0 if t < 3.0 else 0.8, "altitude": 110.0, "airspeed": 16.0}
    if vid == "mr":
        if t < 6.0:
            return {"mode": 4, "position": (NAN, NAN, 20.0)}  # TAKEOFF
        return {"mode": 2, "position": (230.0, 30.0, 20.0)}  # POSITION
    if vid == "uni":
        return {"mode": 1, "yaw": math.pi - 0.1 * t, "yaw_rate": -0.1, "altitude": 85.0, "airspeed": 15.0}
    if vid == "pm":
        return {"mode": 2, "position": (-150.0, 50.0, 60.0)}
    return {"mode": 3, "velocity": (2.0, 1.0, 0.5) if t < 8.0 else (-1.0, 2.0, 0.0)}  # VELOCITY


class TickController:
    """Every vehicle's controller, on the probe node; `answer_every_clock` also answers non-tick clocks."""

    def __init__(self, probe, reverse: bool, answer_every_clock: bool) -> None:
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock

        from uav_team_common import names
        from uav_team_msgs.msg import AutopilotSetpoint

        self.node, self.msg_type = probe.node, AutopilotSetpoint
        self.order = tuple(reversed(IDS)) if reverse else IDS
        self.answer_every_clock = answer_every_clock
        self.pubs = {
            v: self.node.create_publisher(
                AutopilotSetpoint, names.vehicle_topic(v, names.AUTOPILOT_SETPOINT), names.COMMAND_QOS
            )
            for v in IDS
        }
        # sim_bridge starts its lockstep once each vehicle has a setpoint publisher and an odometry subscriber.
        self.subs = [
            self.node.create_subscription(
                Odometry, names.vehicle_topic(v, names.SIM_ODOM), lambda m: None, names.ODOM_QOS
            )
            for v in IDS
        ]
        self.subs.append(self.node.create_subscription(Clock, names.CLOCK, self._on_clock, names.CLOCK_QOS))
        self.answered: set[int] = set()
        self.flying: dict[str, dict] = {}

    def _publish(self, vid: str, stamp, fields: dict) -> None:
        m = self.msg_type(vehicle_id=vid, mode=fields["mode"])
        m.header.stamp = stamp
        m.header.frame_id = "map"
        for name in ("yaw", "yaw_rate", "altitude", "airspeed"):
            setattr(m, name, float(fields.get(name, NAN)))
        m.position.x, m.position.y, m.position.z = fields.get("position", (NAN, NAN, NAN))
        m.velocity.x, m.velocity.y, m.velocity.z = fields.get("velocity", (NAN, NAN, NAN))
        self.pubs[vid].publish(m)

    def _on_clock(self, msg) -> None:
        t = msg.clock.sec + msg.clock.nanosec * 1e-9
        k = round(t * PHYSICS_RATE)
        if k % STEPS_PER_TICK == 0 and k not in self.answered:
            self.answered.add(k)
            for vid in self.order:
                self.flying[vid] = setpoint_fields(vid, k / PHYSICS_RATE)
                self._publish(vid, msg.clock, self.flying[vid])
        elif self.answer_every_clock:
            for vid in self.order:
                if vid in self.flying:  # re-send what it flies, stamped with this (non-tick) time
                    self._publish(vid, msg.clock, self.flying[vid])

    def close(self) -> None:
        for s in self.subs:
            self.node.destroy_subscription(s)
        for p in self.pubs.values():
            self.node.destroy_publisher(p)


def run_once(launcher, probe, tmp_path, name: str, reverse: bool, answer_every_clock: bool) -> dict:
    from uav_sim_bridge.truth_log import load_truth_log

    scenario = tmp_path / "determinism.yaml"
    scenario.write_text(SCENARIO)
    out = tmp_path / name
    ctl = TickController(probe, reverse, answer_every_clock)
    try:
        sim = launcher.run(
            "uav_sim_bridge", "sim_bridge",
            "-p", f"scenario_file:={scenario}", "-p", "lockstep:=true", "-p", f"lockstep_rate:={LOCKSTEP_RATE}.0",
            "-p", f"physics_rate:={PHYSICS_RATE}.0", "-p", f"record_dir:={out}", "-p", "start_timeout:=60.0",
            name=name,
        )  # fmt: skip
        probe.spin_until(lambda: sim.proc.poll() is not None, timeout=240.0, what=f"the lockstep run {name} to end")
    finally:
        ctl.close()
    log = sim.output()
    assert sim.proc.returncode == 0, log[-3000:]
    m = re.search(r"(\d+) lockstep ticks timed out", log)
    assert m is not None, log[-3000:]
    assert m.group(1) == "0", f"{name}: a tick went on without every setpoint, so it is not a lockstep run"
    assert len(ctl.answered) >= 20.0 * LOCKSTEP_RATE
    return load_truth_log(out / "ground_truth.npz")


def test_two_lockstep_runs_of_the_same_scenario_and_seed_give_bit_identical_ground_truth(launcher, probe, tmp_path):
    a = run_once(launcher, probe, tmp_path, "run1", reverse=False, answer_every_clock=False)
    b = run_once(launcher, probe, tmp_path, "run2", reverse=True, answer_every_clock=True)

    # The runs are real flights of the commanded modes and faults, not a frozen state.
    n = int(20.0 * 10.0) + 1  # ground truth at 10 Hz from t = 0 to 20 s
    assert len(a["truth_t"]) == n * len(IDS)
    pos = a["truth_position"].reshape(n, len(IDS), 3)
    assert pos[-1, IDS.index("mr"), 2] > 15.0  # took off to 20 m
    assert np.linalg.norm(pos[-1, IDS.index("pm")] - (-150.0, 50.0, 60.0)) < 20.0  # flew to its position setpoint
    assert (~a["gps_fix"]).sum() == 10  # uni's GPS lost for 1 s (10 fixes at 10 Hz)

    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape, k
        if a[k].dtype.kind == "f":
            same = np.array_equal(a[k], b[k], equal_nan=True)  # NaN only where the GPS is lost, in both runs
            assert same, f"{k}: max |diff| {np.nanmax(np.abs(a[k] - b[k]))}"
        else:
            assert np.array_equal(a[k], b[k]), k
