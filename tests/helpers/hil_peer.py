"""A pymavlink peer that plays PX4 against px4_hil, over TCP or a pseudo-terminal, and the F450 flight both tests fly.

Like PX4's simulator_mavlink it sends a heartbeat and then HIL_ACTUATOR_CONTROLS (with the lockstep
flag, or with ``flags`` as PX4's HITL stream fills them), one per HIL_SENSOR. ``fly_f450_in_lockstep``
checks lockstep (one physics step of 4 ms per actuator message, nothing without one), HIL_SENSOR /
HIL_GPS against the ground truth the node publishes on /<id>/sim/truth_odom at the same simulated
time (position, velocity, body rates, attitude through the magnetometer, pressure altitude, gravity
at rest, the climb explained by the accelerometer), and that motor commands move the aircraft the
PX4 quad-x way. Used by tests/integration/test_hil_px4_peer.py (TCP) and test_hil_serial_peer.py (pty).
"""

from __future__ import annotations

import errno
import os
import select
import socket
import time
from collections.abc import Callable

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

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
NODE_ARGS = (
    "-p", "model:=f450", "-p", "real_time_factor:=0.0", "-p", "odom_rate:=250.0", "-p", "state_rate:=250.0",
    *[a for kv in ZERO_NOISE for a in ("-p", kv)],
)  # fmt: skip
"""px4_hil arguments of both tests: the F450, exact sensors, as fast as the peer answers, truth at every step."""


