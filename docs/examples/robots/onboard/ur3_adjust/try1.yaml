# Universal Robots UR3 of example-robot-data 6.0.0 (ur_description/urdf/ur3_robot.urdf), the
# package as shipped: ur3's first try (the base 35 cm from the product, on the table) with
# `adjust`, which lets the dry run take its own checked advice for the base pose, the envelope
# and the deposit. Where ur3 took a second try to narrow the envelope and stand the base on a
# pedestal as advised, this one is accepted with those changes made by the dry run.
name: ur3_adjust
urdf: example-robot-data/robots/ur_description/urdf/ur3_robot.urdf
base_pose: {xyz: [0.0, -0.15, 0.0], rpy: [0.0, 0.0, 0.0]}   # 35 cm from the product
arm_joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
             wrist_2_joint, wrist_3_joint]
tool_link: tool0
tool_offset: 0.05
deposit: suggested
tray_size: 0.3
products: [SB, DB, FB]
adjust: [base_pose, envelope, deposit]
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.5
card: >-
  Universal Robots UR3: a 6-joint arm on a fixed base at the origin of its base frame, 0.5 m
  reach, with a 5 cm vacuum cup on its flange pointing down. It picks a part by touching the
  centre of its top face and lifting it straight up; it cannot pick a part that something
  else rests on.
