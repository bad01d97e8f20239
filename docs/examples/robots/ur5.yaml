# Universal Robots UR5 with a vacuum cup on tool0, uploaded as a description package: the UR5
# of example-robot-data 6.0.0 (its ur_description: .dae visuals, .stl collisions). Its URDF
# refers to package://example-robot-data/robots/ur_description/..., so the archive holds a
# folder example-robot-data/ with the package.xml and robots/ur_description/ (docs/robots.md):
#   cd <site-packages>/cmeel.prefix/share && zip -r erd.zip example-robot-data/package.xml \
#       example-robot-data/robots/ur_description
#   curl -F template=@ur5.yaml -F package=@erd.zip "$URL/api/robots?dry_run=true"
# Joint indices are pybullet's (getJointInfo): 0 is the fixed world joint, 8 ends at tool0.
name: ur5
urdf: example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
# The first try copied the UR10's layout (base at y = 0.1, home facing +x): validation found
# four far FB corners failing, two out of reach (5 cm closer, it said), one with the upper arm
# in the table at the approach ("try home: [-2.106, ...]", turned to face the product) and
# one whose lift pushed the forearm into the support block. Following it: the base 5 cm
# closer and the home it gave; every check passes.
base_pose: {xyz: [0.0, 0.05, 0.0], rpy: [0.0, 0.0, 0.0]}
arm_joints: [1, 2, 3, 4, 5, 6]          # joint 0 is world_joint (fixed)
tool_link: 8                            # tool0, the flange, z outwards
tool_offset: 0.05
marker_to_base: [-0.4, -0.85, 0.02]     # the marker where the Panda's lies, in the image
# Turned to face the product (validation's suggestion): IK from here finds clear postures.
home: [-2.106, -1.571, 1.571, -1.571, -1.571, 0.0]
max_velocity: [3.15, 3.15, 3.15, 3.2, 3.2, 3.2]              # rad/s, the URDF's limits
max_acceleration: [8.0, 8.0, 10.0, 15.0, 15.0, 15.0]         # rad/s^2
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.85
card: >-
  Universal Robots UR5: a 6-joint arm on a fixed base at the origin of its base frame, 0.85 m
  reach, with a 5 cm vacuum cup on its flange pointing down. Its shoulder is offset 14 cm to
  the side of the base axis. It picks a part by touching the centre of its top face and
  lifting it straight up; it cannot pick a part that something else rests on.
