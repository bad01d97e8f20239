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
# pybullet joint indices of the arm, base to tip: the joints the planner moves.
arm_joints: [0, 1, 2, 3, 4, 5, 6]
# Joints held at a fixed value (e.g. fingers of a gripper the vacuum cup replaces).
fixed_joints: {}
# Passive joints moved by a linkage: joint -> {arm joint: coefficient}, q = sum(c * q_arm).
coupled_joints: {}
tool_link: 6                            # the link the vacuum cup is bolted to (its z axis out)
tool_offset: 0.05                       # cup length along the tool z axis, metres
# Add to a point in the ArUco marker frame to get it in the base frame (paper Table 4). The
# marker is laid on the table there, so it must fall inside the camera image (around
# (-0.4, -0.8) in the world works); z is the tool height above the detected surface at which
# the pick starts.
marker_to_base: [-0.4, -0.8, 0.05]
home: [-1.571, 0.5, 0.0, -1.6, 0.0, 1.0, 0.0]   # rad, one per arm joint; out of the camera's view
max_velocity: [1.71, 1.71, 1.75, 2.27, 2.44, 3.14, 3.14]     # rad/s per arm joint
max_acceleration: [10.0, 10.0, 10.0, 10.0, 15.0, 15.0, 15.0]  # rad/s^2 per arm joint
speed_scale: 0.5                        # cobot speed: fraction of the limits above, (0, 1]
primitives: [pick_and_place, drag]
reach: 0.8                              # metres from the base origin; the action module checks it
# Optional, for a robot too small for the standard cell: the deposit in the base frame
# (default: the world's (0, 0.7, 0.5)), the tray's inner size and the product frame's origin
# in the world (default (0, -0.5, 0)).
# deposit: [0.0, 0.2, 0.1]
# tray_size: 0.2
# product_origin: [0.0, -0.45, 0.0]
# Optional: `collision` makes the simulated cameras draw the robot's collision shapes instead
# of its visual meshes (faster frames for robots with heavy meshes; the 3D view is unchanged).
# sim_visuals: visual
# The morphology card the action module's prompt includes (paper Proposal 8): plain text.
card: >-
  My robot: a 7-joint arm on a fixed base at the origin of its base frame, 0.8 m reach, with a
  5 cm vacuum cup pointing down. It picks a part by touching the centre of its top face and
  lifting it straight up; it cannot pick a part that something else rests on.
