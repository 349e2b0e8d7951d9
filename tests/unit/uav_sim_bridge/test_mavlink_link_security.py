"""mavlink_bridge's link against hostile input: field validation, the setpoint fence, log sanitising,
a UDP link that keeps the autopilot it adopted (issue 12, deliverable 4) - and the ArduPlane take-off's TKOFF_ALT.

Frames are packed with pymavlink as a (possibly lying) autopilot would send them and fed to
:class:`MavlinkLink` on a simulated clock; the transports use real loopback sockets on free ports.
"""

from __future__ import annotations

import math
import random
import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from uav_sim_bridge import frames
from uav_sim_bridge import mavlink_link as core
from uav_sim_bridge.mavlink_link import LinkConfig, LogEvent, MavlinkLink, Setpoint, parse_link_url
from uav_sim_bridge.mavlink_transport import UdpClient, UdpServer
from uav_sim_bridge.mavlink_validation import MAX_ORIGIN_DISTANCE, frame_problem, sanitize

ORIGIN = (47.397742, 8.545594, 488.0)
INF, NAN = math.inf, math.nan


class Peer:
    """Packs frames as system ``sysid``; collects what the link sends."""

    def __init__(self, sysid: int = 1, mav_type: int = mav.MAV_TYPE_QUADROTOR) -> None:
        self.mav = mav.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.mav_type = mav_type
        self.rx = mav.MAVLink(None)
        self.rx.robust_parsing = True
        self.got: list = []

    def send_fn(self, buf: bytes) -> bool:
        self.got += [m for m in self.rx.parse_buffer(buf) or [] if m.get_type() != "BAD_DATA"]
        return True

    def pack(self, msg) -> bytes:
        return msg.pack(self.mav)

    def heartbeat(self, armed: bool = False, custom_mode: int = 0) -> bytes:
        base = 0x01 | (0x80 if armed else 0)
        return self.pack(mav.MAVLink_heartbeat_message(self.mav_type, 3, base, custom_mode, 3, 3))

    def sent(self, mtype: str) -> list:
        return [m for m in self.got if m.get_type() == mtype]


def make_link(peer: Peer, **cfg) -> tuple[MavlinkLink, float]:
    link = MavlinkLink("uav1", LinkConfig(origin=ORIGIN, **cfg), peer.send_fn)
    t = 10.0
    link.feed(peer.heartbeat(), t)
    assert link.target == (1, 1)
    return link, t


def gpi(lat_e7=None, lon_e7=None, alt_mm=None, rel_mm=0, v=(0, 0, 0), enu=(0.0, 0.0, 0.0)):
    lat, lon, alt = frames.enu_to_global_int(enu, ORIGIN)
    lat, lon = (lat if lat_e7 is None else lat_e7), (lon if lon_e7 is None else lon_e7)
    alt_mm = round(alt * 1000) if alt_mm is None else alt_mm
    return mav.MAVLink_global_position_int_message(1000, lat, lon, alt_mm, rel_mm, *v, 0)


# -- field validation ---------------------------------------------------------------------------
def test_an_infinite_attitude_is_dropped_counted_and_logged_never_fatal():
    p = Peer()
    link, t = make_link(p)
    link.feed(p.pack(mav.MAVLink_attitude_message(1, INF, 0.1, 0.2, 0, 0, 0)), t)
    link.feed(p.pack(mav.MAVLink_attitude_message(1, 0.1, NAN, 0.2, 0, 0, 0)), t)
    link.feed(p.pack(mav.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 1e9, 0, 0)), t)
    assert link.telemetry.attitude == (0.0, 0.0, 0.0) and link.stats.implausible == 3
    logs = [e.text for e in link.drain_events() if isinstance(e, LogEvent) and "dropping ATTITUDE" in e.text]
    assert logs and "not finite" in logs[0]
    link.feed(p.pack(mav.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0)), t)
    assert link.telemetry.attitude == pytest.approx((0.1, 0.2, 0.3))
    assert link.diagnostics(t)["implausible_frames"] == "3"


