"""MavlinkLink, the protocol engine of mavlink_bridge, against a scripted autopilot (no sockets, simulated clock).

``FakeAutopilot`` answers what the link sends synchronously and queues its own frames;
``Bench`` delivers them at the next step of a simulated clock (20 ms), so every timing
below - heartbeat loss within the timeout, the PX4 stream before OFFBOARD - is exact.
The last test flies the link against the real simulator endpoint on loopback.
"""

from __future__ import annotations

import math
import random
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from uav_sim_bridge import frames
from uav_sim_bridge import mavlink_link as core
from uav_sim_bridge.mavlink_link import FaultEvent, LinkConfig, LogEvent, MavlinkLink, Setpoint
from uav_sim_bridge.mavlink_signing import SigningConfig, configure_outgoing

ORIGIN = (47.397742, 8.545594, 488.0)
KEY = bytes(range(1, 33))
ACCEPTED = mav.MAV_RESULT_ACCEPTED


class FakeAutopilot:
    """A scripted autopilot: answers commands (``results`` per command id, ``silent`` ones never), streams telemetry."""

    def __init__(self, autopilot=mav.MAV_AUTOPILOT_ARDUPILOTMEGA, mav_type=mav.MAV_TYPE_QUADROTOR, sysid=1, key=None):
        self.mav = mav.MAVLink(self, srcSystem=sysid, srcComponent=1)
        if key is not None:
            configure_outgoing(self.mav, SigningConfig(key, link_id=9))
        self.rx = mav.MAVLink(None)
        self.rx.robust_parsing = True
        self.autopilot, self.type = autopilot, mav_type
        self.custom_mode = 0
        self.armed = False
        self.position = np.zeros(3)  # ENU
        self.fix_type = mav.GPS_FIX_TYPE_3D_FIX
        self.results: dict[int, int] = {}
        self.silent: set[int] = set()
        self.intervals: set[int] = set()
        self.streams = False
        self.stream_by_default = False
        self.cut = False  # no traffic either way
        self.out: list[bytes] = []
        self.received: list = []  # (time, message) from the link
        self.now = 0.0

    # the link's transport
    def write(self, buf: bytes) -> None:
        self.out.append(bytes(buf))

    def link_send(self, buf: bytes) -> bool:
        if self.cut:
            return True  # sent into the void
        for m in self.rx.parse_buffer(buf) or []:
            if m.get_type() != "BAD_DATA":
                self.received.append((self.now, m))
                self._handle(m)
        return True

    def take(self) -> list[bytes]:
        out, self.out = self.out, []
        return [] if self.cut else out

    def sent(self, mtype: str, command: int | None = None) -> list:
        return [
            m
            for _, m in self.received
            if m.get_type() == mtype and (command is None or getattr(m, "command", None) == command)
        ]

    # behaviour
    def _handle(self, m) -> None:
        t = m.get_type()
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            cmd = int(m.command)
            result = self.results.get(cmd, ACCEPTED)
            if result == ACCEPTED:
                self._apply(cmd, m)
            if cmd not in self.silent:
                self.mav.command_ack_send(cmd, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())
        elif t == "REQUEST_DATA_STREAM":
            self.streams = True

    def _apply(self, cmd: int, m) -> None:
        if cmd == mav.MAV_CMD_DO_SET_MODE:
            px4 = self.autopilot == mav.MAV_AUTOPILOT_PX4
            self.custom_mode = (int(m.param2) << 16) | (int(m.param3) << 24) if px4 else int(m.param2)
        elif cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = m.param1 == 1.0
        elif cmd == mav.MAV_CMD_NAV_TAKEOFF:
            self.position[2] = max(self.position[2], 1.0)
        elif cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            self.intervals.add(int(m.param1))
        elif cmd == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.custom_mode = 6

    def heartbeat(self) -> None:
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self.mav.heartbeat_send(self.type, self.autopilot, base, self.custom_mode, mav.MAV_STATE_STANDBY)

    def telemetry(self, t: float) -> None:
        ms = int(t * 1000)
        every = self.streams or self.stream_by_default
        if every or mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT in self.intervals:
            lat, lon, alt = frames.enu_to_global_int(self.position, ORIGIN)
            self.mav.global_position_int_send(
                ms, lat, lon, round(alt * 1000), round(self.position[2] * 1000), 0, 0, 0, 0
            )
        if every or mav.MAVLINK_MSG_ID_GPS_RAW_INT in self.intervals:
            lat, lon, alt = frames.enu_to_global_int(self.position, ORIGIN)
            self.mav.gps_raw_int_send(ms * 1000, self.fix_type, lat, lon, round(alt * 1000), 80, 120, 0, 0, 12)
        if every or mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE in self.intervals:
            on_ground = self.position[2] < 0.5
            landed = mav.MAV_LANDED_STATE_ON_GROUND if on_ground else mav.MAV_LANDED_STATE_IN_AIR
            self.mav.extended_sys_state_send(0, landed)


