# Franka Emika Panda of example-robot-data 6.0.0 (its panda_description) with its own Franka
# hand as the tool: the two finger joints as parallel jaws, the hand's TCP link as the tool
# link (9 mm above the fingertips); the package as shipped. First try.
name: panda_hand_erd
urdf: example-robot-data/robots/panda_description/urdf/panda.urdf
arm_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
             panda_joint6, panda_joint7]
tool_link: panda_hand_tcp
tool_offset: 0.009
tools:
  parallel_jaw:
    fingers: [panda_finger_joint1, panda_finger_joint2]
    stroke: 0.08
    finger_length: 0.045
    finger_width: 0.021
    finger_thickness: 0.026
    grip_force: 20.0
    pad_friction: 1.0
deposit: suggested
products: [DEVICE]
speed_scale: 0.5
primitives: [pick_and_place]
reach: 0.855
card: >-
  Franka Emika Panda with its own parallel-jaw hand: a 7-joint arm on a fixed base at the
  origin of its base frame, 0.855 m reach, two fingers that open 8 cm. It picks a part by
  lowering the open fingers beside it, across its narrower side, and closing them; it cannot
  hold a part wider than 8 cm across, a flat part, or one without room beside it for the
  fingers. It has no suction cup.
