# UFactory xArm 7 with a vacuum cup on link_eef, uploaded as a description package: the xArm 7
# of example-robot-data 6.0.0 (its xarm_description, .stl meshes). Its URDF refers to
# package://example-robot-data/robots/xarm_description/..., so the archive holds a folder
# example-robot-data/ with the package.xml and robots/xarm_description/:
#   cd <site-packages>/cmeel.prefix/share && zip -r xarm.zip example-robot-data/package.xml \
#       example-robot-data/robots/xarm_description
#   curl -F template=@xarm7.yaml -F package=@xarm.zip "$URL/api/robots?dry_run=true"
# The first try stood at the origin with the cell's deposit: validation found the deposit
# reachable only with the cup tilted 40 degrees and two far FB corners 3.9-5.8 cm out of
# reach, and advised a deposit of its own and the base 5 cm closer (twice).
name: xarm7
urdf: example-robot-data/robots/xarm_description/urdf/xarm7.urdf
base_pose: {xyz: [0.0, -0.1, 0.0], rpy: [0.0, 0.0, 0.0]}   # 10 cm towards the product
arm_joints: [1, 2, 3, 4, 5, 6, 7]       # joint 0 is world_joint (fixed)
tool_link: 8                            # link_eef, z out of the flange
tool_offset: 0.05
marker_to_base: [-0.4, -0.7, 0.05]      # keeps the marker at (-0.4, -0.8) in the world
home: [0.0, 0.0, 0.0, 1.571, 0.0, 1.571, 0.0]
max_velocity: [3.14, 3.14, 3.14, 3.14, 3.14, 3.14, 3.14]     # rad/s, the URDF's limits
max_acceleration: [10.0, 10.0, 10.0, 10.0, 15.0, 15.0, 15.0]  # rad/s^2
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 0.7
deposit: [0.0, 0.5, 0.35]               # base frame: reached with the cup straight down
card: >-
  UFactory xArm 7: a 7-joint arm on a fixed base at the origin of its base frame, 0.7 m reach,
  with a 5 cm vacuum cup on its flange pointing down. It picks a part by touching the centre
  of its top face and lifting it straight up; it cannot pick a part that something else
  rests on.
