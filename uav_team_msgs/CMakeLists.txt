cmake_minimum_required(VERSION 3.16)
project(uav_team_msgs)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# Every interface file in msg/, srv/ and action/ is part of the package.
file(GLOB _msgs RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS "msg/*.msg")
file(GLOB _srvs RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS "srv/*.srv")
file(GLOB _actions RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS "action/*.action")
list(SORT _msgs)
list(SORT _srvs)
list(SORT _actions)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_msgs} ${_srvs} ${_actions}
  DEPENDENCIES std_msgs geometry_msgs
)

# Shared ROS-side helpers every package imports (names and QoS of ARCHITECTURE
# section 3, parameter declaration with descriptors). Pure rclpy, no algorithms.
ament_python_install_package(uav_team_common)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
