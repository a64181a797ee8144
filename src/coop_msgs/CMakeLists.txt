cmake_minimum_required(VERSION 3.8)
project(coop_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ArmEstimate.msg"
  "msg/ControllerStatus.msg"
  "msg/InternalForce.msg"
  "msg/SimStatus.msg"
  "msg/RunInfo.msg"
  "msg/RunState.msg"
  "msg/EffortCommand.msg"
  "msg/RecorderProgress.msg"
  "msg/RunProgress.msg"
  "msg/MessageBatch.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
