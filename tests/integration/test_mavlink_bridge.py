"""mavlink_bridge end to end on loopback: ROS setpoints in, MAVLink to the simulator's endpoint, ROS state out.

The simulator serves its F450 (scenario id ``quad1``) as an ArduCopter-like MAVLink
endpoint; the bridge links it as vehicle ``uav1``, so everything on ``/uav1/...``
(autopilot status, odometry, GPS, faults) comes from the bridge and only
``/sim/ground_truth`` from the simulator. A test node plays vehicle control: it
publishes AutopilotSetpoints on ``/uav1/autopilot/setpoint`` at 10 Hz and checks each
phase against ground truth.

1. TAKEOFF 30 m -> POSITION 200 m east -> HOLD -> orbit (VELOCITY setpoints) -> LAND;
2. the simulator frozen (SIGSTOP): heartbeat loss reported within 3 s, RTL failsafe;
3. signing on both ends: the flight works; unsigned and wrongly keyed commands to the
   endpoint are refused and counted (reported back in a STATUSTEXT);
4. 10,000 random bytes and 1,000 malformed frames at the bridge's udpin port: no crash,
   nothing acted on, counters on /diagnostics;
plus the startup refusals (exit status 2).
"""

from __future__ import annotations

import math
import os
import random
import signal
import socket
import time

import pytest

mavutil = pytest.importorskip("pymavlink.mavutil")

ORIGIN = (47.397742, 8.545594, 488.0)
SCENARIO = """
name: mavlink_bridge_quad
origin: {{lat: 47.397742, lon: 8.545594, alt: 488.0}}
duration: 0.0
vehicles:
  - {{id: quad1, model: f450, position: [0.0, 0.0, 0.0], yaw_deg: 90.0, mavlink_port: {port}}}
"""
NAN = math.nan


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _origin_args() -> tuple[str, ...]:
    return ("-p", f"origin_lat:={ORIGIN[0]}", "-p", f"origin_lon:={ORIGIN[1]}", "-p", f"origin_alt:={ORIGIN[2]}")


def _start(launcher, tmp_path, *bridge_args: str, sim_args: tuple[str, ...] = (), rtf: float = 2.0):
    """sim_bridge with a MAVLink F450 and mavlink_bridge linked to it as uav1."""
    port = _free_udp_port()
    f = tmp_path / "quad.yaml"
    f.write_text(SCENARIO.format(port=port))
    sim = launcher.run(
        "uav_sim_bridge",
        "sim_bridge",
        "-p",
        f"scenario_file:={f}",
        "-p",
        f"real_time_factor:={rtf}",
        *sim_args,
        name="sim",
    )
    bridge = launcher.run(
        "uav_sim_bridge",
        "mavlink_bridge",
        "-p",
        f"links:=['uav1=udpout://127.0.0.1:{port}']",
        *_origin_args(),
        *bridge_args,
        name="bridge",
    )
    return sim, bridge, port


