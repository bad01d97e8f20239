# Kinova Jaco 2 (6 joints, j2s6s200) with a vacuum cup, uploaded as a description package: the
# Jaco of example-robot-data 6.0.0 (its kinova_description, .dae meshes, collisions too).
# Validation's first try (tool_link 7, the end effector, at the origin) noted that the end
# effector's x axis, not its z, points out of the hand, and 11 of 16 corner picks failed. As it
# advised, the URDF got a cup mount whose z is the end effector's x; add before </robot> in
# robots/kinova_description/robots/kinova.urdf:
#   <joint name="cup_mount_joint" type="fixed">
#     <origin rpy="0 1.5708 0" xyz="0 0 0"/>
#     <parent link="j2s6s200_end_effector"/>
#     <child link="cup_mount"/>
#   </joint>
#   <link name="cup_mount"/>
# then zip example-robot-data/package.xml and example-robot-data/robots/kinova_description.
# Validation then advised the base 5 cm closer four times (the high corners were out of
# reach with the cup down) and a deposit of its own (the cell's was reached tilted).
name: jaco
urdf: example-robot-data/robots/kinova_description/robots/kinova.urdf
base_pose: {xyz: [0.0, -0.2, 0.0], rpy: [0.0, 0.0, 0.0]}    # 20 cm towards the product
arm_joints: [1, 2, 3, 4, 5, 6]          # joint 0 fixes the arm to its mounting block
tool_link: 8                            # cup_mount (added above); the fingers are fixed links
tool_offset: 0.05
marker_to_base: [-0.4, -0.6, 0.05]      # keeps the marker at (-0.4, -0.8) in the world
# Kinova's angles: joints 2, 3 and 5 range 0.82-5.46, 0.33-5.95 and 0.52-5.76 rad.
home: [4.71, 2.84, 1.0, 4.2, 1.45, 1.32]
max_velocity: [0.628, 0.628, 0.628, 0.838, 0.838, 0.838]     # rad/s, the URDF's limits
max_acceleration: [2.0, 2.0, 2.0, 3.0, 3.0, 3.0]             # rad/s^2
speed_scale: 1.0
primitives: [pick_and_place, drag]
reach: 0.9
deposit: [0.0, 0.55, 0.4]               # base frame: reached with the cup straight down
card: >-
  Kinova Jaco 2: a 6-joint arm on a fixed base at the origin of its base frame, 0.9 m reach,
  with a 5 cm vacuum cup on its hand pointing down. It moves slowly (0.6 rad/s). It picks a
  part by touching the centre of its top face and lifting it straight up; it cannot pick a
  part that something else rests on.
