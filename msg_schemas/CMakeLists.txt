cmake_minimum_required(VERSION 3.16)
project(disk_flutter_msgs)

# Interface package for disk_flutter_ros. Builds with colcon on a ROS 2 Jazzy machine, and with
# plain cmake against the PyPI ROS wheels (see scripts/setup_ros.sh).

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

set(msg_files
  "msg/SpindleSpeed.msg"
  "msg/ProbeFrame.msg"
  "msg/FlutterStatus.msg"
  "msg/SafeSpeed.msg"
  "msg/Spectrum.msg"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)

ament_package()
