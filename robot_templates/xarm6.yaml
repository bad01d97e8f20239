# UFactory xArm6 with a vacuum cup on the flange (pybullet_data model, no gripper).
name: xarm6
urdf: xarm/xarm6_robot.urdf
base_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
arm_joints: [1, 2, 3, 4, 5, 6]          # joint 0 is the fixed world joint
tool_link: 6                            # link6, the flange
tool_offset: 0.05
# Not in the paper's Table 4 (the xArm6 was a physical robot there): the same marker placement
# as the Panda and the iiwa, whose bases stand where the xArm's does.
marker_to_base: [-0.4, -0.8, 0.05]
home: [-1.571, -0.3, -1.2, 0.0, 1.5, 0.0]
max_velocity: [3.14, 3.14, 3.14, 3.14, 3.14, 3.14]           # rad/s (180 deg/s)
max_acceleration: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]       # rad/s^2 (1145 deg/s^2)
speed_scale: 0.5
primitives: [pick_and_place, drag]
# Data sheet: 0.7 m from the base axis to the flange at shoulder height (0.267 m). The loop
# measures reach from the base origin to the cup tip: sqrt(0.7^2 + 0.267^2) + 0.05 = 0.8.
reach: 0.8
card: >-
  UFactory xArm6: a 6-joint arm on a fixed base at the origin of its base frame, 0.7 m reach from its shoulder,
  with a 5 cm vacuum cup on its flange pointing down. It picks a part by touching the centre
  of its top face and lifting it straight up; it cannot pick a part that something else
  rests on. With six joints it has no spare degree of freedom: far or high targets may
  need the wrist tilted.
