# KUKA LBR iiwa 7 R800 with a vacuum cup on the flange (pybullet_data model).
name: kuka_iiwa
urdf: kuka_iiwa/model.urdf
base_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
arm_joints: [0, 1, 2, 3, 4, 5, 6]
tool_link: 6                            # lbr_iiwa_link_7, the flange
tool_offset: 0.05                       # vacuum cup length, metres
marker_to_base: [-0.4, -0.8, 0.05]      # paper Table 4
# Facing the product with the upper arm upright: the hand stays above the camera's view. (Leaning
# 0.5 rad further forward it hung in front of a raised product and perception was 4-10 cm off.)
home: [-1.571, 0.0, 0.0, -1.6, 0.0, 1.0, 0.0]
max_velocity: [1.71, 1.71, 1.75, 2.27, 2.44, 3.14, 3.14]     # rad/s, KUKA data sheet
max_acceleration: [10.0, 10.0, 10.0, 10.0, 15.0, 15.0, 15.0]  # rad/s^2
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.8
card: >-
  KUKA LBR iiwa 7 R800: a 7-joint redundant arm with a spherical shoulder and wrist on a fixed
  base at the origin of its base frame, 0.8 m reach, with a 5 cm vacuum cup on its flange
  pointing down. It picks a part by touching the centre of its top face and lifting it
  straight up; it cannot pick a part that something else rests on.
