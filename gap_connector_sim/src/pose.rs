//! Poses in the graph's convention: position in metres, quaternion **w, x, y, z**.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::error::{Result, SimError};

/// A rigid transform, position in metres and a unit quaternion in **wxyz** (scalar first) order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position `[x, y, z]` in metres.
    pub position: [f64; 3],
    /// Orientation `[w, x, y, z]`.
    pub rotation_wxyz: [f64; 4],
}

impl Pose {
    /// Identity transform.
    pub const IDENTITY: Pose = Pose { position: [0.0; 3], rotation_wxyz: [1.0, 0.0, 0.0, 0.0] };

    /// Build from position and wxyz quaternion.
    pub fn new(position: [f64; 3], rotation_wxyz: [f64; 4]) -> Self {
        Self { position, rotation_wxyz }
    }

    /// Converts to an isometry, normalising the quaternion; NaN or zero quaternions are rejected.
    pub fn to_isometry(&self) -> Result<Isometry3<f64>> {
        let [w, x, y, z] = self.rotation_wxyz;
        let q = Quaternion::new(w, x, y, z);
        let n = q.norm();
        if !n.is_finite() || n < 1e-9 || self.position.iter().any(|v| !v.is_finite()) {
            return Err(SimError::InvalidArgument {
                name: "pose",
                detail: format!("non-finite position or zero quaternion: {self:?}"),
            });
        }
        Ok(Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            UnitQuaternion::from_quaternion(q),
        ))
    }

    /// Converts from an isometry.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let q = iso.rotation.quaternion();
        let t = iso.translation.vector;
        Self { position: [t.x, t.y, t.z], rotation_wxyz: [q.w, q.i, q.j, q.k] }
    }

    /// Position as a nalgebra vector.
    pub fn translation(&self) -> Vector3<f64> {
        Vector3::new(self.position[0], self.position[1], self.position[2])
    }
}
