//! The URDF's joints, as the kinematics (and the simulator's scene) use them: kind, links,
//! origin, axis and limits. Links' geometry and inertia are not read.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// URDF joint kinds the kinematics support.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis` (revolute and continuous).
    Revolute,
    /// Translation along `axis`.
    Prismatic,
    /// Rigid.
    Fixed,
}

/// One URDF joint.
#[derive(Debug, Clone)]
pub struct UrdfJoint {
    /// Joint name.
    pub name: String,
    /// Parent link.
    pub parent: String,
    /// Child link.
    pub child: String,
    /// Parent link → child link at zero position.
    pub origin: Isometry3<f64>,
    /// Unit axis in the child frame (zero for fixed joints).
    pub axis: Vector3<f64>,
    /// Kind.
    pub kind: JointKind,
    /// Lower limit (rad or m; `-inf` for continuous joints and for limits with lower ≥ upper).
    pub lower: f64,
    /// Upper limit (`inf` likewise).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s; `inf` when the URDF gives none).
    pub velocity: f64,
}

impl UrdfJoint {
    /// Reads one `urdf-rs` joint; `None` for the kinds not modelled (floating, planar, spherical).
    pub(crate) fn from_urdf(j: &urdf_rs::Joint) -> Option<UrdfJoint> {
        let kind = match j.joint_type {
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            _ => return None,
        };
        let axis = Vector3::from(*j.axis.xyz);
        let axis = if kind == JointKind::Fixed || axis.norm() < 1e-12 { Vector3::zeros() } else { axis.normalize() };
        let continuous = matches!(j.joint_type, urdf_rs::JointType::Continuous);
        let (lower, upper) = if continuous || j.limit.lower >= j.limit.upper {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (j.limit.lower, j.limit.upper)
        };
        Some(UrdfJoint {
            name: j.name.clone(),
            parent: j.parent.link.clone(),
            child: j.child.link.clone(),
            origin: origin_of(&j.origin),
            axis,
            kind,
            lower,
            upper,
            velocity: if j.limit.velocity > 0.0 { j.limit.velocity } else { f64::INFINITY },
        })
    }

    /// The joint's own motion at position `q` (identity for fixed joints).
    pub fn motion(&self, q: f64) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        self.move_frame(&mut t, q);
        t
    }

    /// Applies the joint's motion at `q` on the right of `t` (`t ← t · motion(q)`), rotating
    /// or translating only: the simulator's IK answers depend on this exact arithmetic.
    pub(crate) fn move_frame(&self, t: &mut Isometry3<f64>, q: f64) {
        match self.kind {
            JointKind::Revolute => *t *= UnitQuaternion::from_scaled_axis(self.axis * q),
            JointKind::Prismatic => *t *= Translation3::from(self.axis * q),
            JointKind::Fixed => {}
        }
    }
}

fn origin_of(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *pose.xyz;
    let [r, p, yw] = *pose.rpy;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yw))
}
