# Universal Robots UR10 with a vacuum cup on tool0 (our URDF from the published DH parameters).
name: ur10
urdf: ur10.urdf                         # robot_templates/urdf/ur10.urdf
# 10 cm further from the product than the Panda's: with the paper's marker offset below, the
# marker then lies where the Panda's does, inside the camera image (at the base origin it
# would lie at y = -0.9, cut by the image's lower edge). The deposit in the base frame is then
# (0, 0.6, 0.5): describe() derives it.
base_pose: {xyz: [0.0, 0.1, 0.0], rpy: [0.0, 0.0, 0.0]}
arm_joints: [0, 1, 2, 3, 4, 5]
tool_link: 6                            # tool0, the flange, z outwards
tool_offset: 0.05
marker_to_base: [-0.4, -0.9, 0.02]      # paper Table 4
home: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]
max_velocity: [2.094, 2.094, 3.142, 3.142, 3.142, 3.142]     # rad/s (120 and 180 deg/s)
max_acceleration: [8.0, 8.0, 10.0, 15.0, 15.0, 15.0]         # rad/s^2
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 1.3
card: >-
  Universal Robots UR10: a 6-joint arm on a fixed base at the origin of its base frame, 1.3 m
  reach, with a 5 cm vacuum cup on its flange pointing down. Its shoulder is offset 22 cm to
  the side of the base axis, so the upper arm sweeps a wide arc: it needs room around the
  product. It picks a part by touching the centre of its top face and lifting it straight up;
  it cannot pick a part that something else rests on.
