# The right arm of Rethink Robotics' Baxter from example-robot-data 6.0.0 (baxter_description,
# urdf/baxter.urdf: the whole robot, two 7-joint arms, a head and electric grippers), its
# pedestal top on the table behind the product, facing it; a vacuum cup on the right hand in
# place of its gripper; the package as shipped. First try: written from
# robot_templates/_template.yaml in the URDF's own words; the left arm held in Baxter's tucked
# pose (baxter_tools' tuck_arms), the head and the fingers held still; no home, limits or
# marker offset (derived), the deposit suggested.
name: baxter_right
urdf: example-robot-data/robots/baxter_description/urdf/baxter.urdf
base_pose: {xyz: [0.0, -0.1, 0.0], rpy: [0.0, 0.0, -1.5708]}   # facing the product (-y)
arm_joints: [right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
fixed_joints: {left_s0: -1.0, left_s1: -2.07, left_e0: 3.0, left_e1: 2.55, left_w0: 0.0,
               left_w1: 0.01, left_w2: 0.0, head_pan: 0.0, r_gripper_l_finger_joint: 0.0,
               r_gripper_r_finger_joint: 0.0, l_gripper_l_finger_joint: 0.0,
               l_gripper_r_finger_joint: 0.0}
tool: {mount: right_hand_link, length: 0.05, drop: below_mount}
deposit: suggested
products: [SB, DB, FB]
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 1.0
card: >-
  The right arm of a Rethink Baxter: 7 joints from a shoulder on the robot's torso, 1.0 m
  reach, with a 5 cm vacuum cup in place of its gripper, pointing down. It picks a part by
  touching the centre of its top face and lifting it straight up; it cannot pick a part that
  something else rests on.
