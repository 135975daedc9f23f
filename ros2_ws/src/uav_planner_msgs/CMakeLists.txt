cmake_minimum_required(VERSION 3.8)
project(uav_planner_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Cuboid.msg"
  "msg/ObstacleMap.msg"
  "msg/Prism.msg"
  "msg/GroundUser.msg"
  "msg/GroundUserArray.msg"
  "msg/LinkBudget.msg"
  "msg/PlanWaypoint.msg"
  "msg/PlannedUser.msg"
  "msg/Plan.msg"
  "msg/MissionProgress.msg"
  "srv/RegisterUsers.srv"
  "srv/RemoveUsers.srv"
  "action/PlanMission.action"
  "action/UploadMission.action"
  "action/FlyMission.action"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
