# The SO-100 desktop arm of example-robot-data 6.0.0 (so_arm_description, urdf/so100.urdf: five
# arm joints and a jaw), with a vacuum cup on its gripper link in place of the jaw; the package
# as shipped. Fourth try: the base turned 90 degrees (not advised: the third dry run found no
# deposit, its advice was generic), so that the product and a deposit behind it lie at the two
# ends of the shoulder pan's +-2 rad; the rest as the third try (the 16 cm pedestal, as advised).
name: so100
urdf: example-robot-data/robots/so_arm_description/urdf/so100.urdf
base_pose: {xyz: [0.0, -0.3, 0.164], rpy: [0.0, 0.0, 1.5708]}
arm_joints: [shoulder_pan, shoulder_lift, elbow_flex, wrist_flex, wrist_roll]
fixed_joints: {gripper: 0.0}
tool: {mount: gripper, rpy: [1.5708, 0.0, 0.0], length: 0.03}
product_origin: suggested
deposit: suggested
tray_size: 0.15
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.35
card: >-
  SO-100: a 5-joint desktop arm on a fixed base at the origin of its base frame, 0.35 m reach,
  with a 3 cm vacuum cup on its gripper pointing down. It picks a part by touching the centre
  of its top face and lifting it straight up; it cannot pick a part that something else rests
  on.
