"""A pymavlink peer that plays PX4 SITL flies the JSBSim F450 through px4_hil's simulator MAVLink interface.

Like PX4's simulator_mavlink it connects by TCP to the simulator's port, sends a heartbeat and then
HIL_ACTUATOR_CONTROLS with the lockstep flag, one per HIL_SENSOR. Checked: lockstep (one physics
step of 4 ms per actuator message, nothing without one), HIL_SENSOR / HIL_GPS against the ground
truth the node publishes on /<id>/sim/truth_odom at the same simulated time (position, velocity, body
rates, attitude through the magnetometer, pressure altitude, gravity at rest, the climb explained
by the accelerometer), and that motor commands move the aircraft the PX4 quad-x way.
"""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

mavlink = pytest.importorskip("pymavlink.dialects.v20.common")

ORIGIN = (47.397742, 8.545594, 488.0)
DT_US = 4000
G = 9.80665
ZERO_NOISE = [
    f"{name}:=0.0"
    for name in (
        "accel_noise", "gyro_noise", "mag_noise", "baro_noise",
        "gps_noise_horizontal", "gps_noise_vertical", "gps_noise_velocity",
    )
]  # fmt: skip


def _free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Px4Peer:
    """The autopilot's end of the link, as PX4's simulator_mavlink does it."""

    def __init__(self, port: int, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:  # PX4 retries the connect until the simulator listens
            try:
                self.sock = socket.create_connection(("127.0.0.1", port), timeout=1.0)
                break
            except OSError as exc:
                if time.monotonic() > deadline:
                    raise TimeoutError(
                        f"the simulator did not accept a TCP connection on {port} in {timeout:g} s"
                    ) from exc
                time.sleep(0.2)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.last_t = 0
        self.sock.sendall(self.mav.heartbeat_encode(0, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0).pack(self.mav))

    def read(self, timeout: float) -> list:
        """Messages that arrive within ``timeout`` s (at most one recv)."""
        self.sock.settimeout(timeout)
        try:
            data = self.sock.recv(65536)
        except TimeoutError:
            return []
        assert data, "the simulator closed the link"
        return [m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]

    def sensors_until_quiet(self, quiet: float, timeout: float) -> list:
        """Everything until nothing comes for ``quiet`` s."""
        out, deadline = [], time.monotonic() + timeout
        while time.monotonic() < deadline:
            got = self.read(quiet)
            if not got:
                return out
            out += got
        raise TimeoutError(f"the simulator kept sending for {timeout:g} s")

    def send_controls(self, controls, armed: bool = True) -> None:
        c = [float(x) for x in controls] + [0.0] * (16 - len(controls))
        mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        msg = self.mav.hil_actuator_controls_encode(self.last_t, c, mode, mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
        self.sock.sendall(msg.pack(self.mav))

    def step(self, controls, armed: bool = True) -> list:
        """One lockstep exchange: the messages of the next state (exactly one HIL_SENSOR, 4 ms later)."""
        self.send_controls(controls, armed)
        got: list = []
        deadline = time.monotonic() + 10.0
        while not any(m.get_type() == "HIL_SENSOR" for m in got):
            assert time.monotonic() < deadline, "no HIL_SENSOR answered an actuator message within 10 s"
            got += self.read(1.0)
        sensors = [m for m in got if m.get_type() == "HIL_SENSOR"]
        assert len(sensors) == 1 and sensors[0].time_usec == self.last_t + DT_US, [m.time_usec for m in sensors]
        self.last_t = sensors[0].time_usec
        return got

    def fly(self, controls, seconds: float) -> list:
        out = []
        for _ in range(round(seconds * 1e6 / DT_US)):
            out += self.step(controls)
        return out

    def fly_to_gps_fix(self, controls) -> list:
        """Step until a state with a HIL_GPS (10 Hz); the messages of every step."""
        out: list = []
        for _ in range(100):
            got = self.step(controls)
            out += got
            if any(m.get_type() == "HIL_GPS" for m in got):
                return out
        raise AssertionError("no HIL_GPS within 100 steps (0.4 s)")


def _stamp_us(m) -> int:
    return m.header.stamp.sec * 1_000_000 + m.header.stamp.nanosec // 1000


def test_pymavlink_peer_playing_px4_flies_the_f450_through_hil_in_lockstep(launcher, probe):
    from nav_msgs.msg import Odometry

    from uav_sim_bridge import frames, names
    from uav_sim_bridge.hil import FIELDS_MAG, MagneticField

    port = _free_tcp_port()
    node = launcher.run(
        "uav_sim_bridge", "px4_hil",
        "-p", "vehicle_id:=hil1", "-p", "model:=f450", "-p", f"port:={port}", "-p", "real_time_factor:=0.0",
        "-p", "odom_rate:=250.0", "-p", "state_rate:=250.0",
        *[a for kv in ZERO_NOISE for a in ("-p", kv)],
        name="px4_hil",
    )  # fmt: skip
    odom = probe.subscribe(Odometry, names.vehicle_topic("hil1", names.SIM_TRUTH_ODOM), names.ODOM_QOS)
    peer = Px4Peer(port, timeout=60.0)

    def truth_at(t_us: int) -> Odometry:
        probe.spin_until(lambda: any(_stamp_us(m) == t_us for m in odom), 10.0, f"/hil1/sim/truth_odom at t={t_us} us")
        return next(m for m in reversed(odom) if _stamp_us(m) == t_us)

    def attitude(o: Odometry) -> tuple[np.ndarray, np.ndarray]:
        q = o.pose.pose.orientation
        return np.array([q.x, q.y, q.z, q.w]), frames.euler_from_quaternion([q.x, q.y, q.z, q.w])

    def check_against_truth(msgs: list) -> Odometry:
        """The last HIL_SENSOR and HIL_GPS (of one state) agree with /hil1/sim/truth_odom at the same simulated time."""
        s = next(m for m in reversed(msgs) if m.get_type() == "HIL_SENSOR")
        g = next(m for m in reversed(msgs) if m.get_type() == "HIL_GPS")
        assert g.time_usec == s.time_usec and g.fix_type == 3 and g.satellites_visible >= 6
        o = truth_at(s.time_usec)
        p = o.pose.pose.position
        lat, lon, alt = frames.enu_to_geodetic(p.x, p.y, p.z, ORIGIN)
        assert abs(g.lat - lat * 1e7) <= 1.0 and abs(g.lon - lon * 1e7) <= 1.0  # 1e-7 deg: about 1 cm
        assert abs(g.alt - alt * 1000.0) <= 1.0
        q, rpy = attitude(o)
        tw = o.twist.twist
        v_ned = frames.enu_to_ned(frames.quaternion_rotate(q, [tw.linear.x, tw.linear.y, tw.linear.z]))
        np.testing.assert_allclose([g.vn, g.ve, g.vd], v_ned * 100.0, atol=1.0)
        rates_frd = frames.flu_to_frd([tw.angular.x, tw.angular.y, tw.angular.z])
        np.testing.assert_allclose([s.xgyro, s.ygyro, s.zgyro], rates_frd, atol=1e-5)
        assert s.pressure_alt == pytest.approx(alt, abs=0.01)
        if s.fields_updated & FIELDS_MAG == FIELDS_MAG:  # the attitude, seen through the magnetometer
            euler = frames.euler_enu_flu_to_ned_frd(*rpy)
            mag = frames.rotation_matrix_from_euler(*euler).T @ MagneticField().ned()
            np.testing.assert_allclose([s.xmag, s.ymag, s.zmag], mag, atol=1e-5)
        return o

    # Free-running until the first actuator message: sensors at real time, time in 4 ms steps
    boot = [m for m in peer.read(5.0) + peer.read(1.0) if m.get_type() == "HIL_SENSOR"]
    assert boot and [m.time_usec for m in boot] == [boot[0].time_usec + DT_US * i for i in range(len(boot))]
    # The first actuator message engages the lockstep: after it, nothing comes without the next one
    peer.send_controls([0.0] * 4, armed=False)
    tail = [m.time_usec for m in peer.sensors_until_quiet(0.5, 10.0) if m.get_type() == "HIL_SENSOR"]
    peer.last_t = max([m.time_usec for m in boot] + tail)

    # At rest on the gear, disarmed: gravity on the accelerometer, no rotation, GPS = truth
    rest = peer.fly([0.0] * 4, 0.2)
    fix = peer.fly_to_gps_fix([0.0] * 4)
    assert peer.read(0.3) == []  # lockstep: the simulator waits for the autopilot
    o0 = check_against_truth(fix)
    accel = np.array([(m.xacc, m.yacc, m.zacc) for m in rest if m.get_type() == "HIL_SENSOR"])
    np.testing.assert_allclose(accel.mean(axis=0), [0.0, 0.0, -G], atol=0.1)
    assert o0.pose.pose.position.z < 0.2

    # Disarmed: the motor outputs are ignored (PX4 sends zeros then anyway)
    for _ in range(25):
        peer.step([0.9] * 4, armed=False)
    assert truth_at(peer.last_t).pose.pose.position.z < 0.2
    # All motors above hover: it climbs; the accelerometer explains the velocity change
    climb = peer.fly([0.7] * 4, 1.2)
    climb += (fix := peer.fly_to_gps_fix([0.7] * 4))
    o1 = check_against_truth(fix)
    assert o1.pose.pose.position.z > 3.0
    states = {m.time_usec: m for m in climb if m.get_type() == "HIL_STATE_QUATERNION"}
    dv = np.zeros(3)
    for s in (m for m in climb if m.get_type() == "HIL_SENSOR"):
        w, x, y, z = states[s.time_usec].attitude_quaternion
        dv += (frames.quaternion_rotate([x, y, z, w], [s.xacc, s.yacc, s.zacc]) + [0.0, 0.0, G]) * DT_US * 1e-6
    q1, _ = attitude(o1)
    tw = o1.twist.twist
    v1_ned = frames.enu_to_ned(frames.quaternion_rotate(q1, [tw.linear.x, tw.linear.y, tw.linear.z]))
    np.testing.assert_allclose(dv, v1_ned, atol=0.2)  # it started at rest
    assert min(m.zacc for m in climb if m.get_type() == "HIL_SENSOR") < -15.0

    # Front-right + aft-left faster (their props turn counter-clockwise): yaws clockwise seen from above
    _, rpy1 = attitude(o1)
    peer.fly([0.75, 0.75, 0.6, 0.6], 0.3)
    fix = peer.fly_to_gps_fix([0.75, 0.75, 0.6, 0.6])
    o2 = check_against_truth(fix)
    s2 = next(m for m in reversed(fix) if m.get_type() == "HIL_SENSOR")
    _, rpy2 = attitude(o2)
    assert s2.zgyro > 0.3 and o2.twist.twist.angular.z < -0.3  # r > 0 (FRD) is a negative ENU yaw rate
    assert frames.wrap_pi(rpy2[2] - rpy1[2]) < -0.05

    # Left motors (aft-left, front-left) faster: rolls right
    peer.fly([0.6, 0.72, 0.72, 0.6], 0.15)
    fix = peer.fly_to_gps_fix([0.6, 0.72, 0.72, 0.6])
    o3 = check_against_truth(fix)
    s3 = next(m for m in reversed(fix) if m.get_type() == "HIL_SENSOR")
    _, rpy3 = attitude(o3)
    assert s3.xgyro > 0.3 and o3.twist.twist.angular.x > 0.3 and rpy3[0] > rpy2[0] + 0.02

    peer.sock.close()
    assert node.alive(), node.output()[-2000:]