class Pilot:
    """Vehicle control's stand-in: setpoints on /uav1/autopilot/setpoint, state from the bridge and the truth."""

    def __init__(self, probe, vid: str = "uav1") -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import NavSatFix

        from uav_team_common import names
        from uav_team_msgs.msg import AutopilotSetpoint, AutopilotStatus, FaultReport, TrackArray

        self.probe, self.vid, self.Setpoint = probe, vid, AutopilotSetpoint
        self.pub = probe.node.create_publisher(
            AutopilotSetpoint, names.vehicle_topic(vid, names.AUTOPILOT_SETPOINT), names.COMMAND_QOS
        )
        self.truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS, keep=2000)
        self.status = probe.subscribe(
            AutopilotStatus, names.vehicle_topic(vid, names.AUTOPILOT_STATUS), names.COMMAND_QOS, keep=5000
        )
        self.odom = probe.subscribe(Odometry, names.vehicle_topic(vid, names.SIM_ODOM), names.ODOM_QOS, keep=200)
        self.gps = probe.subscribe(NavSatFix, names.vehicle_topic(vid, names.SIM_GPS), names.SENSOR_QOS, keep=200)
        self.faults = probe.subscribe(FaultReport, names.vehicle_topic(vid, names.FDI_FAULTS), names.EVENT_QOS)
        self.diag = probe.subscribe(DiagnosticArray, names.DIAGNOSTICS, names.COMMAND_QOS, keep=100)
        self.fault_times: list[float] = []  # wall time of arrival of each FaultReport
        self._seen_faults = 0

    # -- state
    def quad(self):
        if not self.truth:
            return None
        return next((t for t in self.truth[-1].tracks if t.track_id == "quad1"), None)

    def pos(self) -> tuple[float, float, float] | None:
        q = self.quad()
        return None if q is None else (q.position.x, q.position.y, q.position.z)

    def last_status(self):
        return self.status[-1] if self.status else None

    def link_diag(self) -> dict[str, str]:
        for arr in reversed(self.diag):
            for st in arr.status:
                if st.name.endswith(f": {self.vid}"):
                    return {kv.key: kv.value for kv in st.values}
        return {}

    # -- orders
    def sp(self, mode: int, position=(NAN, NAN, NAN), velocity=(NAN, NAN, NAN), **fields):
        m = self.Setpoint(vehicle_id=self.vid, mode=mode)
        m.position.x, m.position.y, m.position.z = position
        m.velocity.x, m.velocity.y, m.velocity.z = velocity
        m.yaw, m.yaw_rate, m.altitude, m.airspeed = (
            fields.get(k, NAN) for k in ("yaw", "yaw_rate", "altitude", "airspeed")
        )
        return m

    def spin(self, seconds: float = 0.02) -> None:
        end = time.monotonic() + seconds
        while True:
            self.probe.executor.spin_once(timeout_sec=0.01)
            while len(self.faults) > self._seen_faults:
                self._seen_faults += 1
                self.fault_times.append(time.monotonic())
            if time.monotonic() >= end:
                return

    def fly(self, make_sp, until, timeout: float, what: str, rate: float = 10.0):
        """Publish make_sp() at `rate` until until() is truthy (its value is returned) or `timeout` s pass."""
        deadline = time.monotonic() + timeout
        next_pub = 0.0
        while True:
            now = time.monotonic()
            if make_sp is not None and now >= next_pub:
                self.pub.publish(make_sp())
                next_pub = now + 1.0 / rate
            self.spin(0.02)
            got = until()
            if got:
                return got
            if now > deadline:
                st = self.last_status()
                raise TimeoutError(
                    f"timed out after {timeout:g} s waiting for {what}; truth {self.pos()}, "
                    f"status {(st.mode, st.armed, st.link_ok) if st else None}"
                )


def _wait_link_and_telemetry(p: Pilot, timeout: float = 90.0) -> None:
    from uav_team_msgs.msg import AutopilotStatus

    p.fly(
        None,
        lambda: (
            (s := p.last_status()) is not None
            and s.link_ok
            and s.autopilot_type == AutopilotStatus.AUTOPILOT_ARDUPILOT
            and p.odom
            and p.quad() is not None
        ),
        timeout,
        "the bridge's link to the simulated autopilot, its odometry and ground truth",
    )


def _dist(a, b) -> float:
    return math.dist(a, b)


