"""px4_hil (/sim): a JSBSim vehicle as the physics of PX4 SITL (or a HITL flight controller), PX4's way.

    ros2 run uav_sim_bridge px4_hil --ros-args -p model:=f450 -p instance:=0   # then: make px4_sitl none_iris

    ros2 run uav_sim_bridge px4_hil --ros-args -p serial_device:=/dev/ttyACM0 -p baud:=921600   # HITL (SYS_HITL=1)

Serves PX4's simulator MAVLink interface on TCP ``port + instance`` (PX4's simulator_mavlink
connects to 4560 + its instance, px4-rc.simulator; not 4560 + 10 * instance) or, with
``serial_device``, on a serial port (a flight controller's USB port in HITL, as jMAVSim's ``-d
/dev/ttyACM0 -b 921600``): HIL_SENSOR every physics step, HIL_GPS, HIL_STATE_QUATERNION out,
HIL_ACTUATOR_CONTROLS in. Over TCP: lockstep on the actuator messages (one physics step per
message) once PX4 sets their lockstep flag, free-running before that. Over serial: free-running
at real time on the newest outputs (a flight controller runs on its own clock, and PX4's HITL
stream uses the flag's bit as "MAIN1 is a motor"), unless ``serial_lockstep`` is set (a peer that
does lockstep over the serial line: then exactly as over TCP). Protocol, sensor models and frames:
uav_sim_bridge/hil.py; the links: uav_sim_bridge/hil_link.py; how to point PX4 at it:
docs/hil.md. The vehicle is flown only by the autopilot's outputs: no baseline autopilot, no ROS
setpoints.

Publishes   /clock (rosgraph_msgs/Clock: the simulated time, = HIL time_usec) if `publish_clock`
            /<id>/sim/truth_odom (nav_msgs/Odometry, best effort, ground truth: pose ENU map, twist in
            <id>/base_link FLU, stamped with the simulated time). Not /<id>/sim/odom: with PX4 in the loop
            that topic is PX4's estimate, published by mavlink_bridge.

While no autopilot is connected (serial: the device cannot be opened, or failed) the physics
waits (simulated time stands still); a new connection (serial: the device re-opened, retried
after 1 s doubling to 8 s) goes on from the current state and time. Bytes that are not MAVLink
(noise on the line, a wrong baud rate) are skipped and reported in the log every 5 s. While the lockstep waits on the autopilot,
the current /clock and odometry are re-published every 0.5 s of wall time (late joiners).
"""

from __future__ import annotations

import math
import select
import socket
import sys
import time
from typing import Protocol

import rclpy
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from uav_sim_bridge import frames, names
from uav_sim_bridge.hil import (
    DEFAULT_DT_US,
    DEFAULT_PORT,
    FlyingWingChannels,
    HilConfig,
    HilSession,
    MagneticField,
    RateSchedule,
    SensorNoise,
)
from uav_sim_bridge.hil_link import LinkLost, SerialHilLink, TcpHilLink, output_bytes_per_second, serial_url
from uav_sim_bridge.models.hil_vehicles import HIL_MODELS, make_hil_vehicle
from uav_sim_bridge.models.jsbsim_aircraft import DEFAULT_ORIGIN
from uav_sim_bridge.models.types import AircraftState
from uav_sim_bridge.scenario import check_vehicle_id
from uav_team_common import cli
from uav_team_common.params import Param, declare

