"""The interfaces' constants as Python enums, for cores that do not import messages.

Every constant of every .msg / .srv / .action of uav_team_msgs appears here once,
under an enum named after its interface and constant prefix
(`FaultReport.FAULT_ENGINE_OUT` -> `Fault.ENGINE_OUT`); a unit test parses the
interface files and fails if a value differs or a constant is missing on either
side. Integer enums compare equal to the message fields (IntEnum), string enums
to the strings (StrEnum). Fault names (``"engine_out"``) are the lower-case enum
names, the spelling scenario files, services and logs use.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum


class SetpointMode(IntEnum):  # AutopilotSetpoint.MODE_*
    HOLD = 0
    HEADING_ALT_SPEED = 1
    POSITION = 2
    VELOCITY = 3
    TAKEOFF = 4
    LAND = 5
    RETURN = 6


class AutopilotType(IntEnum):  # AutopilotStatus.AUTOPILOT_*
    SIMULATED = 0
    PX4 = 1
    ARDUPILOT = 2
    OTHER = 3


class BearingSource(IntEnum):  # Bearing.SOURCE_*
    VEHICLE = 0
    TARGET = 1


class DetectionClass(IntEnum):  # Detection.CLASS_*
    UNKNOWN = 0
    TARGET = 1
    OBSTACLE = 2
    VEHICLE = 3


class Fault(IntEnum):  # FaultReport.FAULT_*
    NONE = 0
    ENGINE_OUT = 1
    SURFACE_STUCK = 2
    GPS_LOSS = 3
    GPS_BIAS = 4
    SENSOR_NOISE = 5
    COMM_LOSS = 6
    HEARTBEAT_LOSS = 7
    BATTERY_LOW = 8

    @property
    def label(self) -> str:
        """The fault's name as files, services and logs spell it ("engine_out")."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> Fault:
        try:
            return cls[label.strip().upper()]
        except KeyError:
            known = ", ".join(f.label for f in cls if f is not cls.NONE)
            raise ValueError(f"unknown fault {label!r} (known: {known})") from None


class Severity(IntEnum):  # FaultReport.SEVERITY_*
    INFO = 0
    WARNING = 1
    CRITICAL = 2


class FaultAction(IntEnum):  # FaultReport.ACTION_*
    NONE = 0
    DEGRADED = 1
    LEAVE_FORMATION = 2
    RETURN = 3
    LAND = 4


class Law(StrEnum):  # FormationSpec.LAW_*
    BEARING_CIRCULAR = "bearing_circular"
    DIFFERENTIAL_GAME = "differential_game"
    CONSENSUS = "consensus_4th_order"


class GuidanceMode(IntEnum):  # GuidanceCommand.MODE_*
    NONE = 0
    HEADING_RATE = 1
    ACCELERATION = 2
    VELOCITY = 3
    HEADING = 4


class TaskType(StrEnum):  # Task.TYPE_*
    SURVEY_AREA = "survey_area"
    TRACK_TARGET = "track_target"
    ORBIT_POINT = "orbit_point"
    ESCORT = "escort"
    GOTO = "goto"
    RETURN = "return"
    FORMATION = "formation"


class TaskState(IntEnum):  # TaskStatus.STATE_*
    PENDING = 0
    ACTIVE = 1
    COMPLETED = 2
    FAILED = 3
    ABORTED = 4
    REPLACED = 5


class PlanState(IntEnum):  # TeamPlan.STATE_*
    PROPOSED = 0
    APPROVED = 1
    REJECTED = 2
    EXECUTING = 3
    COMPLETED = 4
    ABORTED = 5


class ZoneKind(IntEnum):  # Zone.KIND_*
    NO_FLY = 0
    HAZARD = 1
    BUILDING = 2


class Order(StrEnum):  # VehicleCommand.ORDER_*
    TAKEOFF = "takeoff"
    GOTO = "goto"
    HOLD = "hold"
    ORBIT = "orbit"
    LAND = "land"
    RTL = "rtl"
    FOLLOW_GUIDANCE = "follow_guidance"


#: interface -> (constant prefix, enum): what the unit test checks against the interface files.
MIRRORS: dict[str, tuple[tuple[str, type[IntEnum] | type[StrEnum]], ...]] = {
    "msg/AutopilotSetpoint": (("MODE_", SetpointMode),),
    "msg/AutopilotStatus": (("AUTOPILOT_", AutopilotType),),
    "msg/Bearing": (("SOURCE_", BearingSource),),
    "msg/Detection": (("CLASS_", DetectionClass),),
    "msg/FaultReport": (("FAULT_", Fault), ("SEVERITY_", Severity), ("ACTION_", FaultAction)),
    "msg/FormationSpec": (("LAW_", Law),),
    "msg/GuidanceCommand": (("MODE_", GuidanceMode),),
    "msg/Task": (("TYPE_", TaskType),),
    "msg/TaskStatus": (("STATE_", TaskState),),
    "msg/TeamPlan": (("STATE_", PlanState),),
    "msg/Zone": (("KIND_", ZoneKind),),
    "srv/VehicleCommand": (("ORDER_", Order),),
}
