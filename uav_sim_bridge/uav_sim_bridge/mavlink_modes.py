"""Flight-mode tables of ArduPilot (Copter, Plane) and PX4 for MAVLink (no ROS, no pymavlink).

A MAVLink autopilot reports its flight mode in ``HEARTBEAT.custom_mode`` (with
``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`` set in ``base_mode``) and accepts a new
one through ``SET_MODE`` / ``MAV_CMD_DO_SET_MODE``. What the number means
depends on the autopilot and the vehicle:

* **ArduPilot** (``HEARTBEAT.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA``):
  ``custom_mode`` is the mode number of the firmware - ArduCopter's for
  multirotors, ArduPlane's for fixed wings (:data:`COPTER_MODES`,
  :data:`PLANE_MODES`). The names are those pymavlink's
  ``mavutil.mode_mapping_acm`` / ``mode_mapping_apm`` use, so
  ``mavutil`` clients (``master.set_mode("GUIDED")``, ``master.flightmode``)
  agree with these tables.
* **PX4** (``MAV_AUTOPILOT_PX4``): ``custom_mode`` packs a main mode in bits
  16-23 and a sub mode (AUTO only) in bits 24-31 (:func:`px4_custom_mode`,
  :data:`PX4_MODES`). ``MAV_CMD_DO_SET_MODE`` takes them as param2 (main) and
  param3 (sub).

Vehicle types are the simulator's: ``"fixed_wing"`` or ``"multirotor"``.
Every value here is a plain int, so the module imports without pymavlink; the
MAVLink constants it needs are spelled out with their names.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

FIXED_WING = "fixed_wing"
MULTIROTOR = "multirotor"
VEHICLE_TYPES = (FIXED_WING, MULTIROTOR)

# MAVLink common.xml values used below.
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED = 64
MAV_MODE_FLAG_SAFETY_ARMED = 128

#: ArduCopter flight modes (``Mode::Number``), name -> HEARTBEAT.custom_mode.
COPTER_MODES: Mapping[str, int] = MappingProxyType(
    {
        "STABILIZE": 0,
        "ACRO": 1,
        "ALT_HOLD": 2,
        "AUTO": 3,
        "GUIDED": 4,
        "LOITER": 5,
        "RTL": 6,
        "CIRCLE": 7,
        "LAND": 9,
        "DRIFT": 11,
        "SPORT": 13,
        "FLIP": 14,
        "AUTOTUNE": 15,
        "POSHOLD": 16,
        "BRAKE": 17,
        "THROW": 18,
        "AVOID_ADSB": 19,
        "GUIDED_NOGPS": 20,
        "SMART_RTL": 21,
        "FLOWHOLD": 22,
        "FOLLOW": 23,
        "ZIGZAG": 24,
        "SYSTEMID": 25,
        "AUTOROTATE": 26,
        "AUTO_RTL": 27,
        "TURTLE": 28,
    }
)

#: ArduPlane flight modes (``Mode::Number``), name -> HEARTBEAT.custom_mode.
PLANE_MODES: Mapping[str, int] = MappingProxyType(
    {
        "MANUAL": 0,
        "CIRCLE": 1,
        "STABILIZE": 2,
        "TRAINING": 3,
        "ACRO": 4,
        "FBWA": 5,
        "FBWB": 6,
        "CRUISE": 7,
        "AUTOTUNE": 8,
        "AUTO": 10,
        "RTL": 11,
        "LOITER": 12,
        "TAKEOFF": 13,
        "AVOID_ADSB": 14,
        "GUIDED": 15,
        "INITIALISING": 16,
        "QSTABILIZE": 17,
        "QHOVER": 18,
        "QLOITER": 19,
        "QLAND": 20,
        "QRTL": 21,
        "QAUTOTUNE": 22,
        "QACRO": 23,
        "THERMAL": 24,
        "LOITERALTQLAND": 25,
    }
)

# Modes in which ArduPilot's HEARTBEAT sets MAV_MODE_FLAG_GUIDED_ENABLED
# (the autopilot navigates on its own).
_COPTER_GUIDED_FLAG = frozenset(
    {"AUTO", "RTL", "LOITER", "AVOID_ADSB", "FOLLOW", "GUIDED", "CIRCLE", "POSHOLD", "BRAKE", "SMART_RTL", "AUTO_RTL"}
)
_PLANE_MANUAL = frozenset({"MANUAL", "TRAINING", "ACRO"})
_PLANE_GUIDED_FLAG = frozenset({"AUTO", "RTL", "LOITER", "AVOID_ADSB", "GUIDED", "CIRCLE", "QRTL", "TAKEOFF"})


def _check_vehicle_type(vehicle_type: str) -> None:
    if vehicle_type not in VEHICLE_TYPES:
        raise ValueError(f"vehicle_type must be one of {VEHICLE_TYPES}, got {vehicle_type!r}")


def mav_type(vehicle_type: str) -> int:
    """``HEARTBEAT.type`` of a vehicle type: MAV_TYPE_FIXED_WING or MAV_TYPE_QUADROTOR."""
    _check_vehicle_type(vehicle_type)
    return MAV_TYPE_FIXED_WING if vehicle_type == FIXED_WING else MAV_TYPE_QUADROTOR


def ardupilot_modes(vehicle_type: str) -> Mapping[str, int]:
    """The ArduPilot mode table of a vehicle type (ArduPlane or ArduCopter)."""
    _check_vehicle_type(vehicle_type)
    return PLANE_MODES if vehicle_type == FIXED_WING else COPTER_MODES


def ardupilot_mode_number(vehicle_type: str, name: str) -> int:
    """``custom_mode`` of an ArduPilot mode name (case-insensitive); KeyError if unknown."""
    table = ardupilot_modes(vehicle_type)
    key = name.strip().upper()
    if key not in table:
        raise KeyError(f"{name!r} is not an ArduPilot {vehicle_type} mode (known: {', '.join(table)})")
    return table[key]


def ardupilot_mode_name(vehicle_type: str, number: int) -> str | None:
    """Name of an ArduPilot ``custom_mode`` number, or None if the firmware has no such mode."""
    for name, value in ardupilot_modes(vehicle_type).items():
        if value == number:
            return name
    return None


def ardupilot_base_mode(vehicle_type: str, mode: str, armed: bool) -> int:
    """``HEARTBEAT.base_mode`` as ArduPilot fills it for ``mode``.

    Always ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`` (the mode is in custom_mode),
    ``SAFETY_ARMED`` when armed, and the loose STABILIZE / GUIDED /
    MANUAL_INPUT hints ArduCopter's ``GCS_MAVLINK_Copter::base_mode()`` and
    ArduPlane's ``base_mode()`` add for generic ground stations.
    """
    _check_vehicle_type(vehicle_type)
    flags = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if vehicle_type == MULTIROTOR:
        flags |= MAV_MODE_FLAG_STABILIZE_ENABLED | MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if mode in _COPTER_GUIDED_FLAG:
            flags |= MAV_MODE_FLAG_GUIDED_ENABLED
    elif mode in _PLANE_MANUAL:
        flags |= MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    elif mode in _PLANE_GUIDED_FLAG:
        flags |= MAV_MODE_FLAG_GUIDED_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED
    elif mode != "INITIALISING":
        flags |= MAV_MODE_FLAG_STABILIZE_ENABLED
    if armed:
        flags |= MAV_MODE_FLAG_SAFETY_ARMED
    return flags


# --------------------------------------------------------------------------
# PX4
# --------------------------------------------------------------------------
#: PX4 main modes (``px4_custom_mode.h``: PX4_CUSTOM_MAIN_MODE_*).
PX4_MAIN_MODES: Mapping[str, int] = MappingProxyType(
    {
        "MANUAL": 1,
        "ALTCTL": 2,
        "POSCTL": 3,
        "AUTO": 4,
        "ACRO": 5,
        "OFFBOARD": 6,
        "STABILIZED": 7,
        "RATTITUDE": 8,
    }
)

#: PX4 AUTO sub modes (PX4_CUSTOM_SUB_MODE_AUTO_*).
PX4_AUTO_SUB_MODES: Mapping[str, int] = MappingProxyType(
    {
        "READY": 1,
        "TAKEOFF": 2,
        "LOITER": 3,
        "MISSION": 4,
        "RTL": 5,
        "LAND": 6,
        "RTGS": 7,
        "FOLLOW_TARGET": 8,
        "PRECLAND": 9,
    }
)


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """Pack a PX4 main / sub mode into ``HEARTBEAT.custom_mode``."""
    if not (0 <= main_mode <= 255 and 0 <= sub_mode <= 255):
        raise ValueError(f"PX4 main/sub modes are bytes, got {main_mode}, {sub_mode}")
    return (main_mode << 16) | (sub_mode << 24)


def px4_main_sub(custom_mode: int) -> tuple[int, int]:
    """Unpack ``HEARTBEAT.custom_mode`` of PX4 into ``(main_mode, sub_mode)``."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


