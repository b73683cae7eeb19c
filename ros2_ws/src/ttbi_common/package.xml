<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ttbi_common</name>
  <version>0.1.0</version>
  <description>Shared numerics for the TTBI twin: Newmark integrator, scenario loading and validation, physical constants, the output-folder lock.</description>
  <maintainer email="ttbi-dev@example.com">TTBI developers</maintainer>
  <license>Apache-2.0</license>


  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