# =====================================================================================
def test_bridge_flies_takeoff_goto_hold_orbit_land_through_the_simulators_mavlink_endpoint(launcher, probe, tmp_path):
    from uav_team_msgs.msg import AutopilotSetpoint as SP

    _start(launcher, tmp_path)
    p = Pilot(probe)
    _wait_link_and_telemetry(p)
    st = p.last_status()
    assert st.vehicle_model == "quadrotor" and st.mode == "STABILIZE" and not st.armed
    o = p.odom[-1].pose.pose.position
    assert _dist((o.x, o.y, o.z), p.pos()) < 1.0, "odometry from GLOBAL_POSITION_INT agrees with the truth"
    p.fly(None, lambda: p.gps, 10.0, "GPS fixes from GPS_RAW_INT")
    assert p.gps[-1].status.status >= 0 and abs(p.gps[-1].latitude - ORIGIN[0]) < 1e-4

    # 1. TAKEOFF to 30 m: the bridge sets GUIDED, arms and takes off
    p.fly(lambda: p.sp(SP.MODE_TAKEOFF, position=(NAN, NAN, 30.0)), lambda: p.pos()[2] > 29.0, 90.0, "takeoff to 30 m")
    st = p.last_status()
    assert st.armed and st.mode == "GUIDED" and st.setpoint_mode == SP.MODE_TAKEOFF
    x0, y0, _ = p.pos()
    assert math.hypot(x0, y0) < 2.0, "straight up"

    # 2. POSITION 200 m east at 30 m
    goal = (200.0, 0.0, 30.0)
    p.fly(
        lambda: p.sp(SP.MODE_POSITION, position=goal), lambda: _dist(p.pos(), goal) < 2.0, 120.0, "arrival 200 m east"
    )
    p.fly(lambda: p.sp(SP.MODE_POSITION, position=goal), lambda: p.quad().velocity.x ** 2 < 0.25, 30.0, "stop")
    o = p.odom[-1].pose.pose.position
    assert _dist((o.x, o.y, o.z), p.pos()) < 1.5, "the bridge's odometry follows the vehicle"

    # 3. HOLD: stays at the point where it was ordered to hold
    here = p.pos()
    n0 = len(p.truth)
    p.fly(lambda: p.sp(SP.MODE_HOLD), lambda: len(p.truth) - n0 >= 40, 30.0, "4 s (simulated) of hold")
    held = [next(t for t in a.tracks if t.track_id == "quad1").position for a in p.truth[n0:]]
    worst = max(_dist((q.x, q.y, q.z), here) for q in held)
    assert worst < 2.0, f"hold: {worst:.2f} m from the hold point"

    # 4. orbit: VELOCITY setpoints along a 30 m circle (centre 30 m west), counter-clockwise, 5 m/s
    cx, cy, radius, speed = here[0] - 30.0, here[1], 30.0, 5.0
    swept = {"angle": 0.0, "last": math.atan2(here[1] - cy, here[0] - cx), "errors": []}

    def orbit_sp():
        x, y, z = p.pos()
        a = math.atan2(y - cy, x - cx)
        r = math.hypot(x - cx, y - cy)
        radial = 0.5 * (radius - r)  # back onto the circle
        vx = -speed * math.sin(a) + radial * math.cos(a)
        vy = speed * math.cos(a) + radial * math.sin(a)
        return p.sp(SP.MODE_VELOCITY, velocity=(vx, vy, 0.5 * (30.0 - z)))

    def half_circle():
        x, y, _ = p.pos()
        a = math.atan2(y - cy, x - cx)
        swept["angle"] += (a - swept["last"] + math.pi) % (2 * math.pi) - math.pi
        swept["last"] = a
        if swept["angle"] > 0.5:
            swept["errors"].append(abs(math.hypot(x - cx, y - cy) - radius))
        return swept["angle"] >= math.pi

    p.fly(orbit_sp, half_circle, 90.0, "half an orbit", rate=10.0)
    assert max(swept["errors"]) < 3.0, f"orbit radius error up to {max(swept['errors']):.2f} m"
    assert p.last_status().mode == "GUIDED" and p.last_status().setpoint_mode == SP.MODE_VELOCITY
    assert abs(p.pos()[0] - (cx - radius)) < 5.0, "half an orbit ends west of the centre"

    # 5. stop (HOLD), then LAND where it is; the autopilot disarms on the ground
    p.fly(lambda: p.sp(SP.MODE_HOLD), lambda: math.hypot(p.quad().velocity.x, p.quad().velocity.y) < 0.3, 30.0, "stop")
    spot = p.pos()
    p.fly(
        lambda: p.sp(SP.MODE_LAND),
        lambda: p.pos()[2] < 0.5 and not p.last_status().armed,
        120.0,
        "landing and disarm",
    )
    assert math.hypot(p.pos()[0] - spot[0], p.pos()[1] - spot[1]) < 2.0 and p.last_status().mode == "LAND"
    d = p.fly(None, lambda: p.link_diag(), 5.0, "diagnostics")
    assert int(d["commands_accepted"]) >= 4 and d["link_ok"] == "True" and int(d["tx_dropped"]) == 0


