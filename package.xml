<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>disk_flutter_ros</name>
  <version>0.1.0</version>
  <description>
    Flutter prediction and live monitoring of guided splined circular saws: the
    spinning-disk solver, the monitoring node, the simulated saw, bag recording and replay.
  </description>
  <maintainer email="disk-flutter@example.com">disk_flutter_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>disk_flutter_msgs</depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-aiohttp</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- mcap and rosbags are on PyPI only (pip install mcap rosbags) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
