"""MAVLink endpoint of one simulated vehicle: the autopilot side of the link (no ROS).

The simulator serves each vehicle as an ArduPilot-like MAVLink system, so a
ground station (QGroundControl, MAVProxy) sees the simulated fleet and the
project's ``mavlink_bridge`` can be tested end to end without a third-party
autopilot. The endpoint does not fly anything: it turns commands into a
:class:`VehicleIntent` that the simulator maps onto its baseline autopilots,
and reports the truth it is given with :meth:`MavlinkVehicleEndpoint.update_state`.

Transport
---------
One UDP socket bound to ``host:port`` (default ``127.0.0.1``; ``port=0`` picks a
free port, read it back from :attr:`MavlinkVehicleEndpoint.port`). It is a UDP
*server*, like mavutil's / MAVProxy's ``udpin:`` and PX4 SITL's local port: it
learns its clients from the packets they send (only from datagrams that hold at
least one valid MAVLink frame, so garbage cannot hijack the link) and sends
everything to every client heard (at most ``max_peers``, the least recently
heard one is dropped first). A client therefore connects with
``mavutil.mavlink_connection("udpout:127.0.0.1:PORT")`` (MAVProxy
``--master=udpout:127.0.0.1:PORT``; QGroundControl: a UDP comm link with server
``127.0.0.1:PORT``) and must send first - its 1 Hz GCS heartbeat is enough; a
new client gets a HEARTBEAT at once. ArduPilot SITL's own UDP convention is the
opposite direction (``--serial0 udpclient:127.0.0.1:14550`` /
``sim_vehicle.py --out udp:127.0.0.1:14550``: the vehicle pushes to a GCS that
listens); ``remote=("127.0.0.1", 14550)`` adds such a fixed destination, so a
GCS listening with ``udpin:0.0.0.0:14550`` (QGC's auto-connect) sees the
vehicle without sending first. QGC listens on 14550 itself, so bind the
endpoints elsewhere: :data:`SUGGESTED_PORT_BASE` ``+ 10 * i`` follows SITL's
10-ports-per-instance stride. MAVLink 2 out (MAVLink 1 or 2 in), signed if ``signing``
is given (see Signing); the endpoint is system ``system_id``, component 1
(MAV_COMP_ID_AUTOPILOT1).

Time and driving
----------------
No thread (and not thread-safe: call everything from the simulator's thread):
the simulator calls :meth:`~MavlinkVehicleEndpoint.poll` with its
clock (sim time or wall time, seconds). Each call reads the pending datagrams
(non-blocking, at most ``max_datagrams_per_poll``), handles them, runs the
timed rules (setpoint timeout, takeoff complete, RTL arrival, auto-disarm) and
sends the telemetry that is due - each message at most once per call, so rates
above the poll rate are capped at it. ``time_boot_ms`` counts from the first
poll (or ``boot_time``).

Telemetry
---------
HEARTBEAT at 1 Hz always: ``type`` MAV_TYPE_FIXED_WING / MAV_TYPE_QUADROTOR,
``autopilot`` MAV_AUTOPILOT_ARDUPILOTMEGA, ``base_mode`` with
CUSTOM_MODE_ENABLED, SAFETY_ARMED and ArduPilot's STABILIZE / GUIDED /
MANUAL_INPUT hints, ``custom_mode`` the ArduCopter / ArduPlane mode number
(:mod:`uav_sim_bridge.mavlink_modes`), ``system_status`` BOOT before the first
state, ACTIVE armed in the air, STANDBY otherwise. Other messages are sent only
when asked for, like ArduPilot with zero SRx_ stream rates (``stream_by_default=True``
instead starts them at ``default_rates_hz``, like PX4, which streams unasked):

* ``REQUEST_DATA_STREAM`` (rate Hz, capped at 50; start_stop 0 or rate 0 stops):
  EXTENDED_STATUS -> SYS_STATUS, GPS_RAW_INT, EXTENDED_SYS_STATE;
  POSITION -> GLOBAL_POSITION_INT, LOCAL_POSITION_NED; EXTRA1 -> ATTITUDE;
  EXTRA2 -> VFR_HUD; ALL -> all of these. No COMMAND_ACK (there is none in MAVLink).
* ``MAV_CMD_SET_MESSAGE_INTERVAL`` (param1 message id, param2 interval us;
  0 = default rate, -1 = stop, clamped to [1 ms, 60 s]), ``MAV_CMD_GET_MESSAGE_INTERVAL``
  (answers MESSAGE_INTERVAL), ``MAV_CMD_REQUEST_MESSAGE`` (param1 message id, sent
  once), ``MAV_CMD_GET_HOME_POSITION``, ``MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES``.
  These also reach HOME_POSITION and AUTOPILOT_VERSION.

Conversions (:mod:`uav_sim_bridge.frames`): ATTITUDE is the FRD body in NED
(``phi = roll, theta = -pitch, psi = pi/2 - yaw``, wrapped to [-pi, pi), rates
``(p, -q, -r)``); GLOBAL_POSITION_INT lat/lon 1e7 deg, ``alt`` mm, ``relative_alt`` mm
above home, ``vx, vy, vz`` cm/s NED, ``hdg`` cdeg from north; LOCAL_POSITION_NED
is the ENU map position/velocity in NED, i.e. the map origin is the EKF origin
(ArduPilot's local frame origin). The geodetic position is the state's own
``lat, lon, alt_msl`` (recomputed from the ENU position if not finite); like
JSBSim, ``alt`` is the height above the WGS-84 ellipsoid (no geoid model), and
GPS_RAW_INT's ``alt_ellipsoid`` is the same number. Home is the first state's
position and is reset at every arming, as ArduPilot does.

Commands (COMMAND_LONG; COMMAND_INT too) - each answered by one COMMAND_ACK
---------------------------------------------------------------------------
Results follow ArduPilot and the MAV_RESULT definitions: ACCEPTED; FAILED = valid
command refused in the current state (ArduPilot's answer for a failed arming
check, mode change or takeoff); DENIED = bad parameters - non-finite ones, and
(unlike ArduPilot without a fence) a target point farther than 100 km from the map
origin or outside [-1000, 30000] m AMSL, or a speed above 150 m/s
(:mod:`uav_sim_bridge.mavlink_validation`'s physical limits); UNSUPPORTED = unknown
command. A refusal is also explained in a STATUSTEXT (severity WARNING) and in
:attr:`EndpointStats.last_rejection`.

============================  =================================================
COMPONENT_ARM_DISARM (400)    param1 1 arm / 0 disarm (else UNSUPPORTED). Arm: FAILED
                              before the first state ("need position estimate")
                              or in a mode that is not armable (copter: AUTO, RTL,
                              SMART_RTL, LAND, CIRCLE, BRAKE; plane: all supported
                              modes arm) - force (param2 2989) skips nothing here,
                              the mode check is not an arming check in ArduPilot
                              either. Disarm: FAILED while not landed unless
                              param2 = 21196 (force). Already in that state: ACCEPTED.
NAV_TAKEOFF (22)              param7 altitude above home, m (COMMAND_INT: z, frame
                              GLOBAL_RELATIVE_ALT[_INT] else DENIED). Copter: FAILED
                              unless armed, landed, in GUIDED / LOITER / POSHOLD
                              (ALT_HOLD if param3 != 0) and above the current height;
                              kind ``takeoff`` over the current point, ``hold`` once
                              within ``takeoff_complete_tolerance`` of the altitude.
                              Plane (an extension: ArduPlane answers FAILED unless it
                              is a QuadPlane, and takes off in TAKEOFF mode): needs
                              armed, switches to TAKEOFF, altitude param7 or
                              ``takeoff_altitude`` (TKOFF_ALT) if <= 0.
NAV_LAND (21)                 Copter: mode LAND, kind ``land`` at the current point
                              (target z = ``ground_z``); auto-disarm once landed for
                              ``auto_disarm_delay`` s. Plane: see DO_LAND_START.
DO_LAND_START (189)           Plane, and NAV_LAND on a plane (an extension; ArduPlane
                              lands only along a mission's landing sequence): mode
                              AUTO, kind ``land`` at the current point. DO_LAND_START
                              on a copter: FAILED (no mission).
NAV_RETURN_TO_LAUNCH (20)     mode RTL: kind ``rtl`` to home at
                              ``max(z, home + rtl_altitude)`` (copter RTL_ALT 15 m) /
                              ``home + rtl_altitude`` (plane ALT_HOLD_RTL 100 m);
                              a copter within ``rtl_arrival_radius`` of home then
                              gets kind ``land`` (still RTL) and auto-disarms.
NAV_LOITER_UNLIM (17)         mode LOITER.
DO_SET_MODE (176)             param1 base_mode must have CUSTOM_MODE_ENABLED (else
                              DENIED), param2 the mode number; unknown or unsupported
                              mode: FAILED. (SET_MODE, the message, does the same and
                              is acked with command = 11, as ArduPilot does.)
DO_CHANGE_SPEED (178)         param1 0 air / 1 ground speed, param2 m/s > 0 (else
                              DENIED; climb/descent types DENIED); FAILED outside
                              GUIDED (plane also AUTO). Sets ``intent.speed``.
DO_REPOSITION (192)           lat/lon (COMMAND_INT x, y 1e7; COMMAND_LONG param5/6 deg
                              with relative altitude), z altitude in the frame,
                              0/0 = here, 0 m relative = current height; param1 speed
                              (> 0), param4 yaw deg (NaN keeps). Not in GUIDED and
                              param2 bit 0 (CHANGE_MODE) clear: DENIED; with it,
                              switches to GUIDED. FAILED when not flying.
CONDITION_YAW (115)           copter only (plane UNSUPPORTED): param1 deg [0, 360],
                              param3 direction -1/0/1, param4 1 = relative. Sets yaw.
SET/GET_MESSAGE_INTERVAL,     see Telemetry; a message the endpoint cannot produce:
REQUEST_MESSAGE, ...          FAILED (as ArduPilot).
anything else                 UNSUPPORTED.
============================  =================================================

Supported modes (others in the tables: FAILED): copter STABILIZE, ACRO, ALT_HOLD,
GUIDED, LOITER, RTL, CIRCLE, LAND, POSHOLD, BRAKE, SMART_RTL - AUTO is refused, as
ArduCopter refuses it without a mission (there is no mission protocol here:
MISSION_REQUEST_LIST is answered with an empty MISSION_COUNT); plane MANUAL, CIRCLE,
STABILIZE, TRAINING, ACRO, FBWA, FBWB, CRUISE, AUTO, RTL, LOITER, TAKEOFF, GUIDED
(no Q modes: not a QuadPlane). Without RC input every mode other than RTL, LAND and
TAKEOFF is kind ``hold`` at the point where it was entered; setting the current mode
again changes nothing (ArduPilot does not re-initialise it either).

Setpoints (no ACK, as in ArduPilot)
-----------------------------------
``SET_POSITION_TARGET_LOCAL_NED`` (frames LOCAL_NED - the map origin -,
LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED; BODY frames are rotated by the
heading only, offsets are added to the current position, BODY_OFFSET_NED yaw is
relative) and ``SET_POSITION_TARGET_GLOBAL_INT`` (GLOBAL[_INT] = ellipsoidal
height, GLOBAL_RELATIVE_ALT[_INT] = above home, GLOBAL_TERRAIN_ALT[_INT] = above
the flat ground ``ground_z``) follow ArduCopter's ``type_mask`` rules: a set X/Y/Z
ignore bit ignores the whole position (likewise velocity, acceleration); position
only -> kind ``position``; velocity only -> ``velocity``; both -> ``position``
with the velocity as feed-forward; yaw (rad, NED heading) and yaw_rate (rad/s,
NED sense) are used unless their ignore bits are set. They act only in GUIDED,
armed, and - for a multirotor - in the air or during a takeoff (ArduCopter stays
on the ground until a takeoff); otherwise they are ignored
(``stats.setpoints_ignored``). An unusable one (other frame, NaN, |v| > 150
m/s, FORCE_SET with acceleration, acceleration only - not emulated - or
everything ignored) makes the vehicle stop and hold where it is, as ArduCopter's
``mode_guided.init(true)`` does (``stats.setpoints_rejected``); so does a
position beyond the commands' physical limits (above) or a yaw rate above 50
rad/s. Velocity targets expire: after ``guided_timeout`` s (GUID_TIMEOUT, 3 s)
without a new setpoint a ``velocity`` intent becomes ``hold`` here and a
position target loses its velocity feed-forward. A plane accepts the same
setpoints in GUIDED (an extension: ArduPlane takes only altitude changes from
them and positions from DO_REPOSITION).

Other messages: PARAM_REQUEST_LIST / _READ answer a few read-only parameters
(SYSID_THISMAV; copter RTL_ALT cm, GUID_TIMEOUT s; plane ALT_HOLD_RTL cm, TKOFF_ALT
m); PARAM_SET echoes the unchanged value (the protocol's "rejected"); TIMESYNC
requests are answered; HEARTBEATs of clients only keep them known. Messages for
another system (target_system not 0 or ours, target_component not 0 or 1) are
ignored and counted. Garbage - random bytes, frames with a bad CRC, frames cut
short at the end of a datagram - is counted in ``parse_errors`` and dropped; the
parser restarts at every datagram, so one bad datagram never spoils the next.

Signing
-------
With ``signing`` (a :class:`~uav_sim_bridge.mavlink_signing.SigningConfig`; key file format
in :mod:`uav_sim_bridge.mavlink_signing`) every frame sent is signed (MAVLink 2, link id
``signing.link_id``, timestamps from the wall clock - not the simulated one - and never
behind the newest timestamp received), and every frame received is checked before
anything reads it, as ArduPilot does on a channel with signing on: unsigned frames (and
MAVLink 1), frames signed with another key and replayed ones (a timestamp not newer
than the last of its stream, or a new stream more than a minute old) are dropped and
counted in :attr:`EndpointStats.unsigned_rejected` / ``bad_signature`` / ``replayed``,
except the message ids in ``signing.allow_unsigned``. A dropped frame does not make its
sender a client. So that a ground station sees them, the counts are reported in a
STATUSTEXT (severity WARNING) to the clients, at most once a second while they grow
(an extension: ArduPilot only counts them).

SYS_STATUS reports the geofence as ArduPilot does without a fence: not present, not
enabled, healthy (so MAVProxy announces no "fence breach"). MAVLink FTP
(FILE_TRANSFER_PROTOCOL) is refused at once with a NAK (FileNotFound for open/list,
UnknownCommand otherwise; ``stats.ftp_refused``), so a ground station falls back to
PARAM_REQUEST_LIST instead of waiting for a timeout.

ArduPilot behaviour left out: GCS/RC/battery failsafes, the 10 s auto-disarm on
the ground outside LAND/RTL, RTL's climb-before-return (the intent points straight
at the RTL point), missions, fences, FTP, the SETUP_SIGNING message (the key comes from
the simulator's configuration).

How PX4 differs (for mavlink_bridge; this endpoint does not emulate it)
----------------------------------------------------------------------
PX4 reports ``autopilot`` MAV_AUTOPILOT_PX4 and packs ``custom_mode`` as main mode
<< 16 | sub mode << 24 (:data:`uav_sim_bridge.mavlink_modes.PX4_MODES`);
DO_SET_MODE takes main/sub as param2/param3. Its external-control mode is OFFBOARD
(main 6), not GUIDED: the vehicle must already receive a setpoint stream at more
than 2 Hz (SET_POSITION_TARGET_LOCAL_NED in LOCAL_NED / BODY_NED,
SET_POSITION_TARGET_GLOBAL_INT, SET_ATTITUDE_TARGET) before OFFBOARD is accepted or
it can arm in it, and must keep receiving it: after COM_OF_LOSS_T without
setpoints it leaves OFFBOARD for the COM_OBL_RC_ACT failsafe (position hold, land,
RTL ...). To hold a point in OFFBOARD you stream that point. Takeoff, land and RTL
are the AUTO sub modes TAKEOFF / LAND / RTL; MAV_CMD_NAV_TAKEOFF's param7 is an
AMSL altitude there (NaN = MIS_TAKEOFF_ALT), not above home. PX4 streams its
telemetry without being asked (per-link mavlink stream configuration). Arming and
forcing use the same command (force 21196 for both directions).
"""

