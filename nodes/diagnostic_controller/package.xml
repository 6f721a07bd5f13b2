<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>diagnostic_controller</name>
  <version>0.1.0</version>
  <description>Diagnostic controller of the limbact hydraulic elbow (issue 16): transparent mode (interaction torque to zero) and position tracking during perturbations, on the SEHA, MB or MBFF torque loop; publishes the stamped valve command and its state.</description>
  <maintainer email="limbact@example.invalid">limbact</maintainer>
  <license>Apache-2.0</license>

  <!-- Built by colcon-ros-cargo + cargo-ament-build from this crate's Cargo.toml (a member of the
       limbact Cargo workspace; see docs/decisions/0006-colcon-ament-cargo.md). The node serialises its
       messages itself (crate limbact_msgs), so the message packages are needed only at run time, by
       the ROS tools that introspect its topics (ros2 topic echo, ros2 bag): exec_depend, not depend.
       rcl_interfaces: the parameter services every node serves. -->
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>limbact_interfaces</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