@pytest.mark.parametrize(
    "msg, says",
    [
        (gpi(lat_e7=2_000_000_000), "not on Earth"),  # latitude 200 deg
        (gpi(lon_e7=-1_900_000_000), "not on Earth"),
        (gpi(lat_e7=1093, lon_e7=-50), "km from the map origin"),  # ArduPlane before its EKF origin: near (0, 0)
        (gpi(alt_mm=-2_000_000_000), "altitude"),
        (gpi(v=(30000, 0, 0)), "velocity"),  # 300 m/s
        (gpi(enu=(150e3, 0.0, 0.0)), "km from the map origin"),
    ],
)
def test_implausible_positions_never_reach_the_telemetry(msg, says):
    p = Peer()
    link, t = make_link(p)
    link.feed(p.pack(msg), t)
    assert link.position_enu() is None and link.telemetry.global_count == 0
    assert says in frame_problem(msg, ORIGIN)
    link.feed(p.pack(gpi(enu=(100.0, -50.0, 20.0))), t)
    assert link.position_enu() == pytest.approx([100.0, -50.0, 20.0], abs=0.05)


def test_random_frames_never_raise_and_what_is_kept_is_within_physical_ranges():
    """A campaign: 3000 frames of the validated types with random, often absurd, field values."""
    rng = random.Random(12)
    p = Peer()
    link, t = make_link(p)

    def f() -> float:
        return rng.choice([NAN, INF, -INF, 1e30, -1e30, 0.0, rng.uniform(-10, 10), rng.uniform(-1e4, 1e4)])

    def i32() -> int:
        return rng.choice([0, 2**31 - 1, -(2**31), rng.randint(-(2**31), 2**31 - 1), rng.randint(-1000, 1000)])

    def i16() -> int:
        return rng.randint(-(2**15), 2**15 - 1)

    makers = [
        lambda: mav.MAVLink_attitude_message(1, f(), f(), f(), f(), f(), f()),
        lambda: mav.MAVLink_global_position_int_message(1, i32(), i32(), i32(), i32(), i16(), i16(), i16(), 0),
        lambda: mav.MAVLink_local_position_ned_message(1, f(), f(), f(), f(), f(), f()),
        lambda: mav.MAVLink_vfr_hud_message(f(), f(), rng.randint(-180, 180), rng.randint(0, 100), f(), f()),
        lambda: mav.MAVLink_gps_raw_int_message(1, rng.randint(0, 6), i32(), i32(), i32(), 100, 100, 0, 0, 10),
        lambda: mav.MAVLink_home_position_message(i32(), i32(), i32(), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0),
    ]
    kept = 0
    for k in range(3000):
        t += 0.01
        link.feed(p.pack(rng.choice(makers)()), t)
        link.tick(t)
        tm = link.telemetry
        assert all(math.isfinite(a) for a in tm.attitude) and abs(tm.attitude[1]) <= math.pi / 2 + 1e-3
        assert all(math.isfinite(r) and abs(r) <= 50.0 for r in tm.rates)
        pos = link.position_enu()
        if pos is not None:
            kept += 1
            assert math.hypot(pos[0], pos[1]) <= MAX_ORIGIN_DISTANCE and math.isfinite(pos[2])
        assert all(abs(c) <= 15000 for c in tm.vel_ned_cm)
        assert all(math.isfinite(c) and abs(c) <= 150.0 for c in tm.local_vel_ned)
        if k % 500 == 0:
            link.feed(p.heartbeat(), t)
    st = link.status()
    assert math.isnan(st.airspeed) or 0.0 <= st.airspeed <= 150.0
    print(f"random frames: {link.stats.implausible} of 3000 dropped as implausible")
    assert link.stats.implausible > 1000