class Bench:
    """A MavlinkLink and a FakeAutopilot on a simulated clock."""

    def __init__(self, fake: FakeAutopilot, **cfg) -> None:
        self.fake = fake
        self.link = MavlinkLink("uav1", LinkConfig(origin=ORIGIN, **cfg), fake.link_send)
        self.t = 100.0
        self.events: list = []
        self._next_hb = self.t
        self._next_tm = self.t

    def step(self, dt: float = 0.02) -> None:
        self.t = round(self.t + dt, 6)
        f = self.fake
        f.now = self.t
        if not f.cut:
            if self.t >= self._next_hb:
                f.heartbeat()
                self._next_hb += 1.0
            if self.t >= self._next_tm:
                f.telemetry(self.t)
                self._next_tm += 0.1
        for frame in f.take():
            self.link.feed(frame, self.t)
        self.link.tick(self.t)
        self.events += self.link.drain_events()

    def run(self, seconds: float) -> None:
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.step()

    def until(self, pred, seconds: float, what: str) -> float:
        end = self.t + seconds
        while not pred():
            if self.t > end:
                raise AssertionError(f"not within {seconds:g} s (simulated): {what}; log:\n" + "\n".join(self.log()))
            self.step()
        return self.t

    def log(self) -> list[str]:
        return [e.text for e in self.events if isinstance(e, LogEvent)]

    def faults(self) -> list[FaultEvent]:
        return [e for e in self.events if isinstance(e, FaultEvent)]

    def setpoint(self, sp: Setpoint) -> None:
        self.link.set_setpoint(sp, self.t)
        self.events += self.link.drain_events()

    def stream(self, sp: Setpoint, seconds: float, rate: float = 20.0) -> None:
        """Publish a setpoint at `rate` for `seconds`, as vehicle control does."""
        end, nxt = self.t + seconds, self.t
        while self.t < end:
            if self.t >= nxt:
                self.setpoint(sp)
                nxt += 1.0 / rate
            self.step()


def commands(fake: FakeAutopilot) -> list[str]:
    """Names of the flight commands the link sent, in order (telemetry requests left out)."""
    names = {v: k.removeprefix("MAV_CMD_") for k, v in vars(mav).items() if k.startswith("MAV_CMD_")}
    out = []
    for _, m in fake.received:
        if m.get_type() in ("COMMAND_LONG", "COMMAND_INT") and m.command != mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            out.append(names.get(m.command, str(m.command)))
    return out


