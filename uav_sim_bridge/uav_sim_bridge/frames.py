"""Frame conventions and conversions shared by the simulation bridge.

Conventions (ROS REP 103 / REP 105):

* Map frame **ENU**: x east, y north, z up, metres relative to a geodetic
  origin ``(lat0 [deg], lon0 [deg], h0 [m])``.
* Body frame **FLU**: x forward, y left, z up.
* Aerospace frames used internally by JSBSim: local **NED** (north, east,
  down) and body **FRD** (forward, right, down).
* ENU yaw: rad, counter-clockwise from east.  NED heading (JSBSim ``psi``):
  rad, clockwise from north.  ``yaw_enu = pi/2 - psi_ned``.
* Euler angles are intrinsic Z-Y-X (yaw, pitch, roll).  Because the FLU
  y-axis points left, a positive FLU/ENU *pitch* is nose **down**
  (``pitch_flu = -theta_frd``); roll has the same sign in both conventions.
* Quaternions are returned in ROS order ``[x, y, z, w]``.

Geodesy uses :mod:`pymap3d` (WGS-84 ellipsoid, ellipsoidal heights); the
axis swaps are plain numpy.  Every function is pure and accepts scalars or
array-likes whose last axis has length 3 where a vector is expected.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pymap3d

FT_TO_M: float = 0.3048
"""Exact international foot, metres per foot."""
M_TO_FT: float = 1.0 / FT_TO_M

# Axis-swap matrices (each is its own inverse).
_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_FLU_FRD = np.diag([1.0, -1.0, -1.0])

Origin = tuple[float, float, float]
"""Geodetic origin ``(lat0 deg, lon0 deg, h0 m above the WGS-84 ellipsoid)``."""


# --------------------------------------------------------------------------
# Angles
# --------------------------------------------------------------------------
def wrap_pi(angle: float) -> float:
    """Wrap an angle to ``[-pi, pi)`` (rad): MAVLink's range for yaw (ATTITUDE), unlike the (-pi, pi] of
    `uav_team_common.geometry.wrap_pi` that the ROS side uses."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def wrap_2pi(angle: float) -> float:
    """Wrap an angle to ``[0, 2 pi)`` (rad)."""
    return angle % (2.0 * math.pi)


def yaw_enu_to_heading_ned(yaw_enu: float) -> float:
    """ENU yaw (CCW from east) -> NED heading psi (CW from north) in [0, 2pi)."""
    return wrap_2pi(0.5 * math.pi - yaw_enu)


def heading_ned_to_yaw_enu(heading_ned: float) -> float:
    """NED heading psi (CW from north) -> ENU yaw (CCW from east) in [-pi, pi)."""
    return wrap_pi(0.5 * math.pi - heading_ned)


# --------------------------------------------------------------------------
# Vector axis swaps
# --------------------------------------------------------------------------
def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """Re-express a vector (or stack of vectors, last axis 3) from ENU in NED."""
    return np.asarray(v, dtype=float) @ _ENU_NED.T


def ned_to_enu(v: np.ndarray) -> np.ndarray:
    """Re-express a vector (or stack of vectors, last axis 3) from NED in ENU."""
    return np.asarray(v, dtype=float) @ _ENU_NED.T


def frd_to_flu(v: np.ndarray) -> np.ndarray:
    """Body FRD -> body FLU (also for angular rates: ``(p, q, r) -> (p, -q, -r)``)."""
    return np.asarray(v, dtype=float) @ _FLU_FRD.T


def flu_to_frd(v: np.ndarray) -> np.ndarray:
    """Body FLU -> body FRD (also for angular rates)."""
    return np.asarray(v, dtype=float) @ _FLU_FRD.T


# --------------------------------------------------------------------------
# Attitude
# --------------------------------------------------------------------------
def rotation_matrix_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Body-to-world rotation ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (intrinsic ZYX).

    Valid for either pairing (NED world / FRD body with JSBSim's phi, theta,
    psi, or ENU world / FLU body with REP 103 roll, pitch, yaw).
    """
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def euler_from_rotation_matrix(rot: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rotation_matrix_from_euler`: ``[roll, pitch, yaw]`` (rad)."""
    r = np.asarray(rot, dtype=float)
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    yaw = math.atan2(r[1, 0], r[0, 0])
    return np.array([roll, pitch, yaw])


