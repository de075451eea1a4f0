# gap_connector_real driving gap_connector_sim's `sim_node` as its ROS 2 driver — the setup the
# connector's tests use (and a working example of every key).
#
#   sim_node -p serve_tools:=[sim,perception]        # the driver (+ sim.*/perception.* tools)
#   real_connector_node --config gap_connector_real/config/sim_panda.yaml   # robot.* over CallTool
#
# Names are sim_node's defaults (gap_connector_sim::ros): 9 joints on /joint_states, the arm
# controller `panda_arm_controller`, the gripper controller `panda_hand_controller` (its
# GripperCommand.position is the finger joint position, half the opening: `gripper_position:
# half_width`), two cameras with `<camera>_optical_frame` frames on /tf_static.
name: sim_panda
urdf: urdf/sim_panda.urdf          # the sim's own URDF (same joint origins as its MuJoCo bodies)
base_frame: panda_link0            # = the sim's world frame (world → base_link → panda_link0 are identities)
ee_frame: panda_hand               # what the sim's robot.get_ee_pose reports
arm:
  joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  joint_states_topic: /joint_states
  trajectory_action: /panda_arm_controller/follow_joint_trajectory
  # Franka's "ready" pose, the sim's home.
  home: [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483]
gripper:
  action: /panda_hand_controller/gripper_cmd
  joints: [panda_finger_joint1, panda_finger_joint2]
  open_joint_position: 0.04        # m per finger
  closed_joint_position: 0.0
  open_command: 0.04               # half_width: the finger joint position
  closed_command: 0.0
  max_effort: 20.0                 # ignored by sim_node
  accept_stalled: true             # closing on an object stalls; sim_node then succeeds anyway
cameras:
  - name: agentview
    image_topic: /agentview/image_raw
    depth_topic: /agentview/depth/image_raw
    info_topic: /agentview/camera_info
    optical_frame: agentview_optical_frame
  - name: robot0_eye_in_hand
    image_topic: /robot0_eye_in_hand/image_raw
    depth_topic: /robot0_eye_in_hand/depth/image_raw
    info_topic: /robot0_eye_in_hand/camera_info
    optical_frame: robot0_eye_in_hand_optical_frame
motion:
  velocity_scaling: 0.5            # of the URDF's velocity limits (2.175 / 2.61 rad/s)
  max_joint_acceleration: 3.0      # rad/s²
  max_cartesian_speed: 0.2         # m/s peak
  goal_time_tolerance_s: 1.0
timeouts:
  server_wait_s: 30.0              # sim_node takes a few seconds to build its scene
  state_wait_s: 30.0
