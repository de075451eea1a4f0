//! A small tf buffer: the latest transform of every frame from `/tf` and `/tf_static`, and
//! lookups between two frames of the tree.
//!
//! It keeps no history (lookups use the newest transforms), which is what the connector needs:
//! camera mounts are static, and the arm's own links come from its URDF and joint state rather
//! than from `/tf` (see [`crate::connector`]). ROS messages carry quaternions **x, y, z, w**;
//! the conversion goes through gap_core's tested `From` impls.

use std::collections::HashMap;

use gap_core::types::Se3Pose;
use gap_msgs::geometry_msgs::TransformStamped;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// An isometry from a ROS transform (quaternion normalised; a zero quaternion is the identity).
pub fn iso_from_transform(t: &gap_msgs::geometry_msgs::Transform) -> Isometry3<f64> {
    let p = Se3Pose::from(*t);
    let q = Quaternion::new(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z);
    let rot = if q.norm() > 1e-12 { UnitQuaternion::from_quaternion(q) } else { UnitQuaternion::identity() };
    Isometry3::from_parts(Translation3::new(p.position.x, p.position.y, p.position.z), rot)
}

/// The newest transform of each child frame.
#[derive(Debug, Default, Clone)]
pub struct TfBuffer {
    /// child → (parent, parent → child).
    edges: HashMap<String, (String, Isometry3<f64>)>,
}

fn strip(frame: &str) -> &str {
    frame.trim_start_matches('/')
}

impl TfBuffer {
    /// Stores the transforms of one `TFMessage`.
    pub fn insert(&mut self, transforms: &[TransformStamped]) {
        for t in transforms {
            let child = strip(&t.child_frame_id).to_string();
            let parent = strip(&t.header.frame_id).to_string();
            if child.is_empty() || parent.is_empty() || child == parent {
                continue;
            }
            self.edges.insert(child, (parent, iso_from_transform(&t.transform)));
        }
    }

    /// Stores one transform `parent → child`.
    pub fn set(&mut self, parent: &str, child: &str, iso: Isometry3<f64>) {
        self.edges.insert(strip(child).to_string(), (strip(parent).to_string(), iso));
    }

    /// The parent of a frame.
    pub fn parent(&self, frame: &str) -> Option<&str> {
        self.edges.get(strip(frame)).map(|(p, _)| p.as_str())
    }

    /// Whether any transform names the frame.
    pub fn knows(&self, frame: &str) -> bool {
        let f = strip(frame);
        self.edges.contains_key(f) || self.edges.values().any(|(p, _)| p == f)
    }

    /// `frame`'s chain to its root: (frame, root → frame) for every ancestor, nearest first.
    fn to_root(&self, frame: &str) -> Vec<(String, Isometry3<f64>)> {
        let mut out = vec![(frame.to_string(), Isometry3::identity())];
        let mut cur = frame.to_string();
        let mut acc = Isometry3::identity();
        while let Some((parent, iso)) = self.edges.get(&cur) {
            if out.len() > self.edges.len() + 1 {
                break; // a cycle in bad data
            }
            acc = iso * acc;
            out.push((parent.clone(), acc));
            cur = parent.clone();
        }
        // out[i].1 is ancestor_i → frame; keep that meaning.
        out
    }

    /// `target → source`: the pose of `source` in `target` (tf2's `lookupTransform(target,
    /// source)`), through their nearest common ancestor. `None` if they are not connected.
    pub fn lookup(&self, target: &str, source: &str) -> Option<Isometry3<f64>> {
        let (target, source) = (strip(target), strip(source));
        if target == source {
            return Some(Isometry3::identity());
        }
        let up_source = self.to_root(source);
        let up_target = self.to_root(target);
        for (anc, anc_to_source) in &up_source {
            if let Some((_, anc_to_target)) = up_target.iter().find(|(f, _)| f == anc) {
                return Some(anc_to_target.inverse() * anc_to_source);
            }
        }
        None
    }

    /// Walks up from `frame` until `stop` says yes: returns (that ancestor, ancestor → frame).
    pub fn up_to(&self, frame: &str, stop: impl Fn(&str) -> bool) -> Option<(String, Isometry3<f64>)> {
        self.to_root(strip(frame)).into_iter().find(|(f, _)| stop(f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gap_msgs::geometry_msgs::{Quaternion as RosQ, Transform, Vector3 as RosV};
    use gap_msgs::std_msgs::Header;
    use nalgebra::Vector3;

    fn ts(parent: &str, child: &str, xyz: [f64; 3], yaw: f64) -> TransformStamped {
        TransformStamped {
            header: Header::new(Default::default(), parent),
            child_frame_id: child.into(),
            transform: Transform {
                translation: RosV { x: xyz[0], y: xyz[1], z: xyz[2] },
                // ROS order x, y, z, w.
                rotation: RosQ { x: 0.0, y: 0.0, z: (yaw / 2.0).sin(), w: (yaw / 2.0).cos() },
            },
        }
    }

    #[test]
    fn lookups_go_through_the_common_ancestor() {
        let mut tf = TfBuffer::default();
        let half_pi = std::f64::consts::FRAC_PI_2;
        tf.insert(&[
            ts("world", "base_link", [1.0, 0.0, 0.0], 0.0),
            ts("base_link", "link0", [0.0, 0.0, 0.5], half_pi),
            ts("/world", "cam_optical", [0.0, 2.0, 1.0], 0.0),
        ]);
        let p = tf.lookup("link0", "cam_optical").unwrap();
        // cam in world (0,2,1); link0 in world (1,0,0.5) rotated 90° about z.
        let in_world = Vector3::new(-1.0, 2.0, 0.5);
        let expect = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -half_pi) * in_world;
        assert!((p.translation.vector - expect).norm() < 1e-12, "{p:?}");
        assert!(tf.lookup("world", "world").is_some());
        assert!(tf.lookup("world", "nowhere").is_none());
        assert_eq!(tf.parent("link0"), Some("base_link"));
        assert!(tf.knows("world") && !tf.knows("nowhere"));
        let (anc, up) = tf.up_to("link0", |f| f == "world").unwrap();
        assert_eq!(anc, "world");
        assert!((up.translation.vector - Vector3::new(1.0, 0.0, 0.5)).norm() < 1e-12);
        // The newest transform wins.
        tf.insert(&[ts("world", "cam_optical", [0.0, 3.0, 1.0], 0.0)]);
        assert!((tf.lookup("world", "cam_optical").unwrap().translation.y - 3.0).abs() < 1e-12);
    }
}
