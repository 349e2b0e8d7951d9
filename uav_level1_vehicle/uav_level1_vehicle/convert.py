"""Message <-> core conversions of level 1 (the edge of the functional core)."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from nav_msgs.msg import Odometry

from uav_level1_vehicle.core.estimate import Estimate, RawState, rotate
from uav_team_msgs.msg import VehicleState


def stamp_to_s(stamp: TimeMsg) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def s_to_stamp(t: float) -> TimeMsg:
    sec = math.floor(t)
    return TimeMsg(sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def raw_from_odom(msg: Odometry, airspeed: float = float("nan")) -> RawState:
    """Odometry (pose in map ENU, twist in base_link FLU, as nav_msgs specifies) -> RawState."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    quat = np.array([q.x, q.y, q.z, q.w])
    return RawState(
        t=stamp_to_s(msg.header.stamp),
        position=np.array([p.x, p.y, p.z]),
        velocity=rotate(quat, np.array([v.x, v.y, v.z])),
        quaternion=quat,
        body_rates=np.array([w.x, w.y, w.z]),
        airspeed=airspeed,
    )


def state_msg(vehicle_id: str, est: Estimate, stamp: TimeMsg, gps_valid: bool = True) -> VehicleState:
    m = VehicleState()
    m.header.stamp = stamp
    m.header.frame_id = "map"
    m.vehicle_id = vehicle_id
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(x) for x in est.position)
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = (float(x) for x in est.quaternion)
    m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = (float(x) for x in est.velocity)
    m.twist.angular.x, m.twist.angular.y, m.twist.angular.z = (float(x) for x in est.body_rates)
    m.yaw = float(est.yaw)
    m.course = float(est.course)
    m.airspeed = float(est.airspeed)
    m.groundspeed = float(est.groundspeed)
    var = float(est.position_variance)
    m.position_covariance = [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var]
    m.gps_valid = gps_valid
    return m


def state_position(m: VehicleState) -> np.ndarray:
    p = m.pose.position
    return np.array([p.x, p.y, p.z])


def state_velocity(m: VehicleState) -> np.ndarray:
    v = m.twist.linear
    return np.array([v.x, v.y, v.z])


G = 9.80665  # m/s^2


def state_turn_rate(m: VehicleState, min_speed: float = 3.0) -> float:
    """Course rate of a coordinated turn, rad/s CCW: -g tan(roll) / V (FLU roll > 0 = right wing down).

    V is the true airspeed if known, else the ground speed. The relation holds for a fixed wing in a
    coordinated turn and, roughly, for a multirotor turning while it flies forward (it tilts into the
    turn). It is what a trajectory predictor needs: the gyros' yaw rate carries the Dutch-roll
    oscillation of a small flying wing (+/-0.1 rad/s on the Zagi), which the track does not follow, and
    differentiated velocities carry the estimate's noise. NaN below `min_speed` (hovering: no course)
    or beyond 80 deg of bank.
    """
    o = m.pose.orientation
    roll = math.atan2(2.0 * (o.w * o.x + o.y * o.z), 1.0 - 2.0 * (o.x * o.x + o.y * o.y))
    v = m.airspeed if math.isfinite(m.airspeed) and m.airspeed > 0.0 else m.groundspeed
    if not (math.isfinite(roll) and math.isfinite(v)) or v < min_speed or abs(roll) > math.radians(80.0):
        return math.nan
    return -G * math.tan(roll) / v


def state_is_finite(m: VehicleState) -> bool:
    vals = (*state_position(m), *state_velocity(m), m.yaw)
    return all(math.isfinite(x) for x in vals)
