# uFactory uArm Swift Pro with its suction cup (our URDF from the published kinematics).
# A desktop arm of 0.32 m reach cannot span the standard cell (product 0.5 m in front of the
# base, deposit 0.7 m behind it), so it brings a scaled-down cell: it stands 0.22 m from the
# product, its deposit tray (0.2 m inside) is beside it, and the placements it is tested at
# are a few centimetres rather than the paper's 0.1 m (see docs/robots.md).
name: uarm_swift_pro
urdf: uarm_swift_pro.urdf               # robot_templates/urdf/uarm_swift_pro.urdf
# Facing the product: base x points along world -y.
base_pose: {xyz: [0.0, -0.22, 0.0], rpy: [0.0, 0.0, -1.5708]}
arm_joints: [0, 1, 2, 4]                # base yaw, shoulder, elbow, cup yaw
coupled_joints: {3: {1: -1.0, 2: -1.0}} # the parallel linkage keeps the head level
tool_link: 4                            # cup_mount, z down
tool_offset: 0.03                       # suction cup length
# The marker lies where it does for the Panda, (-0.4, -0.8) in the world, expressed in this
# base frame; the pick starts 2 cm above the detected surface.
marker_to_base: [0.58, -0.4, 0.02]
home: [0.0, -0.3, -0.5, 0.0]
max_velocity: [2.0, 2.0, 2.0, 3.0]      # rad/s
max_acceleration: [6.0, 6.0, 6.0, 10.0] # rad/s^2
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.32
deposit: [0.0, 0.2, 0.1]                # base frame: 0.2 m to the arm's left, 0.1 m up
tray_size: 0.2
product_origin: [0.0, -0.45, 0.0]
card: >-
  uFactory uArm Swift Pro: a 4-axis desktop arm (base yaw, shoulder, elbow, cup yaw) whose
  parallel linkage keeps its suction cup pointing straight down, on a fixed base at the
  origin of its base frame, 0.32 m reach and about 0.25 m working height. It picks a part by
  touching the centre of its top face and lifting it straight up; it cannot tilt its cup, so
  it cannot reach past the edge of its workspace by leaning.
