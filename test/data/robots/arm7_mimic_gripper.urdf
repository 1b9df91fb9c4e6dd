<?xml version="1.0"?>
<!-- arm7_gripper.urdf with the gripper of most public URDFs (docs/robots.md): the second
     finger joint is a <mimic> of the first, so that one value opens both fingers (its axis
     is mirrored: multiplier 1). The plant has no mimic joints: the scenario locks the first
     finger, and the second is fixed with it. Mounted on a spacecraft by robot.base. -->
<robot name="test_arm7_mimic_gripper">
  <link name="mount">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00291667" ixy="0" ixz="0" iyy="0.00291667" iyz="0" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="arm7_joint_1" type="revolute">
    <parent link="mount"/>
    <child link="link_a"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="link_a">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0325" ixy="0" ixz="0" iyy="0.0325" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <joint name="arm7_joint_2" type="revolute">
    <parent link="link_a"/>
    <child link="link_b"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="link_b">
    <inertial>
      <origin xyz="0.45 0 0" rpy="0 0 0"/>
      <mass value="7.0"/>
      <inertia ixx="0.00875" ixy="0" ixz="0" iyy="0.476875" iyz="0" izz="0.476875"/>
    </inertial>
  </link>
  <joint name="arm7_joint_3" type="revolute">
    <parent link="link_b"/>
    <child link="link_c"/>
    <origin xyz="0.9 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="link_c">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.00375" ixy="0" ixz="0" iyy="0.011875" iyz="0" izz="0.011875"/>
    </inertial>
  </link>
  <joint name="arm7_joint_4" type="revolute">
    <parent link="link_c"/>
    <child link="link_d"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="link_d">
    <inertial>
      <origin xyz="0.45 0 0" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.0075" ixy="0" ixz="0" iyy="0.40875" iyz="0" izz="0.40875"/>
    </inertial>
  </link>
  <joint name="arm7_joint_5" type="revolute">
    <parent link="link_d"/>
    <child link="link_e"/>
    <origin xyz="0.9 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="link_e">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.00791667" iyz="0" izz="0.00791667"/>
    </inertial>
  </link>
  <joint name="arm7_joint_6" type="revolute">
    <parent link="link_e"/>
    <child link="link_f"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="link_f">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.001875" ixy="0" ixz="0" iyy="0.0059375" iyz="0" izz="0.0059375"/>
    </inertial>
  </link>
  <joint name="arm7_joint_7" type="revolute">
    <parent link="link_f"/>
    <child link="hand"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="5"/>
  </joint>
  <link name="hand">
    <inertial>
      <origin xyz="0.06 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.00219" iyz="0" izz="0.00219"/>
    </inertial>
  </link>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="hand"/>
    <child link="finger_left"/>
    <origin xyz="0.12 0.02 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="100" velocity="0.2"/>
  </joint>
  <link name="finger_left">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="6.5e-05" iyz="0" izz="6.5e-05"/>
    </inertial>
  </link>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="hand"/>
    <child link="finger_right"/>
    <origin xyz="0.12 -0.02 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="100" velocity="0.2"/>
    <mimic joint="finger_left_joint" multiplier="1" offset="0"/>
  </joint>
  <link name="finger_right">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="6.5e-05" iyz="0" izz="6.5e-05"/>
    </inertial>
  </link>
</robot>
