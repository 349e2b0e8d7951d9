<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uav_team_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of a UAV team: one declarative team file, a pure planner from it to the processes to start, and a supervisor that waits until the team listens, starts the simulator, and restarts what dies.</description>
  <maintainer email="maintainers@uav-team.invalid">UAV team maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>uav_team_msgs</exec_depend>
  <exec_depend>uav_sim_bridge</exec_depend>
  <exec_depend>uav_level1_vehicle</exec_depend>
  <exec_depend>uav_level2_formation</exec_depend>
  <exec_depend>uav_level3_planning</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