def euler_ned_frd_to_enu_flu(phi: float, theta: float, psi: float) -> np.ndarray:
    """Aerospace Euler angles (FRD body in NED) -> REP 103 ``[roll, pitch, yaw]``
    of the FLU body in ENU.

    Closed form: ``roll = phi``, ``pitch = -theta``, ``yaw = pi/2 - psi``
    (yaw wrapped to [-pi, pi)).
    """
    return np.array([wrap_pi(phi), -theta, heading_ned_to_yaw_enu(psi)])


def euler_enu_flu_to_ned_frd(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Inverse of :func:`euler_ned_frd_to_enu_flu`: ``[phi, theta, psi]``, psi in [0, 2pi)."""
    return np.array([wrap_pi(roll), -pitch, yaw_enu_to_heading_ned(yaw)])


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion ``[x, y, z, w]`` (ROS order) of intrinsic ZYX Euler angles."""
    return np.array(quaternion_tuple_from_euler(roll, pitch, yaw))


def quaternion_tuple_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """:func:`quaternion_from_euler` as a tuple of floats (scalar inputs; for message-building hot paths)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def euler_from_quaternion(q: np.ndarray) -> np.ndarray:
    """``[roll, pitch, yaw]`` (intrinsic ZYX) of a quaternion ``[x, y, z, w]``."""
    x, y, z, w = (float(c) for c in np.asarray(q, dtype=float) / np.linalg.norm(q))
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def quaternion_multiply(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Hamilton product ``q1 * q2`` of quaternions in ``[x, y, z, w]`` order."""
    x1, y1, z1, w1 = np.asarray(q1, dtype=float)
    x2, y2, z2, w2 = np.asarray(q2, dtype=float)
    return np.array(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ]
    )


