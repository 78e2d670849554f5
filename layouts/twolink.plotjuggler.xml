<?xml version='1.0' encoding='UTF-8'?>
<!-- twolink_ros: e1, s, tau, phi_hat and the disturbance of the paper graph.
     Live (ROS2 Topic Subscriber) or from a bag (Data -> ROS2 bag); curves of
     sensor_msgs/JointState topics are <topic>/<joint name>/<field>, as the
     ROS 2 plugin of PlotJuggler names them. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="twolink" containers="1">
   <Container>
    <DockSplitter orientation="-" count="5" sizes="0.200000;0.200000;0.200000;0.200000;0.200000">
     <DockArea name="tracking error e1 [rad]">
      <plot style="Lines" mode="TimeSeries" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/controller/state/joint1/e1/position" color="#1f77b4"/>
       <curve name="/controller/state/joint2/e1/position" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="sliding variable s [rad/s]">
      <plot style="Lines" mode="TimeSeries" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/controller/state/joint1/s/position" color="#1f77b4"/>
       <curve name="/controller/state/joint2/s/position" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="torque tau [N m]: commanded, applied">
      <plot style="Lines" mode="TimeSeries" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/controller/state/joint1/tau/position" color="#1f77b4"/>
       <curve name="/controller/state/joint2/tau/position" color="#d62728"/>
       <curve name="/joint_states/joint1/effort" color="#2ca02c"/>
       <curve name="/joint_states/joint2/effort" color="#ff7f0e"/>
      </plot>
     </DockArea>
     <DockArea name="lumped disturbance [N m]: phi_hat, phi">
      <plot style="Lines" mode="TimeSeries" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/controller/state/joint1/phi_hat/position" color="#1f77b4"/>
       <curve name="/controller/state/joint2/phi_hat/position" color="#d62728"/>
       <curve name="/plant/lumped_disturbance/joint1/effort" color="#2ca02c"/>
       <curve name="/plant/lumped_disturbance/joint2/effort" color="#ff7f0e"/>
      </plot>
     </DockArea>
     <DockArea name="injected disturbance [N m] (first point of each window)">
      <plot style="Lines" mode="TimeSeries" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/disturbance/torque/points[0]/effort[0]" color="#1f77b4"/>
       <curve name="/disturbance/torque/points[0]/effort[1]" color="#d62728"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad ROS2 bags">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
   <selected_topics value="/controller/state;/joint_states;/plant/lumped_disturbance;/disturbance/torque"/>
  </plugin>
  <plugin ID="ROS2 Topic Subscriber">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
   <selected_topics value="/controller/state;/joint_states;/plant/lumped_disturbance;/disturbance/torque"/>
  </plugin>
 </Plugins>
 <customMathEquations/>
 <snippets/>
</root>