#: PX4 modes by the names pymavlink's ``mavutil.px4_map`` uses (plus PRECLAND), -> custom_mode.
PX4_MODES: Mapping[str, int] = MappingProxyType(
    {
        "MANUAL": px4_custom_mode(PX4_MAIN_MODES["MANUAL"]),
        "STABILIZED": px4_custom_mode(PX4_MAIN_MODES["STABILIZED"]),
        "ACRO": px4_custom_mode(PX4_MAIN_MODES["ACRO"]),
        "RATTITUDE": px4_custom_mode(PX4_MAIN_MODES["RATTITUDE"]),
        "ALTCTL": px4_custom_mode(PX4_MAIN_MODES["ALTCTL"]),
        "POSCTL": px4_custom_mode(PX4_MAIN_MODES["POSCTL"]),
        "OFFBOARD": px4_custom_mode(PX4_MAIN_MODES["OFFBOARD"]),
        "READY": px4_custom_mode(PX4_MAIN_MODES["AUTO"], PX4_AUTO_SUB_MODES["READY"]),
        "TAKEOFF": px4_custom_mode(PX4_MAIN_MODES["AUTO"], PX4_AUTO_SUB_MODES["TAKEOFF"]),
        "LOITER": px4_custom_mode(PX4_MAIN_MODES["AUTO"], PX4_AUTO_SUB_MODES["LOITER"]),
        "MISSION": px4_custom_mode(PX4_MAIN_MODES["AUTO"], PX4_AUTO_SUB_MODES["MISSION"]),
        "RTL": px4_custom_mode(PX4_MAIN_MODES["AUTO"], PX4_AUTO_SUB_MODES["RTL"]),
        "LAND": px4_custom_mode(PX4_MAIN_MODES["AUTO"], PX4_AUTO_SUB_MODES["LAND"]),
        "RTGS": px4_custom_mode(PX4_MAIN_MODES["AUTO"], PX4_AUTO_SUB_MODES["RTGS"]),
        "FOLLOWME": px4_custom_mode(PX4_MAIN_MODES["AUTO"], PX4_AUTO_SUB_MODES["FOLLOW_TARGET"]),
        "PRECLAND": px4_custom_mode(PX4_MAIN_MODES["AUTO"], PX4_AUTO_SUB_MODES["PRECLAND"]),
    }
)


def px4_mode_name(custom_mode: int) -> str | None:
    """Name (a :data:`PX4_MODES` key) of a PX4 ``custom_mode``, or None if unknown."""
    main, sub = px4_main_sub(custom_mode)
    if main != PX4_MAIN_MODES["AUTO"]:
        sub = 0  # only AUTO has sub modes; others may carry garbage there
    for name, value in PX4_MODES.items():
        if value == px4_custom_mode(main, sub):
            return name
    return None
