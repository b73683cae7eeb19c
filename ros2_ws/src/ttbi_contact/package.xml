<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttbi_contact</name>
  <version>0.1.0</version>
  <description>Rail irregularities, Hertz and multi-point wheel-rail contact, the staggered time marching loop and the in-process runner (no ROS 2 node: the twin is ttbi_twin).</description>
  <maintainer email="ttbi-dev@example.com">TTBI developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ttbi_common</exec_depend>
  <exec_depend>ttbi_io</exec_depend>
  <exec_depend>ttbi_vehicle</exec_depend>
  <exec_depend>ttbi_bridge</exec_depend>
  <exec_depend>ttbi_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
