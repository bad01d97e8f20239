# UFactory xArm6 with a vacuum cup on the flange (pybullet_data model, no gripper).
# Straight down, the cup reaches about 0.6 m out at 0.5 m height and 0.55 m at 0.55 m: too
# little to span the standard cell from the world origin (product 0.5-0.6 m in front, with pick
# approaches up to 0.55 m high; deposit 0.7 m behind at 0.5 m). There it reached the deposit only
# with the cup tilted, so parts fell 4-12 cm off-centre, and the top of a product raised 0.2 m
# not at all. So it stands 0.15 m nearer the product and brings its own deposit, both reached
# with the cup pointing straight down.
name: xarm6
urdf: xarm/xarm6_robot.urdf
# 0.15 m towards the product: the lid of a stack raised 0.2 m (pick approach about 0.45 m out,
# 0.55 m up) and the far cells of FB (0.54 m out, 0.48 m up) are then 10 and 7 cm inside the
# straight-down reach. From the work camera only the top of the base shows, behind the product.
base_pose: {xyz: [0.0, -0.15, 0.0], rpy: [0.0, 0.0, 0.0]}
arm_joints: [1, 2, 3, 4, 5, 6]          # joint 0 is the fixed world joint
tool_link: 6                            # link6, the flange
tool_offset: 0.05
# Not in the paper's Table 4 (the xArm6 was a physical robot there). The marker lies where it
# does for the Panda and the iiwa, (-0.4, -0.8) in the world, expressed in this base frame; the
# pick starts 5 cm above the detected surface.
marker_to_base: [-0.4, -0.65, 0.05]
# Facing the product, cup 0.15 m out and 0.5 m up, elbow raised behind the base: above the
# work camera's view (which ends about 0.3 m up over the base), and a posture from which IK
# finds the elbow-up solutions the straight descents need.
home: [-1.571, -1.05, -0.877, 0.0, 1.927, -1.571]
max_velocity: [3.14, 3.14, 3.14, 3.14, 3.14, 3.14]           # rad/s (180 deg/s)
max_acceleration: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]       # rad/s^2 (1145 deg/s^2)
speed_scale: 0.5
primitives: [pick_and_place, drag]
# Data sheet: 0.7 m from the base axis to the flange at shoulder height (0.267 m). The loop
# measures reach from the base origin to the cup tip: sqrt(0.7^2 + 0.267^2) + 0.05 = 0.8.
reach: 0.8
# Base frame: 0.6 m behind the base and 0.35 m up, i.e. (0, 0.45, 0.35) in the world, 8 cm
# inside the straight-down reach at that height. With the default 0.4 m tray its near wall
# stands at world y = 0.24, just past the top edge of the work camera's image, so parts already
# removed never show up in the view perception searches.
deposit: [0.0, 0.6, 0.35]
card: >-
  UFactory xArm6: a 6-joint arm on a fixed base at the origin of its base frame, 0.7 m reach from its shoulder,
  with a 5 cm vacuum cup on its flange pointing down. It picks a part by touching the centre
  of its top face and lifting it straight up; it cannot pick a part that something else
  rests on. With six joints it has no spare degree of freedom: far or high targets may
  need the wrist tilted.