# -- the setpoint fence -----------------------------------------------------------------------
@pytest.mark.parametrize(
    "sp, says",
    [
        (Setpoint(core.POSITION, position=(1e7, 0.0, 30.0)), "beyond the bridge's fence radius"),  # 10,000 km
        (Setpoint(core.POSITION, position=(0.0, 1e30, 30.0)), "beyond the bridge's fence radius"),
        (Setpoint(core.POSITION, position=(10.0, 0.0, 1e30)), "outside the bridge's fence"),
        (Setpoint(core.POSITION, position=(10.0, INF, 30.0)), "not finite"),
        (Setpoint(core.TAKEOFF, position=(NAN, NAN, 1e6)), "outside the bridge's fence"),
        (Setpoint(core.HEADING_ALT_SPEED, yaw=0.0, altitude=-5000.0, airspeed=15.0), "outside the bridge's fence"),
        (Setpoint(core.RETURN, position=(3e4, 0.0, NAN)), "beyond the bridge's fence radius"),
    ],
)
def test_setpoints_beyond_the_fence_are_refused_before_anything_is_sent(sp, says):
    p = Peer()
    link, t = make_link(p)
    p.got.clear()
    assert link.set_setpoint(sp, t) is False
    link.tick(t + 0.5)
    assert not [m for m in p.got if m.get_type() not in ("HEARTBEAT", "COMMAND_LONG")]
    assert not [m for m in p.got if m.get_type() == "COMMAND_LONG" and m.command != mav.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert link.stats.setpoints_rejected == 1
    assert says in core.setpoint_problem(sp, core.Fence())
    assert any(says in e.text for e in link.drain_events() if isinstance(e, LogEvent))


def test_a_setpoint_inside_the_fence_is_accepted():
    p = Peer()
    link, t = make_link(p, fence=core.Fence(radius=500.0, min_z=0.0, max_z=120.0))
    assert link.set_setpoint(Setpoint(core.POSITION, position=(300.0, 300.0, 50.0)), t)
    assert not link.set_setpoint(Setpoint(core.POSITION, position=(401.0, 300.0, 50.0)), t)  # 500.8 m
    assert not link.set_setpoint(Setpoint(core.POSITION, position=(10.0, 10.0, 130.0)), t)


# -- log sanitising -------------------------------------------------------------------------------
def test_statustext_escapes_are_not_copied_into_the_log():
    p = Peer()
    link, t = make_link(p)
    link.feed(p.pack(mav.MAVLink_statustext_message(4, b"\x1b[2J\x1b]0;pwned\x07ok\nfake line")), t)
    text = [e.text for e in link.drain_events() if isinstance(e, LogEvent) and "autopilot says" in e.text][0]
    assert "\x1b" not in text and "\n" not in text and "\x07" not in text
    assert "\\x1b[2J" in text and "ok\\nfake line" in text
    assert sanitize("a\u202eb") == "a\\u202eb"  # a right-to-left override is shown, not obeyed


# -- a UDP link keeps the autopilot it adopted ---------------------------------------------------
def _udp(host: str = "127.0.0.1") -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, 0))
    s.settimeout(2.0)
    return s


def _recv_all(tr, tries: int = 100) -> list:
    import time

    out: list = []
    for _ in range(tries):
        out += tr.receive()
        if out:
            return out
        time.sleep(0.01)
    return out


def test_udpin_keeps_its_autopilot_while_it_is_alive_and_drops_other_sources():
    srv = UdpServer(parse_link_url("udpin://127.0.0.1:24510"))  # a port of this test range
    srv.open(0.0)
    autopilot, intruder = _udp(), _udp()
    try:
        assert srv.local_address[0] == "127.0.0.1"  # bound where the link says, not 0.0.0.0
        addr = srv.local_address
        autopilot.sendto(b"hb", addr)
        ((data, src),) = _recv_all(srv)
        assert srv.accepts(src, peer_alive=False)
        srv.learn(src)
        intruder.sendto(b"hb with the autopilot's system id", addr)
        ((_, src2),) = _recv_all(srv)
        assert src2 != src and not srv.accepts(src2, peer_alive=True) and srv.foreign_dropped == 1
        assert any("dropping datagrams from" in line for line in srv.drain_log())
        assert srv.peer == src  # the reply still goes to the autopilot
        # the autopilot fell silent (link lost): a restarted autopilot on a new port may be adopted again
        assert srv.accepts(src2, peer_alive=False)
    finally:
        srv.close()
        autopilot.close()
        intruder.close()