PARAMS = (
    Param("vehicle_id", "uav1", "Vehicle id (namespace of its ground-truth topics)"),
    Param("model", "f450", f"Vehicle model: {' or '.join(HIL_MODELS)}"),
    Param("port", DEFAULT_PORT, "TCP base port; the simulator listens on port + instance", "", 1024, 65000),
    Param("instance", 0, "PX4 SITL instance (px4 -i N) this simulator serves", "", 0, 255),
    Param("bind_address", "127.0.0.1", "Address to listen on (0.0.0.0: PX4 on another machine)"),
    Param(
        "serial_device",
        "",
        "Serial port of a flight controller in HITL (e.g. /dev/ttyACM0); empty = TCP (PX4 SITL)",
    ),
    Param("baud", 921600, "Baud rate of serial_device (USB CDC ignores it; a UART needs it)", "", 9600, 2000000),
    Param(
        "serial_lockstep",
        False,
        "Serial link: honour the lockstep flag of HIL_ACTUATOR_CONTROLS (off: free-running, as HITL needs)",
    ),
    Param("origin_lat", DEFAULT_ORIGIN[0], "Latitude of the map origin (PX4 SITL home by default)", "deg", -90.0, 90.0),
    Param("origin_lon", DEFAULT_ORIGIN[1], "Longitude of the map origin", "deg", -180.0, 180.0),
    Param("origin_alt", DEFAULT_ORIGIN[2], "Height of the map origin and the ground", "m", -500.0, 10000.0),
    Param("x", 0.0, "Initial position east of the origin", "m", -1e6, 1e6),
    Param("y", 0.0, "Initial position north of the origin", "m", -1e6, 1e6),
    Param(
        "z",
        0.0,
        "Initial altitude above the origin (f450: <= 0.5 starts on the ground; zagi_mav: >= 10)",
        "m",
        0.0,
        1e4,
    ),
    Param("yaw_deg", 0.0, "Initial yaw, ENU (counter-clockwise from east)", "deg", -360.0, 360.0),
    Param("airspeed", 15.0, "Initial airspeed of the zagi_mav (starts trimmed in level flight)", "m/s", 1.0, 100.0),
    Param("physics_dt_us", DEFAULT_DT_US, "Physics step (one per actuator message in lockstep)", "us", 1000, 20000),
    Param(
        "real_time_factor",
        1.0,
        "Simulated seconds per wall second at most; 0 = in lockstep as fast as the autopilot answers "
        "(free-running before lockstep: real time)",
        "",
        0.0,
        100.0,
    ),
    Param("gps_rate", 10.0, "HIL_GPS rate (simulated time)", "Hz", 0.1, 1000.0),
    Param("mag_rate", 100.0, "Magnetometer rate in HIL_SENSOR", "Hz", 0.1, 1000.0),
    Param("baro_rate", 50.0, "Barometer (and differential pressure) rate in HIL_SENSOR", "Hz", 0.1, 1000.0),
    Param(
        "state_rate", 50.0, "HIL_STATE_QUATERNION rate until the autopilot asks for another; 0 = off", "Hz", 0.0, 1000.0
    ),
    Param("accel_noise", 0.05, "Accelerometer noise, 1-sigma per axis (white)", "m/s^2", 0.0, 100.0),
    Param("gyro_noise", 0.003, "Gyro noise, 1-sigma per axis (white)", "rad/s", 0.0, 10.0),
    Param("mag_noise", 0.002, "Magnetometer noise, 1-sigma per axis (white)", "gauss", 0.0, 10.0),
    Param("baro_noise", 0.02, "Barometer noise, 1-sigma (white)", "hPa", 0.0, 100.0),
    Param("gps_noise_horizontal", 0.3, "GPS position noise, 1-sigma per horizontal axis (white)", "m", 0.0, 1000.0),
    Param("gps_noise_vertical", 0.5, "GPS altitude noise, 1-sigma (white)", "m", 0.0, 1000.0),
    Param("gps_noise_velocity", 0.05, "GPS velocity noise, 1-sigma per axis (white)", "m/s", 0.0, 100.0),
    Param("mag_declination_deg", 3.0, "Earth field declination (east of true north)", "deg", -180.0, 180.0),
    Param("mag_inclination_deg", 63.5, "Earth field inclination (down from horizontal)", "deg", -90.0, 90.0),
    Param("mag_intensity", 0.48, "Earth field strength", "gauss", 0.0, 2.0),
    Param("seed", 0, "Seed of the sensor noise", "", 0, 2**31 - 1),
    Param("wing_left_elevon_channel", 0, "zagi_mav: output (0-based) of the left elevon (PX4 MAIN1)", "", 0, 15),
    Param("wing_right_elevon_channel", 1, "zagi_mav: output of the right elevon (PX4 MAIN2)", "", 0, 15),
    Param("wing_throttle_channel", 3, "zagi_mav: output of the throttle (PX4 MAIN4)", "", 0, 15),
    Param("odom_rate", 50.0, "Rate of /<id>/sim/truth_odom (simulated time)", "Hz", 1.0, 1000.0),
    Param("publish_clock", True, "Publish /clock (leave off if another simulator publishes it)"),
    Param("clock_rate", 50.0, "Rate of /clock (simulated time)", "Hz", 1.0, 1000.0),
)

