"""AutopilotSetpoint -> MAVLink mapping of mavlink_bridge, and the COMMAND_ACK / retry state machine."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from uav_sim_bridge import frames
from uav_sim_bridge import mavlink_link as core
from uav_sim_bridge.mavlink_link import Command, CommandManager, MappingContext, Setpoint, map_setpoint

ORIGIN = (47.397742, 8.545594, 488.0)
T = (1, 1)


def ctx(flavour=core.ARDUPILOT, vclass=core.MULTIROTOR, position=(0.0, 0.0, 30.0), **kw) -> MappingContext:
    return MappingContext(
        flavour, vclass, ORIGIN, T, 1234, None if position is None else np.array(position, dtype=float), **kw
    )


def enu_of(msg) -> np.ndarray:
    return frames.global_int_to_enu(msg.lat_int, msg.lon_int, round(msg.alt * 1000), ORIGIN)


# ------------------------------------------------------------------ setpoint validation
@pytest.mark.parametrize(
    ("sp", "reason"),
    [
        (Setpoint(99), "unknown mode 99"),
        (Setpoint(core.POSITION, position=(1.0, math.nan, 3.0)), "POSITION needs a finite position"),
        (Setpoint(core.VELOCITY), "VELOCITY needs a finite velocity"),
        (Setpoint(core.VELOCITY, velocity=(300.0, 0.0, 0.0)), "above 150 m/s"),
        (Setpoint(core.HEADING_ALT_SPEED, yaw=0.0, altitude=50.0), "needs finite airspeed"),
        (Setpoint(core.HEADING_ALT_SPEED, yaw=0.0, altitude=50.0, airspeed=-1.0), "airspeed -1.0 m/s is not in"),
        (Setpoint(core.TAKEOFF), "TAKEOFF needs a finite position.z"),
        (Setpoint(core.POSITION, position=(0.0, 0.0, 10.0), airspeed=-3.0), "speed -3.0 m/s"),
    ],
)
def test_unusable_setpoints_are_refused_with_the_reason(sp, reason):
    assert reason in core.setpoint_problem(sp)


def test_usable_setpoints_pass_and_takeoff_takes_z_from_position_or_altitude():
    for sp in (
        Setpoint(core.HOLD),
        Setpoint(core.LAND),
        Setpoint(core.RETURN),
        Setpoint(core.TAKEOFF, position=(math.nan, math.nan, 30.0)),
        Setpoint(core.TAKEOFF, altitude=25.0),
        Setpoint(core.POSITION, position=(200.0, 0.0, 30.0)),
        Setpoint(core.VELOCITY, velocity=(1.0, 2.0, 0.5)),
        Setpoint(core.HEADING_ALT_SPEED, yaw=1.0, altitude=100.0, airspeed=15.0),
    ):
        assert core.setpoint_problem(sp) == ""
    assert Setpoint(core.TAKEOFF, position=(0.0, 0.0, 30.0), altitude=5.0).takeoff_altitude == 30.0
    assert Setpoint(core.TAKEOFF, altitude=5.0).takeoff_altitude == 5.0


# ------------------------------------------------------------------ mapping
def test_position_is_a_global_int_target_of_the_enu_point_position_bits_only():
    out = map_setpoint(Setpoint(core.POSITION, position=(200.0, -50.0, 30.0)), ctx())
    m = out.message
    assert m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT" and (m.target_system, m.target_component) == T
    assert m.coordinate_frame == mav.MAV_FRAME_GLOBAL_INT
    assert m.type_mask == core.POSITION_MASK == 0b0000_1101_1111_1000
    assert enu_of(m) == pytest.approx([200.0, -50.0, 30.0], abs=0.02)
    assert m.alt == pytest.approx(ORIGIN[2] + 30.0, abs=0.01)  # altitude in the origin's reference
    assert out.speed is None and out.reposition is None


def test_position_with_yaw_and_speed_uses_the_yaw_bit_and_asks_for_the_speed():
    out = map_setpoint(Setpoint(core.POSITION, position=(0.0, 10.0, 5.0), yaw=math.pi / 2, airspeed=7.0), ctx())
    m = out.message
    assert not m.type_mask & mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    assert m.type_mask & mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    assert m.yaw == pytest.approx(0.0)  # ENU north = NED heading 0
    assert out.speed == 7.0


def test_velocity_is_a_local_ned_velocity_target_with_yaw_or_yaw_rate():
    out = map_setpoint(Setpoint(core.VELOCITY, velocity=(3.0, 4.0, 1.0)), ctx())
    m = out.message
    assert m.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and m.coordinate_frame == mav.MAV_FRAME_LOCAL_NED
    assert m.type_mask == core.VELOCITY_MASK == 0b0000_1101_1100_0111
    assert (m.vx, m.vy, m.vz) == pytest.approx((4.0, 3.0, -1.0))  # north, east, down
    m2 = map_setpoint(Setpoint(core.VELOCITY, velocity=(1.0, 0.0, 0.0), yaw_rate=0.2), ctx()).message
    assert not m2.type_mask & mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    assert m2.type_mask & mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE and m2.yaw_rate == pytest.approx(-0.2)
    m3 = map_setpoint(Setpoint(core.VELOCITY, velocity=(1.0, 0.0, 0.0), yaw=0.0, yaw_rate=0.2), ctx()).message
    assert not m3.type_mask & mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE and m3.yaw == pytest.approx(math.pi / 2)
    assert m3.type_mask & mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE  # yaw wins over yaw rate


def test_copter_heading_alt_speed_flies_along_the_heading_and_climbs_towards_the_altitude():
    sp = Setpoint(core.HEADING_ALT_SPEED, yaw=math.pi / 2, altitude=40.0, airspeed=8.0)  # north at 8 m/s
    m = map_setpoint(sp, ctx(position=(0.0, 0.0, 30.0), climb_gain=0.5, max_climb=3.0)).message
    assert (m.vx, m.vy) == pytest.approx((8.0, 0.0), abs=1e-9)
    assert m.vz == pytest.approx(-3.0)  # 10 m low: 5 m/s wanted, clamped to 3 m/s, up = -down
    m = map_setpoint(sp, ctx(position=(0.0, 0.0, 39.0))).message
    assert m.vz == pytest.approx(-0.5)
    assert m.yaw == pytest.approx(0.0) and not m.type_mask & mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    assert map_setpoint(sp, ctx(position=None)).message.vz == 0.0  # no altitude known: level


def test_plane_heading_alt_speed_is_a_guided_point_ahead_and_a_speed_change():
    sp = Setpoint(core.HEADING_ALT_SPEED, yaw=0.0, altitude=120.0, airspeed=18.0)  # east
    out = map_setpoint(sp, ctx(vclass=core.FIXED_WING, position=(100.0, 50.0, 100.0), lookahead=300.0))
    assert out.message is None and out.speed == 18.0
    assert out.reposition == pytest.approx([400.0, 50.0, 120.0])
    px4 = map_setpoint(sp, ctx(flavour=core.PX4, vclass=core.FIXED_WING, position=(100.0, 50.0, 100.0)))
    assert px4.message.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"
    assert enu_of(px4.message) == pytest.approx([400.0, 50.0, 120.0], abs=0.05)


def test_plane_velocity_becomes_heading_and_speed():
    sp = Setpoint(core.VELOCITY, velocity=(0.0, 15.0, 1.0))  # north at 15 m/s, climbing 1 m/s
    out = map_setpoint(sp, ctx(vclass=core.FIXED_WING, position=(0.0, 0.0, 100.0), lookahead=200.0, climb_horizon=5.0))
    assert out.reposition == pytest.approx([0.0, 200.0, 105.0], abs=1e-9) and out.speed == pytest.approx(15.0)


def test_hold_is_a_position_target_at_the_hold_point_or_a_stop():
    out = map_setpoint(Setpoint(core.HOLD), ctx(), hold_point=np.array([5.0, 6.0, 30.0]))
    assert enu_of(out.message) == pytest.approx([5.0, 6.0, 30.0], abs=0.02)
    stop = map_setpoint(Setpoint(core.HOLD), ctx(), hold_point=None).message
    assert stop.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and (stop.vx, stop.vy, stop.vz) == (0, 0, 0)
    with pytest.raises(ValueError):
        map_setpoint(Setpoint(core.LAND), ctx())


def test_mode_numbers_for_both_autopilots():
    assert core.set_mode_params(core.ARDUPILOT, core.MULTIROTOR, "GUIDED")[:2] == (1.0, 4.0)
    assert core.set_mode_params(core.ARDUPILOT, core.FIXED_WING, "GUIDED")[:2] == (1.0, 15.0)
    assert core.set_mode_params(core.PX4, core.MULTIROTOR, "OFFBOARD")[:3] == (1.0, 6.0, 0.0)
    assert core.set_mode_params(core.PX4, core.MULTIROTOR, "LOITER")[:3] == (1.0, 4.0, 3.0)
    assert core.guided_mode(core.PX4) == "OFFBOARD" and core.guided_mode(core.ARDUPILOT) == "GUIDED"
    assert core.hold_mode(core.ARDUPILOT, core.MULTIROTOR) == "BRAKE"
    assert core.hold_mode(core.ARDUPILOT, core.FIXED_WING) == core.hold_mode(core.PX4, core.MULTIROTOR) == "LOITER"
    assert core.autopilot_mode_name(core.PX4, core.MULTIROTOR, 6 << 16, 1) == "OFFBOARD"
    assert core.autopilot_mode_name(core.ARDUPILOT, core.MULTIROTOR, 4, 1) == "GUIDED"
    assert core.autopilot_mode_name(core.ARDUPILOT, core.MULTIROTOR, 99, 1) == "MODE_99"
    assert core.vehicle_class_of(mav.MAV_TYPE_HEXAROTOR) == core.MULTIROTOR
    assert core.vehicle_class_of(mav.MAV_TYPE_VTOL_TILTROTOR) == core.FIXED_WING
    assert core.vehicle_class_of(mav.MAV_TYPE_GROUND_ROVER) == ""


# ------------------------------------------------------------------ commands and ACKs
def cmd(command=400, tag="", retries=None, done=None):
    return Command(command, (1.0, 0, 0, 0, 0, 0, 0), f"cmd {command}", tag=tag, retries=retries, on_done=done)


def test_a_command_is_sent_once_and_finished_by_its_ack():
    results = []
    m = CommandManager(timeout=1.0, retries=3)
    m.submit(cmd(done=lambda c, r: results.append((c.command, r, c.attempts))))
    assert [c.attempts for c in m.due(0.0)] == [1]
    assert m.due(0.5) == []  # nothing to resend before the timeout
    m.on_ack(400, mav.MAV_RESULT_ACCEPTED, 0.6)
    assert results == [(400, mav.MAV_RESULT_ACCEPTED, 1)] and m.pending() == 0
    assert m.on_ack(400, mav.MAV_RESULT_ACCEPTED, 0.7) is None and m.unexpected_acks == 1


def test_an_unanswered_command_is_resent_with_growing_confirmation_then_times_out():
    results = []
    m = CommandManager(timeout=1.0, retries=2)
    m.submit(cmd(done=lambda c, r: results.append(r)))
    sends = [(t, [c.attempts for c in m.due(t)]) for t in (0.0, 0.9, 1.0, 2.0, 3.0, 4.0)]
    assert sends == [(0.0, [1]), (0.9, []), (1.0, [2]), (2.0, [3]), (3.0, []), (4.0, [])]
    assert results == [core.TIMEOUT] and m.timeouts == 1 and m.resent == 2 and m.pending() == 0


def test_refusals_end_a_command_and_in_progress_extends_the_wait():
    results = []
    m = CommandManager(timeout=1.0, retries=3, in_progress_timeout=10.0)
    m.submit(cmd(22, done=lambda c, r: results.append(r)))
    m.due(0.0)
    m.on_ack(22, core.IN_PROGRESS, 0.5)
    assert m.due(5.0) == []  # still in progress: no resend
    m.on_ack(22, mav.MAV_RESULT_FAILED, 6.0)
    assert results == [mav.MAV_RESULT_FAILED] and m.refused == 1


def test_temporarily_rejected_is_retried():
    results = []
    m = CommandManager(timeout=1.0, retries=1)
    m.submit(cmd(done=lambda c, r: results.append(r)))
    m.due(0.0)
    m.on_ack(400, mav.MAV_RESULT_TEMPORARILY_REJECTED, 0.1)
    assert results == [] and [c.attempts for c in m.due(1.1)] == [2]
    m.on_ack(400, mav.MAV_RESULT_TEMPORARILY_REJECTED, 1.2)  # out of retries: final
    assert results == [mav.MAV_RESULT_TEMPORARILY_REJECTED]


def test_one_command_per_id_is_outstanding_others_run_in_parallel():
    m = CommandManager(timeout=1.0, retries=0)
    a, b, c = m.submit(cmd(511)), m.submit(cmd(511)), m.submit(cmd(176))
    assert m.due(0.0) == [a, c]  # b waits: an ACK only names the command id
    m.on_ack(511, mav.MAV_RESULT_ACCEPTED, 0.1)
    assert m.due(0.2) == [b]


def test_cancelled_commands_are_not_resent_and_report_nothing():
    results = []
    m = CommandManager(timeout=1.0, retries=3)
    m.submit(cmd(400, tag="plan", done=lambda c, r: results.append(r)))
    m.submit(cmd(400, tag="plan", done=lambda c, r: results.append(r)))
    m.due(0.0)
    assert m.cancel("plan") == 2 and m.pending("plan") == 0
    assert m.due(1.5) == []
    m.submit(cmd(400, tag="other"))
    assert [x.tag for x in m.due(1.6)] == ["other"]
    assert results == []
