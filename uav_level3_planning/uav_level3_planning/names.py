"""Names and QoS used by the level-3 agents (the contract lives in uav_team_common.names)."""

from uav_team_common.names import (  # noqa: F401  (re-exported)
    APPROVE_PLAN_SRV,
    BEARINGS,
    COMMAND_QOS,
    EVENT_QOS,
    EXECUTE_MISSION_ACTION,
    FDI_FAULTS,
    LATCHED_QOS,
    MISSION_STATUS,
    MISSION_TASK,
    SENSOR_QOS,
    STATE,
    SUBMIT_MISSION_SRV,
    TEAM_PERFORMANCE,
    TEAM_PLAN,
    TEAM_QOS,
    TEAM_TRACKS,
    vehicle_topic,
)
