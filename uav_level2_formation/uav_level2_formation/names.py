"""Names and QoS used by the level-2 agents (the contract lives in uav_team_common.names)."""

from uav_team_common.names import (  # noqa: F401  (re-exported)
    AUTOPILOT_STATUS,
    BEARINGS,
    COMM_NEIGHBORS,
    COMMAND_QOS,
    DETECTIONS,
    DIAGNOSTICS,
    EVENT_QOS,
    FDI_FAULTS,
    FORMATION_COMMAND,
    FORMATION_SPEC,
    GUIDANCE_COMMAND,
    LATCHED_QOS,
    LOCAL_SITUATION,
    MISSION_STATUS,
    MISSION_TASK,
    SENSOR_QOS,
    STATE,
    VEHICLE_COMMAND_SRV,
)
