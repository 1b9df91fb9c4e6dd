<?xml version="1.0" encoding="UTF-8"?>
<!-- fftsm: the errors, the torques and the timing of a run (docs/recording.md "Layouts"). -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="errors" containers="1">
   <Container>
    <DockSplitter orientation="-" count="2" sizes="0.500000;0.500000">
     <DockArea name="e1 = q - q_d (rad)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="5.000000" bottom="-1.000000" top="1.000000"/>
       <limitY/>
       <curve name="/controller_node/e1/joint_1/position" color="#1f77b4"/>
       <curve name="/controller_node/e1/joint_2/position" color="#ff7f0e"/>
       <curve name="/controller_node/e1/joint_3/position" color="#2ca02c"/>
       <curve name="/controller_node/e1/joint_4/position" color="#d62728"/>
       <curve name="/controller_node/e1/joint_5/position" color="#9467bd"/>
       <curve name="/controller_node/e1/joint_6/position" color="#8c564b"/>
       <curve name="/controller_node/e1/joint_7/position" color="#e377c2"/>
      </plot>
     </DockArea>
     <DockArea name="e2 = qdot - qdot_d (rad/s)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="5.000000" bottom="-1.000000" top="1.000000"/>
       <limitY/>
       <curve name="/controller_node/e2/joint_1/velocity" color="#1f77b4"/>
       <curve name="/controller_node/e2/joint_2/velocity" color="#ff7f0e"/>
       <curve name="/controller_node/e2/joint_3/velocity" color="#2ca02c"/>
       <curve name="/controller_node/e2/joint_4/velocity" color="#d62728"/>
       <curve name="/controller_node/e2/joint_5/velocity" color="#9467bd"/>
       <curve name="/controller_node/e2/joint_6/velocity" color="#8c564b"/>
       <curve name="/controller_node/e2/joint_7/velocity" color="#e377c2"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="torques" containers="1">
   <Container>
    <DockSplitter orientation="-" count="2" sizes="0.500000;0.500000">
     <DockArea name="tau, the command (N*m)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="5.000000" bottom="-1.000000" top="1.000000"/>
       <limitY/>
       <curve name="/effort_controller/commands/data[0]" color="#1f77b4"/>
       <curve name="/effort_controller/commands/data[1]" color="#ff7f0e"/>
       <curve name="/effort_controller/commands/data[2]" color="#2ca02c"/>
       <curve name="/effort_controller/commands/data[3]" color="#d62728"/>
       <curve name="/effort_controller/commands/data[4]" color="#9467bd"/>
       <curve name="/effort_controller/commands/data[5]" color="#8c564b"/>
       <curve name="/effort_controller/commands/data[6]" color="#e377c2"/>
      </plot>
     </DockArea>
     <DockArea name="tau applied, in the next state (N*m)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="5.000000" bottom="-1.000000" top="1.000000"/>
       <limitY/>
       <curve name="/joint_states/joint_1/effort" color="#1f77b4"/>
       <curve name="/joint_states/joint_2/effort" color="#ff7f0e"/>
       <curve name="/joint_states/joint_3/effort" color="#2ca02c"/>
       <curve name="/joint_states/joint_4/effort" color="#d62728"/>
       <curve name="/joint_states/joint_5/effort" color="#9467bd"/>
       <curve name="/joint_states/joint_6/effort" color="#8c564b"/>
       <curve name="/joint_states/joint_7/effort" color="#e377c2"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="timing" containers="1">
   <Container>
    <DockSplitter orientation="-" count="2" sizes="0.500000;0.500000">
     <DockArea name="compute time, state to command (s)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="5.000000" bottom="-1.000000" top="1.000000"/>
       <limitY/>
       <curve name="/controller_node/timing/data[0]" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="overruns of the 1 ms step">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="5.000000" bottom="-1.000000" top="1.000000"/>
       <limitY/>
       <curve name="/controller_node/timing/data[3]" color="#1f77b4"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad ROS2 bags">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
   <selected_topics value="/controller_node/e1;/controller_node/e2;/effort_controller/commands;/controller_node/timing;/joint_states"/>
  </plugin>
  <plugin ID="ROS2 Topic Subscriber">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
   <selected_topics value="/controller_node/e1;/controller_node/e2;/effort_controller/commands;/controller_node/timing;/joint_states"/>
  </plugin>
 </Plugins>
 <customMathEquations/>
 <snippets/>
</root>
