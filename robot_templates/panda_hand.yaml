# Franka Emika Panda with its own two-finger hand (pybullet_data model): the fingers are the
# URDF's panda_finger_joint1/2 (0 closed .. 0.04 m open each), closing under force control.
name: panda_hand
urdf: franka_panda/panda.urdf
base_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
arm_joints: [0, 1, 2, 3, 4, 5, 6]         # panda_joint1 .. panda_joint7
tool_link: 11                             # panda_grasptarget
# panda_grasptarget lies 7 mm above the fingertips (hand z 0.105; the fingers start at 0.0584
# and their collision mesh is 0.0538 long): the tool point is between the tips.
tool_offset: 0.007
tools:
  parallel_jaw:
    fingers: [9, 10]                    # panda_finger_joint1, panda_finger_joint2
    stroke: 0.08                        # both fingers at 0.04
    finger_length: 0.045                # tips to the hand's underside (its collision mesh)
    finger_width: 0.021                 # the finger mesh along the jaws
    finger_thickness: 0.026             # the finger mesh across the jaws, pad to back
    grip_force: 20.0                    # N per finger: the URDF's effort limit
    pad_friction: 1.0                   # the URDF's lateral_friction of the fingers
marker_to_base: [-0.4, -0.8, 0.05]
home: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
max_velocity: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]        # rad/s
max_acceleration: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]         # rad/s^2
speed_scale: 0.5
primitives: [pick_and_place]
reach: 0.855
deposit: [0.0, 0.6, 0.4]
products: [DEVICE]
sim_visuals: collision
card: >-
  Franka Emika Panda with its own parallel-jaw hand: a 7-joint arm on a fixed base at the
  origin of its base frame, 0.855 m reach, two fingers that open 8 cm. It picks a part by
  lowering the open fingers beside it, across its narrower side, and closing them; it cannot
  hold a part wider than 8 cm across, a flat part, or one without room beside it for the
  fingers. It has no suction cup.
