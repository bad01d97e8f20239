# Rethink Robotics' Baxter from example-robot-data 6.0.0 (baxter_description/urdf/baxter.urdf:
# a torso on a pedestal, a panning head and two 7-joint arms with grippers), the package as
# shipped, written from the URDF and docs/robots.md alone, before any dry run of it: the
# pedestal on the floor beside a 0.75 m table (the base frame, at the torso's foot, 0.93 m up:
# 0.18 m above the table top), facing the product, a vacuum cup on the right hand in place of
# its gripper, the package's SRDF named for the links that touch by design. The rest is left
# to the dry run: the arm's joints, the other arm and the head, the tool frame, the home, the
# deposit, and what `adjust` lets it change.
name: baxter
urdf: example-robot-data/robots/baxter_description/urdf/baxter.urdf
srdf: example-robot-data/robots/baxter_description/srdf/baxter_manipulation.srdf
base_pose: {xyz: [0.0, 0.1, 0.18], rpy: [0.0, 0.0, -1.5708]}   # the pedestal on the floor, facing -y
tool: {mount: right_hand_link, rpy: suggested, xyz: suggested, length: 0.05, drop: below_mount}
deposit: suggested
products: [SB, DB, FB]
adjust: [base_pose, envelope, product_origin, deposit]
speed_scale: 0.5
