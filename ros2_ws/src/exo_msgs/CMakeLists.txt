cmake_minimum_required(VERSION 3.8)
project(exo_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AssistControllerState.msg"
  "msg/LiftTask.msg"
  "msg/Prediction.msg"
  "srv/PredictLift.srv"
  "srv/ReplanLift.srv"
  "srv/ReplayPrediction.srv"
  "action/PlanLift.action"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