# ------------------------------------------------------------------ identity, heartbeat, telemetry request
def test_link_adopts_the_autopilot_by_heartbeat_and_targets_its_component():
    fake = FakeAutopilot(sysid=7)
    b = Bench(fake)
    gcs = mav.MAVLink(None, srcSystem=200, srcComponent=190)  # another ground station on the same link
    b.link.feed(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3).pack(gcs), b.t)
    assert b.link.target is None and b.link.stats.foreign == 1
    b.until(lambda: b.link.target is not None, 2.0, "adoption")
    assert b.link.target == (7, 1) and b.link.flavour == core.ARDUPILOT and b.link.vehicle_class == core.MULTIROTOR
    b.run(0.5)  # the requests go one at a time (an ACK names only the command id)
    intervals = fake.sent("COMMAND_LONG", mav.MAV_CMD_SET_MESSAGE_INTERVAL)
    assert intervals and all((m.target_system, m.target_component) == (7, 1) for m in intervals)
    asked = {int(m.param1) for m in intervals}
    assert {
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mav.MAVLINK_MSG_ID_ATTITUDE,
        mav.MAVLINK_MSG_ID_GPS_RAW_INT,
    } <= asked
    assert int(1e6 / intervals[0].param2) == 10  # 10 Hz position
    assert "autopilot ArduPilot quadrotor is system 7 component 1" in "\n".join(b.log())


def test_link_sends_its_own_gcs_heartbeat_at_1_hz_before_and_after_adoption():
    fake = FakeAutopilot()
    fake.cut = True
    b = Bench(fake)
    b.run(5.0)
    fake.cut = False
    b.run(5.0)
    hbs = [t for t, m in fake.received if m.get_type() == "HEARTBEAT"]
    assert all(m.type == mav.MAV_TYPE_GCS for m in fake.sent("HEARTBEAT"))
    assert len(hbs) in (4, 5, 6) and all(0.9 < b - a < 1.1 for a, b in zip(hbs, hbs[1:], strict=False))


def test_a_pinned_system_id_ignores_other_autopilots():
    fake = FakeAutopilot(sysid=3)
    b = Bench(fake, system_id=4)
    b.run(3.0)
    assert b.link.target is None and b.link.stats.foreign >= 3


def test_refused_message_intervals_fall_back_to_request_data_stream():
    fake = FakeAutopilot()
    fake.results[mav.MAV_CMD_SET_MESSAGE_INTERVAL] = mav.MAV_RESULT_UNSUPPORTED
    b = Bench(fake)
    b.until(lambda: b.link.position_enu() is not None, 5.0, "position via REQUEST_DATA_STREAM")
    assert fake.sent("REQUEST_DATA_STREAM") and any("falling back to REQUEST_DATA_STREAM" in t for t in b.log())


def test_unanswered_message_intervals_fall_back_too_and_a_silent_autopilot_is_asked_again():
    fake = FakeAutopilot()
    fake.silent.add(mav.MAV_CMD_SET_MESSAGE_INTERVAL)
    fake.results[mav.MAV_CMD_SET_MESSAGE_INTERVAL] = mav.MAV_RESULT_FAILED  # and it does nothing
    b = Bench(fake, command_timeout=0.5, telemetry_timeout=5.0)
    b.until(lambda: fake.streams, 30.0, "REQUEST_DATA_STREAM after the unanswered requests")
    b.until(lambda: b.link.position_enu() is not None, 2.0, "position")
    # an autopilot that accepts but never streams is asked again after telemetry_timeout
    fake2 = FakeAutopilot()
    fake2.results[mav.MAV_CMD_SET_MESSAGE_INTERVAL] = mav.MAV_RESULT_ACCEPTED
    fake2.intervals = set()
    b2 = Bench(fake2, telemetry_timeout=3.0)
    fake2._apply = lambda cmd, m: None  # accepts everything, does nothing
    b2.until(lambda: fake2.streams, 6.0, "a second request after telemetry_timeout")
    assert any("no GLOBAL_POSITION_INT" in t and "asking again" in t for t in b2.log())


