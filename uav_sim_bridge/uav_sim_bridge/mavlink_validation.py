"""Physical-range checks of the MAVLink fields that reach ROS or a vehicle (no ROS, no I/O).

An autopilot, a radio or an attacker on the link can send any bit pattern a frame's CRC
accepts: NaN and infinite angles, latitude 200 degrees, 1e9 m/s, or (ArduPilot before its
EKF has an origin) a position a few metres from latitude 0, longitude 0 - thousands of
kilometres from the map. :func:`frame_problem` says what is wrong with a received frame
('' if nothing); the link drops such a frame whole (nothing of it reaches its telemetry),
counts it and logs the reason. :func:`sanitize` makes autopilot text safe for a log line.

The limits are physical, not the envelope of one airframe: anything outside them is a unit
error, a corrupt frame or a lie, never a state to act on.
"""

from __future__ import annotations

import math
from typing import Any

from uav_sim_bridge import frames

MAX_SPEED = 150.0  # m/s, any velocity component or airspeed
MAX_RATE = 50.0  # rad/s, body rates
MIN_ALT, MAX_ALT = -1000.0, 30000.0  # m AMSL (and relative to home: +-MAX_ALT)
MAX_ORIGIN_DISTANCE = 100e3  # m: a position farther from the map origin is not this team's
_EPS = 1e-3


def _finite(*xs: float) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)


def position_problem(
    lat_e7: int, lon_e7: int, alt_mm: int | None, origin: frames.Origin, max_distance: float = MAX_ORIGIN_DISTANCE
) -> str:
    """'' if a (lat, lon, alt) in MAVLink's integer units is on Earth and within ``max_distance`` of the origin."""
    lat, lon = lat_e7 * 1e-7, lon_e7 * 1e-7
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return f"latitude {lat:.7f}, longitude {lon:.7f} deg are not on Earth"
    alt = 0.0 if alt_mm is None else alt_mm * 1e-3
    if not MIN_ALT <= alt <= MAX_ALT:
        return f"altitude {alt:.1f} m is outside [{MIN_ALT:g}, {MAX_ALT:g}] m"
    e = frames.geodetic_to_enu(lat, lon, origin[2] if alt_mm is None else alt, origin)
    d = math.hypot(float(e[0]), float(e[1]))
    if d > max_distance:
        return (
            f"({lat:.7f}, {lon:.7f}) is {d / 1000.0:.0f} km from the map origin (more than {max_distance / 1000.0:g} km: "
            "the autopilot has no position yet, or origin_* is not the mission's)"
        )
    return ""


def _speeds(name: str, values: tuple[float, ...], limit: float = MAX_SPEED) -> str:
    if not _finite(*values):
        return f"{name} {values} is not finite"
    bad = [v for v in values if abs(v) > limit]
    return f"{name} {values} beyond {limit:g}" if bad else ""


def frame_problem(msg: Any, origin: frames.Origin, max_distance: float = MAX_ORIGIN_DISTANCE) -> str:
    """'' if the frame's fields the bridge uses are within physical ranges, else what is wrong."""
    t = msg.get_type()
    if t == "GLOBAL_POSITION_INT":
        why = position_problem(msg.lat, msg.lon, msg.alt, origin, max_distance)
        if why:
            return why
        if not -MAX_ALT * 1000 <= msg.relative_alt <= MAX_ALT * 1000:
            return f"relative_alt {msg.relative_alt * 1e-3:.1f} m is outside +-{MAX_ALT:g} m"
        return _speeds("velocity (m/s)", (msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01))
    if t == "ATTITUDE":
        r, p, y = msg.roll, msg.pitch, msg.yaw
        if not _finite(r, p, y):
            return f"attitude (roll {r}, pitch {p}, yaw {y}) is not finite"
        if abs(r) > math.pi + _EPS or abs(p) > math.pi / 2 + _EPS or abs(y) > 2 * math.pi + _EPS:
            return f"attitude (roll {r:g}, pitch {p:g}, yaw {y:g}) rad is outside +-pi, +-pi/2, +-2pi"
        return _speeds("body rates (rad/s)", (msg.rollspeed, msg.pitchspeed, msg.yawspeed), MAX_RATE)
    if t == "LOCAL_POSITION_NED":
        return _speeds("velocity (m/s)", (msg.vx, msg.vy, msg.vz))
    if t == "GPS_RAW_INT":
        if msg.fix_type < 2:  # no fix: the position fields mean nothing (often 0, 0)
            return ""
        return position_problem(msg.lat, msg.lon, msg.alt, origin, max_distance)
    if t == "HOME_POSITION":
        return position_problem(msg.latitude, msg.longitude, msg.altitude, origin, max_distance)
    if t == "VFR_HUD":
        if not _finite(msg.airspeed, msg.groundspeed):
            return f"airspeed {msg.airspeed}, groundspeed {msg.groundspeed} not finite"
        if not (-1.0 <= msg.airspeed <= MAX_SPEED and 0.0 <= msg.groundspeed <= MAX_SPEED):
            return f"airspeed {msg.airspeed:g}, groundspeed {msg.groundspeed:g} m/s outside [0, {MAX_SPEED:g}]"
        return ""
    if t == "SYS_STATUS":
        if not -1 <= msg.battery_remaining <= 100:
            return f"battery_remaining {msg.battery_remaining} % is outside -1..100"
        return ""
    return ""


def sanitize(text: str, limit: int = 200) -> str:
    """Printable text for a log line: control characters (terminal escapes, newlines) shown as \\xNN, cut at ``limit``."""
    out = []
    for ch in text[:limit]:
        if ch.isprintable() and ch not in "\x1b\x7f":
            out.append(ch)
        else:
            out.append(ch.encode("unicode_escape").decode("ascii") if ord(ch) < 0x10000 else "?")
    return "".join(out) + ("..." if len(text) > limit else "")
