<?xml version="1.0"?>
<!-- A small 6-DOF arm for the tests (docs/robots.md): a flange, six revolute joints
     (axes z y y z y z), links about 1 m and 4-8 kg. Mounted on a spacecraft by the scenario's
     robot.base; its own root link is the mounting flange. -->
<robot name="test_arm6">
  <link name="flange">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00291667" ixy="0" ixz="0" iyy="0.00291667" iyz="0" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="arm6_joint_1" type="revolute">
    <parent link="flange"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="shoulder">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0325" ixy="0" ixz="0" iyy="0.0325" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <joint name="arm6_joint_2" type="revolute">
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.671667" iyz="0" izz="0.671667"/>
    </inertial>
  </link>
  <joint name="arm6_joint_3" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.0075" ixy="0" ixz="0" iyy="0.50375" iyz="0" izz="0.50375"/>
    </inertial>
  </link>
  <joint name="arm6_joint_4" type="revolute">
    <parent link="forearm"/>
    <child link="wrist_1"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="wrist_1">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.00791667" iyz="0" izz="0.00791667"/>
    </inertial>
  </link>
  <joint name="arm6_joint_5" type="revolute">
    <parent link="wrist_1"/>
    <child link="wrist_2"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="wrist_2">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.001875" ixy="0" ixz="0" iyy="0.0059375" iyz="0" izz="0.0059375"/>
    </inertial>
  </link>
  <joint name="arm6_joint_6" type="revolute">
    <parent link="wrist_2"/>
    <child link="tool"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00125" ixy="0" ixz="0" iyy="0.00145833" iyz="0" izz="0.00145833"/>
    </inertial>
  </link>
</robot>
