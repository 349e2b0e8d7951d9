"""level1_stack: the level-1 agents of several vehicles in one process.

    ros2 run uav_level1_vehicle level1_stack --vehicles uav1,uav2 --ros-args -p use_sim_time:=true

Node names and topics are those of the single-agent executables.
"""

from uav_level1_vehicle.nodes.communication_agent import CommunicationAgent
from uav_level1_vehicle.nodes.sensing_agent import SensingAgent
from uav_level1_vehicle.nodes.vehicle_control_agent import VehicleControlAgent
from uav_team_common.runtime import run_stack


def main(args=None) -> int:
    return run_stack("level1_stack", [SensingAgent, VehicleControlAgent, CommunicationAgent], args)
