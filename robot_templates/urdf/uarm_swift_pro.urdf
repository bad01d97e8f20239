<?xml version="1.0"?>
<!-- uFactory uArm Swift Pro, written for ACT-FLEX from its published kinematics (firmware
     constants): shoulder 106.6 mm above the table and 13.2 mm in front of the base axis, lower
     arm 142.07 mm, upper arm 158.81 mm, front end 44.5 mm. The real arm is a 4-axis parallel
     linkage: base yaw, shoulder, elbow, and a suction head that the linkage keeps level. Here
     the linkage is the passive joint wrist_pitch, which the template couples to
     -(shoulder + elbow) so the head stays level in every configuration; wrist_yaw turns the cup.
     Collision geometry is capsules and boxes; limits follow the real workspace (base +-90 deg,
     lower arm -35..80 deg from vertical, upper arm -70..90 deg relative to it). -->
<robot name="uarm_swift_pro">
  <link name="base_link">
    <inertial><mass value="1.0"/><inertia ixx="0.002" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.035"/><geometry><cylinder radius="0.065" length="0.07"/></geometry>
      <material name="black"><color rgba="0.15 0.15 0.17 1"/></material></visual>
    <collision><origin xyz="0 0 0.035"/><geometry><cylinder radius="0.065" length="0.07"/></geometry></collision>
  </link>
  <joint name="base_yaw" type="revolute">
    <parent link="base_link"/><child link="turntable"/>
    <origin xyz="0 0 0.07"/><axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="10" velocity="2.0"/>
  </joint>
  <link name="turntable">
    <inertial><mass value="0.3"/><inertia ixx="0.0005" iyy="0.0005" izz="0.0005" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0132 0 0.0366" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.09"/></geometry>
      <material name="black"/></visual>
    <collision><origin xyz="0.0132 0 0.0366" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.09"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turntable"/><child link="lower_arm"/>
    <origin xyz="0.0132 0 0.0366"/><axis xyz="0 1 0"/>
    <limit lower="-0.61" upper="1.40" effort="10" velocity="2.0"/>
  </joint>
  <link name="lower_arm">
    <inertial><origin xyz="0 0 0.071"/><mass value="0.2"/><inertia ixx="0.0004" iyy="0.0004" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.071"/><geometry><capsule radius="0.018" length="0.10"/></geometry>
      <material name="black"/></visual>
    <collision><origin xyz="0 0 0.071"/><geometry><capsule radius="0.018" length="0.10"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="lower_arm"/><child link="upper_arm"/>
    <origin xyz="0 0 0.14207"/><axis xyz="0 1 0"/>
    <limit lower="-1.22" upper="1.57" effort="10" velocity="2.0"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.079 0 0"/><mass value="0.15"/><inertia ixx="0.0001" iyy="0.0004" izz="0.0004" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.079 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.015" length="0.12"/></geometry>
      <material name="black"/></visual>
    <collision><origin xyz="0.079 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.015" length="0.12"/></geometry></collision>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <parent link="upper_arm"/><child link="head"/>
    <origin xyz="0.15881 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="10" velocity="4.0"/>
  </joint>
  <link name="head">
    <inertial><mass value="0.05"/><inertia ixx="0.00001" iyy="0.00001" izz="0.00001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.03 0 -0.005"/><geometry><box size="0.05 0.03 0.03"/></geometry>
      <material name="black"/></visual>
    <collision><origin xyz="0.03 0 -0.005"/><geometry><box size="0.05 0.03 0.03"/></geometry></collision>
  </link>
  <joint name="wrist_yaw" type="revolute">
    <parent link="head"/><child link="cup_mount"/>
    <origin xyz="0.0445 0 -0.02" rpy="3.1416 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="5" velocity="3.0"/>
  </joint>
  <link name="cup_mount">
    <inertial><mass value="0.02"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
</robot>