def quaternion_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vector ``v`` by unit quaternion ``q`` ``[x, y, z, w]`` (body -> world)."""
    qv = np.asarray(q, dtype=float)
    u, w = qv[:3], qv[3]
    vv = np.asarray(v, dtype=float)
    t = 2.0 * np.cross(u, vv)
    return vv + w * t + np.cross(u, t)


# --------------------------------------------------------------------------
# Geodesy (pymap3d, WGS-84)
# --------------------------------------------------------------------------
_WGS84_A = 6378137.0  # m, semi-major axis (pymap3d's "wgs84")
_WGS84_B = 6356752.31424518  # m, semi-minor axis


def _geodetic_to_ecef(lat: float, lon: float, alt: float) -> tuple[float, float, float]:
    """pymap3d.geodetic2ecef (WGS-84, degrees) in scalar math, same formula and operation order."""
    lat, lon = math.radians(lat), math.radians(lon)
    cl, sl = math.cos(lat), math.sin(lat)
    n = _WGS84_A**2 / math.hypot(_WGS84_A * cl, _WGS84_B * sl)
    return (n + alt) * cl * math.cos(lon), (n + alt) * cl * math.sin(lon), (n * (_WGS84_B / _WGS84_A) ** 2 + alt) * sl


@functools.lru_cache(maxsize=64)
def _enu_frame(lat0: float, lon0: float, h0: float) -> tuple[float, ...]:
    """ECEF of the origin and the sines / cosines of its latitude and longitude."""
    la, lo = math.radians(lat0), math.radians(lon0)
    return (*_geodetic_to_ecef(lat0, lon0, h0), math.sin(la), math.cos(la), math.sin(lo), math.cos(lo))


def geodetic_to_enu(lat: float, lon: float, alt: float, origin: Origin) -> np.ndarray:
    """Geodetic ``(deg, deg, m)`` -> ENU ``[x, y, z]`` metres about ``origin`` (scalars).

    pymap3d.geodetic2enu's algorithm (ECEF difference rotated into the origin's
    ENU axes) in plain float math with the origin's terms cached: it runs on
    every state read, where pymap3d costs ~7x more per call; agrees with pymap3d
    to a few nanometres (tests/unit/uav_sim_bridge/test_mavlink_frames.py).
    """
    x0, y0, z0, slat, clat, slon, clon = _enu_frame(float(origin[0]), float(origin[1]), float(origin[2]))
    x, y, z = _geodetic_to_ecef(float(lat), float(lon), float(alt))
    u, v, w = x - x0, y - y0, z - z0
    t = clon * u + slon * v
    return np.array([-slon * u + clon * v, -slat * t + clat * w, clat * t + slat * w])


def enu_to_geodetic(x: float, y: float, z: float, origin: Origin) -> tuple[float, float, float]:
    """ENU metres about ``origin`` -> geodetic ``(lat deg, lon deg, alt m)``."""
    lat0, lon0, h0 = origin
    lat, lon, alt = pymap3d.enu2geodetic(x, y, z, lat0, lon0, h0)
    return float(lat), float(lon), float(alt)


# --------------------------------------------------------------------------
# MAVLink side (mavlink_bridge, the simulator's MAVLink endpoint)
# --------------------------------------------------------------------------
# MAVLink's global messages carry latitude / longitude as int32 degrees * 1e7 and
# altitudes in mm (GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION) or as float metres
# (SET_POSITION_TARGET_GLOBAL_INT.alt); local ones are NED metres about the
# autopilot's EKF origin; attitude is the FRD body in NED. The map frame's origin
# altitude must be in the autopilot's altitude reference (AMSL for ArduPilot / PX4
# telemetry; the simulator's endpoint reports WGS-84 heights, matching its scenario
# origin): pymap3d treats both alike, which over a few km is exact to well below the
# GPS noise because the geoid undulation is nearly constant there.
_INT32_MAX = 2**31 - 1


def degrees_to_e7(deg: float) -> int:
    """Degrees -> MAVLink int32 degrees * 1e7 (rounded; ValueError if not finite or out of range)."""
    if not math.isfinite(deg) or abs(deg) > 180.0:
        raise ValueError(f"not a latitude / longitude in degrees: {deg!r}")
    return round(deg * 1e7)


def global_int_to_enu(lat_e7: int, lon_e7: int, alt_mm: int, origin: Origin) -> np.ndarray:
    """MAVLink global position (1e7 deg, 1e7 deg, mm) -> ENU ``[x, y, z]`` m about ``origin``."""
    return geodetic_to_enu(lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3, origin)


def enu_to_global_int(enu: np.ndarray, origin: Origin) -> tuple[int, int, float]:
    """ENU point about ``origin`` -> ``(lat 1e7 deg, lon 1e7 deg, alt m)`` as SET_POSITION_TARGET_GLOBAL_INT wants."""
    x, y, z = (float(c) for c in np.asarray(enu, dtype=float).reshape(3))
    lat, lon, alt = enu_to_geodetic(x, y, z, origin)
    return degrees_to_e7(lat), degrees_to_e7(lon), float(alt)


def yaw_rate_enu_to_ned(yaw_rate_enu: float) -> float:
    """ENU yaw rate (rad/s, > 0 turns left / CCW seen from above) -> NED yaw rate (> 0 turns right)."""
    return -float(yaw_rate_enu)


def mavlink_yaw_from_enu(yaw_enu: float) -> float:
    """ENU yaw -> the ``yaw`` of a MAVLink setpoint: NED heading in ``[-pi, pi)`` (PX4 wants that range)."""
    return wrap_pi(0.5 * math.pi - yaw_enu)


def attitude_to_enu_flu(phi: float, theta: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
    """MAVLink ATTITUDE angles (FRD body in NED, rad) -> (REP 103 ``[roll, pitch, yaw]``, quaternion ``[x, y, z, w]``)."""
    rpy = euler_ned_frd_to_enu_flu(phi, theta, psi)
    return rpy, quaternion_from_euler(*(float(a) for a in rpy))


def quaternion_rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate ``v`` by the inverse of unit quaternion ``q`` ``[x, y, z, w]`` (world -> body)."""
    qv = np.asarray(q, dtype=float)
    return quaternion_rotate(np.array([-qv[0], -qv[1], -qv[2], qv[3]]), v)


def point_along_heading(x: float, y: float, yaw_enu: float, distance: float) -> tuple[float, float]:
    """The ENU point ``distance`` m ahead of ``(x, y)`` along ENU yaw ``yaw_enu``."""
    return x + distance * math.cos(yaw_enu), y + distance * math.sin(yaw_enu)
