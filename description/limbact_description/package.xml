<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>limbact_description</name>
  <version>0.1.0</version>
  <description>Robot description (URDF) of the limbact hydraulic elbow: the actuator and load joints with the plant's end stops, effort and velocity limits and inertias.</description>
  <maintainer email="limbact@example.invalid">limbact</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <exec_depend>robot_state_publisher</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