class SocketStream:
    """The peer's end of a TCP connection to the simulator (PX4 retries the connect until it listens)."""

    def __init__(self, port: int, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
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

    def send(self, data: bytes) -> None:
        self.sock.sendall(data)

    def recv(self, timeout: float) -> bytes | None:
        """Bytes within ``timeout`` s (None: nothing came; b"": the simulator closed the link)."""
        self.sock.settimeout(timeout)
        try:
            return self.sock.recv(65536)
        except TimeoutError:
            return None

    def close(self) -> None:
        self.sock.close()


class FdStream:
    """The peer's end of a serial line: the master side of a pseudo-terminal (raw mode)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def send(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            select.select([], [self.fd], [], 5.0)
            view = view[os.write(self.fd, view) :]

    def recv(self, timeout: float) -> bytes | None:
        r, _, _ = select.select([self.fd], [], [], timeout)
        if not r:
            return None
        try:
            return os.read(self.fd, 65536)
        except OSError as exc:  # EIO: nobody has the other side open
            if exc.errno == errno.EIO:
                return None
            raise

    def close(self) -> None:
        os.close(self.fd)


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Px4Peer:
    """The autopilot's end of the link, as PX4's simulator_mavlink does it."""

    def __init__(self, stream: SocketStream | FdStream, flags: int = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP):
        self.stream = stream
        self.flags = flags
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True
        self.last_t = 0
        self.stream.send(self.mav.heartbeat_encode(0, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0).pack(self.mav))

    def read(self, timeout: float) -> list:
        """Messages that arrive within ``timeout`` s (at most one read)."""
        data = self.stream.recv(timeout)
        if data is None:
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
        self.stream.send(self.mav.hil_actuator_controls_encode(self.last_t, c, mode, self.flags).pack(self.mav))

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


def stamp_us(m) -> int:
    return m.header.stamp.sec * 1_000_000 + m.header.stamp.nanosec // 1000


class Truth:
    """/<id>/sim/truth_odom as the test sees it, and HIL_SENSOR / HIL_GPS checked against it."""

    def __init__(self, probe, vehicle_id: str) -> None:
        from nav_msgs.msg import Odometry

        from uav_sim_bridge import names

        self.probe, self.vid = probe, vehicle_id
        self.odom = probe.subscribe(Odometry, names.vehicle_topic(vehicle_id, names.SIM_TRUTH_ODOM), names.ODOM_QOS)

    def at(self, t_us: int):
        self.probe.spin_until(
            lambda: any(stamp_us(m) == t_us for m in self.odom), 10.0, f"/{self.vid}/sim/truth_odom at t={t_us} us"
        )
        return next(m for m in reversed(self.odom) if stamp_us(m) == t_us)

    @staticmethod
    def attitude(o) -> tuple[np.ndarray, np.ndarray]:
        from uav_sim_bridge import frames

        q = o.pose.pose.orientation
        return np.array([q.x, q.y, q.z, q.w]), frames.euler_from_quaternion([q.x, q.y, q.z, q.w])

    @staticmethod
    def velocity_ned(o) -> np.ndarray:
        from uav_sim_bridge import frames

        q, _ = Truth.attitude(o)
        tw = o.twist.twist
        return frames.enu_to_ned(frames.quaternion_rotate(q, [tw.linear.x, tw.linear.y, tw.linear.z]))

    def check(self, msgs: list, t_us: int | None = None):
        """The last HIL_SENSOR and HIL_GPS (of one state) agree with the truth at the same simulated time."""
        from uav_sim_bridge import frames
        from uav_sim_bridge.hil import FIELDS_MAG, MagneticField

        s = next(m for m in reversed(msgs) if m.get_type() == "HIL_SENSOR")
        g = next(m for m in reversed(msgs) if m.get_type() == "HIL_GPS")
        assert g.time_usec == s.time_usec and g.fix_type == 3 and g.satellites_visible >= 6
        o = self.at(s.time_usec)
        p = o.pose.pose.position
        lat, lon, alt = frames.enu_to_geodetic(p.x, p.y, p.z, ORIGIN)
        assert abs(g.lat - lat * 1e7) <= 1.0 and abs(g.lon - lon * 1e7) <= 1.0  # 1e-7 deg: about 1 cm
        assert abs(g.alt - alt * 1000.0) <= 1.0
        _, rpy = self.attitude(o)
        np.testing.assert_allclose([g.vn, g.ve, g.vd], self.velocity_ned(o) * 100.0, atol=1.0)
        tw = o.twist.twist
        rates_frd = frames.flu_to_frd([tw.angular.x, tw.angular.y, tw.angular.z])
        np.testing.assert_allclose([s.xgyro, s.ygyro, s.zgyro], rates_frd, atol=1e-5)
        assert s.pressure_alt == pytest.approx(alt, abs=0.01)
        if s.fields_updated & FIELDS_MAG == FIELDS_MAG:  # the attitude, seen through the magnetometer
            euler = frames.euler_enu_flu_to_ned_frd(*rpy)
            mag = frames.rotation_matrix_from_euler(*euler).T @ MagneticField().ned()
            np.testing.assert_allclose([s.xmag, s.ymag, s.zmag], mag, atol=1e-5)
        return o


def engage_lockstep(peer: Px4Peer) -> list[int]:
    """Free-running until the first actuator message (sensors at real time, time in 4 ms steps), then the
    first actuator message engages the lockstep: after it nothing comes without the next one. Returns the
    boot sensors' times."""
    boot = [m for m in peer.read(5.0) + peer.read(1.0) if m.get_type() == "HIL_SENSOR"]
    assert boot and [m.time_usec for m in boot] == [boot[0].time_usec + DT_US * i for i in range(len(boot))]
    peer.send_controls([0.0] * 4, armed=False)
    tail = [m.time_usec for m in peer.sensors_until_quiet(0.5, 10.0) if m.get_type() == "HIL_SENSOR"]
    peer.last_t = max([m.time_usec for m in boot] + tail)
    return [m.time_usec for m in boot]


def fly_f450_in_lockstep(peer: Px4Peer, truth: Truth, on_ground: Callable[[], None] = lambda: None) -> None:
    """The lockstep flight of both tests, from an engaged lockstep on the ground (see the module doc).
    ``on_ground`` runs once the aircraft was checked at rest (a test's own checks while the lockstep waits)."""
    from uav_sim_bridge import frames

    # At rest on the gear, disarmed: gravity on the accelerometer, no rotation, GPS = truth
    rest = peer.fly([0.0] * 4, 0.2)
    fix = peer.fly_to_gps_fix([0.0] * 4)
    assert peer.read(0.3) == []  # lockstep: the simulator waits for the autopilot
    o0 = truth.check(fix)
    accel = np.array([(m.xacc, m.yacc, m.zacc) for m in rest if m.get_type() == "HIL_SENSOR"])
    np.testing.assert_allclose(accel.mean(axis=0), [0.0, 0.0, -G], atol=0.1)
    assert o0.pose.pose.position.z < 0.2
    on_ground()

    # Disarmed: the motor outputs are ignored (PX4 sends zeros then anyway)
    for _ in range(25):
        peer.step([0.9] * 4, armed=False)
    assert truth.at(peer.last_t).pose.pose.position.z < 0.2
    # All motors above hover: it climbs; the accelerometer explains the velocity change
    climb = peer.fly([0.7] * 4, 1.2)
    climb += (fix := peer.fly_to_gps_fix([0.7] * 4))
    o1 = truth.check(fix)
    assert o1.pose.pose.position.z > 3.0
    states = {m.time_usec: m for m in climb if m.get_type() == "HIL_STATE_QUATERNION"}
    dv = np.zeros(3)
    for s in (m for m in climb if m.get_type() == "HIL_SENSOR"):
        w, x, y, z = states[s.time_usec].attitude_quaternion
        dv += (frames.quaternion_rotate([x, y, z, w], [s.xacc, s.yacc, s.zacc]) + [0.0, 0.0, G]) * DT_US * 1e-6
    np.testing.assert_allclose(dv, truth.velocity_ned(o1), atol=0.2)  # it started at rest
    assert min(m.zacc for m in climb if m.get_type() == "HIL_SENSOR") < -15.0

    # Front-right + aft-left faster (their props turn counter-clockwise): yaws clockwise seen from above
    _, rpy1 = truth.attitude(o1)
    peer.fly([0.75, 0.75, 0.6, 0.6], 0.3)
    fix = peer.fly_to_gps_fix([0.75, 0.75, 0.6, 0.6])
    o2 = truth.check(fix)
    s2 = next(m for m in reversed(fix) if m.get_type() == "HIL_SENSOR")
    _, rpy2 = truth.attitude(o2)
    assert s2.zgyro > 0.3 and o2.twist.twist.angular.z < -0.3  # r > 0 (FRD) is a negative ENU yaw rate
    assert frames.wrap_pi(rpy2[2] - rpy1[2]) < -0.05

    # Left motors (aft-left, front-left) faster: rolls right
    peer.fly([0.6, 0.72, 0.72, 0.6], 0.15)
    fix = peer.fly_to_gps_fix([0.6, 0.72, 0.72, 0.6])
    o3 = truth.check(fix)
    s3 = next(m for m in reversed(fix) if m.get_type() == "HIL_SENSOR")
    _, rpy3 = truth.attitude(o3)
    assert s3.xgyro > 0.3 and o3.twist.twist.angular.x > 0.3 and rpy3[0] > rpy2[0] + 0.02
