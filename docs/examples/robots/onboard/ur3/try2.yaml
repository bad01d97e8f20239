# Universal Robots UR3 of example-robot-data 6.0.0 (its ur_description, .dae visuals, .stl
# collisions), with a vacuum cup on tool0; the package as shipped, zipped as
# docs/examples/robots/ur5.yaml says. First try: written from robot_templates/_template.yaml in
# the URDF's own words; no home, limits or marker offset (derived), the deposit suggested.
# Second try: the first dry run's advice, the envelope narrowed and the base moved.
name: ur3
urdf: example-robot-data/robots/ur_description/urdf/ur3_robot.urdf
base_pose: {xyz: [0.0, -0.2, 0.1], rpy: [0.0, 0.0, 0.0]}   # on a 10 cm pedestal, as advised
arm_joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
             wrist_2_joint, wrist_3_joint]
tool_link: tool0
tool_offset: 0.05
deposit: suggested
tray_size: 0.3
products: [SB, DB, FB]
envelope: {x: [-0.05, 0.05], y: [-0.075, -0.025], z: [0.0, 0.1]}   # as advised
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.5
card: >-
  Universal Robots UR3: a 6-joint arm on a fixed base at the origin of its base frame, 0.5 m
  reach, with a 5 cm vacuum cup on its flange pointing down. It picks a part by touching the
  centre of its top face and lifting it straight up; it cannot pick a part that something
  else rests on.