def test_udpout_binds_loopback_for_a_loopback_peer_and_drops_every_other_source():
    autopilot, intruder = _udp(), _udp()
    cli = UdpClient(parse_link_url(f"udpout://127.0.0.1:{autopilot.getsockname()[1]}"))
    cli.open(0.0)
    try:
        assert cli.local_address[0] == "127.0.0.1"
        assert cli.send(b"gcs hb")
        data, back = autopilot.recvfrom(100)
        autopilot.sendto(b"telemetry", back)
        intruder.sendto(b"fake telemetry", back)
        got = _recv_all(cli)
        got += _recv_all(cli, 20)
        kept = [d for d, src in got if cli.accepts(src, True)]
        assert kept == [b"telemetry"] and cli.foreign_dropped == 1
    finally:
        cli.close()
        autopilot.close()
        intruder.close()


# -- ArduPlane take-off: TKOFF_ALT set before the TAKEOFF mode, disarmed streams held back ---------
def _ready_plane(p: Peer, link: MavlinkLink, t: float) -> None:
    link.feed(p.pack(gpi()), t)
    lat, lon, alt = frames.enu_to_global_int((0.0, 0.0, 0.0), ORIGIN)
    link.feed(p.pack(mav.MAVLink_gps_raw_int_message(1, 3, lat, lon, round(alt * 1000), 80, 120, 0, 0, 12)), t)


def test_arduplane_takeoff_sets_tkoff_alt_in_whole_metres_then_arms_and_switches_to_takeoff():
    p = Peer(mav_type=mav.MAV_TYPE_FIXED_WING)
    link, t = make_link(p)
    _ready_plane(p, link, t)
    assert link.set_setpoint(Setpoint(core.TAKEOFF, position=(NAN, NAN, 59.7)), t)
    link.tick(t + 0.05)
    (ps,) = p.sent("PARAM_SET")
    assert ps.param_id == "TKOFF_ALT" and ps.param_value == 60.0
    assert not [m for m in p.sent("COMMAND_LONG") if m.command == mav.MAV_CMD_COMPONENT_ARM_DISARM]
    link.feed(p.pack(mav.MAVLink_param_value_message(b"TKOFF_ALT", 60.0, mav.MAV_PARAM_TYPE_INT16, 900, 1)), t + 0.1)
    link.tick(t + 0.15)
    (arm,) = [m for m in p.sent("COMMAND_LONG") if m.command == mav.MAV_CMD_COMPONENT_ARM_DISARM]
    assert arm.param1 == 1.0


def test_arduplane_takeoff_fails_with_the_reason_when_tkoff_alt_is_not_taken():
    p = Peer(mav_type=mav.MAV_TYPE_FIXED_WING)
    link, t = make_link(p)
    _ready_plane(p, link, t)
    link.set_setpoint(Setpoint(core.TAKEOFF, position=(NAN, NAN, 80.0)), t)
    for k in range(1, 80):
        link.tick(t + 0.1 * k)
        if k % 5 == 0:  # the autopilot keeps answering its old value
            link.feed(p.pack(mav.MAVLink_param_value_message(b"TKOFF_ALT", 50.0, 4, 900, 1)), t + 0.1 * k)
    errors = [e.text for e in link.drain_events() if isinstance(e, LogEvent) and e.level == "error"]
    assert any("PARAM_SET TKOFF_ALT not reached" in e and "reports 50" in e for e in errors), errors
    assert not [m for m in p.sent("COMMAND_LONG") if m.command == mav.MAV_CMD_COMPONENT_ARM_DISARM]


def test_no_stream_or_reposition_reaches_a_disarmed_arduplane():
    p = Peer(mav_type=mav.MAV_TYPE_FIXED_WING)
    link, t = make_link(p)
    _ready_plane(p, link, t)
    p.got.clear()
    link.set_setpoint(Setpoint(core.HEADING_ALT_SPEED, yaw=0.3, altitude=50.0, airspeed=18.0), t)
    link.set_setpoint(Setpoint(core.HOLD), t + 0.5)
    for k in range(20):
        link.tick(t + 0.6 + 0.1 * k)
    cmds = [m.command for m in p.sent("COMMAND_LONG") + p.sent("COMMAND_INT")]
    assert mav.MAV_CMD_DO_REPOSITION not in cmds and mav.MAV_CMD_DO_SET_MODE not in cmds
    assert mav.MAV_CMD_DO_CHANGE_SPEED not in cmds
