"""The MAVLink side of ``mavlink_bridge`` for one vehicle: link URLs and the protocol engine (no ROS, no I/O).

:class:`MavlinkLink` is fed the bytes its transport received (:meth:`~MavlinkLink.feed`)
and ticked with a monotonic clock (:meth:`~MavlinkLink.tick`); whatever it sends goes
through the ``send`` callable it was given, so the whole ground-station logic runs in a
unit test without a socket. The node (:mod:`uav_sim_bridge.nodes.mavlink_bridge`)
converts ROS messages to :class:`Setpoint` and :class:`LinkStatus` / :class:`Telemetry`
back, and owns the transports (:mod:`uav_sim_bridge.mavlink_transport`).

What one link does
------------------
* **Heartbeat and identity.** Sends its own GCS HEARTBEAT every ``heartbeat_period``.
  Adopts as *the* autopilot the first HEARTBEAT whose ``autopilot`` is not INVALID and
  whose type is not a GCS (optionally only system ``system_id``); target system and
  component of every command and setpoint come from that heartbeat (pymavlink would
  leave ``target_component`` 0). Messages from other systems are counted
  (``foreign``) and ignored. HEARTBEAT.autopilot gives the flavour: ArduPilot (external
  control mode GUIDED), PX4 (OFFBOARD) or other (telemetry only); HEARTBEAT.type the
  vehicle class (multirotor or fixed wing; others: telemetry only).
* **Telemetry request.** A fresh ArduPilot link sends nothing but HEARTBEAT, so at
  adoption and after every reconnect the link asks for each message it uses with
  ``MAV_CMD_SET_MESSAGE_INTERVAL``; if the autopilot refuses one of the required ones
  or never answers, it falls back to ``REQUEST_DATA_STREAM``; and if
  GLOBAL_POSITION_INT still does not come within ``telemetry_timeout``, it asks again.
* **Readiness.** Arming waits until the autopilot is ready - a position
  (GLOBAL_POSITION_INT), a 3D GPS fix, EKF_STATUS_REPORT flags for attitude, horizontal
  and vertical position (ArduPilot, when it reports them), the pre-arm check bit of
  SYS_STATUS (when present) - and the log says what is still missing.
* **Commands.** COMMAND_LONG / COMMAND_INT with COMMAND_ACK handling
  (:class:`CommandManager`): at most one outstanding command per command id (an ACK
  names only the command), resent after ``command_timeout`` with the confirmation field
  counting up, at most ``command_retries`` times; IN_PROGRESS extends the wait;
  TEMPORARILY_REJECTED is retried; DENIED / FAILED / UNSUPPORTED end it. Every outcome
  is logged.
* **Setpoints.** See :func:`map_setpoint` for the mapping of each AutopilotSetpoint mode.
  Discrete orders (TAKEOFF, LAND, RETURN) run as a *plan* - a list of command and wait
  steps with fallbacks - started when the requested mode changes; continuous ones
  (POSITION, VELOCITY, HEADING_ALT_SPEED, HOLD) are streamed at ``setpoint_rate`` from
  this link's own clock, whatever the ROS rate, after the one mode switch into
  GUIDED / OFFBOARD (PX4: the stream runs for ``offboard_warmup`` s first, as PX4
  refuses OFFBOARD without one). The link switches modes only when the requested
  setpoint mode changes, never to undo a pilot's mode change. A VELOCITY or
  HEADING_ALT_SPEED stream whose ROS setpoints stop for ``setpoint_timeout`` turns into a
  position hold at the current point.
* **Link loss.** No autopilot HEARTBEAT for ``link_timeout`` s: ``link_ok`` false, a
  :class:`FaultEvent`, and the ``link_loss_action`` failsafe (none / hold / rtl / land),
  commanded at once (it reaches the autopilot if only the downlink failed) and again
  when the link comes back if it was never acknowledged. After a failsafe, stream
  setpoints of the mode that was being flown are ignored (``setpoints_latched``) until
  a setpoint of another mode arrives: a new, deliberate order. A HEARTBEAT ends the
  loss (a FaultEvent with ``active`` false) and restarts the telemetry request.
* **Signing** (``signing``): outgoing frames are signed (pymavlink); incoming ones are
  checked with :class:`~uav_sim_bridge.mavlink_signing.SignatureVerifier`, and unsigned,
  badly signed or replayed frames are dropped and counted before anything reads them.
* **Statistics** (:class:`LinkStats`): bytes and messages in and out, messages lost
  (gaps in the autopilot's sequence numbers), send failures, bad CRC and other garbage,
  unknown messages, signing rejections, commands, link losses.

Time is the caller's monotonic clock in seconds (the node uses wall time even under
``use_sim_time``: links, timeouts and autopilots live in real time).
"""

from __future__ import annotations

import math
import re
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uav_sim_bridge import frames
from uav_sim_bridge import mavlink_modes as modes
from uav_sim_bridge.mavlink_signing import (
    SignatureVerifier,
    SigningConfig,
    Verdict,
    configure_outgoing,
    refresh_timestamp,
)
from uav_sim_bridge.mavlink_validation import MAX_ORIGIN_DISTANCE, frame_problem, sanitize

__all__ = [
    "FAILSAFE_ACTIONS",
    "Command",
    "CommandManager",
    "FaultEvent",
    "Fence",
    "LinkConfig",
    "LinkSpec",
    "LinkStats",
    "LinkStatus",
    "LinkUrl",
    "LinkUrlError",
    "LogEvent",
    "MavlinkLink",
    "Setpoint",
    "StreamOutput",
    "Telemetry",
    "map_setpoint",
    "parse_link_list",
    "parse_link_spec",
    "parse_link_url",
    "setpoint_problem",
]

# ==========================================================================
# Link URLs
# ==========================================================================
UDPIN, UDPOUT, TCP, SERIAL = "udpin", "udpout", "tcp", "serial"
SCHEMES = (UDPIN, UDPOUT, TCP, SERIAL)
BAUD_RATES = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1000000, 1500000, 2000000)
_VEHICLE_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")  # one ROS name token: becomes /<id>/...
_HOST = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9.-]*[A-Za-z0-9])?$")
_URL = re.compile(r"^([A-Za-z][A-Za-z0-9]*):(//)?(.*)$")
URL_HELP = (
    "udp://[host]:port or udpin://[host]:port (listen), udpout://host:port (send to), "
    "tcp://host:port (connect to), /dev/ttyX:baud (serial)"
)


class LinkUrlError(ValueError):
    """A link URL or link list entry is invalid; the message says which and why."""


@dataclass(frozen=True)
class LinkUrl:
    """Where an autopilot is reached.

    Attributes:
        scheme: ``udpin`` (bind ``host:port`` and answer whoever sends the autopilot's
            heartbeat: ArduPilot SITL ``--out``, a telemetry radio's UDP bridge),
            ``udpout`` (send to ``host:port`` from a free local port: PX4 SITL, the
            simulator's endpoints), ``tcp`` (connect to ``host:port``, reconnect after a
            loss: ArduPilot SITL's 5760) or ``serial`` (``device`` at ``baud``).
    """

    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def datagram(self) -> bool:
        """True for UDP: each datagram holds whole frames (the parser restarts at each)."""
        return self.scheme in (UDPIN, UDPOUT)

    def __str__(self) -> str:
        if self.scheme == SERIAL:
            return f"{self.device}:{self.baud}"
        return f"{self.scheme}://{self.host}:{self.port}"


def parse_link_url(text: str) -> LinkUrl:
    """Parse a link URL (see :data:`URL_HELP`); :class:`LinkUrlError` saying what is wrong.

    ``udp://`` listens (``udpin``), as pymavlink's ``udp:`` and MAVROS's ``udp://`` do;
    the mavutil spelling without ``//`` (``udpout:127.0.0.1:14550``) is accepted too.
    """
    s = str(text).strip()
    if not s:
        raise LinkUrlError(f"empty link URL (expected {URL_HELP})")
    if s.startswith("/") or s.lower().startswith("serial:"):
        return _parse_serial(s)
    m = _URL.match(s)
    if m is None:
        raise LinkUrlError(f"{s!r}: not a link URL (expected {URL_HELP})")
    scheme, rest = m.group(1).lower(), m.group(3)
    if scheme == "udp":
        scheme = UDPIN
    if scheme not in (UDPIN, UDPOUT, TCP):
        raise LinkUrlError(f"{s!r}: unknown scheme {m.group(1)!r} (expected {URL_HELP})")
    if "@" in rest or "/" in rest or "?" in rest:
        raise LinkUrlError(f"{s!r}: expected {scheme}://host:port, nothing more")
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise LinkUrlError(f"{s!r}: missing ':port' (expected {scheme}://host:port)")
    try:
        port = int(port_text)
    except ValueError:
        raise LinkUrlError(f"{s!r}: port {port_text!r} is not a number") from None
    if not 1 <= port <= 65535:
        raise LinkUrlError(f"{s!r}: port {port} is not in 1..65535")
    if not host:
        if scheme != UDPIN:
            raise LinkUrlError(f"{s!r}: {scheme} needs a host (e.g. {scheme}://127.0.0.1:{port})")
        host = "0.0.0.0"
    if host.startswith("["):
        raise LinkUrlError(f"{s!r}: IPv6 addresses are not supported")
    if not _HOST.match(host):
        raise LinkUrlError(f"{s!r}: {host!r} is not a host name or IPv4 address")
    return LinkUrl(scheme, host=host, port=port)


def _parse_serial(s: str) -> LinkUrl:
    path = s
    for prefix in ("serial://", "serial:"):
        if path.lower().startswith(prefix):
            path = path[len(prefix) :]
            break
    device, sep, baud_text = path.rpartition(":")
    if not sep or not device:
        raise LinkUrlError(f"{s!r}: a serial link needs a baud rate, e.g. {path or '/dev/ttyUSB0'}:57600")
    if not device.startswith("/"):
        raise LinkUrlError(f"{s!r}: the serial device must be an absolute path like /dev/ttyUSB0")
    try:
        baud = int(baud_text)
    except ValueError:
        raise LinkUrlError(f"{s!r}: baud rate {baud_text!r} is not a number") from None
    if baud not in BAUD_RATES:
        raise LinkUrlError(f"{s!r}: baud rate {baud} is not one of {', '.join(map(str, BAUD_RATES))}")
    return LinkUrl(SERIAL, device=device, baud=baud)


@dataclass(frozen=True)
class LinkSpec:
    """One vehicle's link: its id, URL, the autopilot system id to adopt (0 = the first heard), signing link id."""

    vehicle_id: str
    url: LinkUrl
    system_id: int = 0
    link_id: int = 0


def check_vehicle_id(vid: str, where: str) -> str:
    v = str(vid).strip().strip("/")
    if not _VEHICLE_ID.match(v):
        raise LinkUrlError(f"{where}: {vid!r} is not a vehicle id (a letter, then letters, digits or _)")
    return v


def parse_link_spec(text: str, index: int = 0) -> LinkSpec:
    """``"uav1=udpout://127.0.0.1:14550"`` -> LinkSpec (signing link id = ``index + 1``)."""
    vid, sep, url = str(text).partition("=")
    where = f"links[{index}] {text!r}"
    if not sep:
        raise LinkUrlError(f"{where}: expected <vehicle id>=<url>, e.g. uav1=udpout://127.0.0.1:14550")
    try:
        parsed = parse_link_url(url)
    except LinkUrlError as exc:
        raise LinkUrlError(f"links[{index}]: {exc}") from None
    return LinkSpec(check_vehicle_id(vid, where), parsed, 0, (index + 1) % 256)


def parse_link_list(entries: Sequence[str], known_ids: Sequence[str] = ()) -> list[LinkSpec]:
    """Every non-empty ``id=url`` entry, checked together (see :func:`check_links`)."""
    specs = [parse_link_spec(e, i) for i, e in enumerate(entries) if str(e).strip()]
    check_links(specs, known_ids)
    return specs


def check_links(specs: Sequence[LinkSpec], known_ids: Sequence[str] = ()) -> None:
    """Refuse duplicate ids, ids outside ``known_ids`` (if given), and two links on one port or device."""
    seen: dict[str, int] = {}
    places: dict[tuple, str] = {}
    known = {k.strip().strip("/") for k in known_ids if k.strip()}
    for i, s in enumerate(specs):
        if s.vehicle_id in seen:
            raise LinkUrlError(f"links: vehicle {s.vehicle_id!r} has two links (entries {seen[s.vehicle_id]} and {i})")
        seen[s.vehicle_id] = i
        if known and s.vehicle_id not in known:
            raise LinkUrlError(f"links: unknown vehicle id {s.vehicle_id!r} (parameter 'vehicles' is {sorted(known)})")
        if not 0 <= s.system_id <= 255 or not 0 <= s.link_id <= 255:
            raise LinkUrlError(f"links: {s.vehicle_id}: system_id and link_id must be in 0..255")
        u = s.url
        place: tuple | None = None
        if u.scheme == UDPIN:
            place = ("udp", u.port)
        elif u.scheme == SERIAL:
            place = ("serial", u.device)
        if place is not None:
            if place in places:
                raise LinkUrlError(f"links: {s.vehicle_id} and {places[place]} both use {u}")
            places[place] = s.vehicle_id


