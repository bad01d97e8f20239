# The PR2's second try (the first, try1.yaml, was refused: see docs/RESULTS.md). Two changes,
# the user's own: the package's SRDF named (its disable_collisions pairs, written by MoveIt's
# setup assistant, are the link pairs the PR2's authors found never to collide; the convex
# hulls pybullet makes of the PR2's shoulder and elbow meshes overlap where the real links do
# not), and a 15 cm cup in place of the 18 cm gripper (a 5 cm cup at the wrist holds a 20 cm
# part against the forearm).
name: pr2_floor
urdf: example-robot-data/robots/pr2_description/urdf/pr2.urdf
srdf: example-robot-data/robots/pr2_description/srdf/pr2.srdf
base_pose: {xyz: [0.0, 0.1, -0.75], rpy: [0.0, 0.0, -1.5708]}   # on the floor, facing -y
fixed_joints: {torso_lift_joint: 0.3}
tool: {mount: r_wrist_roll_link, rpy: suggested, xyz: suggested, length: 0.15, drop: below_mount}
deposit: suggested
products: [SB, DB, FB]
adjust: [base_pose, envelope, product_origin, deposit]
speed_scale: 0.5
