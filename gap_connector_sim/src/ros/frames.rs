//! The frame tree the sim node broadcasts (REP 103/105, robot_state_publisher style):
//!
//! ```text
//! world ─▶ base_link ─▶ panda_link0 ─▶ panda_link1 … panda_link7 ─▶ panda_link8 ─▶ panda_hand ─▶ panda_hand_tcp
//!   │                                                                   │             ├─▶ panda_leftfinger / panda_rightfinger
//!   │                                                                   └─▶ tool0     └─▶ robot0_eye_in_hand_optical_frame
//!   └─▶ agentview_optical_frame
//! ```
//!
//! Fixed joints (and `world → base_link`, identity: the sim's world frame is the robot base
//! frame) go to `/tf_static`; the revolute and prismatic joints of the URDF go to `/tf` with
//! every joint state. `tool0` is the flange (`panda_link8`, ROS-Industrial convention); camera
//! frames are `<camera>_optical_frame` with the optical axes (z forward, x right, y down).

use gap_core::types::{Quaternion as GapQuaternion, Se3Pose, Vec3};
use gap_msgs::builtin_interfaces::Time;
use gap_msgs::geometry_msgs::{Transform, TransformStamped};
use gap_msgs::std_msgs::Header;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use crate::kinematics::{ArmKinematics, JointKind};
use crate::pose::Pose;

/// The world frame.
pub const WORLD: &str = "world";
/// The robot base frame.
pub const BASE_LINK: &str = "base_link";
/// The flange frame.
pub const TOOL0: &str = "tool0";

/// Name of a camera's optical frame.
pub fn optical_frame(camera: &str) -> String {
    format!("{camera}_optical_frame")
}

/// Converts an isometry to a ROS transform (through gap_core's tested wxyz → xyzw conversion).
pub fn to_transform(iso: &Isometry3<f64>) -> Transform {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Se3Pose { position: Vec3 { x: t.x, y: t.y, z: t.z }, rotation: GapQuaternion { w: q.w, x: q.i, y: q.j, z: q.k } }
        .into()
}

/// An isometry from a sim pose (wxyz).
pub fn pose_iso(p: &Pose) -> Isometry3<f64> {
    let [w, x, y, z] = p.rotation_wxyz;
    Isometry3::from_parts(
        Translation3::new(p.position[0], p.position[1], p.position[2]),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
    )
}

fn stamped(stamp: Time, parent: &str, child: &str, iso: &Isometry3<f64>) -> TransformStamped {
    TransformStamped {
        header: Header::new(stamp, parent),
        child_frame_id: child.to_string(),
        transform: to_transform(iso),
    }
}

/// The moving joints of the URDF and how to turn a joint state into their transforms.
#[derive(Debug, Clone)]
pub struct FrameTree {
    kin: ArmKinematics,
}

impl FrameTree {
    /// From the arm kinematics.
    pub fn new(kin: ArmKinematics) -> Self {
        FrameTree { kin }
    }

    /// `/tf_static`: world → base_link → panda_link0, every fixed URDF joint, tool0, and the
    /// camera optical frames (`cameras`: name, parent frame, parent → optical transform).
    pub fn static_transforms(
        &self,
        stamp: Time,
        cameras: &[(String, String, Isometry3<f64>)],
    ) -> Vec<TransformStamped> {
        let id = Isometry3::identity();
        let mut out = vec![stamped(stamp, WORLD, BASE_LINK, &id)];
        if let Some(root) = self.kin.joints().first().map(|j| j.parent.clone()) {
            out.push(stamped(stamp, BASE_LINK, &root, &id));
        }
        for j in self.kin.joints().iter().filter(|j| j.kind == JointKind::Fixed) {
            out.push(stamped(stamp, &j.parent, &j.child, &j.origin));
        }
        if self.kin.joints().iter().any(|j| j.child == "panda_link8") {
            out.push(stamped(stamp, "panda_link8", TOOL0, &id));
        }
        for (name, parent, iso) in cameras {
            out.push(stamped(stamp, parent, &optical_frame(name), iso));
        }
        out
    }

    /// `/tf`: one transform per revolute/prismatic URDF joint, from a joint state (matched by
    /// name; joints missing from the state are skipped).
    pub fn joint_transforms(&self, stamp: Time, names: &[String], positions: &[f64]) -> Vec<TransformStamped> {
        let mut out = Vec::new();
        for j in self.kin.joints().iter().filter(|j| j.kind != JointKind::Fixed) {
            let Some(q) = names.iter().position(|n| *n == j.name).and_then(|i| positions.get(i)) else {
                continue;
            };
            out.push(stamped(stamp, &j.parent, &j.child, &(j.origin * j.motion(*q))));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::PANDA_HOME;

    #[test]
    fn chained_tf_equals_forward_kinematics() {
        let kin = ArmKinematics::panda().unwrap();
        let tree = FrameTree::new(kin.clone());
        let names: Vec<String> = kin.arm_joint_names();
        let stat = tree.static_transforms(Time::default(), &[]);
        let dynm = tree.joint_transforms(Time::default(), &names, &PANDA_HOME);
        assert_eq!(dynm.len(), 7, "fingers are absent from the state, so only the arm joints");
        let all: Vec<&TransformStamped> = stat.iter().chain(&dynm).collect();
        // Walk world → panda_hand.
        let mut frame = "panda_hand".to_string();
        let mut iso = Isometry3::identity();
        while frame != WORLD {
            let t = all.iter().find(|t| t.child_frame_id == frame).unwrap();
            let r = t.transform.rotation;
            let p = t.transform.translation;
            let step = Isometry3::from_parts(
                Translation3::new(p.x, p.y, p.z),
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
            );
            iso = step * iso;
            frame = t.header.frame_id.clone();
        }
        let fk = kin.fk_hand(&PANDA_HOME);
        assert!((iso.translation.vector - fk.translation.vector).norm() < 1e-9);
        assert!(iso.rotation.angle_to(&fk.rotation) < 1e-9);
        assert!(stat.iter().any(|t| t.child_frame_id == TOOL0 && t.header.frame_id == "panda_link8"));
    }

    #[test]
    fn ros_quaternions_are_xyzw() {
        let iso = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let t = to_transform(&iso);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        assert!((t.rotation.z - s).abs() < 1e-12 && (t.rotation.w - s).abs() < 1e-12 && t.rotation.x == 0.0);
        assert_eq!(t.translation.y, 2.0);
    }
}
