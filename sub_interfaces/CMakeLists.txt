cmake_minimum_required(VERSION 3.8)
project(sub_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AcceptedOrder.msg"
  "msg/ControllerStatus.msg"
  "msg/DepthOrder.msg"
  "msg/HeadingOrder.msg"
  "msg/Measurement.msg"
  "msg/RunInfo.msg"
  "msg/SurfaceDeflections.msg"
  "msg/VehicleState.msg"
  "action/Order.action"
  DEPENDENCIES builtin_interfaces std_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