from __future__ import annotations

import math
import socket
import time
from collections import Counter, OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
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
from uav_sim_bridge.mavlink_validation import MAX_ALT, MAX_ORIGIN_DISTANCE, MAX_RATE, MAX_SPEED, MIN_ALT
from uav_sim_bridge.models.types import AircraftState

__all__ = [
    "DEFAULT_RATES_HZ",
    "INTENT_KINDS",
    "SUGGESTED_PORT_BASE",
    "EndpointStats",
    "MavlinkVehicleEndpoint",
    "VehicleIntent",
]

SUGGESTED_PORT_BASE = 14560
"""First endpoint port suggested for a fleet (vehicle i at ``+ 10 * i``), clear of QGC's 14550."""

HOLD, TAKEOFF, LAND, RTL, POSITION, VELOCITY = "hold", "takeoff", "land", "rtl", "position", "velocity"
INTENT_KINDS = (HOLD, TAKEOFF, LAND, RTL, POSITION, VELOCITY)

COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1
FORCE_ARM_MAGIC = 2989.0
FORCE_DISARM_MAGIC = 21196.0
MAX_STREAM_RATE_HZ = 50.0

#: Rates used by ``stream_by_default`` and by SET_MESSAGE_INTERVAL's "default" (0), Hz.
DEFAULT_RATES_HZ: Mapping[str, float] = MappingProxyType(
    {
        "SYS_STATUS": 2.0,
        "GPS_RAW_INT": 2.0,
        "EXTENDED_SYS_STATE": 2.0,
        "ATTITUDE": 10.0,
        "GLOBAL_POSITION_INT": 5.0,
        "LOCAL_POSITION_NED": 5.0,
        "VFR_HUD": 4.0,
    }
)

_MSG = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    "GPS_RAW_INT": mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "GLOBAL_POSITION_INT": mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "VFR_HUD": mavlink.MAVLINK_MSG_ID_VFR_HUD,
    "AUTOPILOT_VERSION": mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    "HOME_POSITION": mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
}
_MSG_NAME = {v: k for k, v in _MSG.items()}

_STREAM_GROUPS = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "GPS_RAW_INT", "EXTENDED_SYS_STATE"),
    mavlink.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mavlink.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
}

_RESULT_NAME = {
    mavlink.MAV_RESULT_ACCEPTED: "ACCEPTED",
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "TEMPORARILY_REJECTED",
    mavlink.MAV_RESULT_DENIED: "DENIED",
    mavlink.MAV_RESULT_UNSUPPORTED: "UNSUPPORTED",
    mavlink.MAV_RESULT_FAILED: "FAILED",
}
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FAILED = mavlink.MAV_RESULT_FAILED

# Modes the endpoint emulates, with the intent kind each one starts with.
_COPTER_SUPPORTED = {
    "STABILIZE": HOLD,
    "ACRO": HOLD,
    "ALT_HOLD": HOLD,
    "GUIDED": HOLD,
    "LOITER": HOLD,
    "RTL": RTL,
    "CIRCLE": HOLD,
    "LAND": LAND,
    "POSHOLD": HOLD,
    "BRAKE": HOLD,
    "SMART_RTL": RTL,
}
_COPTER_ARMABLE = frozenset({"STABILIZE", "ACRO", "ALT_HOLD", "GUIDED", "LOITER", "POSHOLD"})
_PLANE_SUPPORTED = {
    "MANUAL": HOLD,
    "CIRCLE": HOLD,
    "STABILIZE": HOLD,
    "TRAINING": HOLD,
    "ACRO": HOLD,
    "FBWA": HOLD,
    "FBWB": HOLD,
    "CRUISE": HOLD,
    "AUTO": HOLD,
    "RTL": RTL,
    "LOITER": HOLD,
    "TAKEOFF": TAKEOFF,
    "GUIDED": HOLD,
}
_GUIDED_MODES = frozenset({"GUIDED"})