# =====================================================================================
def test_freezing_the_autopilot_is_a_heartbeat_loss_within_3_s_and_the_rtl_failsafe_runs(launcher, probe, tmp_path):
    from uav_team_msgs.msg import AutopilotSetpoint as SP
    from uav_team_msgs.msg import FaultReport

    sim, bridge, _ = _start(launcher, tmp_path, "-p", "link_loss_action:=rtl", "-p", "link_timeout:=3.0")
    p = Pilot(probe)
    _wait_link_and_telemetry(p)
    p.fly(lambda: p.sp(SP.MODE_TAKEOFF, position=(NAN, NAN, 15.0)), lambda: p.pos()[2] > 14.0, 90.0, "takeoff")
    away = (40.0, 0.0, 15.0)
    p.fly(lambda: p.sp(SP.MODE_POSITION, position=away), lambda: _dist(p.pos(), away) < 1.5, 60.0, "40 m east")
    assert not p.faults

    os.killpg(sim.pgid, signal.SIGSTOP)  # the autopilot freezes: no heartbeat, no answers
    t_cut = time.monotonic()
    try:
        lost = p.fly(
            lambda: p.sp(SP.MODE_POSITION, position=away),
            lambda: next((f for f in p.faults if f.active), None),
            10.0,
            "the heartbeat-loss FaultReport",
        )
        latency = p.fault_times[0] - t_cut
        p.fly(lambda: p.sp(SP.MODE_POSITION, position=away), lambda: not p.last_status().link_ok, 2.0, "link_ok false")
    finally:
        os.killpg(sim.pgid, signal.SIGCONT)
    print(f"heartbeat loss reported {latency:.2f} s after the cut (heartbeat age {lost.residual:.2f} s)")
    assert latency <= 3.0 + 0.3, f"detected {latency:.2f} s after the cut"
    assert lost.fault == FaultReport.FAULT_HEARTBEAT_LOSS and lost.vehicle_id == "uav1"
    assert lost.severity == FaultReport.SEVERITY_CRITICAL and lost.action == FaultReport.ACTION_RETURN
    assert 3.0 <= lost.residual < 3.3 and lost.threshold == 3.0
    assert "failsafe 'rtl': commanding NAV_RETURN_TO_LAUNCH" in lost.description
    assert FaultReport.FAULT_HEARTBEAT_LOSS in p.last_status().active_faults

    # back: the fault clears, the RTL reaches the autopilot, and the position setpoints (still coming) are
    # ignored until an order of another mode: the vehicle flies home instead of back to 40 m east
    cleared = p.fly(
        lambda: p.sp(SP.MODE_POSITION, position=away),
        lambda: next((f for f in p.faults if not f.active), None),
        20.0,
        "the FaultReport clearing the loss",
    )
    assert cleared.fault == FaultReport.FAULT_HEARTBEAT_LOSS and "link restored" in cleared.description
    p.fly(lambda: p.sp(SP.MODE_POSITION, position=away), lambda: p.last_status().mode == "RTL", 10.0, "mode RTL")
    p.fly(lambda: p.sp(SP.MODE_POSITION, position=away), lambda: math.hypot(*p.pos()[:2]) < 3.0, 60.0, "back home")
    assert p.last_status().link_ok and not p.last_status().active_faults
    log = bridge.output()
    assert "link lost: no HEARTBEAT from system 1" in log and "commanding NAV_RETURN_TO_LAUNCH" in log
    assert "ignoring POSITION setpoints after the link-loss failsafe" in log


