"""level2_stack: the level-2 agents of several vehicles in one process.

ros2 run uav_level2_formation level2_stack --vehicles uav1,uav2 --ros-args -p use_sim_time:=true
"""

from uav_level2_formation.nodes.fdi_agent import FdiAgent
from uav_level2_formation.nodes.formation_control_agent import FormationControlAgent
from uav_level2_formation.nodes.local_mission_planning_agent import LocalMissionPlanningAgent
from uav_level2_formation.nodes.local_situation_awareness_agent import LocalSituationAwarenessAgent
from uav_level2_formation.nodes.obstacle_avoidance_agent import ObstacleAvoidanceAgent
from uav_team_common.runtime import run_stack


def main(args=None) -> int:
    return run_stack(
        "level2_stack",
        [
            LocalMissionPlanningAgent,
            LocalSituationAwarenessAgent,
            FormationControlAgent,
            ObstacleAvoidanceAgent,
            FdiAgent,
        ],
        args,
    )
