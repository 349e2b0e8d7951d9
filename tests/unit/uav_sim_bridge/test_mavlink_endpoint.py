"""MAVLink endpoint of a simulated vehicle, driven by a plain pymavlink client on loopback.

Every test binds its endpoint to port 0 (a free port) on 127.0.0.1 and drives
``poll()`` itself with a simulated clock, so telemetry rates are exact in sim
time and every loop is bounded by a wall-clock deadline.
"""

from __future__ import annotations

import math
import random
import socket
import time

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from uav_sim_bridge import frames
from uav_sim_bridge import mavlink_modes as modes
from uav_sim_bridge.mavlink_endpoint import MavlinkVehicleEndpoint, VehicleIntent
from uav_sim_bridge.models.types import AircraftState

ORIGIN = (47.397742, 8.545594, 488.0)
MAV = mavlink2
ACCEPTED, DENIED, UNSUPPORTED, FAILED = (
    MAV.MAV_RESULT_ACCEPTED,
    MAV.MAV_RESULT_DENIED,
    MAV.MAV_RESULT_UNSUPPORTED,
    MAV.MAV_RESULT_FAILED,
)
POS_ONLY = (
    MAV.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
VEL_ONLY = (
    MAV.POSITION_TARGET_TYPEMASK_X_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_Z_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | MAV.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


def make_state(pos, vel=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0), airspeed=0.0, t=0.0):
    lat, lon, alt = frames.enu_to_geodetic(*(float(v) for v in pos), ORIGIN)
    return AircraftState(
        t=t, position=pos, velocity=vel, rpy=rpy, body_rates=rates, airspeed=airspeed, lat=lat, lon=lon, alt_msl=alt
    )


class KinematicSim:
    """A trivial 'simulator': flies straight at the intent's target (or velocity) at up to `speed`."""

    def __init__(self, pos, yaw=0.0, speed=10.0):
        self.p = np.array(pos, dtype=float)
        self.v = np.zeros(3)
        self.yaw = yaw
        self.speed = speed

    def step(self, intent: VehicleIntent, dt: float) -> AircraftState:
        v = np.zeros(3)
        if intent.armed:
            if intent.kind == "velocity" and intent.velocity_enu is not None:
                v = np.array(intent.velocity_enu)
            elif intent.target_enu is not None:
                d = intent.target_enu - self.p
                dist = float(np.linalg.norm(d))
                if dist > 1e-9:
                    v = d / dist * min(self.speed, dist / dt)
        self.p = self.p + v * dt
        self.p[2] = max(self.p[2], 0.0)
        self.v = v
        return make_state(self.p, self.v, (0.0, 0.0, self.yaw))


class Link:
    """An endpoint, a mavutil client on loopback, and a simulated clock driving poll()."""

    def __init__(self, endpoint: MavlinkVehicleEndpoint, sim: KinematicSim | None = None):
        self.ep = endpoint
        self.sim = sim
        self.client = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{endpoint.port}", source_system=255, source_component=190, dialect="ardupilotmega"
        )
        self.t = 100.0
        self.inbox: list = []
        self.log: list = []  # everything received, never trimmed
        self.changes = 0

    def close(self):
        self.client.close()
        self.ep.close()

    def drain(self):
        while (m := self.client.recv_match(blocking=False)) is not None:
            if m.get_type() != "BAD_DATA":
                self.inbox.append(m)
                self.log.append(m)

    def step(self, dt=0.02):
        self.t += dt
        if self.sim is not None:
            self.ep.update_state(self.sim.step(self.ep.intent(), dt))
        self.changes += bool(self.ep.poll(self.t))
        self.drain()

    def wait(self, pred, timeout=3.0, dt=0.02):
        """Step until a received message satisfies pred (messages before it are dropped)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.step(dt)
            for i, m in enumerate(self.inbox):
                if pred(m):
                    del self.inbox[: i + 1]
                    return m
            time.sleep(0.0005)
        raise AssertionError(f"no matching message within {timeout} s; got {[m.get_type() for m in self.inbox]}")

    def run_until(self, cond, timeout=5.0, dt=0.02):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.step(dt)
            if cond():
                return
        raise AssertionError("condition not reached in time")

    def connect(self):
        self.client.mav.heartbeat_send(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        return self.wait(lambda m: m.get_type() == "HEARTBEAT")

    def heartbeat(self, pred=lambda m: True):
        return self.wait(lambda m: m.get_type() == "HEARTBEAT" and pred(m), timeout=3.0)

    def command(self, cmd, *params, target=None):
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.client.mav.command_long_send(self.ep.system_id if target is None else target, 1, cmd, 0, *p)
        return self.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)

    def settle(self, n=10):
        """Poll and drain n times without advancing the simulated clock."""
        for _ in range(n):
            time.sleep(0.0005)
            self.changes += bool(self.ep.poll(self.t))
            self.drain()


@pytest.fixture(autouse=True)
def _mavlink2(monkeypatch):
    monkeypatch.setenv("MAVLINK20", "1")


@pytest.fixture
def links():
    made: list[Link] = []

    def factory(vehicle_type="multirotor", system_id=1, sim=None, **kwargs) -> Link:
        link = Link(MavlinkVehicleEndpoint(system_id, 0, vehicle_type, ORIGIN, **kwargs), sim)
        made.append(link)
        return link

    yield factory
    for link in made:
        link.close()


# --------------------------------------------------------------------------
# Identity, heartbeat, streams
# --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("vehicle_type", "mav_type", "mode_name"),
    [("multirotor", MAV.MAV_TYPE_QUADROTOR, "STABILIZE"), ("fixed_wing", MAV.MAV_TYPE_FIXED_WING, "MANUAL")],
)
def test_heartbeat_carries_system_id_type_autopilot_and_mode(links, vehicle_type, mav_type, mode_name):
    link = links(vehicle_type, system_id=42)
    link.ep.update_state(make_state((0.0, 0.0, 0.0)))
    hb = link.connect()
    assert hb.get_srcSystem() == 42 and hb.get_srcComponent() == MAV.MAV_COMP_ID_AUTOPILOT1
    assert hb.type == mav_type
    assert hb.autopilot == MAV.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.base_mode & MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == modes.ardupilot_mode_number(vehicle_type, mode_name)
    assert hb.system_status == MAV.MAV_STATE_STANDBY
    assert link.client.flightmode == mode_name  # pymavlink decodes it with the same table
    assert hb.get_header().incompat_flags == 0 and hb._msgbuf[0] == MAV.PROTOCOL_MARKER_V2  # MAVLink 2


def test_several_endpoints_each_answer_with_their_own_system_id(links):
    fleet = [links("multirotor" if i % 2 else "fixed_wing", system_id=i + 1) for i in range(3)]
    assert len({link.ep.port for link in fleet}) == 3
    for i, link in enumerate(fleet):
        hb = link.connect()
        assert hb.get_srcSystem() == i + 1
        assert link.ep.peers == (("127.0.0.1", link.client.port.getsockname()[1]),)


def test_only_heartbeats_until_streams_are_requested_then_rates_follow_the_request(links):
    link = links()
    link.ep.update_state(make_state((5.0, 5.0, 0.0)))
    link.connect()
    link.inbox.clear()
    for _ in range(150):  # 3 s of sim time
        link.step(0.02)
    link.settle()
    types = [m.get_type() for m in link.inbox]
    assert set(types) == {"HEARTBEAT"} and 3 <= len(types) <= 4

    link.client.mav.request_data_stream_send(1, 1, MAV.MAV_DATA_STREAM_ALL, 10, 1)
    link.settle(5)
    link.inbox.clear()
    for _ in range(100):  # 2 s of sim time at 10 Hz
        link.step(0.02)
    link.settle()
    counts = {t: sum(m.get_type() == t for m in link.inbox) for t in ("GLOBAL_POSITION_INT", "ATTITUDE", "SYS_STATUS")}
    assert all(19 <= n <= 21 for n in counts.values()), counts
    assert any(m.get_type() == "LOCAL_POSITION_NED" for m in link.inbox)
    assert any(m.get_type() == "VFR_HUD" for m in link.inbox)

    link.client.mav.request_data_stream_send(1, 1, MAV.MAV_DATA_STREAM_POSITION, 0, 0)  # stop POSITION
    link.settle(5)
    link.inbox.clear()
    for _ in range(50):
        link.step(0.02)
    link.settle()
    assert not any(m.get_type() == "GLOBAL_POSITION_INT" for m in link.inbox)
    assert any(m.get_type() == "ATTITUDE" for m in link.inbox)


def test_stream_by_default_starts_telemetry_unasked(links):
    link = links(stream_by_default=True)
    link.ep.update_state(make_state((1.0, 2.0, 3.0)))
    link.connect()
    link.wait(lambda m: m.get_type() == "GLOBAL_POSITION_INT")
    link.wait(lambda m: m.get_type() == "ATTITUDE")


def test_set_message_interval_request_message_and_their_acks(links):
    link = links()
    link.ep.update_state(make_state((0.0, 0.0, 0.0)))
    link.connect()
    ack = link.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_ATTITUDE, 50_000)  # 20 Hz
    assert ack.result == ACCEPTED and ack.target_system == 255 and ack.target_component == 190
    link.settle(2)
    link.inbox.clear()
    for _ in range(100):  # 1 s of sim time
        link.step(0.01)
    link.settle()
    assert 19 <= sum(m.get_type() == "ATTITUDE" for m in link.inbox) <= 21

    link.client.mav.command_long_send(
        1, 1, MAV.MAV_CMD_GET_MESSAGE_INTERVAL, 0, MAV.MAVLINK_MSG_ID_ATTITUDE, 0, 0, 0, 0, 0, 0
    )
    mi = link.wait(lambda m: m.get_type() == "MESSAGE_INTERVAL")
    assert mi.message_id == MAV.MAVLINK_MSG_ID_ATTITUDE and mi.interval_us == 50_000

    assert link.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_ATTITUDE, -1).result == ACCEPTED
    link.settle(5)
    link.inbox.clear()
    for _ in range(50):
        link.step(0.02)
    link.settle()
    assert not any(m.get_type() == "ATTITUDE" for m in link.inbox)

    assert link.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100_000).result == FAILED
    assert link.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_HEARTBEAT, -1).result == DENIED
    assert link.command(MAV.MAV_CMD_REQUEST_MESSAGE, MAV.MAVLINK_MSG_ID_HOME_POSITION).result == ACCEPTED
    home = link.wait(lambda m: m.get_type() == "HOME_POSITION")
    assert home.latitude == round(link.ep._home_geo[0] * 1e7)
    assert link.command(MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1).result == ACCEPTED
    ver = link.wait(lambda m: m.get_type() == "AUTOPILOT_VERSION")
    assert ver.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert link.command(MAV.MAV_CMD_REQUEST_MESSAGE, 9999).result == FAILED


# --------------------------------------------------------------------------
# Telemetry content
# --------------------------------------------------------------------------
def test_telemetry_matches_the_state_within_a_metre_after_conversion(links):
    link = links()
    home = (12.0, -7.0, 0.0)
    link.ep.update_state(make_state(home))  # first state = home
    link.connect()
    link.client.mav.request_data_stream_send(1, 1, MAV.MAV_DATA_STREAM_ALL, 20, 1)
    for pos, vel, rpy in [
        ((1234.5, -876.25, 55.3), (3.0, -4.0, 1.5), (0.1, -0.05, 1.0)),
        ((-3000.0, 2500.0, 120.0), (-12.0, 7.5, -2.0), (-0.3, 0.2, -2.5)),
    ]:
        state = make_state(pos, vel, rpy, rates=(0.01, 0.02, -0.03), airspeed=14.0)
        link.ep.update_state(state)
        link.settle(3)
        link.inbox.clear()
        gpi = link.wait(lambda m: m.get_type() == "GLOBAL_POSITION_INT")
        back = frames.geodetic_to_enu(gpi.lat * 1e-7, gpi.lon * 1e-7, gpi.alt * 1e-3, ORIGIN)
        err = float(np.linalg.norm(back - np.array(pos)))
        assert err < 1.0
        assert err < 0.02  # the real resolution: 1e-7 deg ~ 1 cm, 1 mm
        # Above home in the geodetic sense, as ArduPilot: ENU z plus the Earth's curvature drop.
        alt_above_home = state.alt_msl - frames.enu_to_geodetic(*home, ORIGIN)[2]
        assert gpi.relative_alt == pytest.approx(alt_above_home * 1000.0, abs=1.0)
        drop = (pos[0] ** 2 + pos[1] ** 2) / (2 * 6.371e6)  # ellipsoid height - ENU z, ~ d^2 / 2R
        assert alt_above_home - (pos[2] - home[2]) == pytest.approx(drop, rel=0.05)
        v_enu = frames.ned_to_enu(np.array([gpi.vx, gpi.vy, gpi.vz]) / 100.0)
        assert np.allclose(v_enu, vel, atol=0.006)
        assert gpi.hdg == pytest.approx(math.degrees(frames.yaw_enu_to_heading_ned(rpy[2])) * 100.0, abs=1.0)

        lpn = link.wait(lambda m: m.get_type() == "LOCAL_POSITION_NED")
        assert np.allclose(frames.ned_to_enu([lpn.x, lpn.y, lpn.z]), pos, atol=1e-3)
        assert np.allclose(frames.ned_to_enu([lpn.vx, lpn.vy, lpn.vz]), vel, atol=1e-5)

        att = link.wait(lambda m: m.get_type() == "ATTITUDE")
        phi, theta, psi = frames.euler_enu_flu_to_ned_frd(*rpy)
        assert att.roll == pytest.approx(phi, abs=1e-6) and att.pitch == pytest.approx(theta, abs=1e-6)
        assert att.yaw == pytest.approx(frames.wrap_pi(psi), abs=1e-6)
        assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx((0.01, -0.02, 0.03), abs=1e-6)

        hud = link.wait(lambda m: m.get_type() == "VFR_HUD")
        assert hud.airspeed == pytest.approx(14.0) and hud.climb == pytest.approx(vel[2], abs=1e-5)
        gps = link.wait(lambda m: m.get_type() == "GPS_RAW_INT")
        assert gps.fix_type == MAV.GPS_FIX_TYPE_3D_FIX and gps.lat == gpi.lat


# --------------------------------------------------------------------------
# Commands, intents and acks
# --------------------------------------------------------------------------
def test_guided_arm_takeoff_goto_land_produce_the_intents_and_acks(links):
    start = (10.0, 20.0, 0.0)
    link = links("multirotor", system_id=7, sim=KinematicSim(start, yaw=0.3))
    link.settle(2)
    link.connect()
    ep = link.ep

    # In STABILIZE: takeoff is refused (and it is not armed anyway).
    assert link.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == FAILED

    link.client.mav.set_mode_send(7, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes.COPTER_MODES["GUIDED"])
    # SET_MODE is a message, not a command: ArduPilot acks it with command = 11 anyway.
    ack = link.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == MAV.MAVLINK_MSG_ID_SET_MODE)
    assert ack.result == ACCEPTED
    hb = link.heartbeat(lambda m: m.custom_mode == modes.COPTER_MODES["GUIDED"])
    assert hb.base_mode & MAV.MAV_MODE_FLAG_GUIDED_ENABLED and link.client.flightmode == "GUIDED"
    assert ep.intent().mode == "GUIDED" and ep.intent().kind == "hold"

    assert link.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == FAILED  # disarmed
    version = ep.intent_version
    assert link.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    assert ep.intent_version > version and ep.intent().armed
    assert link.heartbeat(lambda m: m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
    assert link.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED  # already armed

    # On the ground a setpoint does nothing (ArduCopter waits for a takeoff).
    ignored = ep.stats().setpoints_ignored
    link.client.mav.set_position_target_local_ned_send(
        0, 7, 1, MAV.MAV_FRAME_LOCAL_NED, POS_ONLY, 5, 5, -5, 0, 0, 0, 0, 0, 0, 0, 0
    )
    link.settle(5)
    assert ep.stats().setpoints_ignored == ignored + 1 and ep.intent().kind == "hold"

    assert link.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == ACCEPTED
    intent = ep.intent()
    assert intent.kind == "takeoff" and intent.altitude == pytest.approx(10.0)
    assert np.allclose(intent.target_enu, (10.0, 20.0, 10.0), atol=1e-6)
    link.run_until(lambda: ep.intent().kind == "hold")
    assert link.sim.p[2] == pytest.approx(10.0, abs=0.5)
    assert link.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == FAILED  # flying
    assert "not landed" in ep.stats().last_rejection

    # Go to north 30, east 20, 15 m up (NED -15), relative to the map origin.
    link.client.mav.set_position_target_local_ned_send(
        0, 7, 1, MAV.MAV_FRAME_LOCAL_NED, POS_ONLY, 30, 20, -15, 0, 0, 0, 0, 0, 0, 0, 0
    )
    link.run_until(lambda: ep.intent().kind == "position")
    intent = ep.intent()
    assert np.allclose(intent.target_enu, (20.0, 30.0, 15.0)) and intent.altitude == pytest.approx(15.0)
    assert intent.velocity_enu is None and intent.yaw is None
    link.run_until(lambda: np.linalg.norm(link.sim.p - (20.0, 30.0, 15.0)) < 0.05)
    link.client.mav.request_data_stream_send(7, 1, MAV.MAV_DATA_STREAM_POSITION, 10, 1)
    gpi = link.wait(lambda m: m.get_type() == "GLOBAL_POSITION_INT")
    assert (
        np.linalg.norm(frames.geodetic_to_enu(gpi.lat * 1e-7, gpi.lon * 1e-7, gpi.alt * 1e-3, ORIGIN) - (20, 30, 15))
        < 0.1
    )

    ack = link.command(MAV.MAV_CMD_NAV_LAND)
    assert ack.result == ACCEPTED
    intent = ep.intent()
    assert (
        intent.mode == "LAND" and intent.kind == "land" and np.allclose(intent.target_enu, (20.0, 30.0, 0.0), atol=0.05)
    )
    link.heartbeat(lambda m: m.custom_mode == modes.COPTER_MODES["LAND"])
    link.run_until(lambda: not ep.intent().armed)  # touchdown, then auto-disarm after 1 s
    assert link.sim.p[2] == pytest.approx(0.0, abs=1e-9)
    link.inbox.clear()
    hb = link.heartbeat()
    assert not hb.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == MAV.MAV_STATE_STANDBY
    assert link.changes >= 6  # poll() reported each change
    acks = ep.stats().acks
    assert acks["ACCEPTED"] >= 5 and acks["FAILED"] == 3


def test_rtl_returns_home_then_lands_and_disarms(links):
    link = links("multirotor", sim=KinematicSim((0.0, 0.0, 0.0)), initial_mode="GUIDED")
    link.settle(2)
    link.connect()
    assert link.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    assert link.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5).result == ACCEPTED
    link.run_until(lambda: link.ep.intent().kind == "hold")
    link.client.mav.set_position_target_local_ned_send(
        0, 1, 1, MAV.MAV_FRAME_LOCAL_NED, POS_ONLY, 40, -30, -8, 0, 0, 0, 0, 0, 0, 0, 0
    )
    link.run_until(lambda: np.linalg.norm(link.sim.p - (-30.0, 40.0, 8.0)) < 0.05)
    assert link.command(MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == ACCEPTED
    intent = link.ep.intent()
    assert intent.mode == "RTL" and intent.kind == "rtl"
    assert np.allclose(intent.target_enu, (0.0, 0.0, 15.0))  # home at RTL_ALT 15 m (above the current 8 m)
    link.run_until(lambda: link.ep.intent().kind == "land")
    link.run_until(lambda: not link.ep.intent().armed, timeout=8.0)
    assert np.linalg.norm(link.sim.p) < 0.05 and link.ep.mode == "RTL"


def test_refusals_use_arducopter_results(links):
    link = links()
    link.connect()
    assert link.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == FAILED  # no position estimate yet
    link.ep.update_state(make_state((0.0, 0.0, 0.0)))
    assert link.command(MAV.MAV_CMD_DO_SET_SERVO, 1, 1500).result == UNSUPPORTED
    assert link.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0.5).result == UNSUPPORTED
    assert link.command(MAV.MAV_CMD_DO_SET_MODE, 0, modes.COPTER_MODES["GUIDED"]).result == DENIED  # no custom flag
    custom = MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert link.command(MAV.MAV_CMD_DO_SET_MODE, custom, modes.COPTER_MODES["AUTO"]).result == FAILED  # no mission
    assert link.command(MAV.MAV_CMD_DO_SET_MODE, custom, 99).result == FAILED
    assert link.command(MAV.MAV_CMD_DO_SET_MODE, custom, modes.COPTER_MODES["LAND"]).result == ACCEPTED
    assert link.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == FAILED  # LAND is not armable
    assert "not armable" in link.ep.stats().last_rejection
    texts = [m for m in link.log if m.get_type() == "STATUSTEXT"]  # sent before the ACK, like ArduPilot
    assert texts[-1].severity == MAV.MAV_SEVERITY_WARNING and "not armable" in texts[-1].text
    link.client.set_mode("RTL")  # pymavlink sends MAV_CMD_DO_SET_MODE
    assert link.wait(lambda m: m.get_type() == "COMMAND_ACK").result == ACCEPTED
    link.heartbeat(lambda m: m.custom_mode == modes.COPTER_MODES["RTL"])
    assert link.command(MAV.MAV_CMD_NAV_LOITER_UNLIM).result == ACCEPTED
    assert link.command(MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == ACCEPTED
    assert link.command(MAV.MAV_CMD_DO_CHANGE_SPEED, 1, 5).result == FAILED  # not GUIDED
    assert link.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan).result == DENIED

    ignored = link.ep.stats().ignored
    link.client.mav.command_long_send(2, 1, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    link.settle(10)
    assert link.ep.stats().ignored == ignored + 1
    assert not any(m.get_type() == "COMMAND_ACK" for m in link.inbox)


def test_global_int_body_frame_and_velocity_setpoints_with_timeout(links):
    link = links("multirotor", initial_mode="GUIDED", initial_armed=True, guided_timeout=0.5)
    here = np.array([100.0, -50.0, 20.0])
    link.ep.update_state(make_state((0.0, 0.0, 0.0)))  # home at the origin
    link.ep.update_state(make_state(here, rpy=(0.0, 0.0, 0.0)))  # facing east: NED heading 90 deg
    link.connect()

    lat, lon, _ = frames.enu_to_geodetic(50.0, -40.0, 0.0, ORIGIN)
    link.client.mav.set_position_target_global_int_send(
        0,
        1,
        1,
        MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        POS_ONLY,
        round(lat * 1e7),
        round(lon * 1e7),
        30.0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    link.run_until(lambda: link.ep.intent().kind == "position")
    assert np.allclose(link.ep.intent().target_enu, (50.0, -40.0, 30.0), atol=0.02)

    # 10 m forward and 2 m right in the body frame, 3 m up, yaw +90 deg relative: ENU +x 10, -y 2, +z 3.
    mask = POS_ONLY & ~MAV.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    link.client.mav.set_position_target_local_ned_send(
        0, 1, 1, MAV.MAV_FRAME_BODY_OFFSET_NED, mask, 10, 2, -3, 0, 0, 0, 0, 0, 0, math.pi / 2, 0
    )
    link.run_until(lambda: np.allclose(link.ep.intent().target_enu, here + (10.0, -2.0, 3.0), atol=1e-6))
    assert link.ep.intent().yaw == pytest.approx(-math.pi / 2)  # heading 180 deg = facing south

    link.client.mav.set_position_target_local_ned_send(
        0, 1, 1, MAV.MAV_FRAME_LOCAL_NED, VEL_ONLY, 0, 0, 0, 1, 2, -0.5, 0, 0, 0, 0, 0
    )
    link.run_until(lambda: link.ep.intent().kind == "velocity")
    assert np.allclose(link.ep.intent().velocity_enu, (2.0, 1.0, 0.5))
    t_last = link.t
    link.run_until(lambda: link.ep.intent().kind == "hold")  # GUID_TIMEOUT expired
    assert 0.5 < link.t - t_last < 0.6
    assert np.allclose(link.ep.intent().target_enu, here)

    rejected = link.ep.stats().setpoints_rejected
    link.client.mav.set_position_target_local_ned_send(
        0, 1, 1, MAV.MAV_FRAME_GLOBAL, POS_ONLY, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0
    )
    link.settle(5)
    assert link.ep.stats().setpoints_rejected == rejected + 1 and link.ep.intent().kind == "hold"


def test_fixed_wing_takeoff_mode_land_and_reposition(links):
    link = links("fixed_wing", sim=KinematicSim((0.0, 0.0, 0.0), speed=15.0))
    link.settle(2)
    link.connect()
    assert link.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED  # ArduPlane arms in MANUAL
    assert link.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 40).result == ACCEPTED
    assert link.ep.mode == "TAKEOFF" and link.ep.intent().altitude == pytest.approx(40.0)
    link.heartbeat(lambda m: m.custom_mode == modes.PLANE_MODES["TAKEOFF"])
    link.run_until(lambda: link.ep.intent().kind == "hold")

    lat, lon, _ = frames.enu_to_geodetic(300.0, 200.0, 0.0, ORIGIN)
    link.client.mav.command_int_send(
        1,
        1,
        MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        MAV.MAV_CMD_DO_REPOSITION,
        0,
        0,
        -1,
        0,
        0,
        math.nan,
        round(lat * 1e7),
        round(lon * 1e7),
        60,
    )
    ack = link.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == MAV.MAV_CMD_DO_REPOSITION)
    assert ack.result == DENIED  # not in GUIDED and CHANGE_MODE not set
    link.client.mav.command_int_send(
        1,
        1,
        MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        MAV.MAV_CMD_DO_REPOSITION,
        0,
        0,
        18,
        1,
        0,
        math.nan,
        round(lat * 1e7),
        round(lon * 1e7),
        60,
    )
    ack = link.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == MAV.MAV_CMD_DO_REPOSITION)
    assert ack.result == ACCEPTED
    intent = link.ep.intent()
    assert intent.mode == "GUIDED" and intent.kind == "position" and intent.speed == pytest.approx(18.0)
    assert np.allclose(intent.target_enu, (300.0, 200.0, 60.0), atol=0.02)

    assert link.command(MAV.MAV_CMD_NAV_LAND).result == ACCEPTED
    assert link.ep.mode == "AUTO" and link.ep.intent().kind == "land"
    assert link.command(MAV.MAV_CMD_CONDITION_YAW, 90).result == UNSUPPORTED


# --------------------------------------------------------------------------
# Robustness
# --------------------------------------------------------------------------
def test_garbage_is_counted_and_never_breaks_the_link(links):
    link = links()
    link.ep.update_state(make_state((0.0, 0.0, 0.0)))
    link.connect()
    ep_addr = ("127.0.0.1", link.ep.port)
    peers = link.ep.peers
    packer = MAV.MAVLink(None, srcSystem=255, srcComponent=190)
    arm = packer.command_long_encode(1, 1, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(packer)
    bad_crc = bytearray(arm)
    bad_crc[-1] ^= 0xFF
    rng = random.Random(7)
    garbage = [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) for _ in range(40)]
    garbage += [arm[: len(arm) // 2], bytes(bad_crc), b"\xfd", b"\xfd\xff" + bytes(20), b"\xfe\x09", b""]
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for i, junk in enumerate(garbage):
            # From the client's own address and from a stranger: neither may break anything.
            (link.client.port if i % 2 else stranger).sendto(junk, ep_addr)
        link.settle(20)
    finally:
        stranger.close()
    stats = link.ep.stats()
    assert stats.datagrams_in >= len(garbage) and stats.parse_errors >= len(garbage) - 2
    assert not link.ep.armed  # the corrupted and the truncated arm commands were not executed
    assert link.ep.peers == peers  # garbage from a new address does not make it a client

    # A truncated frame does not spoil the next datagram, and garbage before a frame is skipped.
    link.client.port.sendto(arm[:10], ep_addr)
    link.client.mav.command_long_send(
        1, 1, MAV.MAV_CMD_REQUEST_MESSAGE, 0, MAV.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0
    )
    assert link.wait(lambda m: m.get_type() == "COMMAND_ACK").result == ACCEPTED
    link.client.port.sendto(b"\x00\x13garbage" + arm, ep_addr)
    assert link.wait(lambda m: m.get_type() == "COMMAND_ACK").command == MAV.MAV_CMD_COMPONENT_ARM_DISARM
    assert link.ep.armed
    assert link.ep.stats().handler_errors == 0 and link.ep.stats().messages_in["COMMAND_LONG"] == 2


def test_absurd_targets_speeds_and_non_finite_integer_params_are_refused(links):
    """Found by scripts/fault_campaign.py (issue 12): finite but absurd targets and speeds (takeoff to 1e30 m,
    DO_REPOSITION 10,000 km away, DO_CHANGE_SPEED 1e9 m/s, a setpoint 1e30 m away) became the intent the
    simulator flies, and NaN / inf where a command takes an integer raised inside the handler."""
    link = links("multirotor", initial_mode="GUIDED", initial_armed=True)
    link.ep.update_state(make_state((0.0, 0.0, 0.0)))
    link.connect()
    ep, nan, inf = link.ep, math.nan, math.inf
    far_lat = ORIGIN[0] - 90.0  # 10,000 km south
    for alt in (1e30, 1e6):
        assert link.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt).result == DENIED
    assert ep.intent().kind == "hold"
    assert link.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == ACCEPTED
    ep.update_state(make_state((0.0, 0.0, 10.0)))  # in the air
    link.settle(2)
    assert ep.intent().kind == "hold" and ep.intent().altitude == pytest.approx(10.0)
    reposition = MAV.MAV_CMD_DO_REPOSITION
    assert link.command(reposition, -1, 0, 0, nan, far_lat, ORIGIN[1], 10).result == DENIED
    assert link.command(reposition, -1, 0, 0, nan, ORIGIN[0], ORIGIN[1], 1e30).result == DENIED
    assert link.command(reposition, 1e9, 0, 0, nan, ORIGIN[0], ORIGIN[1], 10).result == DENIED
    assert link.command(MAV.MAV_CMD_DO_CHANGE_SPEED, 1, 1e9, -1).result == DENIED
    assert "above 150 m/s" in ep.stats().last_rejection
    assert ep.intent().kind == "hold" and ep.intent().speed is None
    assert link.command(MAV.MAV_CMD_DO_CHANGE_SPEED, 1, 12, -1).result == ACCEPTED
    assert link.command(reposition, 8, 0, 0, nan, ORIGIN[0] + 1e-3, ORIGIN[1], 10).result == ACCEPTED  # 111 m
    intent = ep.intent()
    assert intent.kind == "position" and intent.speed == 8.0 and 100.0 < intent.target_enu[1] < 120.0
    for bad in (nan, inf):
        assert link.command(MAV.MAV_CMD_DO_SET_MODE, bad, modes.COPTER_MODES["LAND"]).result == DENIED
        assert link.command(MAV.MAV_CMD_DO_SET_MODE, 1, bad).result == DENIED
        assert link.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, bad, 1e5).result == FAILED
        assert link.command(MAV.MAV_CMD_GET_MESSAGE_INTERVAL, bad).result == FAILED
    assert ep.stats().handler_errors == 0 and ep.mode == "GUIDED"

    # Setpoints beyond the limits: the vehicle stops and holds where it is (ArduCopter's answer to a bad one).
    local = link.client.mav.set_position_target_local_ned_send
    glob = link.client.mav.set_position_target_global_int_send
    lat, lon = round(ORIGIN[0] * 1e7), round(ORIGIN[1] * 1e7)
    both, yaw_rate = POS_ONLY & VEL_ONLY, VEL_ONLY & ~MAV.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    ned, body, rel, amsl = (MAV.MAV_FRAME_LOCAL_NED, MAV.MAV_FRAME_BODY_OFFSET_NED,
                            MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MAV.MAV_FRAME_GLOBAL_INT)  # fmt: skip
    bad_setpoints = [
        lambda: local(0, 1, 1, ned, POS_ONLY, 1e30, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0),
        lambda: local(0, 1, 1, ned, POS_ONLY, 1e7, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0),  # 10,000 km
        lambda: local(0, 1, 1, body, POS_ONLY, 0, 0, -1e30, 0, 0, 0, 0, 0, 0, 0, 0),
        lambda: local(0, 1, 1, ned, VEL_ONLY, 0, 0, 0, 500, 0, 0, 0, 0, 0, 0, 0),
        lambda: local(0, 1, 1, ned, both, 10, 0, -10, 1, 0, 0, 0, 0, 0, 0, 0),  # sane: a position
        lambda: local(0, 1, 1, ned, yaw_rate, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1e30),
        lambda: glob(0, 1, 1, rel, POS_ONLY, lat, lon, 1e30, 0, 0, 0, 0, 0, 0, 0, 0),
        lambda: glob(0, 1, 1, amsl, POS_ONLY, round(far_lat * 1e7), lon, 500, 0, 0, 0, 0, 0, 0, 0, 0),
    ]
    for i, send in enumerate(bad_setpoints):
        rejected = ep.stats().setpoints_rejected
        send()
        link.settle(10)
        intent = ep.intent()
        if i == 4:
            assert intent.kind == "position" and np.allclose(intent.target_enu, (0.0, 10.0, 10.0))
            continue
        assert ep.stats().setpoints_rejected == rejected + 1, i
        assert intent.kind == "hold" and np.allclose(intent.target_enu, (0.0, 0.0, 10.0)), (i, intent)
    assert ep.stats().handler_errors == 0


def test_remote_destination_gets_heartbeats_without_sending_first(links):
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.05)
    try:
        link = links(system_id=9, remote=gcs.getsockname())
        parser = MAV.MAVLink(None)
        deadline = time.monotonic() + 3.0
        got = None
        while got is None and time.monotonic() < deadline:
            link.step()
            try:
                data = gcs.recv(65535)
            except TimeoutError:
                continue
            got = next((m for m in parser.parse_buffer(data) or [] if m.get_type() == "HEARTBEAT"), None)
        assert got is not None and got.get_srcSystem() == 9
    finally:
        gcs.close()


def test_parameters_and_mission_count_answer_a_gcs(links):
    link = links("fixed_wing", system_id=5)
    link.connect()
    link.client.mav.param_request_list_send(5, 1)
    names = set()
    for _ in range(3):
        pv = link.wait(lambda m: m.get_type() == "PARAM_VALUE")
        names.add(pv.param_id)
        assert pv.param_count == 3
    assert names == {"SYSID_THISMAV", "ALT_HOLD_RTL", "TKOFF_ALT"}
    link.client.mav.mission_request_list_send(5, 1)
    assert link.wait(lambda m: m.get_type() == "MISSION_COUNT").count == 0


@pytest.mark.parametrize("vehicle_type", ["multirotor", "fixed_wing"])
def test_sys_status_geofence_bits_as_ardupilot_without_a_fence(links, vehicle_type):
    """Not present, not enabled, healthy: MAVProxy's fence module announces a breach when health is clear."""
    link = links(vehicle_type, sim=KinematicSim((0.0, 0.0, 50.0)))
    link.connect()
    link.client.mav.request_data_stream_send(1, 1, MAV.MAV_DATA_STREAM_EXTENDED_STATUS, 5, 1)
    for _ in range(3):
        s = link.wait(lambda m: m.get_type() == "SYS_STATUS")
        fence = MAV.MAV_SYS_STATUS_GEOFENCE
        assert not s.onboard_control_sensors_present & fence
        assert not s.onboard_control_sensors_enabled & fence
        assert s.onboard_control_sensors_health & fence


