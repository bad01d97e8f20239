# Universal Robots UR10 with the wide-stroke two-finger gripper of our own alone
# (robot_templates/urdf/wide_gripper.urdf), no cup: the jaws-only side of `ur10_changer`.
name: ur10_jaws
urdf: ur10.urdf                         # robot_templates/urdf/ur10.urdf
base_pose: {xyz: [0.0, 0.1, 0.0], rpy: [0.0, 0.0, 0.0]}   # as ur10.yaml
arm_joints: [0, 1, 2, 3, 4, 5]
tool_link: 6                            # tool0, the flange, z outwards
tool_offset: 0.13                       # the fingertips
tools:
  parallel_jaw:
    urdf: wide_gripper.urdf
    fingers: [left_finger_joint, right_finger_joint]
    stroke: 0.14                        # both fingers at 0.07
    finger_length: 0.10                 # tips to the palm's underside
    finger_width: 0.04                  # along the jaws
    finger_thickness: 0.015             # across the jaws
    grip_force: 60.0                    # N per finger
    pad_friction: 1.0
    speed: 0.15
marker_to_base: [-0.4, -0.9, 0.02]      # paper Table 4
home: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]
max_velocity: [2.094, 2.094, 3.142, 3.142, 3.142, 3.142]     # rad/s (120 and 180 deg/s)
max_acceleration: [8.0, 8.0, 10.0, 15.0, 15.0, 15.0]         # rad/s^2
speed_scale: 0.5
primitives: [pick_and_place]
reach: 1.3
card: >-
  Universal Robots UR10 with a two-finger gripper that opens 14 cm: a 6-joint arm on a fixed
  base at the origin of its base frame, 1.3 m reach. It picks a part by lowering the open
  fingers beside it, across its narrower side, and closing them; it cannot hold a part wider
  than 14 cm across, a flat part, or one without room beside it for the fingers. It has no
  suction cup. Its shoulder is offset 22 cm to the side of the base axis.
