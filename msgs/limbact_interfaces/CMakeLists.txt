cmake_minimum_required(VERSION 3.8)
project(limbact_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ValveCommand.msg"
  "msg/TorqueReference.msg"
  "msg/PositionReference.msg"
  "msg/HydraulicState.msg"
  "msg/PositionControllerState.msg"
  "msg/TorqueControllerState.msg"
  "msg/InteractionTorque.msg"
  "msg/ArmState.msg"
  "msg/DiagnosticCommand.msg"
  "msg/DiagnosticControllerState.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