def links_from_reader(reader: Any, known_ids: Sequence[str] = ()) -> list[LinkSpec]:
    """Links of a YAML file read with :mod:`uav_team_common.config_reader` (see the node doc for the format)."""
    out: list[LinkSpec] = []
    for i, item in enumerate(reader.entries("links")):
        if isinstance(item, str):
            out.append(parse_link_spec(item, i))
            continue
        vid = check_vehicle_id(item.str("id"), f"{item.file}: {item.path}.id")
        try:
            url = parse_link_url(item.str("url"))
        except LinkUrlError as exc:
            raise item.error("url", str(exc)) from None
        sysid = item.int("system_id", 0, min=0)
        link_id = item.int("link_id", (i + 1) % 256, min=0)
        item.done()
        out.append(LinkSpec(vid, url, sysid, link_id))
    reader.done()
    try:
        check_links(out, known_ids)
    except LinkUrlError as exc:
        raise LinkUrlError(f"{reader.file}: {exc}") from None
    return out


# ==========================================================================
# Setpoints (the ROS-message-independent AutopilotSetpoint)
# ==========================================================================
# = uav_team_msgs/AutopilotSetpoint.MODE_* (the node checks that they agree)
HOLD, HEADING_ALT_SPEED, POSITION, VELOCITY, TAKEOFF, LAND, RETURN = range(7)
SETPOINT_MODES = {
    HOLD: "HOLD",
    HEADING_ALT_SPEED: "HEADING_ALT_SPEED",
    POSITION: "POSITION",
    VELOCITY: "VELOCITY",
    TAKEOFF: "TAKEOFF",
    LAND: "LAND",
    RETURN: "RETURN",
}
STREAM_MODES = frozenset({HOLD, HEADING_ALT_SPEED, POSITION, VELOCITY})
NO_SETPOINT = 255  # AutopilotStatus.setpoint_mode before any setpoint
MAX_SPEED = 150.0  # m/s: anything faster is a unit error, not an order
MAV_CMD_GUIDED_CHANGE_SPEED = getattr(mavlink, "MAV_CMD_GUIDED_CHANGE_SPEED", 43000)
MAV_CMD_GUIDED_CHANGE_ALTITUDE = getattr(mavlink, "MAV_CMD_GUIDED_CHANGE_ALTITUDE", 43001)
MAV_CMD_GUIDED_CHANGE_HEADING = getattr(mavlink, "MAV_CMD_GUIDED_CHANGE_HEADING", 43002)
GRAVITY = 9.80665
TKOFF_ALT_MIN = 5.0  # m: the lowest ArduPlane take-off altitude the bridge sets
AIRSPEED_STALE = 3.0  # s: a VFR_HUD airspeed older than this is unknown (NaN) in the status

