//! `gap_connector_sim`: the embedded MuJoCo tabletop simulator of gap.
//!
//! A Franka Panda-class arm (real Panda kinematics from `assets/panda.urdf`, primitive geometry,
//! gravity-compensated joint servos and a parallel gripper) stands at a table with a basket and
//! ten grocery objects. Seeded task families (`tabletop/pick_place`, `tabletop/posvar`,
//! `tabletop/distractors`, `tabletop/basket_swap`, and `tabletop/clean_table` with three objects
//! that all go into the basket) place the objects; two cameras
//! (`agentview`, `robot0_eye_in_hand`) render RGB, depth and segmentation offscreen on EGL.
//!
//! The main type is [`Sim`]:
//! - [`Sim::reset`] loads a task deterministically;
//! - motion: [`Sim::move_to_joints`], [`Sim::go_to_pose`], [`Sim::go_to_pose_cartesian`],
//!   [`Sim::execute_trajectory`], [`Sim::go_home`], [`Sim::open_gripper`],
//!   [`Sim::close_gripper`], [`Sim::step`], [`Sim::apply_policy_action`] (20 Hz OSC_POSE);
//! - state: [`Sim::joint_state`], [`Sim::ee_pose`], [`Sim::gripper_fraction`],
//!   [`Sim::camera_pose`], [`Sim::intrinsics`], [`Sim::render`];
//! - ground truth: [`Sim::world_snapshot`] (bodies, AABBs, contacts, basket cavity) and
//!   [`Sim::check_success`]; video via [`Sim::enable_video`] / [`Sim::save_video`].
//!
//! How it fits: [`SimConnector`] runs a [`Sim`] on its own thread and registers its operations
//! as the reserved `robot.*` / `sim.*` tools of gap_core's `ToolRegistry` ([`connector`],
//! [`tools`]), plus the camera-based `perception.locate_object` ([`perception`]); its
//! [`SimConnector::world_source`] feeds checkpoints ([`world_view`]). The executor never depends
//! on this crate. [`kinematics`] is the Panda's 7-joint chain on `gap_kinematics` (URDF FK/IK,
//! shared with the real connector).
//!
//! Recording: [`Sim::set_recording`] (or [`SimConnector::attach_recording`], or the world
//! source's `attach_sink`) sends every control step's joint states, tf, applied action and
//! camera frames to a `gap_core::recording::MessageSink` ([`recording`]).
//!
//! As a ROS 2 driver: [`ros::run_driver`] (binary `sim_node`) publishes `/joint_states`, camera
//! images, `/tf`, `/clock` and serves FollowJointTrajectory / GripperCommand like ros2_control.
//!
//! Conventions: SI units, radians, world frame = robot base frame (z up, table top at z = 0),
//! quaternions **wxyz**, camera poses camera-to-world in the OpenCV optical convention.
//! Needs libmujoco 3.17.0 from `scripts/setup_mujoco.sh`.
#![deny(missing_docs)]

mod attach;
pub mod camera;
pub mod connector;
pub mod control;
pub mod error;
pub mod kinematics;
pub mod perception;
pub mod pose;
pub mod recording;
pub mod ros;
pub mod scene;
pub mod sim;
pub mod task;
pub mod tools;
mod values;
pub mod world;
pub mod world_view;

pub use attach::attach;
pub use camera::{CameraFrame, RenderRequest, VideoReport};
pub use connector::{SimConnector, SimSpec, TaskInfo, wait_for_simulators};
pub use control::{MotionOutcome, StepOutcome};
pub use error::{Result, SimError};
pub use kinematics::{ArmJoints, ArmKinematics, IkOptions, IkSolution};
pub use pose::Pose;
pub use recording::RecordingOptions;
pub use sim::{Interrupt, JointState, Sim, SimConfig};
pub use task::{TaskFamily, TaskSpec};
pub use world::{Aabb, BodyState, Contact, Region, RobotState, SuccessReport, WorldSnapshot};
