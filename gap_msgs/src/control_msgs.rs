//! `control_msgs` (Jazzy layout, as ros2_control's controllers serve them): the
//! FollowJointTrajectory and GripperCommand actions and the messages they use.
//!
//! The action marker types are in [`action`] (`control_msgs::action::GripperCommand`), because
//! `GripperCommand` is also the name of a message.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::std_msgs::Header;
use crate::trajectory_msgs::{
    JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint,
};

/// `control_msgs/msg/JointTolerance`: 0 = unspecified (server default), -1 = no limit.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct JointTolerance {
    pub name: String,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}
crate::message!(JointTolerance, "control_msgs/msg/JointTolerance", "interfaces/control_msgs/msg/JointTolerance.msg");

/// `control_msgs/msg/JointComponentTolerance`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct JointComponentTolerance {
    pub joint_name: String,
    pub component: u16,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}
crate::message!(
    JointComponentTolerance,
    "control_msgs/msg/JointComponentTolerance",
    "interfaces/control_msgs/msg/JointComponentTolerance.msg"
);

impl JointComponentTolerance {
    pub const X_AXIS: u16 = 1;
    pub const Y_AXIS: u16 = 2;
    pub const Z_AXIS: u16 = 3;
    pub const TRANSLATION: u16 = 4;
    pub const ROTATION: u16 = 5;
}

/// `control_msgs/msg/GripperCommand`
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct GripperCommand {
    /// Gripper gap in metres (some drivers use half the finger width).
    pub position: f64,
    pub max_effort: f64,
}
crate::message!(GripperCommand, "control_msgs/msg/GripperCommand", "interfaces/control_msgs/msg/GripperCommand.msg");

/// Goal of `control_msgs/action/FollowJointTrajectory`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct FollowJointTrajectoryGoal {
    pub trajectory: JointTrajectory,
    pub multi_dof_trajectory: MultiDOFJointTrajectory,
    pub path_tolerance: Vec<JointTolerance>,
    pub component_path_tolerance: Vec<JointComponentTolerance>,
    pub goal_tolerance: Vec<JointTolerance>,
    pub component_goal_tolerance: Vec<JointComponentTolerance>,
    pub goal_time_tolerance: Duration,
}

/// Result of `control_msgs/action/FollowJointTrajectory`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct FollowJointTrajectoryResult {
    pub error_code: i32,
    pub error_string: String,
}

impl FollowJointTrajectoryResult {
    pub const SUCCESSFUL: i32 = 0;
    pub const INVALID_GOAL: i32 = -1;
    pub const INVALID_JOINTS: i32 = -2;
    pub const OLD_HEADER_TIMESTAMP: i32 = -3;
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;
}

/// Feedback of `control_msgs/action/FollowJointTrajectory`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct FollowJointTrajectoryFeedback {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub desired: JointTrajectoryPoint,
    pub actual: JointTrajectoryPoint,
    pub error: JointTrajectoryPoint,
    pub multi_dof_joint_names: Vec<String>,
    pub multi_dof_desired: MultiDOFJointTrajectoryPoint,
    pub multi_dof_actual: MultiDOFJointTrajectoryPoint,
    pub multi_dof_error: MultiDOFJointTrajectoryPoint,
}

/// Goal of `control_msgs/action/GripperCommand`.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct GripperCommandGoal {
    pub command: GripperCommand,
}

/// Result of `control_msgs/action/GripperCommand`.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct GripperCommandResult {
    pub position: f64,
    pub effort: f64,
    pub stalled: bool,
    pub reached_goal: bool,
}

/// Feedback of `control_msgs/action/GripperCommand`.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct GripperCommandFeedback {
    pub position: f64,
    pub effort: f64,
    pub stalled: bool,
    pub reached_goal: bool,
}

/// The action types (markers implementing [`crate::Action`]).
pub mod action {
    pub use super::{
        FollowJointTrajectoryFeedback, FollowJointTrajectoryGoal, FollowJointTrajectoryResult, GripperCommandFeedback,
        GripperCommandGoal, GripperCommandResult,
    };

    /// `control_msgs/action/FollowJointTrajectory`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct FollowJointTrajectory;
    crate::action!(
        FollowJointTrajectory,
        FollowJointTrajectoryGoal,
        FollowJointTrajectoryResult,
        FollowJointTrajectoryFeedback,
        "control_msgs/action/FollowJointTrajectory",
        "interfaces/control_msgs/action/FollowJointTrajectory.action"
    );

    /// `control_msgs/action/GripperCommand`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct GripperCommand;
    crate::action!(
        GripperCommand,
        GripperCommandGoal,
        GripperCommandResult,
        GripperCommandFeedback,
        "control_msgs/action/GripperCommand",
        "interfaces/control_msgs/action/GripperCommand.action"
    );
}
