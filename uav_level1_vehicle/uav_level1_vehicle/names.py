"""Names and QoS used by the level-1 agents (the contract lives in uav_team_common.names)."""

from uav_team_common.names import (  # noqa: F401  (re-exported)
    AUTOPILOT_SETPOINT,
    AUTOPILOT_STATUS,
    BEARINGS,
    CLOCK,
    COMM_NEIGHBORS,
    COMM_RX,
    COMMAND_QOS,
    DETECTIONS,
    GUIDANCE_COMMAND,
    LATCHED_QOS,
    ODOM_QOS,
    SENSOR_QOS,
    SIM_GPS,
    SIM_GROUND_TRUTH,
    SIM_ODOM,
    STATE,
    TEAM_BROADCAST,
    VEHICLE_COMMAND_SRV,
)
