# The arm of PAL's TIAGo from example-robot-data 6.0.0 (tiago_description,
# robots/tiago_no_hand.urdf: a mobile base, a lifting torso, a head and a 7-joint arm ending in
# arm_tool_link), its base standing on the table behind the product and facing it, a vacuum cup
# on the arm's tool link; the package as shipped. Second try: the tool frame turned as the
# first dry run said (the tool link's x axis points out of the arm, not its z); the rest as the
# first: the wheels, torso (lowest) and head held still, no home, limits or marker offset, the
# deposit suggested. Not accepted: its cup reaches down only at the table's height.
name: tiago_arm
urdf: example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf
base_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, -1.5708]}   # facing the product (-y)
arm_joints: [arm_1_joint, arm_2_joint, arm_3_joint, arm_4_joint, arm_5_joint, arm_6_joint,
             arm_7_joint]
fixed_joints: {wheel_right_joint: 0.0, wheel_left_joint: 0.0, torso_lift_joint: 0.0,
               head_1_joint: 0.0, head_2_joint: 0.0}
tool: {mount: arm_tool_link, rpy: [0.0, 1.5708, 0.0], length: 0.05}   # as advised
deposit: suggested
products: [SB, DB, FB]
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.9
card: >-
  The arm of a PAL TIAGo: 7 joints from a shoulder on the robot's torso, about 0.9 m reach,
  with a 5 cm vacuum cup on its tool link pointing down. It picks a part by touching the
  centre of its top face and lifting it straight up; it cannot pick a part that something
  else rests on.
