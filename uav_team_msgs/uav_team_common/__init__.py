"""Shared ROS-side helpers of the UAV team stack (installed by uav_team_msgs).

`names` holds every topic, service and action name of ARCHITECTURE section 3 with
its QoS profile; `params` declares node parameters with descriptors. Nodes, tests
and scripts import these instead of spelling names themselves.
"""
