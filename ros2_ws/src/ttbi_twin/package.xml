<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttbi_twin</name>
  <version>0.1.0</version>
  <description>The ROS 2 digital twin: the coordinator node running the staggered time marching loop over the vehicle and track-bridge step services, the service proxies it steps them through, the twin launcher and the twin benchmark.</description>
  <maintainer email="ttbi-dev@example.com">TTBI developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ttbi_common</exec_depend>
  <exec_depend>ttbi_io</exec_depend>
  <exec_depend>ttbi_contact</exec_depend>
  <exec_depend>ttbi_vehicle</exec_depend>
  <exec_depend>ttbi_bridge</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ttbi_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
