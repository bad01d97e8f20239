# PAL's TIAGo from example-robot-data 6.0.0 (tiago_description/robots/tiago_no_hand.urdf: a
# mobile base, a lifting torso, a head and a 7-joint arm ending in arm_tool_link), the package
# as shipped, written from the URDF and docs/robots.md alone: the robot standing on the floor
# beside a 0.75 m table (its base 0.75 m below the table top), facing the product, the torso
# raised all the way and held there, a vacuum cup on the arm's tool link. Everything else is
# left to the dry run: the arm's joints (the chain to the tool link), the reach, the tool
# frame, the home, the deposit, and what `adjust` lets it change.
name: tiago_floor
urdf: example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf
base_pose: {xyz: [0.0, 0.05, -0.75], rpy: [0.0, 0.0, -1.5708]}   # on the floor, facing -y
fixed_joints: {torso_lift_joint: 0.35}
tool: {mount: arm_tool_link, rpy: suggested, xyz: suggested, length: 0.05}
deposit: suggested
products: [SB, DB, FB]
adjust: [base_pose, envelope, product_origin, deposit]
speed_scale: 0.5
