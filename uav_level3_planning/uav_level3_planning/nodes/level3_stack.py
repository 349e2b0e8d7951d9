"""level3_stack: the level-3 agents (namespace /team) in one process.

    ros2 run uav_level3_planning level3_stack --ros-args -p mission_file:=... \
        -p vehicles:="[uav1,uav2]" -p use_sim_time:=true

Parameters given this way reach every agent of the stack (each declares its own).
The stack includes view_agent (/tf and /team/markers, docs/live_view.md): a running team is visible in
RViz / Foxglove without another process.
"""

from uav_level3_planning.nodes.global_situation_awareness_agent import GlobalSituationAwarenessAgent
from uav_level3_planning.nodes.knowledge_fusion_agent import KnowledgeFusionAgent
from uav_level3_planning.nodes.mission_planning_agent import MissionPlanningAgent
from uav_level3_planning.nodes.performance_measurement_agent import PerformanceMeasurementAgent
from uav_level3_planning.nodes.qos_assessment_agent import QosAssessmentAgent
from uav_level3_planning.nodes.view_agent import ViewAgent
from uav_team_common.runtime import run_team


def main(args=None) -> int:
    agents = [
        MissionPlanningAgent,
        KnowledgeFusionAgent,
        GlobalSituationAwarenessAgent,
        PerformanceMeasurementAgent,
        QosAssessmentAgent,
        ViewAgent,
    ]
    return run_team("level3_stack", agents, args)
