# Willow Garage's PR2 from example-robot-data 6.0.0 (pr2_description/urdf/pr2.urdf: an
# omnidirectional base, a lifting torso, a head and two 7-joint arms ending in grippers), the
# package as shipped, written from the URDF and docs/robots.md alone: the robot standing on the
# floor beside a 0.75 m table (its footprint 0.75 m below the table top), facing the product,
# the torso raised near the top of its 0.31 m and held there, a vacuum cup on the right wrist in
# place of the gripper. Everything else is left to the dry run: the arm's joints (the chain to
# the wrist), the reach, the tool frame, the home, the deposit, and what `adjust` may change.
name: pr2_floor
urdf: example-robot-data/robots/pr2_description/urdf/pr2.urdf
base_pose: {xyz: [0.0, 0.1, -0.75], rpy: [0.0, 0.0, -1.5708]}   # on the floor, facing -y
fixed_joints: {torso_lift_joint: 0.3}
tool: {mount: r_wrist_roll_link, rpy: suggested, xyz: suggested, length: 0.05, drop: below_mount}
deposit: suggested
products: [SB, DB, FB]
adjust: [base_pose, envelope, product_origin, deposit]
speed_scale: 0.5
