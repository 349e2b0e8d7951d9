"""Names and QoS used by the simulator bridge (the contract lives in uav_team_common.names)."""

from uav_team_common.names import (  # noqa: F401  (re-exported)
    AUTOPILOT_SETPOINT,
    AUTOPILOT_STATUS,
    CLOCK,
    CLOCK_QOS,
    COMMAND_QOS,
    EVENT_QOS,
    INJECT_FAULT_SRV,
    ODOM_QOS,
    REMOVE_VEHICLE_SRV,
    SENSOR_QOS,
    SET_WIND_SRV,
    SIM_FAULTS,
    SIM_GROUND_TRUTH,
    SIM_ODOM,
    SPAWN_VEHICLE_SRV,
    vehicle_topic,
)

#: nav_msgs/Odometry, ODOM_QOS, per vehicle: the ground truth of a vehicle whose physics serves an autopilot in
#: the loop (px4_hil). Not sim/odom: with PX4 in the loop that is the autopilot's own estimate, from mavlink_bridge.
SIM_TRUTH_ODOM = "sim/truth_odom"
