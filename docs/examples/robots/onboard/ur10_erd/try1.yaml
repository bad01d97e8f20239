# Universal Robots UR10 of example-robot-data 6.0.0 (ROS-Industrial's ur_description: .dae
# visuals, .stl collisions), with a vacuum cup on tool0; the package as shipped. (ACT-FLEX's
# built-in `ur10` is a URDF of its own, written from the DH parameters with capsules.) First
# try: written in the URDF's own words; no home, limits or marker offset (derived), the
# deposit suggested.
name: ur10_erd
urdf: example-robot-data/robots/ur_description/urdf/ur10_robot.urdf
base_pose: {xyz: [0.0, 0.1, 0.0], rpy: [0.0, 0.0, 0.0]}
arm_joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
             wrist_2_joint, wrist_3_joint]
tool_link: tool0
tool_offset: 0.05
deposit: suggested
products: [SB, DB, FB]
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 1.3
card: >-
  Universal Robots UR10: a 6-joint arm on a fixed base at the origin of its base frame, 1.3 m
  reach, with a 5 cm vacuum cup on its flange pointing down. Its shoulder is offset to the
  side of the base axis, so the upper arm sweeps a wide arc. It picks a part by touching the
  centre of its top face and lifting it straight up; it cannot pick a part that something
  else rests on.