# =====================================================================================
def _signed_client(port: int, key: bytes | None, sysid: int, link_id: int):
    os.environ["MAVLINK20"] = "1"
    c = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=190, dialect="ardupilotmega"
    )
    if key is not None:
        c.setup_signing(key, sign_outgoing=True, link_id=link_id)
    return c


def test_with_signing_on_both_ends_the_flight_works_and_unsigned_or_wrongly_keyed_commands_are_refused(
    launcher, probe, tmp_path
):
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from uav_team_msgs.msg import AutopilotSetpoint as SP

    key = os.urandom(32)
    key_file = tmp_path / "team.key"
    key_file.write_text(key.hex() + "\n")
    key_file.chmod(0o600)
    sim, bridge, port = _start(
        launcher,
        tmp_path,
        "-p",
        f"signing_key_file:={key_file}",
        sim_args=("-p", f"mavlink_signing_key_file:={key_file}"),
    )
    p = Pilot(probe)
    _wait_link_and_telemetry(p)
    p.fly(None, lambda: p.link_diag().get("signing", "").startswith("on"), 5.0, "signing on in the diagnostics")
    p.fly(lambda: p.sp(SP.MODE_TAKEOFF, position=(NAN, NAN, 10.0)), lambda: p.pos()[2] > 9.5, 90.0, "signed takeoff")
    goal = (30.0, 0.0, 10.0)
    p.fly(lambda: p.sp(SP.MODE_POSITION, position=goal), lambda: _dist(p.pos(), goal) < 1.5, 60.0, "signed goto")

    # an unsigned sender and a wrongly keyed one order a forced disarm in flight and LAND, five times each
    unsigned = _signed_client(port, None, 250, 0)
    forger = _signed_client(port, os.urandom(32), 251, 3)
    third = _signed_client(port, key, 252, 4)  # a third party with the right key, as a control
    clients = [unsigned, forger, third]
    replies: dict[int, list] = {250: [], 251: [], 252: []}

    def pump():
        for c, sid in ((unsigned, 250), (forger, 251), (third, 252)):
            while (m := c.recv_match(blocking=False)) is not None:
                if m.get_type() != "BAD_DATA":
                    replies[sid].append(m)

    try:
        for _ in range(5):
            for c in (unsigned, forger):
                c.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0)
                c.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, 9, 0, 0, 0, 0, 0)  # LAND
            p.spin(0.05)
        # the endpoint reports what it dropped to its (signed) clients: the bridge logs it
        p.fly(
            lambda: p.sp(SP.MODE_POSITION, position=goal),
            lambda: "Signing: dropped 10 unsigned 10 badsig" in p.link_diag().get("last_statustext", ""),
            15.0,
            "the endpoint's STATUSTEXT counting 10 unsigned and 10 badly signed frames",
        )
        # the control: the same kind of sender with the right key is answered
        third.mav.command_long_send(
            1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
        )
        p.fly(
            lambda: p.sp(SP.MODE_POSITION, position=goal),
            lambda: pump() or any(m.get_type() == "COMMAND_ACK" for m in replies[252]),
            10.0,
            "the ACK to the correctly signed sender",
        )
        pump()
        assert not replies[250] and not replies[251], "nothing goes to senders whose frames were dropped"
        st = p.last_status()
        assert st.armed and st.mode == "GUIDED" and _dist(p.pos(), goal) < 2.0, "the forged orders did nothing"
    finally:
        for c in clients:
            c.close()

    p.fly(lambda: p.sp(SP.MODE_LAND), lambda: p.pos()[2] < 0.5 and not p.last_status().armed, 90.0, "signed landing")
    d = p.link_diag()
    assert d["unsigned_rejected"] == "0" and d["bad_signature"] == "0" and d["signing"].startswith("on")
    assert "signing on (key " in bridge.output()


