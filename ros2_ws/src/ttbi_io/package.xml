<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttbi_io</name>
  <version>0.1.0</version>
  <description>The TTBI twin's message layer: topic names, message types, QoS profiles and EN 1990 deck acceleration limits; CDR encoders and decoders; the rosbag2/MCAP bag writer and reader; the sensor messages of a sample; the shared ROS node support; the synthetic source of known messages for tests and benchmarks.</description>
  <maintainer email="ttbi-dev@example.com">TTBI developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ttbi_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ttbi_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