_CATCH_UP = 0.2  # s: behind the wall-clock pace by more than this, re-anchor instead of bursting


def _stamp(t_us: int) -> Time:
    return Time(sec=int(t_us // 1_000_000), nanosec=int(t_us % 1_000_000) * 1000)


class WallPace:
    """When the next physics step may run on the wall clock: every ``period`` seconds (0 = at once)."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.next: float | None = None

    def wait(self, now: float) -> float:
        return 0.0 if self.next is None or self.period <= 0.0 else max(0.0, self.next - now)

    def stepped(self, now: float) -> None:
        base = now if self.next is None or now - self.next > _CATCH_UP else self.next
        self.next = base + self.period


class _Link(Protocol):  # hil_link.TcpHilLink, hil_link.SerialHilLink
    def fileno(self) -> int: ...
    def read(self) -> bytes: ...
    def write(self, data: bytes) -> None: ...
    def poll(self, now: float) -> None: ...


def _spin(ex: SingleThreadedExecutor) -> None:
    """Serve ROS callbacks without blocking; a shutdown racing the call ends the loop, not the process."""
    try:
        ex.spin_once(timeout_sec=0)
    except (RuntimeError, ExternalShutdownException):
        if rclpy.ok():
            raise


class Px4Hil(Node):
    def __init__(self) -> None:
        super().__init__("px4_hil", namespace="/sim")
        p = declare(self, PARAMS)
        self.p = p
        self.vid = check_vehicle_id(p["vehicle_id"])
        if p["model"] not in HIL_MODELS:
            raise ValueError(
                f"parameter 'model': {p['model']!r} cannot be flown in the loop (choose from {HIL_MODELS})"
            )
        dt = p["physics_dt_us"] * 1e-6
        origin = (p["origin_lat"], p["origin_lon"], p["origin_alt"])
        pose = {"origin": origin, "x": p["x"], "y": p["y"], "z": p["z"], "yaw": math.radians(p["yaw_deg"])}
        if p["model"] == "zagi_mav":
            if p["z"] < 10.0:
                raise ValueError(
                    f"parameter 'z': the zagi_mav starts in level flight, give an altitude >= 10 m, not {p['z']:g}"
                )
            channels = FlyingWingChannels(
                p["wing_left_elevon_channel"], p["wing_right_elevon_channel"], p["wing_throttle_channel"]
            )
            pose.update(airspeed=p["airspeed"], channels=channels)
        self.vehicle = make_hil_vehicle(p["model"], dt, **pose)
        noise = SensorNoise(
            p["accel_noise"], p["gyro_noise"], p["mag_noise"], p["baro_noise"],
            p["gps_noise_horizontal"], p["gps_noise_vertical"], p["gps_noise_velocity"],
        )  # fmt: skip
        cfg = HilConfig(
            dt_us=p["physics_dt_us"],
            gps_rate=p["gps_rate"],
            mag_rate=p["mag_rate"],
            baro_rate=p["baro_rate"],
            state_rate=p["state_rate"],
            noise=noise,
            magnetic_field=MagneticField(p["mag_declination_deg"], p["mag_inclination_deg"], p["mag_intensity"]),
            airspeed_sensor=self.vehicle.airspeed_sensor,
            system_id=min(255, 1 + p["instance"]),
            lockstep_flag=not p["serial_device"] or p["serial_lockstep"],
        )
        self.serial = serial_url(p["serial_device"], p["baud"]) if p["serial_device"] else None
        self.session = HilSession(self.vehicle, cfg, seed=p["seed"])
        self.port = p["port"] + p["instance"]
        self.pub_odom = self.create_publisher(
            Odometry, names.vehicle_topic(self.vid, names.SIM_TRUTH_ODOM), names.ODOM_QOS
        )
        self.pub_clock = self.create_publisher(Clock, names.CLOCK, names.CLOCK_QOS) if p["publish_clock"] else None
        self._odom_due = RateSchedule(p["odom_rate"])
        self._clock_due = RateSchedule(p["clock_rate"])
        self._odom = Odometry()
        self._odom.header.frame_id = "map"
        self._odom.child_frame_id = f"{self.vid}/base_link"
        self._last_publish = 0.0  # wall time, s
        self._trouble_reported = (0, 0, 0.0)  # (unreadable frames, dropped bytes, wall time) at the last report

    # -- outputs -------------------------------------------------------------------
    def _publish(self, force: bool = False) -> None:
        """Publish what is due at the current simulated time (``force``: both, e.g. for late joiners)."""
        t = self.session.time_usec
        if self.pub_clock is not None and (self._clock_due.due(t) or force):
            self.pub_clock.publish(Clock(clock=_stamp(t)))
        if self._odom_due.due(t) or force:
            self.pub_odom.publish(self._odometry(self.vehicle.state(), t))
        self._last_publish = time.monotonic()

    def _odometry(self, s: AircraftState, t_us: int) -> Odometry:
        m = self._odom
        m.header.stamp = _stamp(t_us)
        pp = m.pose.pose
        pp.position.x, pp.position.y, pp.position.z = (float(c) for c in s.position)
        q = frames.quaternion_from_euler(*(float(a) for a in s.rpy))
        pp.orientation.x, pp.orientation.y, pp.orientation.z, pp.orientation.w = (float(c) for c in q)
        tw = m.twist.twist
        tw.linear.x, tw.linear.y, tw.linear.z = (float(c) for c in frames.quaternion_rotate_inverse(q, s.velocity))
        tw.angular.x, tw.angular.y, tw.angular.z = (float(c) for c in s.body_rates)
        return m

    # -- the loop ------------------------------------------------------------------
    def run(self, ex: SingleThreadedExecutor) -> None:
        if self.serial is not None:
            self._run_serial(ex)
        else:
            self._run_tcp(ex)

    def _run_tcp(self, ex: SingleThreadedExecutor) -> None:
        srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            srv.bind((self.p["bind_address"], self.port))
        except OSError as exc:
            raise RuntimeError(f"cannot listen on tcp {self.p['bind_address']}:{self.port}: {exc}") from exc
        srv.listen(1)
        self.get_logger().info(
            f"{self.vid} ({self.p['model']}): waiting for the autopilot on tcp {self.p['bind_address']}:{self.port} "
            f"(PX4 SITL instance {self.p['instance']}), physics {1e6 / self.p['physics_dt_us']:g} Hz"
        )
        try:
            while rclpy.ok():
                r, _, _ = select.select([srv], [], [], 0.1)
                _spin(ex)
                if not r:
                    continue
                conn, peer = srv.accept()
                self.get_logger().info(f"autopilot connected from {peer[0]}:{peer[1]} at t={self.session.time_usec} us")
                link = TcpHilLink(conn, peer)
                try:
                    self._serve(link, ex)
                finally:
                    link.close()
                self._closed("the next connection")
        finally:
            srv.close()

    def _run_serial(self, ex: SingleThreadedExecutor) -> None:
        assert self.serial is not None
        link = SerialHilLink(self.serial)
        need = output_bytes_per_second(1e6 / self.p["physics_dt_us"], self.p["gps_rate"], self.p["state_rate"])
        rtf = self.p["real_time_factor"] if self.p["serial_lockstep"] and self.p["real_time_factor"] > 0 else 1.0
        self.get_logger().info(
            f"{self.vid} ({self.p['model']}): waiting for the autopilot on {link.name} (HITL, "
            f"{'lockstep if it asks' if self.p['serial_lockstep'] else 'free-running at real time'}), "
            f"physics {1e6 / self.p['physics_dt_us']:g} Hz"
        )
        if need * rtf > 0.8 * self.serial.baud / 10:  # 8N1: 10 bits a byte
            self.get_logger().warn(
                f"the sensor messages need about {need * rtf:.0f} bytes/s, more than 80 % of what {self.serial.baud} "
                "baud carries: a real UART will drop frames (USB CDC ignores the baud rate)"
            )
        try:
            while rclpy.ok():
                link.poll(time.monotonic())  # opens the port, or re-opens it after the back-off
                for line in link.drain_log():
                    self.get_logger().warn(f"autopilot link: {line}")
                if not link.connected:
                    select.select([], [], [], 0.1)
                    _spin(ex)
                    continue
                self.get_logger().info(f"autopilot link open: {link.name} at t={self.session.time_usec} us")
                self._serve(link, ex)
                for line in link.drain_log():
                    self.get_logger().warn(f"autopilot link: {line}")
                self._closed(f"{self.serial.device} is back")
        finally:
            link.close()

    def _closed(self, until: str) -> None:
        s = self.session
        self.get_logger().info(
            f"autopilot link closed at t={s.time_usec} us: sent {s.sent}, received {s.received}; "
            f"physics paused until {until}"
        )

    def _serve(self, link: _Link, ex: SingleThreadedExecutor) -> None:
        """Serve one autopilot link until it is lost (or the node shuts down)."""
        try:
            self._lockstep_loop(link, ex)
        except LinkLost as exc:
            self.get_logger().warn(f"autopilot link lost: {exc}")

    def _report_link_trouble(self, link: _Link, now: float) -> None:
        """Unreadable frames (noise, a wrong baud rate) and dropped output: a warning at most every 5 s."""
        bad, dropped, then = self._trouble_reported
        n, d = self.session.received["bad"], getattr(link, "dropped_bytes", 0)
        if (n > bad or d > dropped) and now - then > 5.0:
            if n > bad:
                self.get_logger().warn(
                    f"autopilot link: {n - bad} unreadable MAVLink frames skipped (last: {self.session.bad_reason}); "
                    "noise on the line, or the wrong baud rate?"
                )
            if d > dropped:
                self.get_logger().warn(
                    f"autopilot link: {d - dropped} bytes of sensor messages dropped, the output buffer is full "
                    "(the autopilot is not reading, or the baud rate is too low for the message rates)"
                )
            self._trouble_reported = (n, d, now)

    def _lockstep_loop(self, link: _Link, ex: SingleThreadedExecutor) -> None:
        s = self.session
        s.reset_link()
        rtf = self.p["real_time_factor"]
        dt = self.p["physics_dt_us"] * 1e-6
        free_pace, lock_pace = WallPace(dt / (rtf if rtf > 0 else 1.0)), WallPace(dt / rtf if rtf > 0 else 0.0)
        link.write(s.sensors())
        self._publish()
        last_spin = time.monotonic()
        while rclpy.ok():
            pace = lock_pace if s.lockstep else free_pace
            wait = pace.wait(time.monotonic()) if s.ready() else 0.05
            r, _, _ = select.select([link], [], [], wait)
            if r:
                for reply in s.receive(link.read()):
                    link.write(reply)
                for line in s.drain_log():
                    self.get_logger().info(line)
            now = time.monotonic()
            link.poll(now)
            pace = lock_pace if s.lockstep else free_pace
            if s.ready() and pace.wait(now) <= 0.0:
                link.write(s.advance())
                pace.stepped(now)
                self._publish()
            if now - last_spin > 0.05:
                _spin(ex)
                last_spin = now
                self._report_link_trouble(link, now)
            if not s.ready() and now - self._last_publish > 0.5:
                self._publish(force=True)  # waiting on the autopilot: the current state for late joiners


def main(args=None) -> int:
    cli.init(args)  # --help, and bad arguments as one line
    try:
        node = Px4Hil()
    except (ValueError, RuntimeError) as exc:
        print(f"[px4_hil] refusing to start: {exc}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    code = 0
    try:
        node.run(ex)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError as exc:
        print(f"[px4_hil] {exc}", file=sys.stderr, flush=True)
        code = 2
    finally:
        node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown()
    return code
