<?xml version='1.0' encoding='UTF-8'?>
<!-- limbact: one elbow joint (namespace /elbow) from a main-job bag, runs/<id>/bag/<id>_0.mcap.
     Curve names follow PlotJuggler's ROS 2 message paths: /topic/field, and for
     sensor_msgs/JointState /topic/<joint name>/<position|velocity|effort>.
     Every topic and field here is checked against a recorded bag by tests/python/test_experiments.py. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="joint" containers="1">
   <Container>
    <DockSplitter orientation="-" count="3" sizes="0.333;0.333;0.334">
     <DockArea name="angles (rad)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/elbow/joint_states/elbow_load/position" color="#1f77b4"/>
       <curve name="/elbow/joint_states/elbow_actuator/position" color="#ff7f0e"/>
       <curve name="/elbow/position_reference/position_rad" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="velocities (rad/s)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/elbow/joint_states/elbow_load/velocity" color="#1f77b4"/>
       <curve name="/elbow/joint_states/elbow_actuator/velocity" color="#ff7f0e"/>
      </plot>
     </DockArea>
     <DockArea name="position error (rad)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/elbow/position_controller/state/position_error_rad" color="#d62728"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="hydraulics" containers="1">
   <Container>
    <DockSplitter orientation="-" count="3" sizes="0.333;0.333;0.334">
     <DockArea name="pressures (Pa)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/elbow/chamber_a/pressure/fluid_pressure" color="#1f77b4"/>
       <curve name="/elbow/chamber_b/pressure/fluid_pressure" color="#ff7f0e"/>
       <curve name="/elbow/supply/pressure/fluid_pressure" color="#7f7f7f"/>
       <curve name="/elbow/hydraulic_state/min_pressure_pa" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="torques (N·m)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/elbow/torque_reference/torque_nm" color="#2ca02c"/>
       <curve name="/elbow/torque_controller/state/torque_feedback_nm" color="#1f77b4"/>
       <curve name="/elbow/hydraulic_state/actuator_torque_nm" color="#9467bd"/>
       <curve name="/elbow/hydraulic_state/spring_torque_nm" color="#8c564b"/>
       <curve name="/elbow/joint_states/elbow_actuator/effort" color="#ff7f0e"/>
      </plot>
     </DockArea>
     <DockArea name="valve (V)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/elbow/valve_command/u_v" color="#1f77b4"/>
       <curve name="/elbow/hydraulic_state/valve_command_v" color="#ff7f0e"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad MCAP"/>
  <plugin ID="ROS2 Topic Subscriber"/>
 </Plugins>
 <previouslyLoaded_Datafiles/>
 <customMathEquations/>
 <snippets/>
</root>
