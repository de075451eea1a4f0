//! `trajectory_msgs`: joint trajectories (and the multi-DOF ones FollowJointTrajectory carries).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::geometry_msgs::{Transform, Twist};
use crate::std_msgs::Header;

/// `trajectory_msgs/msg/JointTrajectory`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct JointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<JointTrajectoryPoint>,
}
crate::message!(
    JointTrajectory,
    "trajectory_msgs/msg/JointTrajectory",
    "interfaces/trajectory_msgs/msg/JointTrajectory.msg"
);

/// `trajectory_msgs/msg/JointTrajectoryPoint`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct JointTrajectoryPoint {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub effort: Vec<f64>,
    pub time_from_start: Duration,
}
crate::message!(
    JointTrajectoryPoint,
    "trajectory_msgs/msg/JointTrajectoryPoint",
    "interfaces/trajectory_msgs/msg/JointTrajectoryPoint.msg"
);

/// `trajectory_msgs/msg/MultiDOFJointTrajectory`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct MultiDOFJointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<MultiDOFJointTrajectoryPoint>,
}
crate::message!(
    MultiDOFJointTrajectory,
    "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "interfaces/trajectory_msgs/msg/MultiDOFJointTrajectory.msg"
);

/// `trajectory_msgs/msg/MultiDOFJointTrajectoryPoint`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct MultiDOFJointTrajectoryPoint {
    pub transforms: Vec<Transform>,
    pub velocities: Vec<Twist>,
    pub accelerations: Vec<Twist>,
    pub time_from_start: Duration,
}
crate::message!(
    MultiDOFJointTrajectoryPoint,
    "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint",
    "interfaces/trajectory_msgs/msg/MultiDOFJointTrajectoryPoint.msg"
);
