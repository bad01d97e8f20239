# PAL's TIAGo Pro from example-robot-data 6.0.0 (tiago_pro_description/robots/tiago_pro.urdf:
# an omnidirectional base, a lifting torso, a head and two 7-joint arms with grippers), the
# package as shipped, written from the URDF and docs/robots.md alone: the robot on the floor
# beside a 0.75 m table (its base 0.75 m below the table top), facing the product, the torso
# raised all the way and held there, a vacuum cup on the right arm's tool link in place of its
# gripper. The rest is left to the dry run, as for the TIAGo.
name: tiago_pro
urdf: example-robot-data/robots/tiago_pro_description/robots/tiago_pro.urdf
base_pose: {xyz: [0.0, 0.05, -0.75], rpy: [0.0, 0.0, -1.5708]}   # on the floor, facing -y
fixed_joints: {torso_lift_joint: 0.35}
tool: {mount: arm_right_tool_link, rpy: suggested, xyz: suggested, length: 0.05,
       drop: below_mount}
deposit: suggested
products: [SB, DB, FB]
adjust: [base_pose, envelope, product_origin, deposit]
speed_scale: 0.5
