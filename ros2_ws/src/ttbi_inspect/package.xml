<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttbi_inspect</name>
  <version>0.1.0</version>
  <description>Finding a rail surface defect (RSSI) from the bridge deck accelerometers: a matched-filter detector and locator on the axle pattern, a refinement that fits the twin's own response, the evaluation study and a live node.</description>
  <maintainer email="ttbi-dev@example.com">TTBI developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ttbi_common</exec_depend>
  <exec_depend>ttbi_io</exec_depend>
  <exec_depend>ttbi_interfaces</exec_depend>
  <exec_depend>ttbi_contact</exec_depend>
  <exec_depend>ttbi_record</exec_depend>
  <exec_depend>ttbi_studies</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
