# The left arm of PAL's Talos humanoid from example-robot-data 6.0.0 (talos_data,
# robots/talos_left_arm.urdf: the shoulder link as its root, six joints, a gripper), hung from a
# shoulder mount above the table, a vacuum cup in place of its gripper; the package as shipped.
# First try: the cup on the wrist's tool link as it stands, the gripper dropped.
name: talos_arm
urdf: example-robot-data/robots/talos_data/robots/talos_left_arm.urdf
base_pose: {xyz: [0.0, -0.3, 0.55], rpy: [0.0, 0.0, 0.0]}   # the shoulder 55 cm up
arm_joints: [arm_left_2_joint, arm_left_3_joint, arm_left_4_joint, arm_left_5_joint,
             arm_left_6_joint, arm_left_7_joint]
tool: {mount: wrist_left_ft_tool_link, length: 0.05, drop: below_mount}
deposit: suggested
products: [SB, DB, FB]
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.7
card: >-
  The left arm of a PAL Talos humanoid: 6 joints hanging from a shoulder mount above the table,
  0.7 m reach, with a 5 cm vacuum cup in place of its gripper, pointing down. It picks a part
  by touching the centre of its top face and lifting it straight up; it cannot pick a part
  that something else rests on.