# =====================================================================================
def _fuzz_frames(rng: random.Random) -> list[bytes]:
    """1,000 frames of the autopilot (and an impostor) bent: bit flips, truncation, bad length, flags and CRC."""
    from pymavlink.dialects.v20 import ardupilotmega as mav

    ap = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    armed = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED
    good = [
        mav.MAVLink_heartbeat_message(2, 3, armed, 4, 4, 3).pack(ap),  # "armed in GUIDED"
        mav.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190).pack(ap),
        mav.MAVLink_command_long_message(255, 190, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(ap),
        mav.MAVLink_global_position_int_message(0, 1, 2, 3, 4, 5, 6, 7, 8).pack(ap),
        mav.MAVLink_statustext_message(2, b"fuzz").pack(ap),
    ]
    out = []
    for i in range(1000):
        f = bytearray(rng.choice(good))
        kind = i % 5
        if kind == 0:
            f[rng.randrange(10, len(f))] ^= 1 << rng.randrange(8)
        elif kind == 1:
            f = f[: rng.randrange(1, len(f))]
        elif kind == 2:
            f[1] = (f[1] + rng.randrange(1, 50)) % 256
        elif kind == 3:
            f[2] |= 0x02
        else:
            f[-2] ^= 0xFF
        out.append(bytes(f))
    return out