def test_mavlink_ftp_is_refused_at_once_with_a_nak(links):
    link = links("fixed_wing")
    link.connect()
    for seq, opcode, error in ((7, 4, 10), (8, 3, 10), (9, 5, 7)):  # OpenFileRO, ListDirectory, ReadFile
        req = seq.to_bytes(2, "little") + bytes([0, opcode, 0, 0, 0, 0]) + bytes(4) + b"@PARAM/param.pck"
        link.client.mav.file_transfer_protocol_send(0, 1, 1, req.ljust(251, b"\0"))
        m = link.wait(lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL", timeout=2.0)
        p = bytes(m.payload)
        assert int.from_bytes(p[0:2], "little") == seq + 1
        assert (p[3], p[4], p[5], p[12]) == (129, 1, opcode, error)  # NAK, size 1, request opcode, error
        assert m.target_system == 255 and m.target_component == 190
    assert link.ep.stats().ftp_refused == 3


def test_mode_tables_agree_with_pymavlink():
    for number, name in mavutil.mode_mapping_acm.items():
        if name in modes.COPTER_MODES:
            assert modes.COPTER_MODES[name] == number
    assert all(mavutil.mode_mapping_acm[n] == name for name, n in modes.COPTER_MODES.items())
    assert all(mavutil.mode_mapping_apm[n] == name for name, n in modes.PLANE_MODES.items())
    for name, (_, main, sub) in mavutil.px4_map.items():
        assert modes.PX4_MODES[name] == modes.px4_custom_mode(main, sub)
        assert modes.px4_mode_name(modes.PX4_MODES[name]) == name
        assert modes.px4_main_sub(modes.PX4_MODES[name]) == (main, sub)
    assert modes.ardupilot_mode_name("multirotor", 12) is None
    with pytest.raises(KeyError):
        modes.ardupilot_mode_number("fixed_wing", "POSHOLD")


def test_intent_is_frozen_and_compares_by_value():
    a = VehicleIntent(True, "GUIDED", "position", target_enu=[1, 2, 3], altitude=3)
    b = VehicleIntent(True, "GUIDED", "position", target_enu=np.array([1.0, 2.0, 3.0]), altitude=3.0)
    assert a == b and a != VehicleIntent(True, "GUIDED", "position", target_enu=[1, 2, 4], altitude=3)
    with pytest.raises(ValueError):
        a.target_enu[0] = 5.0
    with pytest.raises(ValueError):
        VehicleIntent(True, "GUIDED", "orbit")
