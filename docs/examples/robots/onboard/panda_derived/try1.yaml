# Franka Emika Panda of example-robot-data 6.0.0 (its panda_description, with the Franka hand),
# a vacuum cup in place of the fingers; the package as shipped. The first try of panda_erd with
# the tool frame left to the dry run (rpy and xyz suggested): where panda_erd took a second try
# to mount the cup 2.2 cm out past the hand, as tool_clear advised, this one derives it.
name: panda_derived
urdf: example-robot-data/robots/panda_description/urdf/panda.urdf
arm_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
             panda_joint6, panda_joint7]
tool: {mount: panda_hand, rpy: suggested, xyz: suggested, length: 0.05,
       drop: [panda_leftfinger, panda_rightfinger]}
deposit: suggested
products: [SB, DB, FB]
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.855
card: >-
  Franka Emika Panda: a 7-joint redundant arm on a fixed base at the origin of its base frame,
  0.855 m reach, with a 5 cm vacuum cup on its hand (the fingers removed) pointing down. It
  picks a part by touching the centre of its top face and lifting it straight up; it cannot
  pick a part that something else rests on.