_POS_IGNORE = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
_VEL_IGNORE = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
_ACC_IGNORE = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
_LOCAL_FRAMES = (
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED,
    mavlink.MAV_FRAME_BODY_OFFSET_NED,
)
_BODY_FRAMES = (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)
# Global frames -> altitude reference: "msl" (ellipsoid), "home", "terrain" (flat ground).
_GLOBAL_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL: "msl",
    mavlink.MAV_FRAME_GLOBAL_INT: "msl",
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: "home",
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "home",
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: "terrain",
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: "terrain",
}

_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
)

_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
)
EMULATED_FIRMWARE_VERSION = (4, 5, 0)
"""ArduPilot version reported in AUTOPILOT_VERSION (release type DEV: an emulation)."""


# --------------------------------------------------------------------------
# Public data types
# --------------------------------------------------------------------------
def _opt_vec3(value: object) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.array(value, dtype=float).reshape(3)
    arr.setflags(write=False)
    return arr


def _opt_float(value: float | None) -> float | None:
    return None if value is None else float(value)


@dataclass(frozen=True, eq=False)
class VehicleIntent:
    """What the MAVLink client asked the vehicle to do, for the simulator's autopilots.

    Attributes:
        armed: Motors armed (a disarmed vehicle should not produce thrust).
        mode: ArduPilot mode name (:mod:`uav_sim_bridge.mavlink_modes`).
        kind: One of :data:`INTENT_KINDS`:
            ``hold`` - stay at ``target_enu`` (hover / loiter);
            ``takeoff`` - climb over ``target_enu[:2]`` to ``altitude``;
            ``land`` - descend at ``target_enu[:2]`` to the ground (``altitude``);
            ``rtl`` - fly to ``target_enu`` (home at the RTL altitude);
            ``position`` - go to ``target_enu``, ``velocity_enu`` (if any) as feed-forward;
            ``velocity`` - fly ``velocity_enu``.
        target_enu: (3,) map ENU point, m, or None (no state known yet / velocity).
        velocity_enu: (3,) ENU velocity, m/s, or None.
        yaw: Commanded ENU yaw (rad, CCW from east) or None (autopilot's choice).
        altitude: Commanded ENU height z, m (the target's z), or None.
        yaw_rate: Commanded ENU yaw rate (rad/s, > 0 turns left) or None.
        speed: Commanded horizontal speed (DO_CHANGE_SPEED / DO_REPOSITION), m/s, or None.
    """

    armed: bool
    mode: str
    kind: str
    target_enu: np.ndarray | None = None
    velocity_enu: np.ndarray | None = None
    yaw: float | None = None
    altitude: float | None = None
    yaw_rate: float | None = None
    speed: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in INTENT_KINDS:
            raise ValueError(f"kind must be one of {INTENT_KINDS}, got {self.kind!r}")
        object.__setattr__(self, "armed", bool(self.armed))
        object.__setattr__(self, "target_enu", _opt_vec3(self.target_enu))
        object.__setattr__(self, "velocity_enu", _opt_vec3(self.velocity_enu))
        for name in ("yaw", "altitude", "yaw_rate", "speed"):
            object.__setattr__(self, name, _opt_float(getattr(self, name)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, VehicleIntent):
            return NotImplemented

        def same(a: Any, b: Any) -> bool:
            if a is None or b is None:
                return a is b
            if isinstance(a, np.ndarray):
                return bool(np.array_equal(a, b))
            return a == b

        return all(
            same(getattr(self, f), getattr(other, f))
            for f in ("armed", "mode", "kind", "target_enu", "velocity_enu", "yaw", "altitude", "yaw_rate", "speed")
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class EndpointStats:
    """Traffic counters of one endpoint (a snapshot; see :meth:`MavlinkVehicleEndpoint.stats`).

    Attributes:
        datagrams_in, bytes_in: UDP datagrams / bytes received.
        packets_in: Valid MAVLink messages received (CRC checked), any target.
        packets_out, bytes_out: Datagrams / bytes sent (one message to two clients is 2).
        parse_errors: Garbage: bad prefix / CRC / length, and frames cut short.
        unknown_messages: Frames of a message id the dialect does not know.
        ignored: Messages addressed to another system or component.
        setpoints_ignored: Setpoints outside GUIDED / on the ground / disarmed.
        setpoints_rejected: Unusable setpoints (the vehicle stopped).
        socket_errors: Failed recvfrom / sendto calls.
        handler_errors: Exceptions raised while handling a message (a bug; see last_rejection).
        messages_in, messages_out: Count per message type name.
        acks: COMMAND_ACKs sent, per result name.
        last_rejection: Reason of the last refused command, or "".
        unsigned_rejected, bad_signature, replayed: Frames dropped by signing (see Signing).
    """

    datagrams_in: int = 0
    bytes_in: int = 0
    packets_in: int = 0
    packets_out: int = 0
    bytes_out: int = 0
    parse_errors: int = 0
    unknown_messages: int = 0
    ignored: int = 0
    setpoints_ignored: int = 0
    setpoints_rejected: int = 0
    socket_errors: int = 0
    handler_errors: int = 0
    messages_in: Mapping[str, int] = field(default_factory=dict)
    messages_out: Mapping[str, int] = field(default_factory=dict)
    acks: Mapping[str, int] = field(default_factory=dict)
    last_rejection: str = ""
    unsigned_rejected: int = 0
    bad_signature: int = 0
    replayed: int = 0
    ftp_refused: int = 0


@dataclass
class _Command:
    """COMMAND_LONG or COMMAND_INT, normalised (x, y raw: degrees for LONG, 1e7 ints for INT)."""

    command: int
    params: tuple[float, float, float, float]
    x: float
    y: float
    z: float
    frame: int | None  # None for COMMAND_LONG
    src: tuple[int, int]


class _Rejected(Exception):
    def __init__(self, result: int, reason: str) -> None:
        super().__init__(reason)
        self.result = result
        self.reason = reason


class _Sink:
    """File-like object pymavlink's MAVLink.send() writes each packed message to."""

    def __init__(self, endpoint: MavlinkVehicleEndpoint) -> None:
        self._endpoint = endpoint

    def write(self, buf: bytes) -> None:
        self._endpoint._write(buf)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _int(value: float, lo: int, hi: int, default: int) -> int:
    """Round and clamp to an integer field's range; non-finite -> default."""
    if not math.isfinite(value):
        return default
    return max(lo, min(hi, round(value)))


def _rotate_heading(north_east: np.ndarray, psi: float) -> np.ndarray:
    """Rotate a (forward, right) body pair into (north, east) by NED heading psi."""
    c, s = math.cos(psi), math.sin(psi)
    f, r = float(north_east[0]), float(north_east[1])
    return np.array([f * c - r * s, f * s + r * c])


# --------------------------------------------------------------------------
# The endpoint
# --------------------------------------------------------------------------
class MavlinkVehicleEndpoint:
    """ArduPilot-like MAVLink system of one simulated vehicle on a UDP port (see the module doc).

    Args:
        system_id: MAVLink system id, 1..255.
        port: UDP port to bind (0 = any free port).
        vehicle_type: ``"fixed_wing"`` (ArduPlane modes) or ``"multirotor"`` (ArduCopter).
        origin: Geodetic origin ``(lat deg, lon deg, h m)`` of the ENU map.
        host: Address to bind.
        remote: Optional fixed ``(host, port)`` that always receives the traffic
            (ArduPilot SITL's ``udpclient:`` convention, e.g. a GCS on 14550).
        stream_by_default: Start the telemetry at ``default_rates_hz`` without a
            request (PX4-like) instead of HEARTBEAT only (ArduPilot-like).
        default_rates_hz: Message name -> Hz used by ``stream_by_default`` and by
            SET_MESSAGE_INTERVAL's default (param2 = 0).
        initial_mode: Mode at start (default STABILIZE / MANUAL, ArduPilot's boot mode).
        initial_armed: Start armed (a vehicle spawned in flight).
        ground_z: ENU height of the flat ground, m (landed detection, land targets).
        takeoff_altitude: Plane TKOFF_ALT, m above home (default 50).
        rtl_altitude: RTL height above home, m (copter RTL_ALT 15, plane ALT_HOLD_RTL 100).
        guided_timeout: GUID_TIMEOUT, s: velocity setpoints expire after it.
        landed_alt_tolerance, landed_speed_tolerance: "Landed" = at most this high
            above ``ground_z`` (m) and this fast (m/s).
        takeoff_complete_tolerance: Takeoff is complete within this of the altitude, m.
        rtl_arrival_radius: A copter in RTL starts landing this close to home, m.
        auto_disarm_delay: A copter landed in LAND / RTL disarms after this, s
            (None: never).
        max_peers: Clients remembered at once.
        max_datagrams_per_poll: Bound on the datagrams one poll() reads.
        boot_time: Clock value of boot for ``time_boot_ms`` (default: first poll).
        signing: MAVLink 2 signing settings (None: no signing; see Signing).
    """

    def __init__(
        self,
        system_id: int,
        port: int,
        vehicle_type: str,
        origin: tuple[float, float, float],
        *,
        host: str = "127.0.0.1",
        remote: tuple[str, int] | None = None,
        stream_by_default: bool = False,
        default_rates_hz: Mapping[str, float] = DEFAULT_RATES_HZ,
        initial_mode: str | None = None,
        initial_armed: bool = False,
        ground_z: float = 0.0,
        takeoff_altitude: float = 50.0,
        rtl_altitude: float | None = None,
        guided_timeout: float = 3.0,
        landed_alt_tolerance: float = 0.3,
        landed_speed_tolerance: float = 0.5,
        takeoff_complete_tolerance: float = 0.5,
        rtl_arrival_radius: float = 2.0,
        auto_disarm_delay: float | None = 1.0,
        max_peers: int = 4,
        max_datagrams_per_poll: int = 256,
        boot_time: float | None = None,
        signing: SigningConfig | None = None,
    ) -> None:
        if not (1 <= int(system_id) <= 255):
            raise ValueError(f"system_id must be in 1..255, got {system_id}")
        if vehicle_type not in modes.VEHICLE_TYPES:
            raise ValueError(f"vehicle_type must be one of {modes.VEHICLE_TYPES}, got {vehicle_type!r}")
        if not (0 <= int(port) <= 65535):
            raise ValueError(f"port must be in 0..65535, got {port}")
        for name, rate in default_rates_hz.items():
            if name not in _MSG or not (rate > 0 and math.isfinite(rate)):
                raise ValueError(f"default_rates_hz: {name!r}: {rate} is not a producible message at a rate > 0")
        if max_peers < 1 or max_datagrams_per_poll < 1:
            raise ValueError("max_peers and max_datagrams_per_poll must be >= 1")
        self._sysid = int(system_id)
        self._vtype = vehicle_type
        self._multirotor = vehicle_type == modes.MULTIROTOR
        self._origin = (float(origin[0]), float(origin[1]), float(origin[2]))
        self._supported = _COPTER_SUPPORTED if self._multirotor else _PLANE_SUPPORTED
        self._default_rates = dict(default_rates_hz)
        self._ground_z = float(ground_z)
        self._takeoff_alt = float(takeoff_altitude)
        self._rtl_alt = float(rtl_altitude if rtl_altitude is not None else (15.0 if self._multirotor else 100.0))
        self._guided_timeout = float(guided_timeout)
        self._landed_alt_tol = float(landed_alt_tolerance)
        self._landed_speed_tol = float(landed_speed_tolerance)
        self._takeoff_tol = float(takeoff_complete_tolerance)
        self._rtl_radius = float(rtl_arrival_radius)
        self._auto_disarm_delay = auto_disarm_delay
        self._max_peers = int(max_peers)
        self._max_datagrams = int(max_datagrams_per_poll)
        self._boot = boot_time

        mode = (initial_mode or ("STABILIZE" if self._multirotor else "MANUAL")).upper()
        if mode not in self._supported:
            raise ValueError(
                f"initial_mode {mode!r} is not emulated for {vehicle_type} (one of {sorted(self._supported)})"
            )

        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setblocking(False)
            self._sock.bind((host, int(port)))
        except OSError:
            self._sock.close()
            raise
        self._mav = mavlink.MAVLink(_Sink(self), srcSystem=self._sysid, srcComponent=COMPONENT_ID)
        # A separate parser: pymavlink would check signatures on the sending object with its own rules.
        self._rx = mavlink.MAVLink(None, srcSystem=self._sysid, srcComponent=COMPONENT_ID)
        self._rx.robust_parsing = True
        self._verifier: SignatureVerifier | None = None
        if signing is not None:
            configure_outgoing(self._mav, signing)
            self._verifier = SignatureVerifier(signing)
        self._signing_reported = 0
        self._signing_report_time = -math.inf

        self._peers: OrderedDict[tuple[str, int], float] = OrderedDict()
        self._pinned: tuple[str, int] | None = None
        if remote is not None:
            self._pinned = (socket.gethostbyname(remote[0]), int(remote[1]))
            self._peers[self._pinned] = -math.inf

        self._intervals: dict[int, float] = {_MSG["HEARTBEAT"]: 1.0}
        if stream_by_default:
            for name, rate in self._default_rates.items():
                self._intervals[_MSG[name]] = 1.0 / rate
        self._next_due: dict[int, float] = {}
        self._now = 0.0 if boot_time is None else float(boot_time)
        self._last_poll: float | None = None

        self._state: AircraftState | None = None
        self._throttle: float | None = None
        self._home_enu: np.ndarray | None = None
        self._home_geo: tuple[float, float, float] | None = None
        self._armed = bool(initial_armed)
        self._mode = mode
        self._kind = self._supported[mode]
        self._target: np.ndarray | None = None
        self._velocity: np.ndarray | None = None
        self._yaw: float | None = None
        self._yaw_rate: float | None = None
        self._altitude: float | None = None
        self._speed: float | None = None
        self._setpoint_time: float | None = None
        self._landed_since: float | None = None
        self._airborne_since_arm = False
        self._intent = self._make_intent()
        self._version = 0
        self._read_version = 0

        self._c: Counter[str] = Counter()
        self._msgs_in: Counter[str] = Counter()
        self._msgs_out: Counter[str] = Counter()
        self._acks: Counter[str] = Counter()
        self._last_rejection = ""
        self._replies: list[Any] = []
        self._closed = False

    # ------------------------------------------------------------------ API
    @property
    def system_id(self) -> int:
        return self._sysid

    @property
    def vehicle_type(self) -> str:
        return self._vtype

    @property
    def port(self) -> int:
        """The bound UDP port (useful with ``port=0``)."""
        return int(self._sock.getsockname()[1])

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    @property
    def peers(self) -> tuple[tuple[str, int], ...]:
        """Addresses the traffic goes to (clients heard, and ``remote``)."""
        return tuple(self._peers)

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def home_enu(self) -> np.ndarray | None:
        return None if self._home_enu is None else self._home_enu.copy()

    @property
    def intent_version(self) -> int:
        """Counter bumped at every change of the intent."""
        return self._version

    @property
    def changed(self) -> bool:
        """True if the intent changed since the last :meth:`intent` call."""
        return self._version != self._read_version

    def intent(self) -> VehicleIntent:
        """The current intent (clears :attr:`changed`)."""
        self._read_version = self._version
        return self._intent

    def stats(self) -> EndpointStats:
        c = self._c
        return EndpointStats(
            datagrams_in=c["datagrams_in"],
            bytes_in=c["bytes_in"],
            packets_in=c["packets_in"],
            packets_out=c["packets_out"],
            bytes_out=c["bytes_out"],
            parse_errors=c["parse_errors"],
            unknown_messages=c["unknown_messages"],
            ignored=c["ignored"],
            setpoints_ignored=c["setpoints_ignored"],
            setpoints_rejected=c["setpoints_rejected"],
            socket_errors=c["socket_errors"],
            handler_errors=c["handler_errors"],
            messages_in=dict(self._msgs_in),
            messages_out=dict(self._msgs_out),
            acks=dict(self._acks),
            last_rejection=self._last_rejection,
            unsigned_rejected=c["unsigned_rejected"],
            bad_signature=c["bad_signature"],
            replayed=c["replayed"],
            ftp_refused=c["ftp_refused"],
        )

    def update_state(self, state: AircraftState, throttle: float | None = None) -> None:
        """Give the endpoint the vehicle's latest truth (and optionally its throttle, 0..1)."""
        first = self._state is None
        self._state = state
        self._throttle = None if throttle is None else float(throttle)
        if self._home_enu is None:
            self._set_home()
        if first and self._target is None and self._kind != VELOCITY:
            self._start_mode_intent()
            self._publish()

    def poll(self, now: float) -> bool:
        """Read and handle pending datagrams, run the timed rules, send due telemetry.

        Returns True if the intent changed during this call.
        """
        if self._closed:
            return False
        now = float(now)
        if self._boot is None:
            self._boot = now
        if self._last_poll is not None and now < self._last_poll:
            self._next_due.clear()  # the clock went back (simulation reset): restart the schedule
        self._last_poll = now
        self._now = now
        version = self._version
        self._receive()
        if self._verifier is not None:
            self._report_signing()
        self._timed_rules()
        self._send_due()
        return self._version != version

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sock.close()

    def __enter__(self) -> MavlinkVehicleEndpoint:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------ receiving
    def _receive(self) -> None:
        for _ in range(self._max_datagrams):
            try:
                data, addr = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ICMP errors reported on the socket: keep going, bounded
                self._c["socket_errors"] += 1
                continue
            self._c["datagrams_in"] += 1
            self._c["bytes_in"] += len(data)
            messages = self._parse(data)
            if not messages:
                continue
            self._touch_peer((str(addr[0]), int(addr[1])))
            for msg in messages:
                try:
                    self._handle(msg)
                except Exception as exc:  # a handler bug must not take the simulator down
                    self._c["handler_errors"] += 1
                    self._last_rejection = f"internal error handling {msg.get_type()}: {exc!r}"

    def _parse(self, data: bytes) -> list[Any]:
        """Valid messages of one datagram; everything else is counted and dropped."""
        good: list[Any] = []
        try:
            parsed = self._rx.parse_buffer(data) or []
        except Exception:  # robust parsing should not raise; be defensive anyway
            parsed = []
            self._c["parse_errors"] += 1
        for msg in parsed:
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                self._c["parse_errors"] += 1
            elif mtype.startswith("UNKNOWN"):
                self._c["unknown_messages"] += 1
            elif self._verifier is None or self._signature_ok(msg):
                good.append(msg)
        if self._rx.buf_len() > 0:  # a frame cut short: UDP frames do not continue in the next datagram
            self._c["parse_errors"] += 1
        self._rx.buf = bytearray()
        self._rx.buf_index = 0
        self._rx.expected_length = mavlink.HEADER_LEN_V1 + 2
        return good

    def _signature_ok(self, msg: Any) -> bool:
        assert self._verifier is not None
        verdict = self._verifier.check(msg.get_msgbuf())
        if verdict.accepted:
            return True
        key = {Verdict.BAD_SIGNATURE: "bad_signature", Verdict.REPLAY: "replayed"}.get(verdict, "unsigned_rejected")
        self._c[key] += 1
        return False

    def _report_signing(self) -> None:
        """STATUSTEXT with the signing rejections, at most once a second while they grow."""
        c = self._c
        total = c["unsigned_rejected"] + c["bad_signature"] + c["replayed"]
        if total == self._signing_reported or self._now - self._signing_report_time < 1.0:
            return
        self._signing_reported = total
        self._signing_report_time = self._now
        text = f"Signing: dropped {c['unsigned_rejected']} unsigned {c['bad_signature']} badsig {c['replayed']} old"
        self._send(self._mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING, text[:50].encode()))

    def _touch_peer(self, addr: tuple[str, int]) -> None:
        new = addr not in self._peers
        if addr != self._pinned:
            self._peers[addr] = self._now
            self._peers.move_to_end(addr)
        if new:
            while len(self._peers) > self._max_peers + (1 if self._pinned else 0):
                oldest = next(a for a in self._peers if a != self._pinned)
                del self._peers[oldest]
            self._next_due[_MSG["HEARTBEAT"]] = self._now  # greet the new client

    def _for_me(self, target_system: int, target_component: int | None = None) -> bool:
        ok = target_system in (0, self._sysid) and (target_component is None or target_component in (0, COMPONENT_ID))
        if not ok:
            self._c["ignored"] += 1
        return ok

    def _handle(self, msg: Any) -> None:
        self._c["packets_in"] += 1
        mtype = msg.get_type()
        self._msgs_in[mtype] += 1
        handler = self._HANDLERS.get(mtype)
        if handler is not None:
            handler(self, msg)

    # --------------------------------------------------------- message handlers
    def _on_command_long(self, m: Any) -> None:
        if not self._for_me(m.target_system, m.target_component):
            return
        cmd = _Command(
            command=int(m.command),
            params=(m.param1, m.param2, m.param3, m.param4),
            x=m.param5,
            y=m.param6,
            z=m.param7,
            frame=None,
            src=(m.get_srcSystem(), m.get_srcComponent()),
        )
        self._run_command(cmd)

    def _on_command_int(self, m: Any) -> None:
        if not self._for_me(m.target_system, m.target_component):
            return
        cmd = _Command(
            command=int(m.command),
            params=(m.param1, m.param2, m.param3, m.param4),
            x=float(m.x),
            y=float(m.y),
            z=m.z,
            frame=int(m.frame),
            src=(m.get_srcSystem(), m.get_srcComponent()),
        )
        self._run_command(cmd)

    def _run_command(self, cmd: _Command) -> None:
        handler = self._COMMANDS.get(cmd.command)
        try:
            if handler is None:
                raise _Rejected(UNSUPPORTED, f"command {cmd.command} not supported")
            result = handler(self, cmd)
        except _Rejected as rej:
            result = rej.result
            self._reject_text(f"cmd {cmd.command}: {rej.reason}")
        except Exception as exc:  # a bug: answer FAILED rather than leave the client waiting
            result = FAILED
            self._c["handler_errors"] += 1
            self._last_rejection = f"internal error in command {cmd.command}: {exc!r}"
        self._ack(cmd.command, result, cmd.src)
        replies, self._replies = self._replies, []
        for msg in replies:  # requested messages follow their ACK
            self._send(msg)
        self._publish()

    def _on_set_mode(self, m: Any) -> None:
        if not self._for_me(m.target_system):
            return
        try:
            result = self._set_mode_common(int(m.base_mode), int(m.custom_mode))
        except _Rejected as rej:
            result = rej.result
            self._reject_text(f"SET_MODE: {rej.reason}")
        # ArduPilot acks the SET_MODE *message* with command = its message id (11).
        self._ack(mavlink.MAVLINK_MSG_ID_SET_MODE, result, (m.get_srcSystem(), m.get_srcComponent()))
        self._publish()

    def _on_request_data_stream(self, m: Any) -> None:
        if not self._for_me(m.target_system, m.target_component):
            return
        if m.start_stop == 1 and m.req_message_rate > 0:
            interval: float | None = 1.0 / min(float(m.req_message_rate), MAX_STREAM_RATE_HZ)
        elif m.start_stop in (0, 1):
            interval = None
        else:
            return
        if m.req_stream_id == mavlink.MAV_DATA_STREAM_ALL:
            names = [n for group in _STREAM_GROUPS.values() for n in group]
        else:
            names = list(_STREAM_GROUPS.get(m.req_stream_id, ()))
        for name in names:
            self._set_interval(_MSG[name], interval)

    def _on_set_position_target_local_ned(self, m: Any) -> None:
        if not self._for_me(m.target_system, m.target_component) or not self._setpoints_allowed():
            return
        frame = int(m.coordinate_frame)
        if frame not in _LOCAL_FRAMES:
            return self._stop(f"SET_POSITION_TARGET_LOCAL_NED frame {frame} not supported")
        mask = int(m.type_mask)
        pos_ign, vel_ign, acc_ign = bool(mask & _POS_IGNORE), bool(mask & _VEL_IGNORE), bool(mask & _ACC_IGNORE)
        if mask & mavlink.POSITION_TARGET_TYPEMASK_FORCE_SET and not acc_ign:
            return self._stop("force setpoints are not supported")
        body = frame in _BODY_FRAMES
        offset = frame != mavlink.MAV_FRAME_LOCAL_NED
        st = self._state
        if (body or offset) and st is None:
            return self._stop("need a position estimate for a relative setpoint")
        psi = self._heading()
        target = None
        if not pos_ign:
            ned = np.array([m.x, m.y, m.z], dtype=float)
            if not np.all(np.isfinite(ned)):
                return self._stop("position setpoint is not finite")
            if body:
                ned[:2] = _rotate_heading(ned[:2], psi)
            target = frames.ned_to_enu(ned)
            if offset:
                assert st is not None
                target = target + st.position
            why = self._target_problem(target)
            if why:
                return self._stop(f"position setpoint {why}")
        velocity = None
        if not vel_ign:
            v = np.array([m.vx, m.vy, m.vz], dtype=float)
            if not np.all(np.isfinite(v)) or float(np.linalg.norm(v)) > MAX_SPEED:
                return self._stop("velocity setpoint is not sane")
            if body:
                v[:2] = _rotate_heading(v[:2], psi)
            velocity = frames.ned_to_enu(v)
        yaw = None
        if not mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE and math.isfinite(m.yaw):
            yaw = frames.heading_ned_to_yaw_enu(m.yaw + (psi if frame == mavlink.MAV_FRAME_BODY_OFFSET_NED else 0.0))
        yaw_rate = None
        if not mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE and math.isfinite(m.yaw_rate):
            if abs(m.yaw_rate) > MAX_RATE:
                return self._stop("yaw rate setpoint is not sane")
            yaw_rate = -float(m.yaw_rate)
        self._apply_setpoint(target, velocity, pos_ign and vel_ign and not acc_ign, yaw, yaw_rate)

    def _on_set_position_target_global_int(self, m: Any) -> None:
        if not self._for_me(m.target_system, m.target_component) or not self._setpoints_allowed():
            return
        ref = _GLOBAL_FRAMES.get(int(m.coordinate_frame))
        if ref is None:
            return self._stop(f"SET_POSITION_TARGET_GLOBAL_INT frame {m.coordinate_frame} not supported")
        mask = int(m.type_mask)
        pos_ign, vel_ign, acc_ign = bool(mask & _POS_IGNORE), bool(mask & _VEL_IGNORE), bool(mask & _ACC_IGNORE)
        if mask & mavlink.POSITION_TARGET_TYPEMASK_FORCE_SET and not acc_ign:
            return self._stop("force setpoints are not supported")
        target = None
        if not pos_ign:
            if ref == "terrain" and not vel_ign:
                return self._stop("position+velocity above terrain is not supported")
            try:
                target = self._global_to_enu(m.lat_int * 1e-7, m.lon_int * 1e-7, float(m.alt), ref)
            except _Rejected as rej:
                return self._stop(rej.reason)
        velocity = None
        if not vel_ign:
            v = np.array([m.vx, m.vy, m.vz], dtype=float)
            if not np.all(np.isfinite(v)) or float(np.linalg.norm(v)) > MAX_SPEED:
                return self._stop("velocity setpoint is not sane")
            velocity = frames.ned_to_enu(v)
        yaw = None
        if not mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE and math.isfinite(m.yaw):
            yaw = frames.heading_ned_to_yaw_enu(m.yaw)
        yaw_rate = None
        if not mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE and math.isfinite(m.yaw_rate):
            if abs(m.yaw_rate) > MAX_RATE:
                return self._stop("yaw rate setpoint is not sane")
            yaw_rate = -float(m.yaw_rate)
        self._apply_setpoint(target, velocity, pos_ign and vel_ign and not acc_ign, yaw, yaw_rate)

    def _on_param_request_list(self, m: Any) -> None:
        if not self._for_me(m.target_system, m.target_component):
            return
        params = self._params()
        for i, (name, value) in enumerate(params):
            self._send_param(name, value, i, len(params))

    def _on_param_request_read(self, m: Any) -> None:
        if not self._for_me(m.target_system, m.target_component):
            return
        params = self._params()
        name = m.param_id.decode(errors="replace") if isinstance(m.param_id, bytes) else str(m.param_id)
        for i, (pname, value) in enumerate(params):
            if (m.param_index >= 0 and i == m.param_index) or (m.param_index < 0 and pname == name.rstrip("\x00")):
                self._send_param(pname, value, i, len(params))
                return

    def _on_param_set(self, m: Any) -> None:
        if not self._for_me(m.target_system, m.target_component):
            return
        name = m.param_id.decode(errors="replace") if isinstance(m.param_id, bytes) else str(m.param_id)
        params = self._params()
        for i, (pname, value) in enumerate(params):
            if pname == name.rstrip("\x00"):
                self._send_param(pname, value, i, len(params))  # unchanged value = not accepted
                self._reject_text(f"PARAM_SET {pname}: parameters are read-only here")
                return

    def _on_timesync(self, m: Any) -> None:
        if m.tc1 == 0:
            self._send(self._mav.timesync_encode(self._boot_ns(), m.ts1))

    def _on_mission_request_list(self, m: Any) -> None:
        if not self._for_me(m.target_system, m.target_component):
            return
        mission_type = getattr(m, "mission_type", 0)
        self._send(self._mav.mission_count_encode(m.get_srcSystem(), m.get_srcComponent(), 0, mission_type))

    def _on_file_transfer_protocol(self, m: Any) -> None:
        """MAVLink FTP is not served: every request gets a NAK at once (no client waits for a timeout).

        The payload (MAVLink FTP spec): seq uint16, session, opcode, size, req_opcode, burst_complete,
        padding, offset uint32, data. Open/list requests are NAKed FileNotFound (10), others
        UnknownCommand (7); MAVProxy then fetches parameters with PARAM_REQUEST_LIST, as it does for
        an autopilot without FTP.
        """
        if not self._for_me(m.target_system):
            return
        req = bytes(m.payload)
        if len(req) < 12:
            return
        seq = int.from_bytes(req[0:2], "little")
        session, opcode = req[2], req[3]
        if opcode in (0, 128, 129):  # None, ACK, NAK: nothing to answer
            return
        error = 10 if opcode in (3, 4, 6, 14) else 7  # List/OpenRO/Create/OpenWO: FileNotFound
        nak = (seq + 1).to_bytes(2, "little") + bytes([session, 129, 1, opcode, 0, 0]) + bytes(4) + bytes([error])
        self._c["ftp_refused"] += 1
        self._send(
            self._mav.file_transfer_protocol_encode(0, m.get_srcSystem(), m.get_srcComponent(), nak.ljust(251, b"\0"))
        )

    _HANDLERS = {
        "FILE_TRANSFER_PROTOCOL": _on_file_transfer_protocol,
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
        "SET_MODE": _on_set_mode,
        "REQUEST_DATA_STREAM": _on_request_data_stream,
        "SET_POSITION_TARGET_LOCAL_NED": _on_set_position_target_local_ned,
        "SET_POSITION_TARGET_GLOBAL_INT": _on_set_position_target_global_int,
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
        "TIMESYNC": _on_timesync,
        "MISSION_REQUEST_LIST": _on_mission_request_list,
    }

    # ------------------------------------------------------------ commands
    def _cmd_arm_disarm(self, cmd: _Command) -> int:
        p1, p2 = cmd.params[0], cmd.params[1]
        if p1 == 1.0:
            if self._armed:
                return ACCEPTED
            if self._state is None:
                raise _Rejected(FAILED, "Arm: need position estimate")
            if self._multirotor and self._mode not in _COPTER_ARMABLE:
                raise _Rejected(FAILED, f"Arm: mode {self._mode} not armable")
            self._armed = True
            self._airborne_since_arm = False
            self._set_home()
            if self._kind == HOLD:
                self._start_mode_intent()  # hold where the vehicle is now
            return ACCEPTED
        if p1 == 0.0:
            if not self._armed:
                return ACCEPTED
            if p2 != FORCE_DISARM_MAGIC and not self._landed():
                raise _Rejected(FAILED, "Disarm: not landed (force with param2 = 21196)")
            self._armed = False
            return ACCEPTED
        raise _Rejected(UNSUPPORTED, f"ARM_DISARM param1 {p1} is neither 0 nor 1")

    def _cmd_takeoff(self, cmd: _Command) -> int:
        if cmd.frame is not None and cmd.frame not in (
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ):
            raise _Rejected(DENIED, "Takeoff: COMMAND_INT frame must be GLOBAL_RELATIVE_ALT")
        alt = float(cmd.z)
        if not math.isfinite(alt):
            raise _Rejected(DENIED, "Takeoff: altitude is not finite")
        if not self._armed:
            raise _Rejected(FAILED, "Takeoff: not armed")
        st = self._state
        if st is None or self._home_enu is None:
            raise _Rejected(FAILED, "Takeoff: need position estimate")
        if not self._multirotor:
            z = self._home_enu[2] + (alt if alt > 0.0 else self._takeoff_alt)
            self._check_target(np.array([st.position[0], st.position[1], z]), "Takeoff")
            self._enter_mode("TAKEOFF")
            self._set_intent(TAKEOFF, target=np.array([st.position[0], st.position[1], z]), altitude=z)
            return ACCEPTED
        allowed = {"GUIDED", "LOITER", "POSHOLD"} | ({"ALT_HOLD"} if cmd.params[2] != 0.0 else set())
        if self._mode not in allowed:
            raise _Rejected(FAILED, f"Takeoff: not supported in {self._mode}")
        if self._kind == TAKEOFF or not self._landed():
            raise _Rejected(FAILED, "Takeoff: already flying")
        z = float(self._home_enu[2] + alt)
        if z <= st.position[2]:
            raise _Rejected(FAILED, "Takeoff: altitude is not above the vehicle")
        self._check_target(np.array([st.position[0], st.position[1], z]), "Takeoff")
        self._set_intent(TAKEOFF, target=np.array([st.position[0], st.position[1], z]), altitude=z)
        return ACCEPTED

    def _cmd_land(self, cmd: _Command) -> int:
        if self._multirotor:
            if cmd.command == mavlink.MAV_CMD_DO_LAND_START:
                raise _Rejected(FAILED, "DO_LAND_START: no mission landing sequence")
            self._enter_mode("LAND")
            return ACCEPTED
        self._enter_mode("AUTO")
        self._set_intent(LAND, target=self._land_target(), altitude=self._ground_z)
        return ACCEPTED

    def _cmd_rtl(self, cmd: _Command) -> int:
        self._enter_mode("RTL")
        return ACCEPTED

    def _cmd_loiter(self, cmd: _Command) -> int:
        self._enter_mode("LOITER")
        return ACCEPTED

    def _cmd_set_mode(self, cmd: _Command) -> int:
        if not _finite(cmd.params[0], cmd.params[1]):
            raise _Rejected(DENIED, "DO_SET_MODE: base mode or mode number is not finite")
        return self._set_mode_common(int(cmd.params[0]), int(cmd.params[1]))

    def _cmd_change_speed(self, cmd: _Command) -> int:
        kind, speed = cmd.params[0], cmd.params[1]
        if kind not in (0.0, 1.0) or not (math.isfinite(speed) and speed > 0.0):
            raise _Rejected(DENIED, "DO_CHANGE_SPEED: only air/ground speed > 0 m/s")
        if speed > MAX_SPEED:
            raise _Rejected(DENIED, f"DO_CHANGE_SPEED: {speed:.6g} m/s is above {MAX_SPEED:g} m/s")
        allowed = _GUIDED_MODES if self._multirotor else _GUIDED_MODES | {"AUTO"}
        if self._mode not in allowed:
            raise _Rejected(FAILED, f"DO_CHANGE_SPEED: not in {self._mode}")
        self._speed = float(speed)
        return ACCEPTED

    def _cmd_reposition(self, cmd: _Command) -> int:
        change_mode = int(cmd.params[1]) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE if _finite(cmd.params[1]) else 0
        if self._mode not in _GUIDED_MODES and not change_mode:
            raise _Rejected(DENIED, "DO_REPOSITION: not in GUIDED and CHANGE_MODE not set")
        if cmd.frame is None:
            lat, lon, ref = float(cmd.x), float(cmd.y), "home"
        else:
            ref = _GLOBAL_FRAMES.get(cmd.frame, "")
            if not ref:
                raise _Rejected(DENIED, f"DO_REPOSITION: frame {cmd.frame} not supported")
            lat, lon = cmd.x * 1e-7, cmd.y * 1e-7
        st = self._state
        if st is None or self._home_geo is None:
            raise _Rejected(FAILED, "DO_REPOSITION: need position estimate")
        alt = float(cmd.z)
        if not _finite(lat, lon, alt):
            raise _Rejected(DENIED, "DO_REPOSITION: location is not finite")
        if math.isfinite(cmd.params[0]) and cmd.params[0] > MAX_SPEED:
            raise _Rejected(DENIED, f"DO_REPOSITION: speed {cmd.params[0]:.6g} m/s is above {MAX_SPEED:g} m/s")
        here = self._geodetic()
        if lat == 0.0 and lon == 0.0:
            lat, lon = here[0], here[1]
        if alt == 0.0 and ref == "home":
            alt = here[2] - self._home_geo[2]
        target = self._global_to_enu(lat, lon, alt, ref)  # raises DENIED on a bad location
        if not self._armed or (self._multirotor and self._landed() and self._kind != TAKEOFF):
            raise _Rejected(FAILED, "DO_REPOSITION: not flying")
        if self._mode not in _GUIDED_MODES:
            self._enter_mode("GUIDED")
        speed, yaw_deg = cmd.params[0], cmd.params[3]
        if math.isfinite(speed) and speed > 0.0:
            self._speed = float(speed)
        yaw = self._yaw
        if self._multirotor and math.isfinite(yaw_deg):
            yaw = frames.heading_ned_to_yaw_enu(math.radians(yaw_deg))
        self._set_intent(POSITION, target=target, altitude=float(target[2]), yaw=yaw)
        self._setpoint_time = self._now
        return ACCEPTED

    def _cmd_condition_yaw(self, cmd: _Command) -> int:
        if not self._multirotor:
            raise _Rejected(UNSUPPORTED, "CONDITION_YAW: not supported by a plane")
        angle, direction, relative = cmd.params[0], cmd.params[2], cmd.params[3]
        if not (0.0 <= angle <= 360.0) or relative not in (0.0, 1.0):
            raise _Rejected(FAILED, "CONDITION_YAW: angle must be 0..360 deg, param4 0 or 1")
        if relative == 1.0:
            if self._state is None:
                raise _Rejected(FAILED, "CONDITION_YAW: need attitude for a relative yaw")
            psi = self._heading() + (-1.0 if direction < 0 else 1.0) * math.radians(angle)
        else:
            psi = math.radians(angle)
        self._yaw = frames.heading_ned_to_yaw_enu(psi)
        return ACCEPTED

    def _cmd_set_message_interval(self, cmd: _Command) -> int:
        msg_id, interval_us = int(cmd.params[0]) if _finite(cmd.params[0]) else -1, cmd.params[1]
        name = _MSG_NAME.get(msg_id)
        if name is None or name in ("AUTOPILOT_VERSION",):
            raise _Rejected(FAILED, f"SET_MESSAGE_INTERVAL: message {msg_id} is not produced")
        if not math.isfinite(interval_us):
            raise _Rejected(DENIED, "SET_MESSAGE_INTERVAL: interval is not finite")
        if interval_us == 0:
            rate = 1.0 if name == "HEARTBEAT" else self._default_rates.get(name)
            if rate is None:
                raise _Rejected(FAILED, f"SET_MESSAGE_INTERVAL: {name} has no default rate")
            interval: float | None = 1.0 / rate
        elif interval_us < 0:
            if name == "HEARTBEAT":
                raise _Rejected(DENIED, "SET_MESSAGE_INTERVAL: HEARTBEAT cannot be stopped")
            interval = None
        else:
            interval = min(max(interval_us, 1000.0), 60e6) * 1e-6
        self._set_interval(msg_id, interval)
        return ACCEPTED

    def _cmd_get_message_interval(self, cmd: _Command) -> int:
        msg_id = int(cmd.params[0]) if _finite(cmd.params[0]) else -1
        if msg_id not in _MSG_NAME or not (0 <= msg_id < 65536):
            self._replies.append(self._mav.message_interval_encode(max(0, min(msg_id, 65535)), 0))
            raise _Rejected(FAILED, f"GET_MESSAGE_INTERVAL: message {msg_id} is not produced")
        interval = self._intervals.get(msg_id)
        self._replies.append(
            self._mav.message_interval_encode(msg_id, -1 if interval is None else round(interval * 1e6))
        )
        return ACCEPTED

    def _cmd_request_message(self, cmd: _Command) -> int:
        msg_id = {
            mavlink.MAV_CMD_GET_HOME_POSITION: _MSG["HOME_POSITION"],
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _MSG["AUTOPILOT_VERSION"],
        }.get(cmd.command, int(cmd.params[0]) if _finite(cmd.params[0]) else -1)
        if msg_id not in _MSG_NAME:
            raise _Rejected(FAILED, f"REQUEST_MESSAGE: message {msg_id} is not produced")
        builder = self._BUILDERS[_MSG_NAME[msg_id]]
        msg = builder(self)
        if msg is None:
            raise _Rejected(FAILED, f"REQUEST_MESSAGE: no data for {_MSG_NAME[msg_id]} yet")
        self._replies.append(msg)
        return ACCEPTED

    _COMMANDS = {
        mavlink.MAV_CMD_COMPONENT_ARM_DISARM: _cmd_arm_disarm,
        mavlink.MAV_CMD_NAV_TAKEOFF: _cmd_takeoff,
        mavlink.MAV_CMD_NAV_LAND: _cmd_land,
        mavlink.MAV_CMD_DO_LAND_START: _cmd_land,
        mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: _cmd_rtl,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM: _cmd_loiter,
        mavlink.MAV_CMD_DO_SET_MODE: _cmd_set_mode,
        mavlink.MAV_CMD_DO_CHANGE_SPEED: _cmd_change_speed,
        mavlink.MAV_CMD_DO_REPOSITION: _cmd_reposition,
        mavlink.MAV_CMD_CONDITION_YAW: _cmd_condition_yaw,
        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: _cmd_set_message_interval,
        mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: _cmd_get_message_interval,
        mavlink.MAV_CMD_REQUEST_MESSAGE: _cmd_request_message,
        mavlink.MAV_CMD_GET_HOME_POSITION: _cmd_request_message,
        mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _cmd_request_message,
    }

    # -------------------------------------------------------- mode and intent
    def _set_mode_common(self, base_mode: int, custom_mode: int) -> int:
        if not base_mode & modes.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            raise _Rejected(DENIED, "set mode: base_mode lacks MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
        name = modes.ardupilot_mode_name(self._vtype, custom_mode)
        if name is None:
            raise _Rejected(FAILED, f"set mode: no mode number {custom_mode}")
        self._enter_mode(name)
        return ACCEPTED

    def _enter_mode(self, name: str) -> None:
        if name not in self._supported:
            why = "needs a mission" if name == "AUTO" else "not emulated"
            raise _Rejected(FAILED, f"mode {name} {why}")
        if name == self._mode:
            return
        self._mode = name
        self._speed = None
        self._yaw = None
        self._start_mode_intent()

    def _start_mode_intent(self) -> None:
        """Intent a mode starts with, from the current state."""
        kind = self._supported[self._mode]
        st = self._state
        self._velocity = None
        self._yaw_rate = None
        self._setpoint_time = None
        if st is None or self._home_enu is None:
            self._kind, self._target, self._altitude = kind, None, None
            return
        x, y, z = (float(v) for v in st.position)
        hx, hy, hz = (float(v) for v in self._home_enu)
        if kind == RTL:
            rz = hz + self._rtl_alt
            if self._multirotor:
                rz = max(rz, z)
            self._set_intent(RTL, target=np.array([hx, hy, rz]), altitude=rz)
        elif kind == TAKEOFF:
            tz = hz + self._takeoff_alt
            self._set_intent(TAKEOFF, target=np.array([x, y, tz]), altitude=tz)
        elif kind == LAND:
            self._set_intent(LAND, target=self._land_target(), altitude=self._ground_z)
        else:
            self._set_intent(HOLD, target=np.array([x, y, z]), altitude=z)

    def _land_target(self) -> np.ndarray | None:
        st = self._state
        return None if st is None else np.array([st.position[0], st.position[1], self._ground_z])

    def _set_intent(
        self,
        kind: str,
        target: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
        altitude: float | None = None,
        yaw: float | None = None,
        yaw_rate: float | None = None,
    ) -> None:
        self._kind = kind
        self._target = None if target is None else np.asarray(target, dtype=float)
        self._velocity = None if velocity is None else np.asarray(velocity, dtype=float)
        self._altitude = altitude
        self._yaw = yaw
        self._yaw_rate = yaw_rate

    def _make_intent(self) -> VehicleIntent:
        return VehicleIntent(
            armed=self._armed,
            mode=self._mode,
            kind=self._kind,
            target_enu=self._target,
            velocity_enu=self._velocity,
            yaw=self._yaw,
            altitude=self._altitude,
            yaw_rate=self._yaw_rate,
            speed=self._speed,
        )

    def _publish(self) -> None:
        new = self._make_intent()
        if new != self._intent:
            self._intent = new
            self._version += 1

    def _setpoints_allowed(self) -> bool:
        ok = (
            self._mode in _GUIDED_MODES
            and self._armed
            and not (self._multirotor and self._kind != TAKEOFF and self._landed())
        )
        if not ok:
            self._c["setpoints_ignored"] += 1
        return ok

    def _apply_setpoint(
        self,
        target: np.ndarray | None,
        velocity: np.ndarray | None,
        accel_only: bool,
        yaw: float | None,
        yaw_rate: float | None,
    ) -> None:
        if target is not None:
            self._set_intent(POSITION, target, velocity, float(target[2]), yaw, yaw_rate)
        elif velocity is not None:
            self._set_intent(VELOCITY, None, velocity, None, yaw, yaw_rate)
        else:
            return self._stop("acceleration-only setpoints are not emulated" if accel_only else "empty setpoint")
        self._setpoint_time = self._now
        self._publish()

    def _stop(self, reason: str) -> None:
        """ArduCopter's answer to an unusable setpoint: stop and hold here."""
        self._c["setpoints_rejected"] += 1
        self._last_rejection = reason
        st = self._state
        if st is None:
            self._set_intent(HOLD)
        else:
            self._set_intent(HOLD, target=st.position.copy(), altitude=float(st.position[2]))
        self._setpoint_time = None
        self._publish()

    def _timed_rules(self) -> None:
        st, now = self._state, self._now
        landed = self._landed()
        if st is None:
            return
        if self._armed and not landed:
            self._airborne_since_arm = True
        self._landed_since = (self._landed_since if self._landed_since is not None else now) if landed else None
        # Velocity targets expire (GUID_TIMEOUT).
        if self._setpoint_time is not None and now - self._setpoint_time > self._guided_timeout:
            if self._kind == VELOCITY:
                self._set_intent(HOLD, target=st.position.copy(), altitude=float(st.position[2]), yaw=self._yaw)
                self._setpoint_time = None
            elif self._velocity is not None:
                self._velocity = None
                self._setpoint_time = None
        # Takeoff complete: hold at the takeoff point.
        if self._kind == TAKEOFF and self._target is not None:
            if st.position[2] >= self._target[2] - self._takeoff_tol:
                self._set_intent(HOLD, target=self._target, altitude=self._altitude, yaw=self._yaw)
        # Copter RTL: land once over home.
        if self._multirotor and self._kind == RTL and self._home_enu is not None:
            if float(np.hypot(*(st.position[:2] - self._home_enu[:2]))) <= self._rtl_radius:
                self._set_intent(LAND, target=np.array([*self._home_enu[:2], self._ground_z]), altitude=self._ground_z)
        # Copter auto-disarm after landing in LAND / RTL.
        if (
            self._multirotor
            and self._armed
            and self._auto_disarm_delay is not None
            and self._kind == LAND
            and (self._mode == "LAND" or self._airborne_since_arm)
            and self._landed_since is not None
            and now - self._landed_since >= self._auto_disarm_delay
        ):
            self._armed = False
        self._publish()

    # ------------------------------------------------------------ state helpers
    def _landed(self) -> bool:
        st = self._state
        if st is None:
            return True
        return (
            float(st.position[2]) - self._ground_z <= self._landed_alt_tol
            and float(np.linalg.norm(st.velocity)) <= self._landed_speed_tol
        )

    def _heading(self) -> float:
        """NED heading psi of the vehicle, rad (0 without a state)."""
        return 0.0 if self._state is None else frames.yaw_enu_to_heading_ned(float(self._state.rpy[2]))

    def _geodetic(self) -> tuple[float, float, float]:
        st = self._state
        assert st is not None
        if _finite(st.lat, st.lon, st.alt_msl):
            return float(st.lat), float(st.lon), float(st.alt_msl)
        return frames.enu_to_geodetic(*(float(v) for v in st.position), self._origin)

    def _set_home(self) -> None:
        if self._state is not None:
            self._home_enu = np.array(self._state.position, dtype=float)
            self._home_geo = self._geodetic()

    def _global_to_enu(self, lat: float, lon: float, alt: float, ref: str) -> np.ndarray:
        if not _finite(lat, lon, alt) or abs(lat) > 90.0 or abs(lon) > 180.0:
            raise _Rejected(DENIED, "location out of range")
        if ref == "msl":
            enu = frames.geodetic_to_enu(lat, lon, alt, self._origin)
        elif ref == "home":
            if self._home_geo is None:
                raise _Rejected(FAILED, "no home position yet")
            enu = frames.geodetic_to_enu(lat, lon, self._home_geo[2] + alt, self._origin)
        else:
            enu = frames.geodetic_to_enu(lat, lon, self._origin[2], self._origin)
            enu[2] = self._ground_z + alt
        self._check_target(enu, "location")
        return enu

    def _target_problem(self, enu: np.ndarray) -> str:
        """'' if an ENU point is one to fly to: within MAX_ORIGIN_DISTANCE of the map origin, at a height in
        [MIN_ALT, MAX_ALT] m (mavlink_validation's physical limits: beyond them a unit error or a lie)."""
        x, y, z = (float(v) for v in enu)
        if not _finite(x, y, z):
            return f"({x}, {y}, {z}) is not finite"
        if math.hypot(x, y) > MAX_ORIGIN_DISTANCE:
            return f"({x:.6g}, {y:.6g}) m is farther than {MAX_ORIGIN_DISTANCE / 1000.0:g} km from the map origin"
        if not MIN_ALT <= z + self._origin[2] <= MAX_ALT:
            return f"height {z + self._origin[2]:.6g} m is outside [{MIN_ALT:g}, {MAX_ALT:g}] m"
        return ""

    def _check_target(self, enu: np.ndarray, what: str) -> None:
        why = self._target_problem(enu)
        if why:
            raise _Rejected(DENIED, f"{what}: {why}")

    def _params(self) -> list[tuple[str, float]]:
        params = [("SYSID_THISMAV", float(self._sysid))]
        if self._multirotor:
            params += [("RTL_ALT", self._rtl_alt * 100.0), ("GUID_TIMEOUT", self._guided_timeout)]
        else:
            params += [("ALT_HOLD_RTL", self._rtl_alt * 100.0), ("TKOFF_ALT", self._takeoff_alt)]
        return params

    # ------------------------------------------------------------ sending
    def _write(self, buf: bytes) -> None:
        for peer in list(self._peers):
            try:
                self._sock.sendto(buf, peer)
            except OSError:
                self._c["socket_errors"] += 1
                continue
            self._c["packets_out"] += 1
            self._c["bytes_out"] += len(buf)

    def _send(self, msg: Any) -> bool:
        if not self._peers or self._closed:
            return False
        if self._verifier is not None:  # wall-clock timestamps, never behind what the clients sent
            refresh_timestamp(self._mav, time.time(), self._verifier.timestamp)
        self._mav.send(msg)
        self._msgs_out[msg.get_type()] += 1
        return True

    def _ack(self, command: int, result: int, src: tuple[int, int]) -> None:
        self._acks[_RESULT_NAME.get(result, str(result))] += 1
        self._send(self._mav.command_ack_encode(command, result, 0, 0, src[0], src[1]))

    def _reject_text(self, reason: str) -> None:
        self._last_rejection = reason
        self._send(self._mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING, reason[:50].encode()))

    def _send_param(self, name: str, value: float, index: int, count: int) -> None:
        self._send(self._mav.param_value_encode(name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32, count, index))

    def _set_interval(self, msg_id: int, interval: float | None) -> None:
        if interval is None:
            self._intervals.pop(msg_id, None)
            self._next_due.pop(msg_id, None)
        else:
            if msg_id not in self._intervals:
                self._next_due[msg_id] = self._now
            self._intervals[msg_id] = float(interval)

    def _send_due(self) -> None:
        now = self._now
        for msg_id, interval in list(self._intervals.items()):
            due = self._next_due.get(msg_id, now)
            if now + 1e-9 < due:
                continue
            self._send_message_id(msg_id)
            nxt = due + interval
            self._next_due[msg_id] = nxt if nxt > now else now + interval

    def _boot_ms(self) -> int:
        return int(max(0.0, self._now - (self._boot or 0.0)) * 1000.0) & 0xFFFFFFFF

    def _boot_us(self) -> int:
        return int(max(0.0, self._now - (self._boot or 0.0)) * 1e6)

    def _boot_ns(self) -> int:
        return int(max(0.0, self._now - (self._boot or 0.0)) * 1e9)

    def _send_message_id(self, msg_id: int) -> bool:
        """Build and send one message; False if there is no data for it (or no client)."""
        builder = self._BUILDERS.get(_MSG_NAME.get(msg_id, ""))
        msg = None if builder is None else builder(self)
        return msg is not None and self._send(msg)

    def _system_status(self) -> int:
        if self._state is None:
            return mavlink.MAV_STATE_BOOT
        return mavlink.MAV_STATE_ACTIVE if self._armed and not self._landed() else mavlink.MAV_STATE_STANDBY

    def _build_heartbeat(self) -> Any:
        return self._mav.heartbeat_encode(
            modes.mav_type(self._vtype),
            mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            modes.ardupilot_base_mode(self._vtype, self._mode, self._armed),
            modes.ardupilot_mode_number(self._vtype, self._mode),
            self._system_status(),
        )

    def _build_sys_status(self) -> Any:
        sensors = _SENSORS | (0 if self._multirotor else mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE)
        health = sensors if self._state is not None else sensors & ~mavlink.MAV_SYS_STATUS_SENSOR_GPS
        # Geofence as ArduPilot reports it without a fence (FENCE_ENABLE 0): not present, not
        # enabled, and *healthy* (health clear = breached). MAVProxy's fence module says
        # "fence breach" when the health bit is clear, so it must be set.
        health |= mavlink.MAV_SYS_STATUS_GEOFENCE
        return self._mav.sys_status_encode(
            sensors, sensors, health, 0, 0xFFFF, -1, -1, 0, min(self._c["parse_errors"], 0xFFFF), 0, 0, 0, 0
        )

    def _build_attitude(self) -> Any:
        st = self._state
        if st is None:
            return None
        phi, theta, psi = frames.euler_enu_flu_to_ned_frd(*(float(a) for a in st.rpy))
        p, q, r = frames.flu_to_frd(st.body_rates)
        return self._mav.attitude_encode(self._boot_ms(), phi, theta, frames.wrap_pi(psi), p, q, r)

    def _build_global_position_int(self) -> Any:
        st = self._state
        if st is None:
            return None
        lat, lon, alt = self._geodetic()
        home_alt = self._home_geo[2] if self._home_geo is not None else alt
        vn, ve, vd = frames.enu_to_ned(st.velocity)
        hdg = _int(math.degrees(self._heading()) * 100.0, 0, 35999, 0xFFFF) % 36000
        i32, i16 = 2**31 - 1, 2**15 - 1
        return self._mav.global_position_int_encode(
            self._boot_ms(),
            _int(lat * 1e7, -i32, i32, 0),
            _int(lon * 1e7, -i32, i32, 0),
            _int(alt * 1000.0, -i32, i32, 0),
            _int((alt - home_alt) * 1000.0, -i32, i32, 0),
            _int(vn * 100.0, -i16, i16, 0),
            _int(ve * 100.0, -i16, i16, 0),
            _int(vd * 100.0, -i16, i16, 0),
            hdg,
        )

    def _build_local_position_ned(self) -> Any:
        st = self._state
        if st is None:
            return None
        x, y, z = frames.enu_to_ned(st.position)
        vx, vy, vz = frames.enu_to_ned(st.velocity)
        return self._mav.local_position_ned_encode(self._boot_ms(), x, y, z, vx, vy, vz)

    def _build_gps_raw_int(self) -> Any:
        st = self._state
        if st is None:
            return self._mav.gps_raw_int_encode(
                self._boot_us(), mavlink.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, 0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 0
            )
        lat, lon, alt = self._geodetic()
        vn, ve = float(st.velocity[1]), float(st.velocity[0])
        ground = math.hypot(vn, ve)
        cog = _int(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0, 0, 35999, 0) if ground > 0.1 else 0xFFFF
        i32 = 2**31 - 1
        alt_mm = _int(alt * 1000.0, -i32, i32, 0)
        return self._mav.gps_raw_int_encode(
            self._boot_us(),
            mavlink.GPS_FIX_TYPE_3D_FIX,
            _int(lat * 1e7, -i32, i32, 0),
            _int(lon * 1e7, -i32, i32, 0),
            alt_mm,
            80,
            120,
            _int(ground * 100.0, 0, 0xFFFE, 0),
            cog,
            16,
            alt_mm,
        )

    def _build_vfr_hud(self) -> Any:
        st = self._state
        if st is None:
            return None
        alt = self._geodetic()[2]
        heading = _int(math.degrees(self._heading()), 0, 359, 0) % 360
        throttle = 0 if self._throttle is None else _int(self._throttle * 100.0, 0, 100, 0)
        ground = float(np.hypot(st.velocity[0], st.velocity[1]))
        return self._mav.vfr_hud_encode(float(st.airspeed), ground, heading, throttle, alt, float(st.velocity[2]))

    def _build_extended_sys_state(self) -> Any:
        if self._state is None:
            landed = mavlink.MAV_LANDED_STATE_UNDEFINED
        elif self._armed and self._kind == TAKEOFF:
            landed = mavlink.MAV_LANDED_STATE_TAKEOFF
        elif self._landed():
            landed = mavlink.MAV_LANDED_STATE_ON_GROUND
        elif self._kind == LAND:
            landed = mavlink.MAV_LANDED_STATE_LANDING
        else:
            landed = mavlink.MAV_LANDED_STATE_IN_AIR
        return self._mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)

    def _build_home_position(self) -> Any:
        if self._home_geo is None or self._home_enu is None:
            return None
        lat, lon, alt = self._home_geo
        x, y, z = frames.enu_to_ned(self._home_enu)
        return self._mav.home_position_encode(
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000.0),
            x,
            y,
            z,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            self._boot_us(),
        )

    def _build_autopilot_version(self) -> Any:
        major, minor, patch = EMULATED_FIRMWARE_VERSION
        version = (major << 24) | (minor << 16) | (patch << 8) | mavlink.FIRMWARE_VERSION_TYPE_DEV
        zeros8 = [0] * 8
        return self._mav.autopilot_version_encode(
            _CAPABILITIES, version, 0, 0, 0, list(b"uavsim\0\0"), zeros8, zeros8, 0, 0, self._sysid
        )

    _BUILDERS = {
        "HEARTBEAT": _build_heartbeat,
        "SYS_STATUS": _build_sys_status,
        "GPS_RAW_INT": _build_gps_raw_int,
        "ATTITUDE": _build_attitude,
        "LOCAL_POSITION_NED": _build_local_position_ned,
        "GLOBAL_POSITION_INT": _build_global_position_int,
        "VFR_HUD": _build_vfr_hud,
        "EXTENDED_SYS_STATE": _build_extended_sys_state,
        "HOME_POSITION": _build_home_position,
        "AUTOPILOT_VERSION": _build_autopilot_version,
    }