# ------------------------------------------------------------------ orders
def test_takeoff_waits_for_gps_then_guided_arm_and_takeoff_follow_at_once():
    fake = FakeAutopilot()
    fake.fix_type = mav.GPS_FIX_TYPE_NO_FIX
    b = Bench(fake)
    b.run(1.0)
    b.stream(Setpoint(core.TAKEOFF, position=(math.nan, math.nan, 30.0)), 3.0)
    assert commands(fake) == []
    assert any("waiting for EKF/GPS readiness: GPS fix type 1 (need 3D)" in t for t in b.log())
    fake.fix_type = mav.GPS_FIX_TYPE_3D_FIX
    b.stream(Setpoint(core.TAKEOFF, position=(math.nan, math.nan, 30.0)), 2.0)
    assert commands(fake) == ["DO_SET_MODE", "COMPONENT_ARM_DISARM", "NAV_TAKEOFF"]
    sent = {m.command: t for t, m in fake.received if m.get_type() == "COMMAND_LONG"}
    assert sent[mav.MAV_CMD_NAV_TAKEOFF] - sent[mav.MAV_CMD_COMPONENT_ARM_DISARM] <= 0.05  # no 10 s auto-disarm
    takeoff = fake.sent("COMMAND_LONG", mav.MAV_CMD_NAV_TAKEOFF)[0]
    assert takeoff.param7 == pytest.approx(30.0, abs=0.01) and (takeoff.target_system, takeoff.target_component) == (
        1,
        1,
    )
    mode = fake.sent("COMMAND_LONG", mav.MAV_CMD_DO_SET_MODE)[0]
    assert (mode.param1, mode.param2) == (1.0, 4.0)  # custom mode, ArduCopter GUIDED
    log = "\n".join(b.log())
    assert "EKF/GPS readiness after" in log and "TAKEOFF to z = 30.0 m: done" in log
    assert "autopilot not ready: waiting for GPS fix type 1 (need 3D)" in log  # said before any order, too
    assert "autopilot ready to fly" in log


def test_a_refused_takeoff_disarms_the_vehicle_it_armed():
    fake = FakeAutopilot()
    fake.results[mav.MAV_CMD_NAV_TAKEOFF] = mav.MAV_RESULT_FAILED
    b = Bench(fake)
    b.run(1.0)
    fake.mav.statustext_send(mav.MAV_SEVERITY_CRITICAL, b"PreArm: Throttle below failsafe")
    b.stream(Setpoint(core.TAKEOFF, altitude=10.0), 2.0)
    assert commands(fake) == ["DO_SET_MODE", "COMPONENT_ARM_DISARM", "NAV_TAKEOFF", "COMPONENT_ARM_DISARM"]
    assert fake.sent("COMMAND_LONG", mav.MAV_CMD_COMPONENT_ARM_DISARM)[-1].param1 == 0.0 and not fake.armed
    log = "\n".join(b.log())
    assert "NAV_TAKEOFF 10.0 m above home: FAILED after 1 attempt(s)" in log and "PreArm: Throttle" in log


def test_unanswered_commands_are_retried_then_given_up_with_a_log_line():
    fake = FakeAutopilot()
    fake.silent.add(mav.MAV_CMD_NAV_LAND)
    fake.results[mav.MAV_CMD_DO_SET_MODE] = mav.MAV_RESULT_FAILED
    b = Bench(fake, command_timeout=1.0, command_retries=2)
    b.run(1.0)
    b.stream(Setpoint(core.LAND), 5.0)
    lands = [(t, m.confirmation) for t, m in fake.received if getattr(m, "command", 0) == mav.MAV_CMD_NAV_LAND]
    assert [c for _, c in lands] == [0, 1, 2] and lands[-1][0] - lands[0][0] == pytest.approx(2.0, abs=0.05)
    log = "\n".join(b.log())
    assert "NAV_LAND: no ACK (timeout) after 3 attempt(s); trying mode LAND" in log and "LAND failed" in log