def test_random_bytes_and_malformed_frames_at_the_bridges_port_crash_nothing_and_are_counted(launcher, probe):
    from pymavlink.dialects.v20 import ardupilotmega as mav

    port = _free_udp_port()
    bridge = launcher.run(
        "uav_sim_bridge",
        "mavlink_bridge",
        "-p",
        f"links:=['uav1=udpin://127.0.0.1:{port}']",
        *_origin_args(),
        name="bridge",
    )
    p = Pilot(probe)
    # a fake ArduCopter (disarmed, LOITER) on a UDP socket: heartbeat, position, GPS; it ACKs and records commands
    ap_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ap_sock.bind(("127.0.0.1", 0))
    ap_sock.setblocking(False)
    ap = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    rx = mav.MAVLink(None)
    rx.robust_parsing = True
    received: list = []
    fuzzer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    impostor = mav.MAVLink(None, srcSystem=9, srcComponent=1)
    state = {"next": 0.0}

    def autopilot():
        now = time.monotonic()
        if now >= state["next"]:
            state["next"] = now + 0.2
            base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            ap_sock.sendto(mav.MAVLink_heartbeat_message(2, 3, base, 5, 3, 3).pack(ap), ("127.0.0.1", port))
            lat, lon = round(ORIGIN[0] * 1e7), round(ORIGIN[1] * 1e7)
            gpi = mav.MAVLink_global_position_int_message(0, lat, lon, round(ORIGIN[2] * 1000), 0, 0, 0, 0, 0)
            ap_sock.sendto(gpi.pack(ap), ("127.0.0.1", port))
        while True:
            try:
                data = ap_sock.recv(65535)
            except BlockingIOError:
                break
            for m in rx.parse_buffer(data) or []:
                received.append(m)
                if m.get_type() == "COMMAND_LONG":
                    ack = mav.MAVLink_command_ack_message(m.command, 0, 0, 0, m.get_srcSystem(), m.get_srcComponent())
                    ap_sock.sendto(ack.pack(ap), ("127.0.0.1", port))

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            autopilot()
            p.spin(0.005)

    try:
        p.fly(None, lambda: autopilot() or ((s := p.last_status()) is not None and s.link_ok), 30.0, "the link up")
        p.fly(None, lambda: autopilot() or p.link_diag().get("mode") == "LOITER", 10.0, "diagnostics")
        base_diag = p.link_diag()
        n_status = len(p.status)
        rng = random.Random(2024)
        datagrams = [bytes(rng.randrange(256) for _ in range(100)) for _ in range(100)]  # 10,000 random bytes
        datagrams += _fuzz_frames(rng)  # 1,000 malformed or truncated frames
        datagrams.append(mav.MAVLink_heartbeat_message(2, 3, 0x81 | 0x80, 4, 4, 3).pack(impostor))  # valid, foreign
        rng.shuffle(datagrams)
        for i, d in enumerate(datagrams):
            # half from a stranger's port, half from the autopilot's own address (its radio garbles them)
            (fuzzer if i % 2 else ap_sock).sendto(d, ("127.0.0.1", port))
            if i % 20 == 19:
                spin(0.02)  # ~1000 datagrams/s, so the kernel buffers need not hold them all
        spin(2.5)  # the bridge's diagnostics come at 1 Hz
        d = p.fly(
            None,
            lambda: (
                autopilot()
                or (
                    (d := p.link_diag())
                    and int(d["rx_datagrams"]) + int(d["foreign_sources_dropped"]) - int(base_diag["rx_datagrams"])
                    >= 1000
                    and d
                )
            ),
            20.0,
            "the garbage counted",
        )
        assert bridge.alive(), "the bridge survived"
        bad = (int(d["bad_crc"]) + int(d["bad_data"])) - (int(base_diag["bad_crc"]) + int(base_diag["bad_data"]))
        dropped = int(d["foreign_sources_dropped"])
        print(
            f"bridge counted {d['bad_crc']} bad CRC, {d['bad_data']} other garbage, {d['foreign_messages']} foreign; "
            f"{dropped} datagrams from the stranger's address dropped before parsing"
        )
        # the stranger's half never reaches the parser (the link keeps its autopilot's address); the autopilot
        # address's half is parsed and counted as garbage
        assert dropped >= 500 and bad >= 450 and int(d["bad_crc"]) >= 150
        assert d["link_ok"] == "True" and d["link_losses"] == "0"
        # nothing acted on: the state the bridge reports never changed, and it sent no flight command
        during = p.status[n_status:]
        assert during and all(not s.armed and s.mode == "LOITER" and s.link_ok for s in during)
        commands = {m.command for m in received if m.get_type() in ("COMMAND_LONG", "COMMAND_INT")}
        assert commands <= {mav.MAV_CMD_SET_MESSAGE_INTERVAL}, commands
        assert not [m for m in received if m.get_type().startswith("SET_POSITION_TARGET")]
    finally:
        ap_sock.close()
        fuzzer.close()


# =====================================================================================
@pytest.mark.parametrize(
    ("args", "reason"),
    [
        (("-p", "links:=['uav1=udpx://127.0.0.1:14550']"), "unknown scheme 'udpx'"),
        (("-p", "links:=['uav1=tcp://127.0.0.1']"), "missing ':port'"),
        (
            ("-p", "links:=['uav3=udpin://127.0.0.1:14999']", "-p", "vehicles:=['uav1','uav2']"),
            "unknown vehicle id 'uav3'",
        ),
        (("-p", "links:=['uav1=udpin://:14998', 'uav1=udpin://:14997']"), "'uav1' has two links"),
        (
            ("-p", "links:=['uav1=udpin://:14996']", "-p", "signing_key_file:=/nonexistent.key"),
            "cannot read the signing key",
        ),
        (("-p", "links:=['uav1=udpin://:14995']", "-p", "link_loss_action:=explode"), "link_loss_action"),
        ((), "no links"),
    ],
)
def test_bad_configuration_is_a_clear_startup_error_with_exit_status_2(launcher, args, reason):
    proc = launcher.run("uav_sim_bridge", "mavlink_bridge", *args, name="bridge")
    assert proc.wait(timeout=60) == 2
    assert "refusing to start" in proc.output() and reason in proc.output()
