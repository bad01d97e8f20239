# Copy this file to robot_templates/<name>.yaml (or upload it: POST /api/robots, alone, with
# its URDF and meshes, or with its description package; see `urdf` below) to add a robot.
# Files starting with "_" are not robots. Every per-robot fact lives here: the code has no
# branch on a robot's name. Validation is a dry run (app/sim/validate.py; POST
# /api/robots?dry_run=true shows its report): the URDF loads, the cell builds, and the arm
# reaches, clears the cell, keeps out of the camera's view and picks the products' parts.

name: my_robot                          # lower case, digits, _; also the file name
# The URDF, by the way the robot is added:
# - a file here or an upload without a URDF: a path in the robot library, relative to
#   robot_templates/urdf/ (or ACTFLEX_ROBOT_DIR's urdf/), else to pybullet_data, e.g.
#   kuka_iiwa/model.urdf (a template file in robot_templates/ may also give an absolute path);
# - an upload with `urdf` (and `meshes`): anything, e.g. my_robot.urdf; it is stored as
#   <name>.urdf, and meshes are named by the paths the URDF gives them;
# - an upload with `package` (a zip or tar of ROS-style package folders): the URDF or .xacro
#   file's path from the archive root, e.g. my_arm_description/urdf/arm.urdf.xacro; kept as
#   written. Its meshes are package://<pkg>/... or relative paths (docs/robots.md).
# Simple collision geometry (boxes, capsules) plans fastest.
urdf: kuka_iiwa/model.urdf
# Where the base frame stands in the world (table-top) frame; rpy in radians, fixed axes.
base_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
# Joints and links are named as the URDF names them (the dry run's report lists them);
# pybullet indices are read too, as older templates give them.
# The arm's joints, base to tip: the joints the planner moves.
arm_joints: [lbr_iiwa_joint_1, lbr_iiwa_joint_2, lbr_iiwa_joint_3, lbr_iiwa_joint_4,
             lbr_iiwa_joint_5, lbr_iiwa_joint_6, lbr_iiwa_joint_7]
# Joints held at a fixed value (e.g. a torso or a head; a gripper the cup replaces is better
# dropped, see tool below).
fixed_joints: {}
# Passive joints moved by a linkage: joint -> {arm joint: coefficient}, q = sum(c * q_arm).
coupled_joints: {}
tool_link: lbr_iiwa_link_7               # the link the vacuum cup is bolted to (its z axis out)
tool_offset: 0.05                       # cup length along the tool z axis, metres
# Or, without editing the URDF, the cup's frame on a mount link: xyz and rpy of the cup's frame
# in the mount link's frame (its z axis is the cup's axis, out of the arm; the dry run's
# tool_axis check says which rpy turns z out), its length, and the links of the arm's own end
# effector to drop (their geometry goes, their joints are fixed: the cup replaces a gripper),
# as names or below_mount (every link under the mount), with keep for exceptions.
# tool: {mount: panda_hand, xyz: [0, 0, 0.022], rpy: [0, 0, 0], length: 0.05,
#        drop: [panda_leftfinger, panda_rightfinger]}
# Optional, the end effector (left out: the vacuum cup). One of
#   tools: {suction: {radius: 0.015, length: 0.05, force: 200}}
#   tools: {parallel_jaw: {fingers: [finger_joint_1, finger_joint_2], stroke: 0.08,
#           finger_length: 0.045, finger_width: 0.021, finger_thickness: 0.026,
#           grip_force: 20, pad_friction: 1.0}}
# The jaws' fingers are prismatic joints of the URDF, closed at their lower limit and open at
# their upper; tool_link and tool_offset then give the point between the fingertips, and the
# fingers close across the tool frame's y axis (robot_templates/panda_hand.yaml). A robot
# wears one tool: the cell has no tool changer.
# Add to a point in the ArUco marker frame to get it in the base frame (paper Table 4). The
# marker is laid on the table there, so it must fall inside the camera image; z is the tool
# height above the detected surface at which the pick starts. Left out, it is derived from
# base_pose: the marker at (-0.4, -0.8) in the world, z 0.05.
marker_to_base: [-0.4, -0.8, 0.05]
# rad, one per arm joint; out of the camera's view. Left out, the dry run's suggested home:
# the cup straight down above the product, clear of it, out of the camera's view, and a
# posture from which IK finds clear postures over every part.
home: [-1.571, 0.5, 0.0, -1.6, 0.0, 1.0, 0.0]
# rad/s per arm joint; left out, the URDF's <limit velocity> (max_effort likewise its effort).
max_velocity: [1.71, 1.71, 1.75, 2.27, 2.44, 3.14, 3.14]
# rad/s^2 per arm joint; left out, 4 x max_velocity (full speed in a quarter of a second).
max_acceleration: [10.0, 10.0, 10.0, 10.0, 15.0, 15.0, 15.0]
speed_scale: 0.5                        # cobot speed: fraction of the limits above, (0, 1]
primitives: [pick_and_place, drag]
reach: 0.8                              # metres from the base origin; the action module checks it
# Optional, for a robot too small for the standard cell: the deposit in the base frame
# (default: the world's (0, 0.7, 0.5); `suggested`: the dry run's suggestion, a point the cup
# reaches straight down holding the largest part clear of the arm), the tray's inner size and
# the product frame's origin in the world (default (0, -0.5, 0)).
# deposit: [0.0, 0.2, 0.1]
# tray_size: 0.2
# product_origin: [0.0, -0.45, 0.0]
# Optional: the placements and products the robot will be offered. The dry run picks every
# product at every corner of the envelope (x, y, z in metres, yaw in radians: the job's
# placement); an uploaded robot is stored with what it proved, and a job outside it is refused
# (422). Default: the paper's grid (x -0.1..0.1, y -0.1..0, z 0..0.2) and SB and FB; with a
# product_origin, a 10 x 3 x 3 cm box and DEVICE.
# envelope: {x: [-0.1, 0.1], y: [-0.1, 0.0], z: [0.0, 0.2], yaw: [0.0, 0.0]}
# products: [SB, DB, FB]
# Optional: `collision` makes the simulated cameras draw the robot's collision shapes instead
# of its visual meshes (faster frames for robots with heavy meshes; the 3D view is unchanged).
# sim_visuals: visual
# The morphology card the action module's prompt includes (paper Proposal 8): plain text.
card: >-
  My robot: a 7-joint arm on a fixed base at the origin of its base frame, 0.8 m reach, with a
  5 cm vacuum cup pointing down. It picks a part by touching the centre of its top face and
  lifting it straight up; it cannot pick a part that something else rests on.
