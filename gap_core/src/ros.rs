//! Conversions between gap's data vocabulary and the ROS 2 message types of `gap_msgs`.
//!
//! The one place where quaternion order flips: ROS messages carry **x, y, z, w**, graphs
//! **w, x, y, z**. Every ROS boundary (the sim node, the real connector, the recorder) converts
//! through these `From` impls.

use gap_msgs::geometry_msgs as ros;

use crate::types;

impl From<types::Quaternion> for ros::Quaternion {
    /// gap `w,x,y,z` → ROS `x,y,z,w`.
    fn from(q: types::Quaternion) -> Self {
        ros::Quaternion { x: q.x, y: q.y, z: q.z, w: q.w }
    }
}

impl From<ros::Quaternion> for types::Quaternion {
    /// ROS `x,y,z,w` → gap `w,x,y,z`.
    fn from(q: ros::Quaternion) -> Self {
        types::Quaternion::from_xyzw([q.x, q.y, q.z, q.w])
    }
}

impl From<types::Vec3> for ros::Point {
    fn from(v: types::Vec3) -> Self {
        ros::Point { x: v.x, y: v.y, z: v.z }
    }
}

impl From<ros::Point> for types::Vec3 {
    fn from(p: ros::Point) -> Self {
        types::Vec3 { x: p.x, y: p.y, z: p.z }
    }
}

impl From<types::Vec3> for ros::Vector3 {
    fn from(v: types::Vec3) -> Self {
        ros::Vector3 { x: v.x, y: v.y, z: v.z }
    }
}

impl From<ros::Vector3> for types::Vec3 {
    fn from(p: ros::Vector3) -> Self {
        types::Vec3 { x: p.x, y: p.y, z: p.z }
    }
}

impl From<types::Se3Pose> for ros::Pose {
    fn from(p: types::Se3Pose) -> Self {
        ros::Pose { position: p.position.into(), orientation: p.rotation.into() }
    }
}

impl From<ros::Pose> for types::Se3Pose {
    fn from(p: ros::Pose) -> Self {
        types::Se3Pose { position: p.position.into(), rotation: p.orientation.into() }
    }
}

impl From<types::Se3Pose> for ros::Transform {
    fn from(p: types::Se3Pose) -> Self {
        ros::Transform { translation: p.position.into(), rotation: p.rotation.into() }
    }
}

impl From<ros::Transform> for types::Se3Pose {
    fn from(t: ros::Transform) -> Self {
        types::Se3Pose { position: t.translation.into(), rotation: t.rotation.into() }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn quaternion_order_converts_between_ros_xyzw_and_gap_wxyz() {
        use crate::types::{Quaternion as GapQ, Se3Pose, Vec3};
        use gap_msgs::geometry_msgs::{Pose, Quaternion as RosQ, Transform};
        // 90° about z: ROS (x, y, z, w) = (0, 0, s, s); gap (w, x, y, z) = (s, 0, 0, s).
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let gap = GapQ { w: s, x: 0.1, y: 0.2, z: s };
        let ros: RosQ = gap.into();
        assert_eq!(ros, RosQ { x: 0.1, y: 0.2, z: s, w: s });
        assert_eq!(GapQ::from(ros), gap);
        // Field order on the wire is x, y, z, w.
        let json = serde_json::to_value(ros).unwrap();
        assert_eq!(json.as_object().unwrap().keys().collect::<Vec<_>>(), ["x", "y", "z", "w"]);
        // The identity is the default on both sides.
        assert_eq!(GapQ::from(RosQ::default()), GapQ::default());
        let pose = Se3Pose { position: Vec3 { x: 1.0, y: 2.0, z: 3.0 }, rotation: gap };
        let ros_pose: Pose = pose.into();
        assert_eq!((ros_pose.position.x, ros_pose.position.z, ros_pose.orientation.w), (1.0, 3.0, s));
        assert_eq!(Se3Pose::from(ros_pose), pose);
        let t: Transform = pose.into();
        assert_eq!(Se3Pose::from(t), pose);
    }
}
