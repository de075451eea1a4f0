//! `geometry_msgs`: points, vectors, quaternions, poses, transforms, twists.
//!
//! ROS quaternions are **x, y, z, w**; gap's (`gap_core::types::Quaternion`) are
//! **w, x, y, z**; `gap_core::ros` converts between them.

use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;

/// `geometry_msgs/msg/Point`
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
crate::message!(Point, "geometry_msgs/msg/Point", "interfaces/geometry_msgs/msg/Point.msg");

/// `geometry_msgs/msg/Vector3`
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
crate::message!(Vector3, "geometry_msgs/msg/Vector3", "interfaces/geometry_msgs/msg/Vector3.msg");

/// `geometry_msgs/msg/Quaternion`, field order **x, y, z, w**. `Default` is the identity
/// (`w = 1`), as the `.msg` defaults say.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}
crate::message!(Quaternion, "geometry_msgs/msg/Quaternion", "interfaces/geometry_msgs/msg/Quaternion.msg");

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

/// `geometry_msgs/msg/Pose`
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}
crate::message!(Pose, "geometry_msgs/msg/Pose", "interfaces/geometry_msgs/msg/Pose.msg");

/// `geometry_msgs/msg/PoseStamped`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}
crate::message!(PoseStamped, "geometry_msgs/msg/PoseStamped", "interfaces/geometry_msgs/msg/PoseStamped.msg");

/// `geometry_msgs/msg/Transform`
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}
crate::message!(Transform, "geometry_msgs/msg/Transform", "interfaces/geometry_msgs/msg/Transform.msg");

/// `geometry_msgs/msg/TransformStamped`: `transform` maps `child_frame_id` into
/// `header.frame_id`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}
crate::message!(
    TransformStamped,
    "geometry_msgs/msg/TransformStamped",
    "interfaces/geometry_msgs/msg/TransformStamped.msg"
);

/// `geometry_msgs/msg/Twist`
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}
crate::message!(Twist, "geometry_msgs/msg/Twist", "interfaces/geometry_msgs/msg/Twist.msg");
