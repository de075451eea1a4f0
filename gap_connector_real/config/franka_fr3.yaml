# Franka Research 3 on franka_ros2 (ros2_control), as brought up by
#   ros2 launch franka_fr3_moveit_config moveit.launch.py robot_ip:=<ip>
# (or franka_bringup with a JointTrajectoryController named fr3_arm_controller).
#
# What the config assumes — check with `ros2 topic list`, `ros2 action list -t`:
# - /joint_states carries fr3_joint1..7 (joint_state_broadcaster, merged by joint_state_publisher
#   with the gripper's fr3_gripper/joint_states, which adds fr3_finger_joint1/2 = width / 2 each).
# - /fr3_arm_controller/follow_joint_trajectory: control_msgs/action/FollowJointTrajectory of a
#   ros2_control JointTrajectoryController over fr3_joint1..7.
# - The gripper is franka_gripper's node `fr3_gripper` (franka_gripper/launch/gripper.launch.py).
#   It offers franka_msgs actions ~/homing, ~/move (width, speed), ~/grasp (width, epsilon, speed,
#   force), a ~/stop service, and ~/gripper_action: control_msgs/action/GripperCommand, the one
#   this connector uses. franka_gripper reads GripperCommand.position as HALF the target width
#   (it multiplies by 2, because MoveIt sends one finger joint): 0.04 opens fully (8 cm), 0.0
#   closes. Opening (target width >= current) runs `move`; closing runs `grasp` with
#   max_effort as the force (N) and a small epsilon, so a grasp that stops on an object can end
#   aborted (the final width is outside the epsilon) — `accept_aborted_close` counts it as
#   closed and the measured width decides (robot.close_gripper returns it; skills check it).
#   If your version names it differently (e.g. /franka_gripper/gripper_action), change `action`.
# - Cameras are not part of franka_ros2: add yours below (e.g. a RealSense on the hand, with
#   its optical frame on tf from a hand-eye calibration, or `mount:` in this file).
#
# Kinematics: urdf/fr3.urdf is written from Franka's published kinematic parameters and FR3
# limits (no download needed). For your exact setup, dump the running robot_description:
#   ros2 param get /robot_state_publisher robot_description --hide-type > fr3_setup.urdf
# and set `urdf: fr3_setup.urdf`.
name: fr3
urdf: urdf/fr3.urdf
base_frame: fr3_link0             # every pose the graph sees is in this frame
ee_frame: fr3_hand                # the flange-mounted Franka Hand; its TCP is 0.1034 m along z,
                                  # which graphs express with tcp_offset (the sim's convention)
arm:
  joints: [fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6, fr3_joint7]
  joint_states_topic: /joint_states
  trajectory_action: /fr3_arm_controller/follow_joint_trajectory
  # Franka's "ready" pose (joint 6 = pi/2 is inside the FR3's 0.5445..4.5169 range).
  home: [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483]
gripper:
  action: /fr3_gripper/gripper_action
  joints: [fr3_finger_joint1, fr3_finger_joint2]
  open_joint_position: 0.04       # m per finger (width / 2)
  closed_joint_position: 0.0
  open_command: 0.04              # half width (see above)
  closed_command: 0.0
  max_effort: 40.0                # grasp force, N (the Franka Hand allows up to 70 N continuous)
  accept_stalled: true
  accept_aborted_close: true
cameras: []
# cameras:
#   - name: wrist
#     image_topic: /camera/camera/color/image_raw
#     depth_topic: /camera/camera/aligned_depth_to_color/image_raw   # 16UC1 mm is converted to m
#     info_topic: /camera/camera/color/camera_info
#     optical_frame: camera_color_optical_frame
#     mount:                                # only if the optical frame is not on tf
#       parent: fr3_hand
#       position: [0.05, 0.0, 0.04]
#       rotation_wxyz: [0.0, 0.7071068, -0.7071068, 0.0]
motion:
  velocity_scaling: 0.2           # of the FR3 limits (2.62 rad/s for joints 1-4): start slow
  max_joint_acceleration: 1.0     # rad/s² (the FR3 allows 10-20; keep margin for payloads)
  max_cartesian_speed: 0.1        # m/s peak for robot.go_to_pose_cartesian
  max_cartesian_angular_speed: 0.5
  min_duration_s: 0.5
  sample_period_s: 0.05
  default_tolerance_rad: 0.01     # the tool spec's 7-DoF default
  goal_time_tolerance_s: 0.5
ik:
  restarts: 8
timeouts:
  server_wait_s: 10.0
  goal_response_s: 3.0
  motion_margin_s: 5.0
  settle_s: 1.5
  gripper_s: 15.0                 # a grasp with homing can take several seconds
  observation_s: 2.0
  state_wait_s: 5.0
