<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>limbact_container</name>
  <version>0.1.0</version>
  <description>Hosts any set of plant_sim, torque_controller, position_controller, diagnostic_controller and scenario in one process as separate ROS 2 nodes (each with its own name, parameters, services, lifecycle); the loop topics between them take an in-process path and are still published on DDS for every DDS subscriber.</description>
  <maintainer email="limbact@example.invalid">limbact</maintainer>
  <license>Apache-2.0</license>

  <!-- Built by colcon-ros-cargo + cargo-ament-build from this crate's Cargo.toml (a member of the
       limbact Cargo workspace; see docs/decisions/0006-colcon-ament-cargo.md). The node serialises its
       messages itself (crate limbact_msgs), so the message packages are needed only at run time, by
       the ROS tools that introspect its topics (ros2 topic echo, ros2 bag): exec_depend, not depend.
       rcl_interfaces: the parameter services every node serves. -->
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>limbact_interfaces</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
