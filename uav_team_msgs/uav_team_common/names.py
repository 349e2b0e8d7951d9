"""Topic, service and action names and their QoS (ARCHITECTURE section 3.2).

Per-vehicle names are relative: a node in namespace ``/uav1`` that uses
``STATE`` gets ``/uav1/state``. Team and simulator names are absolute.
"""

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

# --- QoS profiles -----------------------------------------------------------
#: Telemetry: best effort, keep the newest few (sensor-data style).
SENSOR_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
)
#: Ground-truth odometry from the simulator: best effort, depth 1.
ODOM_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)
#: Commands and status: reliable, volatile.
COMMAND_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
)
#: Latched state (plans, tasks, faults, specs): reliable, transient local.
LATCHED_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)
#: Discrete events (injected faults): reliable, keep the last 50 for late joiners.
EVENT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
)
#: /clock: reliable would stall a lockstep simulator on a slow subscriber.
CLOCK_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)

# --- per vehicle (relative to /<vehicle_id>) ---------------------------------
SIM_ODOM = "sim/odom"  # nav_msgs/Odometry, ODOM_QOS
SIM_GPS = "sim/gps"  # sensor_msgs/NavSatFix, SENSOR_QOS: the GPS receiver (sim_bridge or mavlink_bridge) -> sensing
STATE = "state"  # uav_team_msgs/VehicleState, SENSOR_QOS
BEARINGS = "sensing/bearings"  # uav_team_msgs/BearingArray, SENSOR_QOS
DETECTIONS = "sensing/detections"  # uav_team_msgs/DetectionArray, SENSOR_QOS
COMM_RX = "comm/rx"  # uav_team_msgs/TeamBroadcast, SENSOR_QOS
COMM_NEIGHBORS = "comm/neighbors"  # uav_team_msgs/NeighborTable, SENSOR_QOS
FORMATION_COMMAND = "formation/command"  # uav_team_msgs/GuidanceCommand, COMMAND_QOS
FORMATION_SPEC = "formation/spec"  # uav_team_msgs/FormationSpec, LATCHED_QOS
GUIDANCE_COMMAND = "guidance/command"  # uav_team_msgs/GuidanceCommand, COMMAND_QOS
AUTOPILOT_SETPOINT = "autopilot/setpoint"  # uav_team_msgs/AutopilotSetpoint, COMMAND_QOS
AUTOPILOT_STATUS = "autopilot/status"  # uav_team_msgs/AutopilotStatus, COMMAND_QOS
LOCAL_SITUATION = "local/situation"  # uav_team_msgs/LocalSituation, COMMAND_QOS
MISSION_TASK = "mission/task"  # uav_team_msgs/TaskAssignment, LATCHED_QOS
MISSION_STATUS = "mission/status"  # uav_team_msgs/TaskStatus, COMMAND_QOS
FDI_FAULTS = "fdi/faults"  # uav_team_msgs/FaultReport, LATCHED_QOS
VEHICLE_COMMAND_SRV = "vehicle_control/command"  # uav_team_msgs/srv/VehicleCommand

# --- team level and simulator (absolute) -------------------------------------
CLOCK = "/clock"  # rosgraph_msgs/Clock, CLOCK_QOS
TEAM_BROADCAST = "/team/comm/broadcast"  # uav_team_msgs/TeamBroadcast, SENSOR_QOS
TEAM_PLAN = "/team/plan"  # uav_team_msgs/TeamPlan, LATCHED_QOS
TEAM_SITUATION = "/team/situation"  # uav_team_msgs/SituationPicture, COMMAND_QOS
TEAM_TRACKS = "/team/tracks"  # uav_team_msgs/TrackArray, COMMAND_QOS
TEAM_PERFORMANCE = "/team/performance"  # uav_team_msgs/TeamPerformance, COMMAND_QOS
TEAM_QOS = "/team/qos"  # uav_team_msgs/LinkQualityArray, COMMAND_QOS
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray, COMMAND_QOS
TEAM_MARKERS = "/team/markers"  # visualization_msgs/MarkerArray, COMMAND_QOS
SIM_GROUND_TRUTH = "/sim/ground_truth"  # uav_team_msgs/TrackArray, SENSOR_QOS
SIM_FAULTS = "/sim/faults"  # uav_team_msgs/FaultReport: ground truth of injected faults, EVENT_QOS
SIM_NETWORK_STATS = "/sim/network/stats"  # uav_team_msgs/LinkQualityArray: the emulator's ground-truth link statistics

SUBMIT_MISSION_SRV = "/team/submit_mission"
APPROVE_PLAN_SRV = "/team/approve_plan"
EXECUTE_MISSION_ACTION = "/team/execute_mission"
SPAWN_VEHICLE_SRV = "/sim/spawn_vehicle"
REMOVE_VEHICLE_SRV = "/sim/remove_vehicle"
INJECT_FAULT_SRV = "/sim/inject_fault"
SET_WIND_SRV = "/sim/set_wind"

# --- namespaces ---------------------------------------------------------------
TEAM_NS = "/team"
SIM_NS = "/sim"


def vehicle_ns(vehicle_id: str) -> str:
    """Namespace of a vehicle's nodes: ``uav1`` -> ``/uav1``."""
    return "/" + vehicle_id.strip("/")


def vehicle_topic(vehicle_id: str, relative: str) -> str:
    """Absolute name of a per-vehicle topic: (``uav1``, STATE) -> ``/uav1/state``."""
    return f"{vehicle_ns(vehicle_id)}/{relative}"
