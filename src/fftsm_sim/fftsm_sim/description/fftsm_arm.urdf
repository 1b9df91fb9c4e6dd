<?xml version="1.0"?>
<!--
  fftsm_arm: the reference 7-DOF arm on a free-floating base (docs/design.md, "The reference robot").

  Source table (masses kg, principal inertias kg*m^2 about the body CoM, offsets m, all frames
  parallel to the base frame at q = 0, vectors in the parent link's frame):

    body     mass    Ixx     Iyy    Izz    a_i: joint -> CoM    b_i: CoM -> next joint   axis
    base     1000    72      72     72     (CoM at the origin)  (0.6, 0, 0) to joint 1   free-flyer
    link_1   4.25    0.05    1.28   1.28   (0.6, 0, 0)          (0.6, 0, 0)              z
    link_2   7       0.09    1.46   1.46   (1.5, 0, 0.6)        (1.5, 0, 0.6)            y
    link_3   7       0.09    1.46   1.46   (1.5, 0, 0.6)        (1.5, 0, 0.6)            y
    link_4   4.25    0.05    0.89   0.89   (0, -0.5, 0)         (0, -0.5, 0)             x
    link_5   4.25    0.05    0.89   0.89   (0, 0, 0.5)          (0, 0, 0.5)              y
    link_6   4.25    0.05    0.89   0.89   (0, 0, 0.5)          (0, 0, 0.5)              x
    link_7   4.25    0.021   0.53   0.53   (0.3, 0, 0)          (0.3, 0, 0) to the tool  z

  How the table maps onto this file:
    * base_link's origin is the base CoM; the free-flyer root joint is added by the loader
      (pinocchio.JointModelFreeFlyer()), so the URDF has no world link.
    * link_i's frame sits at joint_i.  Its <inertial> origin is a_i.
    * joint_i's <origin> in its parent link_(i-1) frame is a_(i-1) + b_(i-1)
      (for joint_1: the base's b_0 = (0.6, 0, 0), since the base CoM is the base_link origin):
        joint_1 (0.6, 0, 0)   joint_2 (1.2, 0, 0)   joint_3 (3.0, 0, 1.2)   joint_4 (3.0, 0, 1.2)
        joint_5 (0, -1.0, 0)  joint_6 (0, 0, 1.0)   joint_7 (0, 0, 1.0)     tool_joint (0.6, 0, 0)
    * Every joint origin has rpy = 0, so all frames are parallel to the base frame at q = 0.
    * tool_link is a massless frame at the end of link_7 (the end effector; payloads attach to
      the link_7 frame, see fftsm_sim.uncertainty).
    * Position limits +-2*pi rad, velocity 100 rad/s, effort 10000 N*m: wide enough that the
      paper scenario (peak torques 2.5 to 3.4 kN*m at the start) never meets them.  The plant
      does not enforce limits; they are here for tools that read them.
  Total mass: 1000 + 5 * 4.25 + 2 * 7 = 1035.25 kg.
-->
<robot name="fftsm_arm">

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1000"/>
      <inertia ixx="72" ixy="0" ixz="0" iyy="72" iyz="0" izz="72"/>
    </inertial>
  </link>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="100" effort="10000"/>
  </joint>

  <link name="link_1">
    <inertial>
      <origin xyz="0.6 0 0" rpy="0 0 0"/>
      <mass value="4.25"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="1.28" iyz="0" izz="1.28"/>
    </inertial>
  </link>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="1.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="100" effort="10000"/>
  </joint>

  <link name="link_2">
    <inertial>
      <origin xyz="1.5 0 0.6" rpy="0 0 0"/>
      <mass value="7"/>
      <inertia ixx="0.09" ixy="0" ixz="0" iyy="1.46" iyz="0" izz="1.46"/>
    </inertial>
  </link>

  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="3.0 0 1.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="100" effort="10000"/>
  </joint>

  <link name="link_3">
    <inertial>
      <origin xyz="1.5 0 0.6" rpy="0 0 0"/>
      <mass value="7"/>
      <inertia ixx="0.09" ixy="0" ixz="0" iyy="1.46" iyz="0" izz="1.46"/>
    </inertial>
  </link>

  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="3.0 0 1.2" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="100" effort="10000"/>
  </joint>

  <link name="link_4">
    <inertial>
      <origin xyz="0 -0.5 0" rpy="0 0 0"/>
      <mass value="4.25"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.89" iyz="0" izz="0.89"/>
    </inertial>
  </link>

  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 -1.0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="100" effort="10000"/>
  </joint>

  <link name="link_5">
    <inertial>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <mass value="4.25"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.89" iyz="0" izz="0.89"/>
    </inertial>
  </link>

  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="100" effort="10000"/>
  </joint>

  <link name="link_6">
    <inertial>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <mass value="4.25"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.89" iyz="0" izz="0.89"/>
    </inertial>
  </link>

  <joint name="joint_7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="100" effort="10000"/>
  </joint>

  <link name="link_7">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="4.25"/>
      <inertia ixx="0.021" ixy="0" ixz="0" iyy="0.53" iyz="0" izz="0.53"/>
    </inertial>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link_7"/>
    <child link="tool_link"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tool_link"/>

</robot>
