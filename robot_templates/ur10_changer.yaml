# Universal Robots UR10 with a tool changer on its flange: a vacuum cup and a wide-stroke
# two-finger gripper of our own (robot_templates/urdf/wide_gripper.urdf), swapped at a stand on
# the table beside the robot. Both tools put their tool point 13 cm out of the flange.
name: ur10_changer
urdf: ur10.urdf                         # robot_templates/urdf/ur10.urdf
base_pose: {xyz: [0.0, 0.1, 0.0], rpy: [0.0, 0.0, 0.0]}   # as ur10.yaml
arm_joints: [0, 1, 2, 3, 4, 5]
tool_link: 6                            # tool0, the flange, z outwards
tool_offset: 0.13                       # the cup's tip, the fingertips
tools:
  suction: {radius: 0.015}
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
  changer:
    stand: [0.7, 0.55]                  # beside the robot, out of the camera's image
    worn: suction
    lock_time: 0.5
marker_to_base: [-0.4, -0.9, 0.02]      # paper Table 4
home: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]
max_velocity: [2.094, 2.094, 3.142, 3.142, 3.142, 3.142]     # rad/s (120 and 180 deg/s)
max_acceleration: [8.0, 8.0, 10.0, 15.0, 15.0, 15.0]         # rad/s^2
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 1.3
card: >-
  Universal Robots UR10 with a tool changer: a 6-joint arm on a fixed base at the origin of its
  base frame, 1.3 m reach, wearing either a vacuum cup or a two-finger gripper that opens 14 cm,
  swapped at a tool stand beside it (a change takes a planned trip to the stand). With the cup
  it picks a part by touching the centre of its top face and lifting it straight up; with the
  jaws it lowers the open fingers beside the part, across its narrower side, and closes them
  (not a flat part, not one without room beside it for the fingers). Its shoulder is offset
  22 cm to the side of the base axis: it needs room around the product.
