//! The data vocabulary shared by connectors, skills and scripts, and the registry of type names
//! that subgraph `inputs` declare (workflow spec §8).
//!
//! Poses are `{position: {x, y, z}, rotation: {w, x, y, z}}` with **scalar-first** quaternions,
//! in the world frame unless a name says otherwise. ROS messages use x,y,z,w; every conversion
//! goes through [`Quaternion::from_xyzw`] / [`Quaternion::to_xyzw`].

use crate::value::{Value, ValueMap};

/// Type names a subgraph input may declare.
pub const TYPE_NAMES: [&str; 28] = [
    "Vec3",
    "Quaternion",
    "Se3Pose",
    "OrientedBoundingBox",
    "BoundingBox2D",
    "CameraFrame",
    "Mask",
    "PointCloud",
    "JointState",
    "Trajectory",
    "GripperState",
    "ArmState",
    "Observation",
    "CollisionMesh",
    "WorldConfig",
    "GraspCandidates",
    "FunctionalFeature",
    "SceneEntity",
    "SceneFeature",
    "ArticulationState",
    "ConditionResult",
    "CollisionSphere",
    "AttachedObject",
    "PoseWaypoint",
    "PoseSequence",
    "Centerline",
    "Any",
    "dict",
];

/// Scalar and container names also accepted (`str`, `float`, `list[Vec3]` ...).
const BUILTIN_NAMES: [&str; 8] = ["str", "int", "float", "bool", "list", "string", "number", "None"];

/// Whether a declared input type name resolves. Names ending in `ObservationStream` skip the
/// check; `list[T]`, `Optional[T]` and `T | None` resolve when their parts do.
pub fn is_known_type(name: &str) -> bool {
    let name = name.trim();
    if name.ends_with("ObservationStream") {
        return true;
    }
    if let Some(inner) = name.strip_suffix(']').and_then(|n| n.split_once('[')) {
        return is_known_type(inner.0) && inner.1.split(',').all(is_known_type);
    }
    if name.contains('|') {
        return name.split('|').all(is_known_type);
    }
    matches!(name, "Optional" | "List" | "Dict" | "dict" | "list" | "tuple")
        || TYPE_NAMES.contains(&name)
        || BUILTIN_NAMES.contains(&name)
}

/// A point or direction in metres.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// A unit quaternion, scalar first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quaternion {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { w: 1.0, x: 0.0, y: 0.0, z: 0.0 }
    }
}

impl Quaternion {
    /// From ROS order `[x, y, z, w]`.
    pub fn from_xyzw(q: [f64; 4]) -> Self {
        Quaternion { x: q[0], y: q[1], z: q[2], w: q[3] }
    }

    /// To ROS order `[x, y, z, w]`.
    pub fn to_xyzw(self) -> [f64; 4] {
        [self.x, self.y, self.z, self.w]
    }

    pub fn to_wxyz(self) -> [f64; 4] {
        [self.w, self.x, self.y, self.z]
    }
}

/// A rigid transform: position in metres, rotation scalar-first.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Se3Pose {
    pub position: Vec3,
    pub rotation: Quaternion,
}

fn num(map: &ValueMap, key: &str) -> Option<f64> {
    map.get(key).and_then(Value::as_f64)
}

impl Vec3 {
    pub fn to_value(self) -> Value {
        Value::map([("x", self.x.into()), ("y", self.y.into()), ("z", self.z.into())])
    }

    /// From `{x, y, z}` or `[x, y, z]`.
    pub fn from_value(v: &Value) -> Option<Self> {
        if let Some(m) = v.as_map() {
            return Some(Vec3 { x: num(m, "x")?, y: num(m, "y")?, z: num(m, "z")? });
        }
        match v.to_f64_vec()?.as_slice() {
            [x, y, z] => Some(Vec3 { x: *x, y: *y, z: *z }),
            _ => None,
        }
    }
}

impl Quaternion {
    pub fn to_value(self) -> Value {
        Value::map([("w", self.w.into()), ("x", self.x.into()), ("y", self.y.into()), ("z", self.z.into())])
    }

    /// From `{w, x, y, z}` or `[w, x, y, z]`.
    pub fn from_value(v: &Value) -> Option<Self> {
        if let Some(m) = v.as_map() {
            return Some(Quaternion { w: num(m, "w")?, x: num(m, "x")?, y: num(m, "y")?, z: num(m, "z")? });
        }
        match v.to_f64_vec()?.as_slice() {
            [w, x, y, z] => Some(Quaternion { w: *w, x: *x, y: *y, z: *z }),
            _ => None,
        }
    }
}

impl Se3Pose {
    pub fn to_value(self) -> Value {
        Value::map([("position", self.position.to_value()), ("rotation", self.rotation.to_value())])
    }

    /// From `{position, rotation}` (also accepts `{pose: {...}}` as tools return it).
    pub fn from_value(v: &Value) -> Option<Self> {
        if let Some(inner) = v.get("pose") {
            return Se3Pose::from_value(inner);
        }
        Some(Se3Pose {
            position: Vec3::from_value(v.get("position")?)?,
            rotation: Quaternion::from_value(v.get("rotation").or_else(|| v.get("orientation"))?)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_order_conversions_round_trip() {
        let q = Quaternion { w: 0.5, x: 0.1, y: 0.2, z: 0.3 };
        assert_eq!(q.to_xyzw(), [0.1, 0.2, 0.3, 0.5]);
        assert_eq!(Quaternion::from_xyzw(q.to_xyzw()), q);
        assert_eq!(q.to_wxyz(), [0.5, 0.1, 0.2, 0.3]);
    }

    #[test]
    fn pose_value_round_trip() {
        let p = Se3Pose { position: Vec3 { x: 1.0, y: 2.0, z: 3.0 }, rotation: Quaternion::default() };
        assert_eq!(Se3Pose::from_value(&p.to_value()), Some(p));
        let wrapped = Value::map([("pose", p.to_value())]);
        assert_eq!(Se3Pose::from_value(&wrapped), Some(p));
    }

    #[test]
    fn type_names_resolve() {
        for t in ["OrientedBoundingBox", "list[Vec3]", "Optional[Se3Pose]", "str", "ObservationStream", "Any"] {
            assert!(is_known_type(t), "{t}");
        }
        assert!(!is_known_type("Banana"));
        assert!(!is_known_type("list[Banana]"));
    }
}
