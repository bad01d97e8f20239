"""What each robot template field means, for the upload's answer and the robots page."""

# What each template field means, from robot_templates/_template.yaml's comments; the monitor
# shows it beside a robot's template (a test checks that every RobotTemplate field is here).
FIELD_HELP = {
    "name": "The robot's name: lower case letters, digits and _; also its template's file name.",
    "urdf": "The robot's URDF. Without an uploaded URDF: a path in the robot library "
            "(robot_templates/urdf/, ACTFLEX_ROBOT_DIR's urdf/, else the robots pybullet "
            "ships), e.g. kuka_iiwa/model.urdf. Uploaded with its meshes: stored as "
            "<name>.urdf. In a description package: the URDF or .xacro file's path from the "
            "archive root.",
    "base_pose": "Where the robot's base frame stands in the world (table-top) frame: xyz in "
                 "metres, rpy in radians about fixed axes.",
    "arm_joints": "The joints of the arm, base to tip, by their URDF names (pybullet indices "
                  "are read too): the joints the planner moves. Default: the movable joints from "
                  "the base to the tool's mount link, less fixed_joints and coupled_joints.",
    "fixed_joints": "Joints (by name) held at a fixed value, e.g. the fingers of a gripper the "
                    "vacuum cup replaces.",
    "coupled_joints": "Passive joints moved by a linkage: joint -> {arm joint: coefficient}, "
                      "its value the sum of coefficient x arm joint.",
    "tool_link": "The link (by name) the vacuum cup is bolted to; its z axis should point out "
                 "of the arm, as a flange's does. Or give tool.mount.",
    "tool_offset": "The vacuum cup's length along the tool link's z axis, in metres (or "
                   "tool.length; default 0.05).",
    "tool": "Optional, the cup's frame without editing the URDF: mount (the link it is "
            "mounted on), xyz and rpy (the cup's frame in that link's frame; its z axis is the "
            "cup's axis, out of the arm; either may be \"suggested\": derived from the URDF), "
            "length, drop (links of the arm's own end effector "
            "whose geometry goes, or below_mount for all under the mount) and keep.",
    "tools": "Optional, the end effector: suction (radius, length, force: the vacuum cup, "
             "the default) or parallel_jaw (fingers: the URDF's prismatic finger joints, "
             "lower limit closed, upper open; stroke, finger_length, finger_width, "
             "finger_thickness in metres, grip_force in N per finger, pad_friction). One "
             "tool: there is no tool changer.",
    "srdf": "Optional, with a package: the path of its SRDF in the archive (as urdf names the "
            "URDF). Its disable_collisions pairs become allowed_contacts when the package is "
            "read; the stored template keeps the pairs, not the path.",
    "allowed_contacts": "Optional, link pairs by URDF name ([[link_a, link_b], ...]) that the "
                        "self-collision check skips: pairs the robot's makers found never to "
                        "collide, whose convex hulls overlap in pybullet.",
    "max_effort": "The effort limit of each arm joint (N m, or N); default: the URDF's "
                  "<limit effort>.",
    "envelope": "The placements the robot is offered: x, y, z (m) and yaw (rad) ranges. The "
                "dry run picks every product at each corner; a job outside them is refused "
                "(422). Default: the standard grid, or a small box in a cell of its own.",
    "products": "The products the robot is offered; the dry run picks each one at every "
                "corner of the envelope. Default: SB and FB (DEVICE in a cell of its own).",
    "adjust": "Optional, fields the dry run may set to its own checked advice and run again "
              "(up to 3 times): base_pose, envelope, product_origin, deposit. The report says "
              "what it changed (check 'adjusted'), and the template stored is the one that "
              "passed.",
    "marker_to_base": "Added to a point in the ArUco marker's frame, gives it in the robot's "
                      "base frame (paper Table 4). The marker lies on the table there, so it "
                      "must fall inside the camera image; z is the tool height above the "
                      "detected surface at which a pick starts. Default: derived from "
                      "base_pose, the marker at (-0.4, -0.8) in the world, z 0.05.",
    "home": "The arm's rest pose, in radians, one per arm joint: out of the camera's view, and "
            "where inverse kinematics starts from. Default: the suggested home (the cup down "
            "above the product, clear of it, out of the camera's view).",
    "max_velocity": "The velocity limit of each arm joint, in rad/s; default: the URDF's "
                    "<limit velocity>.",
    "max_acceleration": "The acceleration limit of each arm joint, in rad/s²; default: 4 x "
                        "the velocity limit (full speed in 0.25 s).",
    "speed_scale": "The fraction of those limits the arm moves at, in (0, 1]: a cobot's speed.",
    "primitives": "The motion primitives the action module may choose for this robot "
                  "(pick_and_place, drag). Default: both.",
    "reach": "How far from the base origin the tool reaches, in metres; the action module "
             "refuses points beyond it. Default: how far the cup's tip gets from the base "
             "over random postures of the URDF.",
    "card": "The morphology card the action module's prompt includes (paper Proposal 8): the "
            "robot described in plain text. Default: written from the joints, reach and tool.",
    "deposit": "Optional, for a robot too small for the standard cell: where parts are put, in "
               "the base frame (default: the world's (0, 0.7, 0.5)).",
    "tray_size": "The inner size of the tray at the deposit, in metres.",
    "product_origin": "Optional: where the product frame's origin stands in the world "
                      "(default (0, -0.5, 0)), for a robot with a small cell of its own; "
                      "'suggested': derived from the arm's tool-down workspace, in front of "
                      "its base.",
    "sim_visuals": "What the simulated cameras draw of the robot: its visual meshes, or its "
                   "collision shapes (faster frames for heavy meshes; the 3D view is unchanged).",
}
