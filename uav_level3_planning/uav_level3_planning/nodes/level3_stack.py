"""level3_stack: the level-3 agents (namespace /team) in one process.

ros2 run uav_level3_planning level3_stack --ros-args -p mission_file:=... -p use_sim_time:=true
"""

from uav_level3_planning.nodes.mission_planning_agent import MissionPlanningAgent
from uav_team_common.runtime import run_agent


def main(args=None) -> int:
    # Level 3 is one set of team nodes, not per vehicle: today only mission planning.
    return run_agent(MissionPlanningAgent, args)