_NAN3 = (math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class Setpoint:
    """An AutopilotSetpoint without ROS: ENU map frame, SI units, NaN where unused."""

    mode: int
    position: tuple[float, float, float] = _NAN3
    velocity: tuple[float, float, float] = _NAN3
    yaw: float = math.nan
    yaw_rate: float = math.nan
    altitude: float = math.nan
    airspeed: float = math.nan

    @property
    def takeoff_altitude(self) -> float:
        """TAKEOFF's target ENU z: ``position.z``, else ``altitude``."""
        return self.position[2] if math.isfinite(self.position[2]) else self.altitude


@dataclass(frozen=True)
class Fence:
    """Where a setpoint may send a vehicle: within ``radius`` m (horizontal) of the map origin, z in [min_z, max_z] m ENU.

    The bridge's last line: level 1 checks orders against the mission's geofence; this refuses what no
    mission can mean (10,000 km away, 1e30 m) before it reaches an autopilot.
    """

    radius: float = 20000.0
    min_z: float = -500.0
    max_z: float = 10000.0

    def problem(self, what: str, x: float, y: float, z: float) -> str:
        if math.isfinite(x) and math.isfinite(y) and math.hypot(x, y) > self.radius:
            return f"{what} ({x:.6g}, {y:.6g}) m is {math.hypot(x, y) / 1000.0:.6g} km from the origin, beyond the bridge's fence radius {self.radius:g} m"
        if math.isfinite(z) and not self.min_z <= z <= self.max_z:
            return f"{what} z = {z:.6g} m is outside the bridge's fence [{self.min_z:g}, {self.max_z:g}] m"
        return ""


def setpoint_problem(sp: Setpoint, fence: Fence | None = None) -> str:
    """'' if the setpoint can be flown, else why not (fields its mode needs that are missing or insane, or beyond ``fence``)."""
    if sp.mode not in SETPOINT_MODES:
        return f"unknown mode {sp.mode}"
    name = SETPOINT_MODES[sp.mode]
    if fence is not None:
        x, y, z = sp.position
        where = {POSITION: "position", TAKEOFF: "take-off point", RETURN: "return point"}.get(sp.mode)
        if where is not None and (math.isinf(x) or math.isinf(y) or math.isinf(z)):
            return f"{name}: {where} {sp.position} is not finite"
        if where is not None:
            why = fence.problem(f"{name}: {where}", x, y, z)
            if why:
                return why
        if sp.mode == HEADING_ALT_SPEED:
            why = fence.problem(f"{name}: altitude", math.nan, math.nan, sp.altitude)
            if why:
                return why
        if sp.mode == TAKEOFF:
            why = fence.problem(f"{name}: altitude", math.nan, math.nan, sp.takeoff_altitude)
            if why:
                return why
    if sp.mode == POSITION and not all(math.isfinite(v) for v in sp.position):
        return f"{name} needs a finite position, got {sp.position}"
    if sp.mode == VELOCITY:
        if not all(math.isfinite(v) for v in sp.velocity):
            return f"{name} needs a finite velocity, got {sp.velocity}"
        if math.hypot(*sp.velocity) > MAX_SPEED:
            return f"{name}: |velocity| {math.hypot(*sp.velocity):.1f} m/s is above {MAX_SPEED:g} m/s"
    if sp.mode == HEADING_ALT_SPEED:
        bad = [k for k in ("yaw", "altitude", "airspeed") if not math.isfinite(getattr(sp, k))]
        if bad:
            return f"{name} needs finite {', '.join(bad)}"
        if not 0.0 <= sp.airspeed <= MAX_SPEED:
            return f"{name}: airspeed {sp.airspeed} m/s is not in 0..{MAX_SPEED:g}"
    if sp.mode == TAKEOFF and not math.isfinite(sp.takeoff_altitude):
        return f"{name} needs a finite position.z (or altitude)"
    if sp.mode == POSITION and math.isfinite(sp.airspeed) and not 0.0 <= sp.airspeed <= MAX_SPEED:
        return f"{name}: speed {sp.airspeed} m/s is not in 0..{MAX_SPEED:g}"
    return ""


# ==========================================================================
# Autopilot flavours and vehicle classes
# ==========================================================================
ARDUPILOT, PX4, OTHER = "ardupilot", "px4", "other"
MULTIROTOR, FIXED_WING = modes.MULTIROTOR, modes.FIXED_WING
_MULTIROTOR_TYPES = frozenset(
    {
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_TYPE_COAXIAL,
        mavlink.MAV_TYPE_HELICOPTER,
        mavlink.MAV_TYPE_HEXAROTOR,
        mavlink.MAV_TYPE_OCTOROTOR,
        mavlink.MAV_TYPE_TRICOPTER,
        mavlink.MAV_TYPE_DODECAROTOR,
        getattr(mavlink, "MAV_TYPE_DECAROTOR", 35),
    }
)
# VTOLs fly ArduPlane's mode table (QuadPlane) and PX4's fixed-wing logic.
_FIXED_WING_TYPES = frozenset({mavlink.MAV_TYPE_FIXED_WING, *range(19, 26)})
FAILSAFE_ACTIONS = ("none", "hold", "rtl", "land")


def flavour_of(autopilot: int) -> str:
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUPILOT
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        return PX4
    return OTHER


def vehicle_class_of(mav_type: int) -> str:
    """``multirotor``, ``fixed_wing`` or '' (a type this bridge does not fly)."""
    if mav_type in _MULTIROTOR_TYPES:
        return MULTIROTOR
    if mav_type in _FIXED_WING_TYPES:
        return FIXED_WING
    return ""


def mav_type_name(mav_type: int) -> str:
    entry = mavlink.enums["MAV_TYPE"].get(mav_type)
    return entry.name.removeprefix("MAV_TYPE_").lower() if entry is not None else f"mav_type_{mav_type}"


def autopilot_mode_name(flavour: str, vclass: str, custom_mode: int, base_mode: int) -> str:
    """Mode name as the autopilot's own tools spell it (ArduPilot / PX4 tables), or a raw description."""
    if flavour == ARDUPILOT and vclass:
        return modes.ardupilot_mode_name(vclass, custom_mode) or f"MODE_{custom_mode}"
    if flavour == PX4:
        name = modes.px4_mode_name(custom_mode)
        main, sub = modes.px4_main_sub(custom_mode)
        return name or f"PX4_{main}_{sub}"
    return f"BASE_{base_mode}_CUSTOM_{custom_mode}"


def set_mode_params(flavour: str, vclass: str, name: str) -> tuple[float, ...]:
    """MAV_CMD_DO_SET_MODE params 1..7 for a mode name (KeyError if that autopilot has no such mode)."""
    flag = float(modes.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    if flavour == ARDUPILOT:
        return (flag, float(modes.ardupilot_mode_number(vclass, name)), 0.0, 0.0, 0.0, 0.0, 0.0)
    if flavour == PX4:
        main, sub = modes.px4_main_sub(modes.PX4_MODES[name.upper()])
        return (flag, float(main), float(sub), 0.0, 0.0, 0.0, 0.0)
    raise KeyError(f"no mode table for autopilot flavour {flavour!r}")


def guided_mode(flavour: str) -> str:
    """The external-control mode: ArduPilot GUIDED, PX4 OFFBOARD."""
    return "OFFBOARD" if flavour == PX4 else "GUIDED"


def hold_mode(flavour: str, vclass: str) -> str:
    """A mode that holds without a setpoint stream: ArduCopter BRAKE, ArduPlane / PX4 LOITER."""
    if flavour == ARDUPILOT and vclass == MULTIROTOR:
        return "BRAKE"
    return "LOITER"


# ==========================================================================
# Setpoint -> MAVLink mapping (pure functions)
# ==========================================================================
_IGN_POS = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
_IGN_VEL = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
_IGN_ACC = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
_IGN_YAW = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
_IGN_YAW_RATE = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
#: type_mask of a position-only target (yaw added when given).
POSITION_MASK = _IGN_VEL | _IGN_ACC | _IGN_YAW | _IGN_YAW_RATE
#: type_mask of a velocity-only target (yaw or yaw rate added when given).
VELOCITY_MASK = _IGN_POS | _IGN_ACC | _IGN_YAW | _IGN_YAW_RATE


def _yaw_fields(mask: int, yaw: float, yaw_rate: float) -> tuple[int, float, float]:
    """Clear the yaw (else yaw-rate) ignore bit when given: ENU -> NED."""
    if math.isfinite(yaw):
        return mask & ~_IGN_YAW, frames.mavlink_yaw_from_enu(yaw), 0.0
    if math.isfinite(yaw_rate):
        return mask & ~_IGN_YAW_RATE, 0.0, frames.yaw_rate_enu_to_ned(yaw_rate)
    return mask, 0.0, 0.0


def position_target_global(
    target: tuple[int, int], time_ms: int, enu: Sequence[float], origin: frames.Origin, yaw: float = math.nan
) -> Any:
    """SET_POSITION_TARGET_GLOBAL_INT (frame GLOBAL_INT, altitude in the origin's reference) for an ENU point.

    A global target, not LOCAL_NED: an autopilot's local frame starts at its own EKF
    origin, which is not the map origin in general.
    """
    lat, lon, alt = frames.enu_to_global_int(np.asarray(enu, dtype=float), origin)
    mask, y, _ = _yaw_fields(POSITION_MASK, yaw, math.nan)
    return mavlink.MAVLink_set_position_target_global_int_message(
        time_ms, target[0], target[1], mavlink.MAV_FRAME_GLOBAL_INT, mask, lat, lon, alt, 0, 0, 0, 0, 0, 0, y, 0
    )


def velocity_target_local(
    target: tuple[int, int], time_ms: int, vel_enu: Sequence[float], yaw: float = math.nan, yaw_rate: float = math.nan
) -> Any:
    """SET_POSITION_TARGET_LOCAL_NED, velocity only (frame LOCAL_NED: only its axes matter), yaw or yaw rate."""
    vn, ve, vd = (float(v) for v in frames.enu_to_ned(np.asarray(vel_enu, dtype=float)))
    mask, y, yr = _yaw_fields(VELOCITY_MASK, yaw, yaw_rate)
    return mavlink.MAVLink_set_position_target_local_ned_message(
        time_ms, target[0], target[1], mavlink.MAV_FRAME_LOCAL_NED, mask, 0, 0, 0, vn, ve, vd, 0, 0, 0, y, yr
    )


def copter_heading_alt_speed(
    sp: Setpoint, z: float | None, climb_gain: float, max_climb: float
) -> tuple[np.ndarray, float]:
    """HEADING_ALT_SPEED for a multirotor: velocity ``airspeed`` along ``yaw``, vertical speed from the altitude error.

    ``vz = clamp(climb_gain * (altitude - z), +-max_climb)`` (0 without a position);
    returns (ENU velocity, yaw to face).
    """
    vz = 0.0 if z is None else max(-max_climb, min(max_climb, climb_gain * (sp.altitude - z)))
    v = np.array([sp.airspeed * math.cos(sp.yaw), sp.airspeed * math.sin(sp.yaw), vz])
    return v, sp.yaw


def plane_target_ahead(sp: Setpoint, position: np.ndarray, lookahead: float) -> np.ndarray:
    """HEADING_ALT_SPEED for a plane: the guided point ``lookahead`` m ahead along ``yaw`` at ``altitude``."""
    x, y = frames.point_along_heading(float(position[0]), float(position[1]), sp.yaw, lookahead)
    return np.array([x, y, sp.altitude])


def velocity_as_heading(sp: Setpoint, z: float, horizon: float) -> Setpoint:
    """A plane cannot fly a velocity: heading and speed of its horizontal part, climb over ``horizon`` s."""
    vx, vy, vz = sp.velocity
    yaw = math.atan2(vy, vx) if math.hypot(vx, vy) > 1e-3 else (sp.yaw if math.isfinite(sp.yaw) else 0.0)
    return Setpoint(HEADING_ALT_SPEED, yaw=yaw, altitude=z + vz * horizon, airspeed=math.hypot(vx, vy))


@dataclass(frozen=True)
class StreamOutput:
    """What one stream period sends for a setpoint.

    Attributes:
        message: A SET_POSITION_TARGET_* message, or None.
        reposition: ENU point for a MAV_CMD_DO_REPOSITION (ArduPlane's guided target), or None.
        speed: Speed (m/s) to set with MAV_CMD_DO_CHANGE_SPEED, or None.
    """

    message: Any = None
    reposition: np.ndarray | None = None
    speed: float | None = None
    heading: tuple[float, float, float, float] | None = (
        None  # ArduPlane GUIDED_CHANGE_*: (ENU yaw, yaw rate, airspeed, z)
    )


@dataclass(frozen=True)
class MappingContext:
    """What the mapping needs to know about the vehicle and the link."""

    flavour: str
    vclass: str
    origin: frames.Origin
    target: tuple[int, int]
    time_ms: int = 0
    position: np.ndarray | None = None  # current ENU position, if known
    climb_gain: float = 0.5
    max_climb: float = 3.0
    lookahead: float = 300.0
    climb_horizon: float = 5.0


def map_setpoint(sp: Setpoint, ctx: MappingContext, hold_point: np.ndarray | None = None) -> StreamOutput:
    """The MAVLink output of one streamed setpoint (POSITION, VELOCITY, HEADING_ALT_SPEED, HOLD).

    ============================  ======================================  =============================================
    mode                          multirotor (ArduCopter, PX4)            fixed wing
    ============================  ======================================  =============================================
    POSITION                      SET_POSITION_TARGET_GLOBAL_INT, pos     ArduPlane: DO_REPOSITION to the point;
                                  (+ yaw if given); DO_CHANGE_SPEED if    PX4: the global position target.
                                  ``airspeed`` > 0
    VELOCITY                      SET_POSITION_TARGET_LOCAL_NED, velocity as HEADING_ALT_SPEED along the horizontal
                                  (+ yaw, else yaw rate, if given)        velocity, climbing over ``climb_horizon`` s
    HEADING_ALT_SPEED             velocity ``airspeed`` along ``yaw``,    the point ``lookahead`` m ahead at
                                  vz from the altitude error, yaw         ``altitude`` (as POSITION) + DO_CHANGE_SPEED
    HOLD                          position target at ``hold_point``       (a LOITER mode change, not a stream)
    ============================  ======================================  =============================================
    """
    plane = ctx.vclass == FIXED_WING
    z = None if ctx.position is None else float(ctx.position[2])
    if plane and sp.mode == VELOCITY:
        sp = velocity_as_heading(sp, z if z is not None else sp.velocity[2], ctx.climb_horizon)
    if sp.mode == HOLD:
        if hold_point is None:
            return StreamOutput(message=velocity_target_local(ctx.target, ctx.time_ms, (0.0, 0.0, 0.0)))
        return StreamOutput(message=position_target_global(ctx.target, ctx.time_ms, hold_point, ctx.origin))
    if sp.mode == POSITION:
        speed = sp.airspeed if math.isfinite(sp.airspeed) and sp.airspeed > 0.0 else None
        point = np.array(sp.position, dtype=float)
        if plane and ctx.flavour == ARDUPILOT:
            return StreamOutput(reposition=point, speed=speed)
        return StreamOutput(
            message=position_target_global(ctx.target, ctx.time_ms, point, ctx.origin, sp.yaw), speed=speed
        )
    if sp.mode == VELOCITY:
        return StreamOutput(message=velocity_target_local(ctx.target, ctx.time_ms, sp.velocity, sp.yaw, sp.yaw_rate))
    if sp.mode == HEADING_ALT_SPEED:
        if plane:
            if ctx.position is None:
                return StreamOutput(speed=sp.airspeed)
            point = plane_target_ahead(sp, ctx.position, ctx.lookahead)
            if ctx.flavour == ARDUPILOT:
                # GUIDED_CHANGE_HEADING / _ALTITUDE where the autopilot has them (the link falls back to the
                # DO_REPOSITION point ahead where it answers UNSUPPORTED)
                rate = sp.yaw_rate if math.isfinite(sp.yaw_rate) else 0.0
                return StreamOutput(
                    reposition=point, speed=sp.airspeed, heading=(sp.yaw, rate, sp.airspeed, sp.altitude)
                )
            return StreamOutput(
                message=position_target_global(ctx.target, ctx.time_ms, point, ctx.origin), speed=sp.airspeed
            )
        vel, yaw = copter_heading_alt_speed(sp, z, ctx.climb_gain, ctx.max_climb)
        return StreamOutput(message=velocity_target_local(ctx.target, ctx.time_ms, vel, yaw))
    raise ValueError(f"{SETPOINT_MODES.get(sp.mode, sp.mode)} is not a streamed mode")


# ==========================================================================
# Commands with COMMAND_ACK handling
# ==========================================================================
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
IN_PROGRESS = getattr(mavlink, "MAV_RESULT_IN_PROGRESS", 5)
TIMEOUT = -1  # no ACK after every retry
RESULT_NAMES = {
    ACCEPTED: "ACCEPTED",
    TEMPORARILY_REJECTED: "TEMPORARILY_REJECTED",
    mavlink.MAV_RESULT_DENIED: "DENIED",
    mavlink.MAV_RESULT_UNSUPPORTED: "UNSUPPORTED",
    mavlink.MAV_RESULT_FAILED: "FAILED",
    IN_PROGRESS: "IN_PROGRESS",
    getattr(mavlink, "MAV_RESULT_CANCELLED", 6): "CANCELLED",
    TIMEOUT: "no ACK (timeout)",
}


def result_name(result: int) -> str:
    return RESULT_NAMES.get(result, f"result {result}")


@dataclass(eq=False)
class Command:
    """One COMMAND_LONG (``frame`` None) or COMMAND_INT (params 5, 6 are then lat/lon 1e7 ints).

    ``on_done(command, result)`` is called once with the final MAV_RESULT (or :data:`TIMEOUT`),
    unless the command was cancelled.
    """

    command: int
    params: tuple[float, float, float, float, float, float, float]
    name: str
    frame: int | None = None
    tag: str = ""
    retries: int | None = None  # None: the manager's default
    on_done: Callable[[Command, int], None] | None = None
    attempts: int = 0
    deadline: float = math.inf
    cancelled: bool = False
    first_sent: float = math.nan


class CommandManager:
    """Outstanding commands and their retries (see the module doc). Pure: :meth:`due` says what to (re)send."""

    def __init__(self, timeout: float = 1.0, retries: int = 3, in_progress_timeout: float = 30.0) -> None:
        if timeout <= 0 or retries < 0:
            raise ValueError("command timeout must be > 0 s and retries >= 0")
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.in_progress_timeout = float(in_progress_timeout)
        self._queue: list[Command] = []
        self._inflight: dict[int, Command] = {}
        self.sent = 0
        self.resent = 0
        self.timeouts = 0
        self.refused = 0
        self.accepted = 0
        self.unexpected_acks = 0

    def submit(self, cmd: Command) -> Command:
        self._queue.append(cmd)
        return cmd

    def cancel(self, tag: str) -> int:
        """Drop queued commands with ``tag``; in-flight ones are not resent and report nothing. Count."""
        n = len(self._queue)
        self._queue = [c for c in self._queue if c.tag != tag]
        dropped = n - len(self._queue)
        for c in self._inflight.values():
            if c.tag == tag and not c.cancelled:
                c.cancelled = True
                dropped += 1
        return dropped

    def pending(self, tag: str | None = None) -> int:
        items = [*self._queue, *(c for c in self._inflight.values() if not c.cancelled)]
        return sum(1 for c in items if tag is None or c.tag == tag)

    def on_ack(self, command: int, result: int, now: float) -> Command | None:
        """Handle a COMMAND_ACK; the command it answers (None if nothing was outstanding)."""
        cmd = self._inflight.get(command)
        if cmd is None:
            self.unexpected_acks += 1
            return None
        if result == IN_PROGRESS:
            cmd.deadline = now + self.in_progress_timeout
            return cmd
        if result == TEMPORARILY_REJECTED and cmd.attempts <= self._retries_of(cmd) and not cmd.cancelled:
            cmd.deadline = now + self.timeout  # try again at the next deadline
            return cmd
        del self._inflight[command]
        if result == ACCEPTED:
            self.accepted += 1
        else:
            self.refused += 1
        if not cmd.cancelled and cmd.on_done is not None:
            cmd.on_done(cmd, result)
        return cmd

    def _retries_of(self, cmd: Command) -> int:
        return self.retries if cmd.retries is None else cmd.retries

    def due(self, now: float) -> list[Command]:
        """Commands to send now (first transmissions and retries); finishes the ones out of retries."""
        out: list[Command] = []
        finished: list[Command] = []
        for cid, cmd in list(self._inflight.items()):
            if now < cmd.deadline:
                continue
            if cmd.cancelled or cmd.attempts > self._retries_of(cmd):
                del self._inflight[cid]
                if not cmd.cancelled:
                    self.timeouts += 1
                    finished.append(cmd)
                continue
            cmd.attempts += 1
            cmd.deadline = now + self.timeout
            self.resent += 1
            out.append(cmd)
        waiting: list[Command] = []
        for cmd in self._queue:
            if cmd.command in self._inflight:
                waiting.append(cmd)
                continue
            cmd.attempts = 1
            cmd.first_sent = now
            cmd.deadline = now + self.timeout
            self._inflight[cmd.command] = cmd
            self.sent += 1
            out.append(cmd)
        self._queue = waiting
        for cmd in finished:
            if cmd.on_done is not None:
                cmd.on_done(cmd, TIMEOUT)
        return out


# ==========================================================================
# Plans: command and wait steps with fallbacks
# ==========================================================================
@dataclass
class CommandStep:
    """Send a command (built when the step starts); ``fallback`` is tried if it is refused or unanswered."""

    name: str
    build: Callable[[], Command]
    skip: Callable[[], bool] = lambda: False
    fallback: CommandStep | None = None


@dataclass
class WaitStep:
    """Wait until ``until(now)``; ``why()`` says what is missing (for the log); fail after ``timeout`` s."""

    name: str
    until: Callable[[float], bool]
    why: Callable[[], str] = lambda: ""
    timeout: float | None = None


@dataclass(eq=False)
class Plan:
    name: str
    steps: list[CommandStep | WaitStep]
    on_fail: Callable[[str], None] | None = None
    on_success: Callable[[], None] | None = None
    index: int = 0
    started: float = 0.0
    step_started: float = 0.0
    submitted: bool = False
    state: str = "running"  # running, done, failed, cancelled
    last_wait_log: float = -math.inf
    attempts: list[str] = field(default_factory=list)


# ==========================================================================
# Telemetry (the autopilot's state, ROS-message independent)
# ==========================================================================
_PREARM_CHECK = getattr(mavlink, "MAV_SYS_STATUS_PREARM_CHECK", 0x10000000)
_EKF_NEEDED = mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_POS_VERT_ABS
_EKF_BAD = mavlink.EKF_CONST_POS_MODE | mavlink.EKF_UNINITIALIZED | mavlink.EKF_GPS_GLITCHING


@dataclass
class Telemetry:
    """The latest of each message the bridge uses, as received (MAVLink units); times on the link clock."""

    autopilot: int = -1
    mav_type: int = -1
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0
    heartbeat_time: float = -math.inf
    # GLOBAL_POSITION_INT
    lat_e7: int = 0
    lon_e7: int = 0
    alt_mm: int = 0
    relative_alt_mm: int = 0
    vel_ned_cm: tuple[int, int, int] = (0, 0, 0)
    global_time: float = -math.inf
    global_count: int = 0
    # LOCAL_POSITION_NED (velocity only is used: the local origin is the autopilot's)
    local_vel_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    local_time: float = -math.inf
    # ATTITUDE
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_time: float = -math.inf
    # GPS_RAW_INT
    fix_type: int = -1
    gps_lat_e7: int = 0
    gps_lon_e7: int = 0
    gps_alt_mm: int = 0
    eph: int = 0xFFFF
    epv: int = 0xFFFF
    satellites: int = 255
    h_acc_mm: int = 0
    v_acc_mm: int = 0
    gps_time: float = -math.inf
    gps_count: int = 0
    # SYS_STATUS, VFR_HUD, EXTENDED_SYS_STATE, EKF_STATUS_REPORT, HOME_POSITION
    battery_remaining: int = -1
    sensors_present: int = 0
    sensors_health: int = 0
    sys_status_time: float = -math.inf
    throttle_percent: int = -1
    airspeed: float = math.nan
    vfr_time: float = -math.inf
    landed_state: int = 0
    landed_time: float = -math.inf
    ekf_flags: int = 0
    ekf_time: float = -math.inf
    home: tuple[int, int, int] | None = None
    statustext: deque = field(default_factory=lambda: deque(maxlen=10))
    params: dict = field(default_factory=dict)  # PARAM_VALUE: name -> (value, link time)

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


# ==========================================================================
# Statistics and events
# ==========================================================================
@dataclass
class LinkStats:
    """Counters of one link (monotonic; rates: :meth:`rates`)."""

    rx_bytes: int = 0
    rx_datagrams: int = 0
    rx_messages: int = 0  # accepted messages, any source
    rx_lost: int = 0  # gaps in the autopilot's sequence numbers
    tx_bytes: int = 0
    tx_messages: int = 0
    tx_dropped: int = 0  # could not be sent (no peer yet, socket error, disconnected)
    bad_crc: int = 0
    bad_data: int = 0  # other garbage: bad prefix, bad length, truncated frames
    unknown_messages: int = 0
    unsigned_rejected: int = 0
    bad_signature: int = 0
    replayed: int = 0
    foreign: int = 0  # messages from other systems / components
    setpoints_rejected: int = 0
    setpoints_latched: int = 0
    link_losses: int = 0
    unsigned_before_setup: int = 0  # accepted unsigned from the autopilot before SETUP_SIGNING took
    implausible: int = 0  # frames from the autopilot with fields outside physical ranges (dropped)
    _last: tuple[float, int, int] | None = None

    def rates(self, now: float) -> tuple[float, float]:
        """(received, sent) messages per second since the previous call (0, 0 at the first)."""
        prev, self._last = self._last, (now, self.rx_messages, self.tx_messages)
        if prev is None or now <= prev[0]:
            return 0.0, 0.0
        dt = now - prev[0]
        return (self.rx_messages - prev[1]) / dt, (self.tx_messages - prev[2]) / dt


@dataclass(frozen=True)
class LogEvent:
    level: str  # debug, info, warn, error
    text: str


@dataclass(frozen=True)
class FaultEvent:
    """Heartbeat loss (``active``) or its end. ``residual``: heartbeat age at detection / outage length, s."""

    active: bool
    residual: float
    threshold: float
    action: str
    description: str


@dataclass(frozen=True)
class LinkStatus:
    """What AutopilotStatus reports (see :meth:`MavlinkLink.status`)."""

    vehicle_id: str
    flavour: str  # ardupilot / px4 / other / '' (no autopilot heard yet)
    vehicle_class: str
    vehicle_model: str
    mode: str
    setpoint_mode: int
    armed: bool
    link_ok: bool
    last_setpoint_age: float
    battery_fraction: float
    throttle: float
    heartbeat_loss: bool
    ready: bool
    ready_reason: str
    airspeed: float = math.nan  # m/s, VFR_HUD.airspeed (NaN if none for AIRSPEED_STALE s, or not plausible)


# ==========================================================================
# The link
# ==========================================================================
@dataclass(frozen=True)
class LinkConfig:
    """Settings of one link (the node's parameters; see config/mavlink_bridge.yaml for units)."""

    origin: frames.Origin
    system_id: int = 0
    gcs_system_id: int = 255
    gcs_component_id: int = mavlink.MAV_COMP_ID_MISSIONPLANNER
    heartbeat_period: float = 1.0
    link_timeout: float = 3.0
    command_timeout: float = 1.0
    command_retries: int = 3
    setpoint_rate: float = 10.0
    setpoint_timeout: float = 1.0
    offboard_warmup: float = 1.0
    telemetry_rate: float = 10.0
    status_telemetry_rate: float = 2.0
    telemetry_timeout: float = 5.0
    link_loss_action: str = "rtl"
    climb_gain: float = 0.5
    max_climb_rate: float = 3.0
    plane_lookahead: float = 300.0
    reposition_period: float = 1.0
    heading_latency: float = 0.25  # s: state-to-command latency of the ground side the fixed-wing heading lead covers
    ready_log_period: float = 10.0
    datagram: bool = True
    signing: SigningConfig | None = None
    fence: Fence = field(default_factory=Fence)
    signing_setup: bool = False  # send the key to the autopilot with SETUP_SIGNING (a trusted link only)
    max_origin_distance: float = MAX_ORIGIN_DISTANCE  # m: received positions farther from the origin are dropped

    def __post_init__(self) -> None:
        if self.link_loss_action not in FAILSAFE_ACTIONS:
            raise ValueError(f"link_loss_action must be one of {FAILSAFE_ACTIONS}, got {self.link_loss_action!r}")
        if self.setpoint_rate <= 2.0:
            raise ValueError(f"setpoint_rate must be above 2 Hz (PX4 leaves OFFBOARD below), got {self.setpoint_rate}")
        for name in ("heartbeat_period", "link_timeout", "command_timeout", "setpoint_timeout", "telemetry_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")


# (message name, id, rate key, required) - what the bridge asks for
_WANTED = (
    ("GLOBAL_POSITION_INT", mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, "fast", True),
    ("ATTITUDE", mavlink.MAVLINK_MSG_ID_ATTITUDE, "fast", True),
    ("GPS_RAW_INT", mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, "fast", True),  # sensing: GPS silence > 2 s = loss
    ("SYS_STATUS", mavlink.MAVLINK_MSG_ID_SYS_STATUS, "slow", True),
    ("LOCAL_POSITION_NED", mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, "fast", False),
    ("VFR_HUD", mavlink.MAVLINK_MSG_ID_VFR_HUD, "slow", False),
    ("EXTENDED_SYS_STATE", mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, "slow", False),
    ("HOME_POSITION", mavlink.MAVLINK_MSG_ID_HOME_POSITION, "home", False),
    ("EKF_STATUS_REPORT", mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT, "slow", False),  # ArduPilot only
)
_STREAMS = (
    (mavlink.MAV_DATA_STREAM_EXTENDED_STATUS, "slow"),
    (mavlink.MAV_DATA_STREAM_POSITION, "fast"),
    (mavlink.MAV_DATA_STREAM_EXTRA1, "fast"),
    (mavlink.MAV_DATA_STREAM_EXTRA2, "slow"),
    (mavlink.MAV_DATA_STREAM_EXTRA3, "slow"),
)
_PARAM_NAME = re.compile(r"^[A-Z0-9_]{1,16}$")
_STATUSTEXT_LEVEL = {0: "error", 1: "error", 2: "error", 3: "error", 4: "warn", 5: "info", 6: "info", 7: "debug"}


class _Sink:
    """The file pymavlink's MAVLink.send() writes to: our send callable, with the outcome kept."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link

    def write(self, buf: bytes) -> None:
        self._link._write(buf)


class MavlinkLink:
    """The ground side of one autopilot link (see the module doc).

    Args:
        vehicle_id: Used in log lines.
        config: The link's settings.
        send: Writes one frame to the transport; returns False if it could not.
        unix_clock: Wall clock for signing timestamps.
    """

    def __init__(
        self,
        vehicle_id: str,
        config: LinkConfig,
        send: Callable[[bytes], bool],
        unix_clock: Callable[[], float] = time.time,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.cfg = config
        self._send_fn = send
        self._unix = unix_clock
        self.stats = LinkStats()
        self.telemetry = Telemetry()
        self.commands = CommandManager(config.command_timeout, config.command_retries)
        self._events: list[LogEvent | FaultEvent] = []
        self._tx = mavlink.MAVLink(_Sink(self), srcSystem=config.gcs_system_id, srcComponent=config.gcs_component_id)
        self._rx = mavlink.MAVLink(None, srcSystem=config.gcs_system_id, srcComponent=config.gcs_component_id)
        self._rx.robust_parsing = True
        self._verifier: SignatureVerifier | None = None
        if config.signing is not None:
            configure_outgoing(self._tx, config.signing, unix_clock())
            self._verifier = SignatureVerifier(config.signing, unix_clock)
        self._t0: float | None = None
        self._now = 0.0
        self._next_heartbeat = -math.inf
        # autopilot identity and link state
        self._target: tuple[int, int] | None = None
        self.flavour = ""
        self.vehicle_class = ""
        self._lost = False
        self._lost_since = 0.0
        self._seq: int | None = None
        # telemetry request
        self._telemetry_asked = -math.inf
        self._telemetry_answers = 0
        self._telemetry_wanted = 0
        self._telemetry_refused: list[str] = []
        self._streams_requested = False
        self._last_telemetry_warn = -math.inf
        # orders
        self._requested: Setpoint | None = None
        self._requested_time = -math.inf
        self._episode_mode: int | None = None
        self._plan: Plan | None = None
        self._switch_attempted = False
        self._stream: Setpoint | None = None
        self._stream_started = 0.0
        self._stream_sent = 0
        self._next_stream = -math.inf
        self._hold_point: np.ndarray | None = None
        self._speed_sent: float | None = None
        self._next_reposition = -math.inf
        self._autopilot_signs = False  # signing_setup: a frame signed with our key came from the autopilot
        self._setup_first = 0.0
        self._next_setup = -math.inf
        self._heading_commands = True
        self._clock_ref: tuple[int, float] | None = None
        self.clock_rate = 1.0  # autopilot seconds per link second (ATTITUDE.time_boot_ms)  # ArduPlane GUIDED_CHANGE_HEADING / _ALTITUDE until refused as unsupported
        self._altitude_sent: tuple[float, float] | None = None  # (ENU z, link time)
        self._latched_mode: int | None = None
        self._failsafe_pending = False
        self._throttle_log: dict[str, float] = {}
        self._said_unsupported = False
        self._adopted_at = 0.0
        self._ready: bool | None = None
        self._last_ready_log = -math.inf

    # ------------------------------------------------------------------ properties
    @property
    def target(self) -> tuple[int, int] | None:
        """(system, component) of the adopted autopilot, or None before its first HEARTBEAT."""
        return self._target

    @property
    def link_ok(self) -> bool:
        return self._target is not None and not self._lost

    @property
    def signing(self) -> SignatureVerifier | None:
        return self._verifier

    def drain_events(self) -> list[LogEvent | FaultEvent]:
        out, self._events = self._events, []
        return out

    # ------------------------------------------------------------------ logging helpers
    def _log(self, level: str, text: str) -> None:
        self._events.append(LogEvent(level, f"{self.vehicle_id}: {text}"))

    def _log_throttled(self, key: str, level: str, text: str, period: float = 5.0) -> None:
        if self._now - self._throttle_log.get(key, -math.inf) >= period:
            self._throttle_log[key] = self._now
            self._log(level, text)

    # ------------------------------------------------------------------ time
    def _time_ms(self) -> int:
        return int(max(0.0, self._now - (self._t0 or 0.0)) * 1000.0) & 0xFFFFFFFF

    # ------------------------------------------------------------------ receiving
    def feed(self, data: bytes, now: float) -> bool:
        """Handle received bytes (one datagram, or a chunk of a stream).

        Returns True if they held an accepted message from the autopilot (for a UDP
        server: the sender's address is the autopilot's).
        """
        self._advance(now)
        self.stats.rx_bytes += len(data)
        self.stats.rx_datagrams += 1
        try:
            parsed = self._rx.parse_buffer(data) or []
        except Exception:  # robust parsing should not raise; never let garbage through
            parsed = []
            self.stats.bad_data += 1
            self._reset_parser()
        if self.cfg.datagram:
            if self._rx.buf_len() > 0:  # a frame cut short: UDP frames never continue in the next datagram
                self.stats.bad_data += 1
            self._reset_parser()
        from_autopilot = False
        for msg in parsed:
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                reason = str(getattr(msg, "reason", ""))
                if "CRC" in reason:
                    self.stats.bad_crc += 1
                else:
                    self.stats.bad_data += 1
                continue
            if mtype.startswith("UNKNOWN"):
                self.stats.unknown_messages += 1
                continue
            if self._verifier is not None and not self._signature_ok(msg):
                continue
            self.stats.rx_messages += 1
            try:
                from_autopilot |= self._handle(msg)
            except Exception as exc:  # a handler bug must not take the link down; say so
                self.stats.bad_data += 1
                self._log_throttled("handler", "error", f"internal error handling {mtype}: {exc!r}")
        self._run_plan()
        self._flush_commands()
        return from_autopilot

    def _reset_parser(self) -> None:
        self._rx.buf = bytearray()
        self._rx.buf_index = 0
        self._rx.expected_length = mavlink.HEADER_LEN_V1 + 2

    def _signature_ok(self, msg: Any) -> bool:
        assert self._verifier is not None
        verdict = self._verifier.check(msg.get_msgbuf())
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if verdict.accepted:
            if self.cfg.signing_setup and not self._autopilot_signs and src == self._target:
                self._autopilot_signs = True
                self._log(
                    "info",
                    f"the autopilot signs its frames with our key {self._now - self._setup_first:.1f} s after "
                    "SETUP_SIGNING: unsigned frames are refused from now on",
                )
            return True
        if verdict == Verdict.UNSIGNED and self.cfg.signing_setup and not self._autopilot_signs:
            # Before SETUP_SIGNING has taken: the autopilot cannot sign yet (only its frames count as such).
            if self._target is None or src == self._target:
                self.stats.unsigned_before_setup += 1
                return True
        if verdict in (Verdict.UNSIGNED, Verdict.MALFORMED):
            self.stats.unsigned_rejected += 1
        elif verdict == Verdict.BAD_SIGNATURE:
            self.stats.bad_signature += 1
        else:
            self.stats.replayed += 1
        self._log_throttled(
            "signing",
            "warn",
            f"dropping {verdict.value} MAVLink messages (last: {msg.get_type()} from system "
            f"{msg.get_srcSystem()}); {self.stats.unsigned_rejected} unsigned, {self.stats.bad_signature} badly "
            f"signed, {self.stats.replayed} replayed so far",
            10.0,
        )
        return False

    def _handle(self, msg: Any) -> bool:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.get_type()
        if self._target is None:
            if mtype == "HEARTBEAT" and self._adoptable(msg, src):
                self._adopt(msg, src)
            else:
                self.stats.foreign += 1
                return False
        if src != self._target:
            self.stats.foreign += 1
            return False
        self._count_sequence(msg.get_seq())
        handler = self._HANDLERS.get(mtype)
        if handler is not None:
            why = frame_problem(msg, self.cfg.origin, self.cfg.max_origin_distance)
            if why:
                self.stats.implausible += 1
                self._log_throttled(
                    f"implausible {mtype}",
                    "warn",
                    f"dropping {mtype} from the autopilot: {why} ({self.stats.implausible} implausible frames so far)",
                    10.0,
                )
                return True
            handler(self, msg)
        return True

    def _adoptable(self, msg: Any, src: tuple[int, int]) -> bool:
        if msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID or msg.type == mavlink.MAV_TYPE_GCS:
            return False
        if src == (self.cfg.gcs_system_id, self.cfg.gcs_component_id):
            return False
        return self.cfg.system_id in (0, src[0])

    def _adopt(self, msg: Any, src: tuple[int, int]) -> None:
        self._target = src
        self._adopted_at = self._now
        self.flavour = flavour_of(msg.autopilot)
        self.vehicle_class = vehicle_class_of(msg.type)
        self.telemetry.heartbeat_time = self._now
        what = {ARDUPILOT: "ArduPilot", PX4: "PX4"}.get(self.flavour, f"autopilot type {msg.autopilot}")
        self._log(
            "info",
            f"autopilot {what} {mav_type_name(msg.type)} is system {src[0]} component {src[1]}; "
            f"external control mode {guided_mode(self.flavour) if self.flavour != OTHER else '(none: telemetry only)'}",
        )
        if not self.vehicle_class:
            self._log("warn", f"{mav_type_name(msg.type)} is not a vehicle class this bridge flies: telemetry only")
        self._request_telemetry()
        if self.flavour == ARDUPILOT and self.vehicle_class == FIXED_WING:  # the heading loop's gain (_send_heading)
            self._send(mavlink.MAVLink_param_request_read_message(src[0], src[1], b"GUIDED_P", -1))

    def _count_sequence(self, seq: int) -> None:
        if self._seq is not None:
            gap = (seq - self._seq - 1) % 256
            if gap < 128:  # a large 'gap' is a reordered or duplicated frame, not a loss
                self.stats.rx_lost += gap
        self._seq = seq

    # --- message handlers (the adopted autopilot only)
    def _on_heartbeat(self, m: Any) -> None:
        t = self.telemetry
        first = t.autopilot < 0
        was_armed, old_mode = t.armed, self.mode_name()
        t.autopilot, t.mav_type, t.base_mode = m.autopilot, m.type, m.base_mode
        t.custom_mode, t.system_status = m.custom_mode, m.system_status
        t.heartbeat_time = self._now
        if self._lost:
            self._on_link_restored()
        if first:
            self._log("info", f"mode {self.mode_name()}, {'armed' if t.armed else 'disarmed'}")
        elif t.armed != was_armed:
            self._log("info", f"{'ARMED' if t.armed else 'DISARMED'} (mode {self.mode_name()})")
        elif self.mode_name() != old_mode:
            self._log("info", f"mode {old_mode} -> {self.mode_name()}")

    def _on_global_position_int(self, m: Any) -> None:
        t = self.telemetry
        t.lat_e7, t.lon_e7, t.alt_mm, t.relative_alt_mm = m.lat, m.lon, m.alt, m.relative_alt
        t.vel_ned_cm = (m.vx, m.vy, m.vz)
        t.global_time = self._now
        t.global_count += 1

    def _on_local_position_ned(self, m: Any) -> None:
        self.telemetry.local_vel_ned = (m.vx, m.vy, m.vz)
        self.telemetry.local_time = self._now

    def _on_attitude(self, m: Any) -> None:
        t = self.telemetry
        # the autopilot's clock rate against ours (SITL_SPEEDUP; 1 for a real autopilot), over >= 2 s
        boot = int(getattr(m, "time_boot_ms", 0))
        ref = self._clock_ref
        if ref is None or boot < ref[0] or self._now < ref[1]:
            self._clock_ref = (boot, self._now)
        elif self._now - ref[1] >= 2.0:
            rate = (boot - ref[0]) * 1e-3 / (self._now - ref[1])
            if 0.05 <= rate <= 100.0:
                self.clock_rate = rate
            self._clock_ref = (boot, self._now)
        t.attitude, t.rates, t.attitude_time = (
            (m.roll, m.pitch, m.yaw),
            (m.rollspeed, m.pitchspeed, m.yawspeed),
            self._now,
        )

    def _on_gps_raw_int(self, m: Any) -> None:
        t = self.telemetry
        t.fix_type, t.gps_lat_e7, t.gps_lon_e7, t.gps_alt_mm = m.fix_type, m.lat, m.lon, m.alt
        t.eph, t.epv, t.satellites = m.eph, m.epv, m.satellites_visible
        t.h_acc_mm, t.v_acc_mm = getattr(m, "h_acc", 0), getattr(m, "v_acc", 0)
        t.gps_time = self._now
        t.gps_count += 1

    def _on_sys_status(self, m: Any) -> None:
        t = self.telemetry
        t.battery_remaining = m.battery_remaining
        t.sensors_present, t.sensors_health = m.onboard_control_sensors_present, m.onboard_control_sensors_health
        t.sys_status_time = self._now

    def _on_vfr_hud(self, m: Any) -> None:
        self.telemetry.throttle_percent, self.telemetry.airspeed = m.throttle, m.airspeed
        self.telemetry.vfr_time = self._now

    def _on_extended_sys_state(self, m: Any) -> None:
        self.telemetry.landed_state, self.telemetry.landed_time = m.landed_state, self._now

    def _on_ekf_status_report(self, m: Any) -> None:
        self.telemetry.ekf_flags, self.telemetry.ekf_time = m.flags, self._now

    def _on_home_position(self, m: Any) -> None:
        self.telemetry.home = (m.latitude, m.longitude, m.altitude)

    def _on_statustext(self, m: Any) -> None:
        text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
        text = sanitize(text.rstrip("\x00").strip())
        self.telemetry.statustext.append((m.severity, text))
        self._log(_STATUSTEXT_LEVEL.get(int(m.severity) & 7, "info"), f"autopilot says: {text}")

    def _on_param_value(self, m: Any) -> None:
        name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        if _PARAM_NAME.match(name) and math.isfinite(m.param_value):
            self.telemetry.params[name] = (float(m.param_value), self._now)

    def _on_command_ack(self, m: Any) -> None:
        if getattr(m, "target_system", 0) not in (0, self.cfg.gcs_system_id):
            return  # another ground station's command
        self.commands.on_ack(int(m.command), int(m.result), self._now)

    _HANDLERS = {
        "HEARTBEAT": _on_heartbeat,
        "GLOBAL_POSITION_INT": _on_global_position_int,
        "LOCAL_POSITION_NED": _on_local_position_ned,
        "ATTITUDE": _on_attitude,
        "GPS_RAW_INT": _on_gps_raw_int,
        "SYS_STATUS": _on_sys_status,
        "VFR_HUD": _on_vfr_hud,
        "EXTENDED_SYS_STATE": _on_extended_sys_state,
        "EKF_STATUS_REPORT": _on_ekf_status_report,
        "HOME_POSITION": _on_home_position,
        "STATUSTEXT": _on_statustext,
        "COMMAND_ACK": _on_command_ack,
        "PARAM_VALUE": _on_param_value,
    }

    # ------------------------------------------------------------------ state queries
    def mode_name(self) -> str:
        t = self.telemetry
        if self._target is None:
            return "NO_AUTOPILOT"
        return autopilot_mode_name(self.flavour, self.vehicle_class, t.custom_mode, t.base_mode)

    def position_enu(self, max_age: float = 3.0) -> np.ndarray | None:
        """ENU position from GLOBAL_POSITION_INT about the map origin, or None (none yet / stale / 0,0)."""
        t = self.telemetry
        if self._now - t.global_time > max_age or (t.lat_e7 == 0 and t.lon_e7 == 0):
            return None
        return frames.global_int_to_enu(t.lat_e7, t.lon_e7, t.alt_mm, self.cfg.origin)

    def velocity_enu(self) -> np.ndarray:
        """ENU velocity: LOCAL_POSITION_NED's (float m/s) when fresh, else GLOBAL_POSITION_INT's (cm/s)."""
        t = self.telemetry
        if self._now - t.local_time <= 1.0 and t.local_time >= t.global_time - 1.0:
            return frames.ned_to_enu(np.array(t.local_vel_ned, dtype=float))
        return frames.ned_to_enu(np.array(t.vel_ned_cm, dtype=float) * 0.01)

    def home_z(self) -> float | None:
        """ENU z of home: HOME_POSITION, else the current height minus GLOBAL_POSITION_INT.relative_alt."""
        t = self.telemetry
        if t.home is not None:
            return float(frames.global_int_to_enu(*t.home, self.cfg.origin)[2])
        p = self.position_enu()
        return None if p is None else float(p[2]) - t.relative_alt_mm * 1e-3

    def landed(self) -> bool:
        """On the ground: EXTENDED_SYS_STATE when fresh, else disarmed or (below 1 m over home and slow)."""
        t = self.telemetry
        if self._now - t.landed_time <= 3.0 and t.landed_state != mavlink.MAV_LANDED_STATE_UNDEFINED:
            return t.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
        if not t.armed:
            return True
        p = self.position_enu()
        if p is None:
            return False
        return t.relative_alt_mm < 1000 and float(np.linalg.norm(self.velocity_enu())) < 0.5

    def flying(self) -> bool:
        return self.telemetry.armed and not self.landed()

    def readiness(self) -> tuple[bool, str]:
        """(ready to arm and fly, what is missing)."""
        t = self.telemetry
        missing = []
        if t.system_status in (mavlink.MAV_STATE_BOOT, mavlink.MAV_STATE_CALIBRATING):
            missing.append(f"system status {t.system_status} (booting / calibrating)")
        if self.position_enu() is None:
            missing.append("no GLOBAL_POSITION_INT position yet")
        if t.fix_type < mavlink.GPS_FIX_TYPE_3D_FIX:
            missing.append("no GPS_RAW_INT yet" if t.fix_type < 0 else f"GPS fix type {t.fix_type} (need 3D)")
        if self._now - t.ekf_time <= 5.0:
            if (t.ekf_flags & _EKF_NEEDED) != _EKF_NEEDED or t.ekf_flags & _EKF_BAD:
                missing.append(f"EKF not ready (EKF_STATUS_REPORT flags 0x{t.ekf_flags:x})")
        if t.sensors_present & _PREARM_CHECK and not t.sensors_health & _PREARM_CHECK:
            missing.append("pre-arm checks failing (SYS_STATUS)")
        return not missing, "; ".join(missing)

    def status(self) -> LinkStatus:
        t = self.telemetry
        ready, why = self.readiness()
        battery = t.battery_remaining / 100.0 if 0 <= t.battery_remaining <= 100 else math.nan
        throttle = t.throttle_percent / 100.0 if 0 <= t.throttle_percent <= 100 else math.nan
        fresh = self._now - t.vfr_time <= AIRSPEED_STALE
        plausible = fresh and math.isfinite(t.airspeed) and 0.0 <= t.airspeed <= MAX_SPEED
        airspeed = float(t.airspeed) if plausible else math.nan
        return LinkStatus(
            vehicle_id=self.vehicle_id,
            flavour=self.flavour,
            vehicle_class=self.vehicle_class,
            vehicle_model=mav_type_name(t.mav_type) if t.mav_type >= 0 else "",
            mode=self.mode_name(),
            setpoint_mode=self._requested.mode if self._requested is not None else NO_SETPOINT,
            armed=t.armed,
            link_ok=self.link_ok,
            last_setpoint_age=self._now - self._requested_time if self._requested is not None else -1.0,
            battery_fraction=battery,
            throttle=throttle,
            heartbeat_loss=self._lost,
            ready=ready,
            ready_reason=why,
            airspeed=airspeed,
        )

    # ------------------------------------------------------------------ sending
    def _write(self, buf: bytes) -> None:
        ok = False
        try:
            ok = bool(self._send_fn(buf))
        except OSError:
            ok = False
        if ok:
            self.stats.tx_messages += 1
            self.stats.tx_bytes += len(buf)
        else:
            self.stats.tx_dropped += 1

    def _send(self, msg: Any) -> None:
        if self._verifier is not None:
            refresh_timestamp(self._tx, self._unix(), self._verifier.timestamp)
        self._tx.send(msg)

    def _send_command(self, cmd: Command) -> None:
        assert self._target is not None
        sysid, compid = self._target
        p = cmd.params
        confirmation = max(0, min(255, cmd.attempts - 1))
        if cmd.frame is None:
            msg = mavlink.MAVLink_command_long_message(sysid, compid, cmd.command, confirmation, *p)
        else:  # COMMAND_INT has no confirmation field
            msg = mavlink.MAVLink_command_int_message(
                sysid, compid, cmd.frame, cmd.command, 0, 0, p[0], p[1], p[2], p[3], int(p[4]), int(p[5]), p[6]
            )
        self._send(msg)

    def _flush_commands(self) -> None:
        if self._target is None:
            return
        for cmd in self.commands.due(self._now):
            if cmd.attempts > 1 and cmd.tag not in ("stream", "telemetry"):
                self._log(
                    "warn",
                    f"{cmd.name}: no ACK after {self.cfg.command_timeout:g} s, sending again (attempt {cmd.attempts})",
                )
            self._send_command(cmd)

    def _command(
        self,
        command: int,
        params: Sequence[float],
        name: str,
        *,
        frame: int | None = None,
        tag: str = "plan",
        retries: int | None = None,
        on_done: Callable[[Command, int], None] | None = None,
    ) -> Command:
        p = tuple(float(v) for v in params) + (0.0,) * (7 - len(params))
        return Command(command, p[:7], name, frame=frame, tag=tag, retries=retries, on_done=on_done)  # type: ignore[arg-type]

    # ------------------------------------------------------------------ the clock
    def _advance(self, now: float) -> None:
        if self._t0 is None:
            self._t0 = now
        self._now = max(self._now, float(now))

    def tick(self, now: float) -> None:
        """Run the timed work: heartbeat, link watch, telemetry watch, plans, setpoint stream, command retries."""
        self._advance(now)
        if now >= self._next_heartbeat:
            self._send(
                mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
                )
            )
            self._next_heartbeat = (
                now + self.cfg.heartbeat_period
                if now - self._next_heartbeat > self.cfg.heartbeat_period
                else self._next_heartbeat + self.cfg.heartbeat_period
            )
        if self._target is None:
            return
        self._watch_link()
        if self._verifier is not None and self.cfg.signing_setup and not self._autopilot_signs and not self._lost:
            self._send_setup_signing()
        if not self._lost:
            self._watch_telemetry()
            self._watch_readiness()
            self._start_episode_if_needed()
            self._maybe_switch_to_guided()
            self._stream_setpoint()
        self._run_plan()
        self._flush_commands()

    def _send_setup_signing(self) -> None:
        """SETUP_SIGNING with our key every 2 s until the autopilot's frames come signed (ArduPilot takes it at once)."""
        if self._now < self._next_setup or self._target is None or self._verifier is None:
            return
        if self._next_setup == -math.inf:
            self._setup_first = self._now
            self._log(
                "warn",
                f"sending SETUP_SIGNING to system {self._target[0]}: the key travels in clear, "
                "so do this only over a trusted link (USB, SITL's TCP port, a wire)",
            )
        self._next_setup = self._now + 2.0
        self._send(
            mavlink.MAVLink_setup_signing_message(
                self._target[0], self._target[1], self._verifier.config.key, self._verifier.timestamp
            )
        )

    # ------------------------------------------------------------------ link loss
    def _watch_link(self) -> None:
        age = self._now - self.telemetry.heartbeat_time
        if not self._lost and age >= self.cfg.link_timeout:
            self._on_link_lost(age)

    def _on_link_lost(self, age: float) -> None:
        self._lost = True
        self._lost_since = self._now - age
        self.stats.link_losses += 1
        action = self.cfg.link_loss_action
        what = self._start_failsafe(action, during_loss=True)
        text = (
            f"link lost: no HEARTBEAT from system {self._target[0] if self._target else '?'} for {age:.1f} s "
            f"(link_timeout {self.cfg.link_timeout:g} s); failsafe '{action}': {what}"
        )
        self._log("error", text)
        self._events.append(FaultEvent(True, age, self.cfg.link_timeout, action, text))

    def _start_failsafe(self, action: str, during_loss: bool) -> str:
        """Command the link-loss action; a sentence saying what was done."""
        if action == "none":
            self._failsafe_pending = False
            return "nothing commanded (link_loss_action none)"
        if not self.telemetry.armed:
            self._failsafe_pending = False
            return "not needed, the vehicle is disarmed"
        if not self.vehicle_class or self.flavour == OTHER:
            self._failsafe_pending = False
            return "cannot be commanded to this autopilot / vehicle type"
        self._cancel_orders()
        self._latched_mode = self._requested.mode if self._requested is not None else None
        self._episode_mode = None  # a discrete order repeated after the loss is carried out again
        self._failsafe_pending = True
        steps = self._failsafe_steps(action)
        self._start_plan(
            Plan(
                f"link-loss failsafe {action.upper()}",
                steps,
                on_fail=self._failsafe_failed,
                on_success=self._failsafe_done,
            )
        )
        if during_loss:
            return (
                f"commanding {steps[0].name} now (it gets through if only the downlink failed; sent again when the "
                "link returns unless acknowledged; the autopilot's own GCS failsafe remains the safety net)"
            )
        return f"commanding {steps[0].name}"

    def _failsafe_steps(self, action: str) -> list[CommandStep | WaitStep]:
        if action == "rtl":
            return [self._rtl_step()]
        if action == "land":
            return [self._land_step()]
        return [self._mode_step(hold_mode(self.flavour, self.vehicle_class))]

    def _failsafe_failed(self, why: str) -> None:
        # Unanswered while the link is down: pending for the reconnect; refused on a live link: given up.
        self._failsafe_pending = self._lost

    def _failsafe_done(self) -> None:
        self._failsafe_pending = False

    def _on_link_restored(self) -> None:
        downtime = self._now - self._lost_since
        self._lost = False
        self._seq = None
        text = f"link restored after {downtime:.1f} s without HEARTBEAT"
        if self._failsafe_pending:
            plan_running = (
                self._plan is not None and self._plan.state == "running" and self._plan.name.startswith("link-loss")
            )
            if not plan_running:
                what = self._start_failsafe(self.cfg.link_loss_action, during_loss=False)
                text += f"; the failsafe was not acknowledged during the loss: {what}"
        self._log("warn", text)
        self._events.append(FaultEvent(False, downtime, self.cfg.link_timeout, self.cfg.link_loss_action, text))
        self._request_telemetry()

    # ------------------------------------------------------------------ telemetry request
    def _rate_hz(self, key: str) -> float:
        return {"fast": self.cfg.telemetry_rate, "slow": self.cfg.status_telemetry_rate, "home": 0.2}[key]

    def _request_telemetry(self) -> None:
        self.commands.cancel("telemetry")
        self._telemetry_asked = self._now
        self._telemetry_answers = 0
        self._telemetry_refused = []
        self._streams_requested = False
        wanted = [w for w in _WANTED if w[0] != "EKF_STATUS_REPORT" or self.flavour == ARDUPILOT]
        self._telemetry_wanted = len(wanted)
        for name, msg_id, key, required in wanted:
            interval_us = 1e6 / self._rate_hz(key)
            self.commands.submit(
                self._command(
                    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                    (msg_id, interval_us),
                    f"SET_MESSAGE_INTERVAL {name}",
                    tag="telemetry",
                    retries=1,
                    on_done=lambda c, r, n=name, req=required: self._on_interval_answer(n, req, r),
                )
            )
        self._flush_commands()

    def _on_interval_answer(self, name: str, required: bool, result: int) -> None:
        self._telemetry_answers += 1
        if result != ACCEPTED and required:
            self._telemetry_refused.append(f"{name} ({result_name(result)})")
        if self._telemetry_answers >= self._telemetry_wanted and self._telemetry_refused:
            self._log(
                "warn",
                f"SET_MESSAGE_INTERVAL refused for {', '.join(self._telemetry_refused)}: falling back to REQUEST_DATA_STREAM",
            )
            self._request_streams()

    def _request_streams(self) -> None:
        assert self._target is not None
        for stream_id, key in _STREAMS:
            rate = max(1, round(self._rate_hz(key)))
            self._send(
                mavlink.MAVLink_request_data_stream_message(self._target[0], self._target[1], stream_id, rate, 1)
            )
        self._streams_requested = True

    def _watch_telemetry(self) -> None:
        t = self.telemetry
        timeout = self.cfg.telemetry_timeout
        if self._now - self._telemetry_asked < timeout or self._now - t.global_time < timeout:
            return
        if self._now - self._last_telemetry_warn < timeout:
            return
        self._last_telemetry_warn = self._now
        self._log(
            "warn",
            f"no GLOBAL_POSITION_INT for {min(self._now - t.global_time, self._now - self._telemetry_asked):.0f} s after "
            "asking for telemetry: asking again (SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM)",
        )
        self._request_telemetry()
        self._request_streams()

    def _watch_readiness(self) -> None:
        """Say when the autopilot becomes ready (EKF/GPS), and what it waits for while it is not."""
        ready, why = self.readiness()
        if ready and self._ready is not True:
            self._log(
                "info",
                f"autopilot ready to fly (position, 3D GPS fix, EKF) {self._now - self._adopted_at:.1f} s after its first heartbeat",
            )
        elif not ready and self._now - self._adopted_at >= 3.0:
            if self._ready is True or self._now - self._last_ready_log >= self.cfg.ready_log_period:
                self._last_ready_log = self._now
                self._log("warn" if self._ready else "info", f"autopilot not ready: waiting for {why}")
        if ready or self._now - self._adopted_at >= 3.0:
            self._ready = ready

    # ------------------------------------------------------------------ orders
    def set_setpoint(self, sp: Setpoint, now: float) -> bool:
        """Take an AutopilotSetpoint; False (counted and logged) if it is refused."""
        self._advance(now)
        why = setpoint_problem(sp, self.cfg.fence)
        if why:
            self.stats.setpoints_rejected += 1
            self._log_throttled(
                "bad_setpoint", "warn", f"refusing setpoint: {why} ({self.stats.setpoints_rejected} so far)"
            )
            return False
        if self._latched_mode is not None:
            if sp.mode == self._latched_mode and sp.mode in STREAM_MODES:
                self.stats.setpoints_latched += 1
                self._log_throttled(
                    "latched",
                    "warn",
                    f"ignoring {SETPOINT_MODES[sp.mode]} setpoints after the link-loss failsafe until an order of "
                    f"another mode arrives ({self.stats.setpoints_latched} so far)",
                )
                return False
            self._log("info", f"a {SETPOINT_MODES[sp.mode]} order ends the link-loss failsafe latch")
            self._latched_mode = None
            self._failsafe_pending = False
        self._requested = sp
        self._requested_time = self._now
        if self._episode_mode == sp.mode:
            self._update_episode(sp)
        self._start_episode_if_needed()
        if self.link_ok:
            self._stream_setpoint()  # a new stream starts now, not at the next tick
        self._run_plan()
        self._flush_commands()
        return True

    def _start_episode_if_needed(self) -> None:
        sp = self._requested
        if sp is None or self._target is None or self._lost or sp.mode == self._episode_mode:
            return
        if self._now - self._requested_time > self.cfg.setpoint_timeout:
            return  # a stale order (e.g. from before the link came up) is not acted on
        if self._latched_mode is not None and sp.mode == self._latched_mode:
            return
        self._episode_mode = sp.mode
        if not self.vehicle_class or self.flavour == OTHER:
            if not self._said_unsupported:
                self._said_unsupported = True
                self._log("warn", f"{SETPOINT_MODES[sp.mode]} ignored: this autopilot / vehicle type is telemetry only")
            return
        self._cancel_orders()
        self._switch_attempted = False
        m, plane = sp.mode, self.vehicle_class == FIXED_WING
        if m == TAKEOFF:
            if self.flying():
                p = self.position_enu()
                if p is not None:
                    self._log("info", f"TAKEOFF while flying: going to z = {sp.takeoff_altitude:.1f} m here")
                    self._start_stream(Setpoint(POSITION, position=(float(p[0]), float(p[1]), sp.takeoff_altitude)))
                return
            self._start_plan(self._takeoff_plan(sp))
        elif m == LAND:
            self._start_plan(Plan("LAND", [self._land_step()]))
        elif m == RETURN:
            self._start_plan(Plan("RETURN", [self._rtl_step()]))
        elif m == HOLD and plane and not self.flying():
            self._log("info", "HOLD on the ground: nothing to do")
        elif m == HOLD and plane:
            self._start_plan(Plan("HOLD", [self._mode_step(hold_mode(self.flavour, self.vehicle_class))]))
        elif m == HOLD:
            if not self.flying():
                self._log("info", "HOLD on the ground: nothing to do")
                return
            self._hold_point = self.position_enu()
            self._start_stream(sp)
            where = "" if self._hold_point is None else " at ({:.1f}, {:.1f}, {:.1f})".format(*self._hold_point)
            self._log("info", f"HOLD{where}")
        else:
            self._start_stream(sp)

    def _update_episode(self, sp: Setpoint) -> None:
        if self._stream is not None and sp.mode in STREAM_MODES and sp.mode != HOLD:
            self._stream = sp

    def _cancel_orders(self) -> None:
        if self._plan is not None and self._plan.state == "running":
            self._plan.state = "cancelled"
        self._plan = None
        self.commands.cancel("plan")
        self.commands.cancel("stream")
        self._stream = None
        self._hold_point = None

    def _start_stream(self, sp: Setpoint) -> None:
        self._stream = sp
        self._stream_started = self._now
        self._stream_sent = 0
        self._next_stream = self._now
        self._speed_sent = None
        self._next_reposition = self._now

    def _maybe_switch_to_guided(self) -> None:
        """One switch into GUIDED / OFFBOARD per order episode, once armed (the stream is already running)."""
        if self._stream is None or self._switch_attempted or not self.telemetry.armed:
            return
        if self._plan is not None and self._plan.state == "running":
            return
        self._switch_attempted = True
        mode = guided_mode(self.flavour)
        steps: list[CommandStep | WaitStep] = []
        if self.flavour == PX4:
            warm = self.cfg.offboard_warmup

            def warmed(now: float) -> bool:
                return now - self._stream_started >= warm and self._stream_sent >= 3

            steps.append(
                WaitStep(
                    "setpoint stream before OFFBOARD",
                    warmed,
                    lambda: f"{self._stream_sent} setpoints sent in {self._now - self._stream_started:.1f} s",
                    timeout=10.0 + warm,
                )
            )
        steps.append(self._mode_step(mode))
        self._start_plan(Plan(f"{SETPOINT_MODES[self._stream.mode]} in {mode}", steps))

    def _stream_setpoint(self) -> None:
        sp = self._stream
        if sp is None:
            return
        if sp.mode in (VELOCITY, HEADING_ALT_SPEED) and self._now - self._requested_time > self.cfg.setpoint_timeout:
            self._hold_point = self.position_enu()
            self._log(
                "warn",
                f"no {SETPOINT_MODES[sp.mode]} setpoint for {self._now - self._requested_time:.1f} s "
                f"(setpoint_timeout {self.cfg.setpoint_timeout:g} s): holding position",
            )
            sp = self._stream = Setpoint(HOLD)
        if self._now < self._next_stream:
            return
        if not self.telemetry.armed and self.flavour != PX4:
            # Nothing to steer on the ground (and ArduPlane's DO_REPOSITION would switch a disarmed, perhaps
            # still initialising, autopilot to GUIDED). PX4 gets its stream before OFFBOARD, armed or not.
            self._log_throttled(
                "disarmed stream", "info", f"{SETPOINT_MODES[sp.mode]} not sent: the vehicle is disarmed", 30.0
            )
            return
        period = 1.0 / self.cfg.setpoint_rate
        self._next_stream = max(self._next_stream + period, self._now)
        ctx = MappingContext(
            flavour=self.flavour,
            vclass=self.vehicle_class,
            origin=self.cfg.origin,
            target=self._target or (0, 0),
            time_ms=self._time_ms(),
            position=self.position_enu(),
            climb_gain=self.cfg.climb_gain,
            max_climb=self.cfg.max_climb_rate,
            lookahead=self.cfg.plane_lookahead,
        )
        out = map_setpoint(sp, ctx, self._hold_point)
        if self._stream_sent == 0:
            self._stream_started = self._now  # PX4's warm-up counts from the first setpoint sent
        if out.message is not None:
            self._send(out.message)
            self._stream_sent += 1
        use_heading = out.heading is not None and self._heading_commands
        if use_heading and self.mode_name() == "GUIDED" and self._now >= self._next_reposition:
            assert out.heading is not None
            self._next_reposition = self._now + self.cfg.reposition_period
            self._send_heading(*out.heading)
            self._stream_sent += 1
        if use_heading:
            return  # speed and altitude go with the heading (GUIDED_CHANGE_SPEED / _ALTITUDE)
        elif not use_heading and out.reposition is not None and self._now >= self._next_reposition:
            self._next_reposition = self._now + self.cfg.reposition_period
            self.commands.cancel("stream")
            self.commands.submit(self._reposition(out.reposition))
            self._stream_sent += 1
        if out.speed is not None and (self._speed_sent is None or abs(out.speed - self._speed_sent) > 0.2):
            self._speed_sent = out.speed
            self.commands.cancel("speed")
            self.commands.submit(
                self._command(
                    mavlink.MAV_CMD_DO_CHANGE_SPEED,
                    (0.0 if self.vehicle_class == FIXED_WING else 1.0, out.speed, -1.0),
                    f"DO_CHANGE_SPEED {out.speed:.1f} m/s",
                    tag="speed",
                    on_done=self._on_speed_answer,
                )
            )

    def _send_heading(self, yaw: float, yaw_rate: float, airspeed: float, z: float) -> None:
        """ArduPlane in GUIDED: fly ENU ``yaw`` turning at ``yaw_rate``, at ``airspeed``, climbing or sinking to ``z``.

        ArduPlane's guided heading loop is proportional only (GUIDED_P centidegrees of bank per radian of
        heading error, no I, no feed-forward): in a steady turn it lags by bank / GUIDED_P. The heading sent
        leads by that much, the bank of the ordered turn rate (atan(V omega / g)) over the gain, so a
        level-1 orbit is flown at its radius and not ~40 % outside it.
        """
        gain = self.telemetry.params.get("GUIDED_P", (5000.0, 0.0))[0]
        k = math.radians(max(gain, 100.0) / 100.0)  # rad of bank per rad of heading error
        v = airspeed if math.isfinite(airspeed) and airspeed > 0 else 0.0
        # The turn rate to lead for: the ordered one, or the one the plane flies now if larger in the same
        # sense (ATTITUDE yawspeed, NED) - on a circle of radius d it is V/d, whose bank the P loop must
        # hold without a heading error, so the error left is the orbit field's own correction.
        t = self.telemetry
        flown = -t.rates[2] if self._now - t.attitude_time < 1.0 else 0.0  # ENU yaw rate
        rate = yaw_rate
        if yaw_rate and flown * yaw_rate > 0 and abs(flown) > abs(yaw_rate):
            rate = flown
        bank = math.atan(v * abs(rate) / GRAVITY)
        # and by the turn made while the command travels: half an update period plus the ROS chain's latency
        # (autopilot -> bridge -> sensing -> vehicle control -> bridge: heading_latency), in the autopilot's time
        delay = (0.5 * self.cfg.reposition_period + self.cfg.heading_latency) * self.clock_rate
        lead = math.copysign(min(bank / k + abs(rate) * delay, math.radians(45.0)), rate) if rate else 0.0
        heading_deg = math.degrees(frames.yaw_enu_to_heading_ned(yaw + lead)) % 360.0
        self.commands.cancel("stream")
        self.commands.submit(
            self._command(
                MAV_CMD_GUIDED_CHANGE_HEADING,
                (1.0, heading_deg, GRAVITY * math.tan(math.radians(45.0)), 0.0, 0.0, 0.0, 0.0),
                f"GUIDED_CHANGE_HEADING {heading_deg:.0f} deg",
                frame=mavlink.MAV_FRAME_GLOBAL,
                tag="stream",
                retries=0,
                on_done=self._on_heading_answer,
            )
        )
        last = self._altitude_sent
        if last is None or abs(last[0] - z) > 0.5 or self._now - last[1] > 5.0:
            self._altitude_sent = (z, self._now)
            amsl = frames.enu_to_geodetic(0.0, 0.0, z, self.cfg.origin)[2]
            self.commands.cancel("altitude")
            self.commands.submit(
                self._command(
                    MAV_CMD_GUIDED_CHANGE_ALTITUDE,
                    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, amsl),
                    f"GUIDED_CHANGE_ALTITUDE {amsl:.1f} m AMSL",
                    frame=mavlink.MAV_FRAME_GLOBAL,
                    tag="altitude",
                    retries=0,
                    on_done=self._on_heading_answer,
                )
            )
        if v > 0 and (self._speed_sent is None or abs(v - self._speed_sent) > 0.2):
            self._speed_sent = v
            self.commands.cancel("speed")
            self.commands.submit(
                self._command(
                    MAV_CMD_GUIDED_CHANGE_SPEED,
                    (0.0, v, 0.0, 0.0, 0.0, 0.0, 0.0),
                    f"GUIDED_CHANGE_SPEED {v:.1f} m/s",
                    frame=mavlink.MAV_FRAME_GLOBAL,
                    tag="speed",
                    retries=1,
                    on_done=self._on_speed_answer,
                )
            )

    def _on_heading_answer(self, cmd: Command, result: int) -> None:
        if result in (mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_DENIED) and self._heading_commands:
            self._heading_commands = False
            self._speed_sent = None  # DO_CHANGE_SPEED from now on
            self._log(
                "warn",
                f"{cmd.name}: {result_name(result)}: flying HEADING_ALT_SPEED with DO_REPOSITION points "
                f"{self.cfg.plane_lookahead:g} m ahead instead",
            )
        elif result not in (ACCEPTED, TIMEOUT):
            self._log_throttled("heading", "warn", f"{cmd.name}: {result_name(result)}")
        if result != ACCEPTED:
            self._altitude_sent = None

    def _on_speed_answer(self, cmd: Command, result: int) -> None:
        if result != ACCEPTED:
            self._log_throttled("speed", "warn", f"{cmd.name}: {result_name(result)}")
            self._speed_sent = None

    def _reposition(self, enu: np.ndarray) -> Command:
        lat, lon, alt = frames.enu_to_global_int(enu, self.cfg.origin)
        return self._command(
            mavlink.MAV_CMD_DO_REPOSITION,
            (-1.0, float(mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), 0.0, math.nan, lat, lon, alt),
            "DO_REPOSITION",
            frame=mavlink.MAV_FRAME_GLOBAL_INT,
            tag="stream",
            retries=0,
        )

    # --- plan building blocks
    def _mode_step(self, mode: str, fallback: CommandStep | None = None) -> CommandStep:
        params = set_mode_params(self.flavour, self.vehicle_class, mode)
        return CommandStep(
            f"mode {mode}",
            lambda: self._command(mavlink.MAV_CMD_DO_SET_MODE, params, f"DO_SET_MODE {mode}"),
            skip=lambda: self.mode_name() == mode,
            fallback=fallback,
        )

    def _arm_step(self) -> CommandStep:
        return CommandStep(
            "ARM",
            lambda: self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0), "ARM"),
            skip=lambda: self.telemetry.armed,
        )

    def _land_step(self) -> CommandStep:
        alt = CommandStep("mode LAND", lambda: self._mode_cmd("LAND"))
        if self.vehicle_class == FIXED_WING and self.flavour == ARDUPILOT:
            alt = CommandStep(
                "DO_LAND_START",
                lambda: self._command(mavlink.MAV_CMD_DO_LAND_START, (), "DO_LAND_START"),
                fallback=None,
            )
        nan = math.nan
        return CommandStep(
            "NAV_LAND",
            lambda: self._command(mavlink.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, nan, nan, nan, nan), "NAV_LAND"),
            fallback=alt,
        )

    def _rtl_step(self) -> CommandStep:
        return CommandStep(
            "NAV_RETURN_TO_LAUNCH",
            lambda: self._command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), "NAV_RETURN_TO_LAUNCH"),
            fallback=CommandStep("mode RTL", lambda: self._mode_cmd("RTL")),
        )

    def _param_step(self, name: str, value: Callable[[], float], tolerance: float = 0.05) -> WaitStep:
        """PARAM_SET ``name`` (REAL32) every command_timeout until the autopilot's PARAM_VALUE echoes it.

        Fails the plan after command_retries + 1 sends without a matching echo (the autopilot refused or
        clamped it: the log says the value it reports).
        """
        state: dict[str, float] = {"sent": 0.0, "next": -math.inf, "asked": -math.inf}

        def until(now: float) -> bool:
            if "value" not in state:
                state["value"] = float(value())
            want = state["value"]
            got = self.telemetry.params.get(name)
            if got is not None and got[1] >= state["asked"] and abs(got[0] - want) <= tolerance:
                self._log("info", f"parameter {name} = {got[0]:g} (was asked for {want:g})")
                return True
            if now >= state["next"] and state["sent"] <= self.cfg.command_retries and self._target is not None:
                if state["sent"] == 0:
                    state["asked"] = now
                state["sent"] += 1
                state["next"] = now + self.cfg.command_timeout
                self._send(
                    mavlink.MAVLink_param_set_message(
                        self._target[0], self._target[1], name.encode(), want, mavlink.MAV_PARAM_TYPE_REAL32
                    )
                )
            return False

        def why() -> str:
            got = self.telemetry.params.get(name)
            told = "no PARAM_VALUE" if got is None else f"the autopilot reports {got[0]:g}"
            return f"{name} := {state.get('value', math.nan):g}: {told} after {int(state['sent'])} PARAM_SET"

        return WaitStep(
            f"PARAM_SET {name}", until, why, timeout=self.cfg.command_timeout * (self.cfg.command_retries + 1.5)
        )

    def _mode_cmd(self, mode: str) -> Command:
        return self._command(
            mavlink.MAV_CMD_DO_SET_MODE, set_mode_params(self.flavour, self.vehicle_class, mode), f"DO_SET_MODE {mode}"
        )

    def _takeoff_plan(self, sp: Setpoint) -> Plan:
        z = sp.takeoff_altitude

        def takeoff_cmd() -> Command:
            nan = math.nan
            if self.flavour == PX4:  # PX4: param7 is AMSL, lat/lon NaN = here
                p = self.position_enu()
                x, y = (0.0, 0.0) if p is None else (float(p[0]), float(p[1]))
                alt = frames.enu_to_geodetic(x, y, z, self.cfg.origin)[2]
                return self._command(
                    mavlink.MAV_CMD_NAV_TAKEOFF, (-1.0, 0.0, 0.0, nan, nan, nan, alt), f"NAV_TAKEOFF {alt:.1f} m AMSL"
                )
            home = self.home_z()
            rel = z - (home if home is not None else 0.0)
            return self._command(
                mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, nan, 0.0, 0.0, rel), f"NAV_TAKEOFF {rel:.1f} m above home"
            )

        def arm_cmd() -> Command:
            return self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0), "ARM")

        def on_fail(why: str) -> None:
            armed_by_us = any(a.startswith("ARM: ACCEPTED") for a in plan.attempts)
            if armed_by_us and self.landed():
                self._log("warn", "disarming: armed for a takeoff that did not happen")
                self.commands.submit(
                    self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, 0.0), "DISARM", tag="safety")
                )

        ready = WaitStep("EKF/GPS readiness", lambda now: self.readiness()[0], lambda: self.readiness()[1])
        takeoff = CommandStep("NAV_TAKEOFF", takeoff_cmd)
        arm = CommandStep("ARM", arm_cmd, skip=lambda: self.telemetry.armed)
        steps: list[CommandStep | WaitStep] = [ready]
        if self.flavour == ARDUPILOT and self.vehicle_class == MULTIROTOR:
            steps.append(self._mode_step("GUIDED"))  # arm in GUIDED, then take off at once (it disarms in ~10 s)
        elif self.flavour == ARDUPILOT:
            # ArduPlane (not a QuadPlane) answers NAV_TAKEOFF with FAILED: mode TAKEOFF climbs to TKOFF_ALT
            # (m above home), so that is set to the ordered altitude first.
            # TKOFF_ALT is whole metres (an integer parameter of ArduPlane): rounded.
            def rel_alt() -> float:
                home = self.home_z()
                return float(max(TKOFF_ALT_MIN, round(z - (home if home is not None else 0.0))))

            steps.append(self._param_step("TKOFF_ALT", rel_alt, tolerance=0.5))
            takeoff.fallback = CommandStep("mode TAKEOFF", lambda: self._mode_cmd("TAKEOFF"))
        steps += [arm, takeoff]
        plan = Plan(f"TAKEOFF to z = {z:.1f} m", steps, on_fail=on_fail)
        return plan

    # --- the plan executor
    def _start_plan(self, plan: Plan) -> None:
        if self._plan is not None and self._plan.state == "running":
            self._plan.state = "cancelled"
            self.commands.cancel("plan")
        plan.started = plan.step_started = self._now
        self._plan = plan
        self._log("info", f"{plan.name}: {' -> '.join(s.name for s in plan.steps)}")
        self._run_plan()

    def _run_plan(self) -> None:
        plan = self._plan
        while plan is not None and plan.state == "running" and self._target is not None:
            if plan.index >= len(plan.steps):
                plan.state = "done"
                self._log("info", f"{plan.name}: done in {self._now - plan.started:.1f} s")
                if plan.on_success is not None:
                    plan.on_success()
                return
            step = plan.steps[plan.index]
            if isinstance(step, WaitStep):
                if step.until(self._now):
                    if self._now - plan.step_started > 0.5:
                        self._log("info", f"{plan.name}: {step.name} after {self._now - plan.step_started:.1f} s")
                    self._next_step(plan)
                    continue
                if step.timeout is not None and self._now - plan.step_started > step.timeout:
                    self._fail_plan(plan, f"{step.name} not reached in {step.timeout:g} s ({step.why()})")
                    return
                if self._now - plan.last_wait_log >= self.cfg.ready_log_period:
                    plan.last_wait_log = self._now
                    self._log("info", f"{plan.name}: waiting for {step.name}: {step.why()}")
                return
            if plan.submitted:
                return
            if step.skip():
                self._next_step(plan)
                continue
            cmd = step.build()
            cmd.on_done = lambda c, r, p=plan, s=step: self._step_answered(p, s, c, r)
            plan.submitted = True
            self.commands.submit(cmd)
            return

    def _next_step(self, plan: Plan) -> None:
        plan.index += 1
        plan.submitted = False
        plan.step_started = self._now

    def _step_answered(self, plan: Plan, step: CommandStep, cmd: Command, result: int) -> None:
        if plan is not self._plan or plan.state != "running":
            return
        outcome = f"{cmd.name}: {result_name(result)} after {cmd.attempts} attempt(s)"
        plan.attempts.append(outcome)
        if result == ACCEPTED:
            self._log("info", f"{plan.name}: {outcome}")
            self._next_step(plan)
        elif step.fallback is not None:
            self._log("warn", f"{plan.name}: {outcome}; trying {step.fallback.name}")
            plan.steps[plan.index] = step.fallback
            plan.submitted = False
        else:
            said = self.telemetry.statustext[-1][1] if self.telemetry.statustext else ""
            self._fail_plan(plan, outcome + (f" (last autopilot message: {said!r})" if said else ""))
            return
        self._run_plan()

    def _fail_plan(self, plan: Plan, why: str) -> None:
        plan.state = "failed"
        self._log("error", f"{plan.name} failed: {why}")
        if plan.on_fail is not None:
            plan.on_fail(why)

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self, now: float) -> dict[str, str]:
        """Key/value pairs for /diagnostics (counters, rates, state)."""
        self._advance(now)
        s, t = self.stats, self.telemetry
        rx_rate, tx_rate = s.rates(self._now)
        ready, why = self.readiness()
        values = {
            "link_ok": str(self.link_ok),
            "autopilot": f"{self.flavour or '-'} system {self._target[0]} component {self._target[1]}"
            if self._target
            else "none heard",
            "vehicle": mav_type_name(t.mav_type) if t.mav_type >= 0 else "-",
            "mode": self.mode_name(),
            "armed": str(t.armed),
            "ready": "yes" if ready else f"no: {why}",
            "heartbeat_age_s": f"{self._now - t.heartbeat_time:.2f}" if math.isfinite(t.heartbeat_time) else "-",
            "rx_datagrams": str(s.rx_datagrams),
            "rx_messages": str(s.rx_messages),
            "rx_bytes": str(s.rx_bytes),
            "rx_rate_msg_s": f"{rx_rate:.1f}",
            "rx_lost": str(s.rx_lost),
            "tx_messages": str(s.tx_messages),
            "tx_bytes": str(s.tx_bytes),
            "tx_rate_msg_s": f"{tx_rate:.1f}",
            "tx_dropped": str(s.tx_dropped),
            "bad_crc": str(s.bad_crc),
            "bad_data": str(s.bad_data),
            "unknown_messages": str(s.unknown_messages),
            "unsigned_rejected": str(s.unsigned_rejected),
            "bad_signature": str(s.bad_signature),
            "replayed": str(s.replayed),
            "foreign_messages": str(s.foreign),
            "commands_sent": str(self.commands.sent),
            "commands_resent": str(self.commands.resent),
            "commands_accepted": str(self.commands.accepted),
            "commands_refused": str(self.commands.refused),
            "commands_timed_out": str(self.commands.timeouts),
            "setpoints_rejected": str(s.setpoints_rejected),
            "setpoints_latched": str(s.setpoints_latched),
            "link_losses": str(s.link_losses),
            "implausible_frames": str(s.implausible),
            "autopilot_clock_rate": f"{self.clock_rate:.2f}",
            "signing": "off"
            if self._verifier is None
            else f"on (link id {self._verifier.config.link_id})"
            + (
                ""
                if not self.cfg.signing_setup
                else "; autopilot signs"
                if self._autopilot_signs
                else "; SETUP_SIGNING sent, autopilot not signing yet"
            ),
            "unsigned_before_setup": str(s.unsigned_before_setup),
            "last_statustext": t.statustext[-1][1] if t.statustext else "",
        }
        if self._plan is not None:
            values["plan"] = f"{self._plan.name}: {self._plan.state}"
        return values
