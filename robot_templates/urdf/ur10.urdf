<?xml version="1.0"?>
<!-- Universal Robots UR10, written for ACT-FLEX from the published DH parameters
     (d1 0.1273, a2 -0.612, a3 -0.5723, d4 0.163941, d5 0.1157, d6 0.0922; alpha1 = alpha4 =
     pi/2, alpha5 = -pi/2), in the joint layout of ROS-Industrial's ur_description. d4 is split
     into the 0.220941 m shoulder offset, the -0.1719 m elbow offset and the 0.1149 m wrist 1
     offset: the upper arm swings 22 cm to the side of the base axis, the offset the paper
     blames for the UR10's collisions. Collision geometry is capsules and cylinders; masses are
     the data sheet's; limits are +-360 deg except the shoulder lift and elbow, narrowed to
     +-180 deg so a planner never winds the arm into itself. tool0 is the flange, z outwards. -->
<robot name="ur10">
  <link name="base_link">
    <inertial><mass value="4.0"/><inertia ixx="0.0061" iyy="0.0061" izz="0.0113" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.09" length="0.08"/></geometry>
      <material name="grey"><color rgba="0.6 0.6 0.62 1"/></material></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.09" length="0.08"/></geometry></collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.1273" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="330" velocity="2.094"/>
  </joint>
  <link name="shoulder_link">
    <inertial><mass value="7.778"/><inertia ixx="0.0315" iyy="0.0315" izz="0.0219" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.06 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.08" length="0.2"/></geometry>
      <material name="blue"><color rgba="0.35 0.55 0.75 1"/></material></visual>
    <collision><origin xyz="0 0.06 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.08" length="0.2"/></geometry></collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0.220941 0" rpy="0 1.5708 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="330" velocity="2.094"/>
  </joint>
  <link name="upper_arm_link">
    <inertial><origin xyz="0 0 0.306"/><mass value="12.93"/><inertia ixx="0.4217" iyy="0.4217" izz="0.0364" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.306"/><geometry><capsule radius="0.06" length="0.46"/></geometry>
      <material name="grey"/></visual>
    <collision><origin xyz="0 0 0.306"/><geometry><capsule radius="0.06" length="0.46"/></geometry></collision>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0 -0.1719 0.612" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.1416"/>
  </joint>
  <link name="forearm_link">
    <inertial><origin xyz="0 0 0.286"/><mass value="3.87"/><inertia ixx="0.1111" iyy="0.1111" izz="0.0109" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.28"/><geometry><capsule radius="0.05" length="0.44"/></geometry>
      <material name="grey"/></visual>
    <collision><origin xyz="0 0 0.28"/><geometry><capsule radius="0.05" length="0.44"/></geometry></collision>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="0 0 0.5723" rpy="0 1.5708 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="56" velocity="3.1416"/>
  </joint>
  <link name="wrist_1_link">
    <inertial><mass value="1.96"/><inertia ixx="0.0051" iyy="0.0051" izz="0.0055" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.06 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.045" length="0.1"/></geometry>
      <material name="blue"/></visual>
    <collision><origin xyz="0 0.06 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.045" length="0.1"/></geometry></collision>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0.1149 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="56" velocity="3.1416"/>
  </joint>
  <link name="wrist_2_link">
    <inertial><mass value="1.96"/><inertia ixx="0.0051" iyy="0.0051" izz="0.0055" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.07"/><geometry><cylinder radius="0.045" length="0.1"/></geometry>
      <material name="blue"/></visual>
    <collision><origin xyz="0 0 0.07"/><geometry><cylinder radius="0.045" length="0.1"/></geometry></collision>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.1157" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="56" velocity="3.1416"/>
  </joint>
  <link name="wrist_3_link">
    <inertial><mass value="0.202"/><inertia ixx="0.0005" iyy="0.0005" izz="0.0005" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.07 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.045" length="0.04"/></geometry>
      <material name="grey"/></visual>
    <collision><origin xyz="0 0.07 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.045" length="0.04"/></geometry></collision>
  </link>
  <joint name="wrist_3_tool0_joint" type="fixed">
    <parent link="wrist_3_link"/><child link="tool0"/>
    <origin xyz="0 0.0922 0" rpy="-1.5708 0 0"/>
  </joint>
  <link name="tool0">
    <inertial><mass value="0.01"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
</robot>