def test_px4_position_streams_before_offboard_and_keeps_above_2_hz():
    fake = FakeAutopilot(autopilot=mav.MAV_AUTOPILOT_PX4)
    fake.armed = True
    fake.position[:] = (0.0, 0.0, 20.0)
    fake.custom_mode = 4 << 16 | 3 << 24  # AUTO.LOITER after its takeoff
    b = Bench(fake, offboard_warmup=1.0, setpoint_rate=10.0)
    b.run(1.0)
    b.stream(Setpoint(core.POSITION, position=(50.0, 0.0, 20.0)), 6.0)
    targets = [t for t, m in fake.received if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]
    switch = [t for t, m in fake.received if getattr(m, "command", 0) == mav.MAV_CMD_DO_SET_MODE]
    assert len(switch) == 1 and fake.sent("COMMAND_LONG", mav.MAV_CMD_DO_SET_MODE)[0].param2 == 6.0  # OFFBOARD
    before = [t for t in targets if t < switch[0]]
    assert switch[0] - targets[0] >= 1.0 and len(before) >= 10
    gaps = np.diff(targets)
    assert gaps.max() < 0.5 and 9.0 <= 1.0 / gaps.mean() <= 11.0  # ~10 Hz, never below 2 Hz
    assert b.link.mode_name() == "OFFBOARD"


def test_px4_takeoff_altitude_is_amsl():
    fake = FakeAutopilot(autopilot=mav.MAV_AUTOPILOT_PX4)
    b = Bench(fake)
    b.stream(Setpoint(core.TAKEOFF, altitude=30.0), 2.0)
    assert commands(fake) == ["COMPONENT_ARM_DISARM", "NAV_TAKEOFF"]
    assert fake.sent("COMMAND_LONG", mav.MAV_CMD_NAV_TAKEOFF)[0].param7 == pytest.approx(ORIGIN[2] + 30.0, abs=0.01)


def test_the_bridge_switches_mode_once_per_order_and_never_fights_the_pilot():
    fake = FakeAutopilot()
    fake.armed, fake.custom_mode = True, 4
    fake.position[:] = (0.0, 0.0, 20.0)
    b = Bench(fake)
    b.run(1.0)
    b.stream(Setpoint(core.POSITION, position=(10.0, 0.0, 20.0)), 1.0)
    assert commands(fake) == []  # already GUIDED: nothing to switch
    fake.custom_mode = 5  # the pilot takes over in LOITER
    b.stream(Setpoint(core.POSITION, position=(20.0, 0.0, 20.0)), 3.0)
    assert commands(fake) == []
    b.stream(Setpoint(core.VELOCITY, velocity=(1.0, 0.0, 0.0)), 1.0)  # a new order: switch once
    assert commands(fake) == ["DO_SET_MODE"]


