<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttbi_record</name>
  <version>0.1.0</version>
  <description>Record, replay and analyse MCAP bags (rosbag2 layout) of the TTBI twin's sensor topics: a recorder node (serialized subscriptions, chunked zstd/lz4 MCAP), a player, an analysis and CSV export command with EN 1990 A2 deck acceleration checks, and a recorder benchmark.</description>
  <maintainer email="ttbi-dev@example.com">TTBI developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>ttbi_interfaces</exec_depend>
  <exec_depend>ttbi_common</exec_depend>
  <exec_depend>ttbi_io</exec_depend>
  <exec_depend>ttbi_contact</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
