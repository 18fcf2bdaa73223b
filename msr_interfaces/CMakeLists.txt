cmake_minimum_required(VERSION 3.16)
project(msr_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ThrusterCommand.msg"
  "msg/NavSolution.msg"
  "msg/FaultTruth.msg"
  "msg/FdiStatus.msg"
  "msg/FdirCommand.msg"
  "msg/ValveState.msg"
  DEPENDENCIES std_msgs builtin_interfaces geometry_msgs
)

ament_package()