def test_a_velocity_stream_without_new_setpoints_turns_into_a_hold():
    fake = FakeAutopilot()
    fake.armed, fake.custom_mode = True, 4
    fake.position[:] = (5.0, 5.0, 20.0)
    b = Bench(fake, setpoint_timeout=1.0)
    b.run(1.0)
    b.stream(Setpoint(core.VELOCITY, velocity=(2.0, 0.0, 0.0)), 1.0)
    n = len(fake.received)
    b.run(2.0)
    later = [m for t, m in fake.received[n:] if t > b.t - 0.9]
    assert any(m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT" for m in later)
    assert not any(m.get_type() == "SET_POSITION_TARGET_LOCAL_NED" for m in later)
    assert any("holding position" in t for t in b.log())


def test_ardupilot_plane_heading_alt_speed_is_guided_change_heading_altitude_and_speed():
    fake = FakeAutopilot(mav_type=mav.MAV_TYPE_FIXED_WING)
    fake.armed, fake.custom_mode = True, 15  # GUIDED
    fake.position[:] = (0.0, 0.0, 100.0)
    b = Bench(fake, plane_lookahead=300.0, reposition_period=0.5)
    b.run(1.0)
    b.stream(Setpoint(core.HEADING_ALT_SPEED, yaw=math.pi / 2, altitude=120.0, airspeed=16.0), 3.0)
    heads = fake.sent("COMMAND_INT", mav.MAV_CMD_GUIDED_CHANGE_HEADING)
    assert 5 <= len(heads) <= 7 and heads[0].param1 == 1.0  # heading type HEADING
    assert min(heads[0].param2, 360.0 - heads[0].param2) < 1e-3  # ENU yaw pi/2 = north, no turn: no lead
    (alt,) = fake.sent("COMMAND_INT", mav.MAV_CMD_GUIDED_CHANGE_ALTITUDE)
    assert alt.z == pytest.approx(ORIGIN[2] + 120.0, abs=0.1) and alt.frame == mav.MAV_FRAME_GLOBAL
    (speed,) = fake.sent("COMMAND_INT", mav.MAV_CMD_GUIDED_CHANGE_SPEED)
    assert speed.param2 == 16.0
    assert not fake.sent("COMMAND_INT", mav.MAV_CMD_DO_REPOSITION)
    # turning left at 0.12 rad/s and 16 m/s: led by the bank (11 deg) over GUIDED_P (50 deg/rad) + the latency
    b.stream(Setpoint(core.HEADING_ALT_SPEED, yaw=math.pi / 2, yaw_rate=0.12, altitude=120.0, airspeed=16.0), 1.0)
    lead = 360.0 - fake.sent("COMMAND_INT", mav.MAV_CMD_GUIDED_CHANGE_HEADING)[-1].param2
    bank = math.degrees(math.atan(16.0 * 0.12 / 9.80665))
    assert lead == pytest.approx(bank / (50.0 * math.pi / 180.0) + math.degrees(0.12 * (0.25 + 0.25)), abs=0.5)


def test_ardupilot_plane_heading_alt_speed_repositions_ahead_where_guided_change_heading_is_unsupported():
    fake = FakeAutopilot(mav_type=mav.MAV_TYPE_FIXED_WING)
    fake.armed, fake.custom_mode = True, 15
    fake.results[mav.MAV_CMD_GUIDED_CHANGE_HEADING] = mav.MAV_RESULT_UNSUPPORTED
    fake.position[:] = (0.0, 0.0, 100.0)
    b = Bench(fake, plane_lookahead=300.0, reposition_period=1.0)
    b.run(1.0)
    b.stream(Setpoint(core.HEADING_ALT_SPEED, yaw=math.pi / 2, altitude=120.0, airspeed=16.0), 3.0)
    assert len(fake.sent("COMMAND_INT", mav.MAV_CMD_GUIDED_CHANGE_HEADING)) == 1
    repos = fake.sent("COMMAND_INT", mav.MAV_CMD_DO_REPOSITION)
    assert 2 <= len(repos) <= 4 and repos[0].frame == mav.MAV_FRAME_GLOBAL_INT
    enu = frames.global_int_to_enu(repos[0].x, repos[0].y, round(repos[0].z * 1000), ORIGIN)
    assert enu == pytest.approx([0.0, 300.0, 120.0], abs=0.1)
    speed = fake.sent("COMMAND_LONG", mav.MAV_CMD_DO_CHANGE_SPEED)
    assert len(speed) == 1 and (speed[0].param1, speed[0].param2) == (0.0, 16.0)


# ------------------------------------------------------------------ link loss
def test_heartbeat_loss_is_detected_within_the_timeout_and_the_failsafe_commanded():
    fake = FakeAutopilot()
    fake.armed, fake.custom_mode = True, 4
    fake.position[:] = (0.0, 0.0, 20.0)
    b = Bench(fake, link_timeout=3.0, link_loss_action="rtl")
    b.run(1.0)
    b.stream(Setpoint(core.POSITION, position=(10.0, 0.0, 20.0)), 1.5)
    fake.cut = True
    cut_at = b.t
    last_hb = b.link.telemetry.heartbeat_time
    t_detect = b.until(lambda: not b.link.link_ok, 5.0, "link loss")
    assert t_detect - last_hb <= 3.0 + 0.02 and t_detect - cut_at <= 3.0 + 0.02
    lost = b.faults()[-1]
    assert lost.active and lost.residual >= 3.0 and lost.threshold == 3.0 and lost.action == "rtl"
    assert "failsafe 'rtl': commanding NAV_RETURN_TO_LAUNCH" in lost.description
    assert b.link.status().heartbeat_loss and not b.link.status().link_ok
    # NAV_RETURN_TO_LAUNCH and then mode RTL are resent command_retries times and given up; back after
    # that, the failsafe is commanded again
    b.run(10.0)
    assert any("failed: DO_SET_MODE RTL: no ACK (timeout) after 4 attempt(s)" in t for t in b.log())
    assert len(fake.sent("COMMAND_LONG", mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)) == 0  # nothing got through
    fake.cut = False
    b.stream(Setpoint(core.POSITION, position=(10.0, 0.0, 20.0)), 3.0)
    restored = b.faults()[-1]
    assert not restored.active and restored.residual > 12.0 and b.link.link_ok
    assert "was not acknowledged during the loss: commanding NAV_RETURN_TO_LAUNCH" in restored.description
    assert fake.custom_mode == 6 and b.link.stats.setpoints_latched > 0
    assert not [m for t, m in fake.received if t > b.t - 2.0 and m.get_type().startswith("SET_POSITION_TARGET")]
    # a new order of another mode releases the latch
    b.stream(Setpoint(core.LAND), 1.0)
    assert commands(fake)[-1] == "NAV_LAND" and any("ends the link-loss failsafe latch" in t for t in b.log())


def test_link_loss_of_a_disarmed_vehicle_or_with_action_none_commands_nothing():
    for armed, action, says in (
        (False, "rtl", "not needed, the vehicle is disarmed"),
        (True, "none", "nothing commanded"),
    ):
        fake = FakeAutopilot()
        fake.armed = armed
        b = Bench(fake, link_loss_action=action)
        b.run(2.0)
        fake.cut = True
        b.until(lambda b=b: not b.link.link_ok, 4.0, "link loss")
        assert says in b.faults()[-1].description and commands(fake) == []


# ------------------------------------------------------------------ robustness
def _frames_for_fuzzing(rng: random.Random) -> list[bytes]:
    """Valid frames of the autopilot, then bent: bad CRC, truncated, bad length, bad flags, garbage inside."""
    src = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    good = [
        mav.MAVLink_heartbeat_message(2, 3, 0x81 | 0x80, 5, 4, 3).pack(src),  # armed, LOITER
        mav.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190).pack(src),
        mav.MAVLink_command_long_message(255, 190, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(src),
        mav.MAVLink_global_position_int_message(0, 1, 2, 3, 4, 5, 6, 7, 8).pack(src),
    ]
    out = []
    for i in range(1000):
        f = bytearray(rng.choice(good))
        kind = i % 5
        if kind == 0:
            f[rng.randrange(10, len(f))] ^= 1 << rng.randrange(8)  # payload or CRC bit flip
        elif kind == 1:
            f = f[: rng.randrange(1, len(f))]  # truncated
        elif kind == 2:
            f[1] = (f[1] + rng.randrange(1, 50)) % 256  # wrong length
        elif kind == 3:
            f[2] |= 0x02  # unknown incompat flag
        else:
            f[-2] ^= 0xFF  # CRC
        out.append(bytes(f))
    return out


def test_random_bytes_and_malformed_frames_crash_nothing_change_nothing_and_are_counted():
    rng = random.Random(4)
    fake = FakeAutopilot()
    b = Bench(fake)
    b.run(2.0)
    before = (b.link.telemetry.armed, b.link.mode_name(), commands(fake))
    for _ in range(100):
        b.link.feed(bytes(rng.randrange(256) for _ in range(100)), b.t)
    for f in _frames_for_fuzzing(rng):
        b.link.feed(f, b.t)
    b.run(1.5)
    s = b.link.stats
    assert (b.link.telemetry.armed, b.link.mode_name(), commands(fake)) == before == (False, "STABILIZE", [])
    assert b.link.link_ok and s.bad_crc >= 400 and s.bad_data >= 200
    assert s.bad_crc + s.bad_data >= 900
    d = b.link.diagnostics(b.t)
    assert int(d["bad_crc"]) == s.bad_crc and int(d["bad_data"]) == s.bad_data


def test_sequence_gaps_count_lost_messages():
    fake = FakeAutopilot()
    b = Bench(fake)
    b.run(1.0)
    lost0 = b.link.stats.rx_lost
    fake.mav.seq = (fake.mav.seq + 5) % 256  # five frames 'lost' on the way
    b.run(0.5)
    assert b.link.stats.rx_lost - lost0 == 5


# ------------------------------------------------------------------ signing
def test_a_signing_link_ignores_an_unsigned_autopilot_and_adopts_a_signed_one():
    b = Bench(FakeAutopilot(), signing=SigningConfig(KEY, link_id=1))
    b.run(2.5)
    assert b.link.target is None and b.link.stats.unsigned_rejected >= 2
    assert any("dropping unsigned MAVLink messages" in t for t in b.log())
    wrong = Bench(FakeAutopilot(key=bytes(32 * [7])), signing=SigningConfig(KEY, link_id=1))
    wrong.run(2.5)
    assert wrong.link.target is None and wrong.link.stats.bad_signature >= 2
    fake = FakeAutopilot(key=KEY)
    good = Bench(fake, signing=SigningConfig(KEY, link_id=1))
    good.until(lambda: good.link.target is not None, 2.0, "adoption of the signed autopilot")
    assert good.link.diagnostics(good.t)["signing"] == "on (link id 1)"
    assert all(m.get_msgbuf()[2] & 0x01 for _, m in fake.received)  # everything the link sent was signed


# ------------------------------------------------------------------ against the simulator endpoint
def test_link_flies_the_simulator_endpoint_on_loopback_takeoff_goto_land():
    from test_mavlink_endpoint import KinematicSim

    from uav_sim_bridge.mavlink_endpoint import MavlinkVehicleEndpoint
    from uav_sim_bridge.mavlink_link import LinkUrl
    from uav_sim_bridge.mavlink_transport import UdpClient

    ep = MavlinkVehicleEndpoint(1, 0, "multirotor", ORIGIN)
    sim = KinematicSim((0.0, 0.0, 0.0), speed=10.0)
    tr = UdpClient(LinkUrl("udpout", "127.0.0.1", ep.port))
    tr.open(0.0)
    link = MavlinkLink("uav1", LinkConfig(origin=ORIGIN), tr.send)
    t = 0.0
    log: list = []

    def step(sp: Setpoint | None = None) -> None:
        nonlocal t
        t += 0.02
        ep.update_state(sim.step(ep.intent(), 0.02))
        ep.poll(t)
        for data, _src in tr.receive():
            link.feed(data, t)
        if sp is not None:
            link.set_setpoint(sp, t)
        link.tick(t)
        log.extend(e.text for e in link.drain_events() if isinstance(e, LogEvent))

    def fly(sp: Setpoint, done, seconds: float, what: str) -> None:
        deadline = time.monotonic() + 20.0
        end = t + seconds
        while not done():
            assert t < end and time.monotonic() < deadline, f"{what} not reached; log:\n" + "\n".join(log)
            step(sp)

    try:
        fly(Setpoint(core.HOLD), lambda: link.position_enu() is not None, 10.0, "telemetry")
        fly(Setpoint(core.TAKEOFF, altitude=30.0), lambda: sim.p[2] > 29.0, 30.0, "takeoff to 30 m")
        assert link.mode_name() == "GUIDED" and link.telemetry.armed
        fly(
            Setpoint(core.POSITION, position=(200.0, 0.0, 30.0)),
            lambda: np.linalg.norm(sim.p - (200.0, 0.0, 30.0)) < 1.0,
            60.0,
            "goto 200 m east",
        )
        settle_until = t + 1.0
        fly(Setpoint(core.POSITION, position=(200.0, 0.0, 30.0)), lambda: t >= settle_until, 2.0, "settling")
        assert link.position_enu() == pytest.approx(sim.p, abs=0.05)  # telemetry agrees with the truth
        fly(Setpoint(core.LAND), lambda: not link.telemetry.armed, 60.0, "landing and disarm")
        assert sim.p == pytest.approx([200.0, 0.0, 0.0], abs=0.5) and link.mode_name() == "LAND"
    finally:
        tr.close()
        ep.close()
