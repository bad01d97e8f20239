<?xml version="1.0"?>
<!-- A wide-stroke two-finger gripper of our own, for a tool changer (robot_templates/ur10_changer.yaml).
     Base frame: the flange it is mounted on, z out of the flange towards the part, the fingers
     closing along y. A 3 cm palm, two 10 cm fingers (1.5 cm thick across the jaws, 4 cm wide
     along them), each travelling 0 (closed, pads touching) to 7 cm: a 14 cm stroke. The tool point
     is between the fingertips, 13 cm from the flange. Boxes for visuals and collisions alike. -->
<robot name="wide_gripper">
  <material name="grey"><color rgba="0.35 0.36 0.40 1"/></material>
  <material name="pad"><color rgba="0.12 0.12 0.14 1"/></material>
  <link name="palm">
    <inertial>
      <origin xyz="0 0 0.015"/>
      <mass value="1.0"/>
      <inertia ixx="0.0041" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0043"/>
    </inertial>
    <visual><origin xyz="0 0 0.015"/><geometry><box size="0.06 0.22 0.03"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.015"/><geometry><box size="0.06 0.22 0.03"/></geometry></collision>
  </link>
  <link name="left_finger">
    <inertial>
      <origin xyz="0 0.0075 0.05"/>
      <mass value="0.2"/>
      <inertia ixx="0.00017" ixy="0" ixz="0" iyy="0.00019" iyz="0" izz="0.00003"/>
    </inertial>
    <visual><origin xyz="0 0.0075 0.05"/><geometry><box size="0.04 0.015 0.10"/></geometry><material name="pad"/></visual>
    <collision><origin xyz="0 0.0075 0.05"/><geometry><box size="0.04 0.015 0.10"/></geometry></collision>
  </link>
  <link name="right_finger">
    <inertial>
      <origin xyz="0 -0.0075 0.05"/>
      <mass value="0.2"/>
      <inertia ixx="0.00017" ixy="0" ixz="0" iyy="0.00019" iyz="0" izz="0.00003"/>
    </inertial>
    <visual><origin xyz="0 -0.0075 0.05"/><geometry><box size="0.04 0.015 0.10"/></geometry><material name="pad"/></visual>
    <collision><origin xyz="0 -0.0075 0.05"/><geometry><box size="0.04 0.015 0.10"/></geometry></collision>
  </link>
  <joint name="left_finger_joint" type="prismatic">
    <parent link="palm"/><child link="left_finger"/>
    <origin xyz="0 0 0.03"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.07" effort="100" velocity="0.15"/>
  </joint>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="palm"/><child link="right_finger"/>
    <origin xyz="0 0 0.03"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.07" effort="100" velocity="0.15"/>
  </joint>
</robot>
