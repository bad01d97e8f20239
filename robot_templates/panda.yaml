# Franka Emika Panda with a vacuum cup on the hand (pybullet_data model).
name: panda
urdf: franka_panda/panda.urdf          # relative to pybullet_data, or to robot_templates/urdf/
base_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}   # in the world (table-top) frame
arm_joints: [0, 1, 2, 3, 4, 5, 6]
fixed_joints: {9: 0.0, 10: 0.0}         # fingers closed, out of the cup's way
tool_link: 11                           # panda_grasptarget
tool_offset: 0.04                       # vacuum cup length along the tool z axis, metres
# Add to a point in the ArUco marker frame to get it in the base frame (paper Table 4);
# z is the tool height above the detected surface at which the pick starts.
marker_to_base: [-0.4, -0.8, 0.05]
home: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
max_velocity: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]        # rad/s
max_acceleration: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]         # rad/s^2
speed_scale: 0.5                        # cobot speed: fraction of the limits above
primitives: [pick_and_place, drag]
reach: 0.855
# Its own deposit (base frame), 10 cm nearer and 10 cm lower than the cell's (0, 0.7, 0.5): there
# the cup reached only tilted 20 degrees, and parts released from a tilted cup landed 1-3 cm off.
deposit: [0.0, 0.6, 0.4]
# The cameras render its collision meshes: ~9 MB of visual OBJ cost ~20 ms a frame.
sim_visuals: collision
card: >-
  Franka Emika Panda: a 7-joint redundant arm on a fixed base at the origin of its base frame,
  0.855 m reach, with a 4 cm vacuum cup pointing down from the hand. It picks a part by
  touching the centre of its top face and lifting it straight up; it cannot pick a part that
  something else rests on, and it reaches farther with the cup low than high.
