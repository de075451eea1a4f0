//! The chain `base` → `tip` of a URDF: which joints move it and in which order their values
//! come, their limits, forward kinematics of the tip and of any other link, and the geometric
//! Jacobian of the tip times a tool offset.

use std::collections::HashMap;

use nalgebra::{DefaultAllocator, Dim, Dyn, Isometry3, Matrix6xX, OMatrix, U6, Vector3, allocator::Allocator};

use crate::joint::{JointKind, UrdfJoint};

/// Why a URDF or a chain could not be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KinematicsError {
    /// The URDF text does not parse.
    #[error("the URDF does not parse: {0}")]
    Parse(String),
    /// A frame is not a link of the URDF.
    #[error("`{link}` is not a link of the URDF (links: {known})")]
    UnknownLink {
        /// The frame asked for.
        link: String,
        /// Some of the URDF's links.
        known: String,
    },
    /// No chain of joints leads from the base to the tip.
    #[error("no chain of joints leads from `{base}` to `{tip}`")]
    NoChain {
        /// Chain start.
        base: String,
        /// Chain end.
        tip: String,
    },
    /// The configured arm joints are not the movable joints of the chain.
    #[error("the movable joints of the chain {base} → {tip} are {chain:?}, but the config lists {config:?}")]
    JointMismatch {
        /// Chain start.
        base: String,
        /// Chain end.
        tip: String,
        /// Movable joints of the chain, base first.
        chain: Vec<String>,
        /// The configured arm joints.
        config: Vec<String>,
    },
    /// A joint type the kinematics do not model.
    #[error("joint `{0}` is of a type the kinematics do not support (revolute, continuous, prismatic and fixed are)")]
    UnsupportedJoint(String),
    /// The chain has another number of movable joints than a [`crate::FixedChain`] needs.
    #[error("the chain {base} → {tip} has {found} movable joints, expected {expected}")]
    JointCount {
        /// Chain start.
        base: String,
        /// Chain end.
        tip: String,
        /// Movable joints found.
        found: usize,
        /// Joints required.
        expected: usize,
    },
}

/// A movable joint of the chain at some configuration: its axis and origin in the base frame,
/// the index of its value (arm order) and its kind.
#[derive(Debug, Clone, Copy)]
pub(crate) struct JointFrame {
    pub axis: Vector3<f64>,
    pub origin: Vector3<f64>,
    pub index: usize,
    pub kind: JointKind,
}

impl JointFrame {
    /// The joint's Jacobian column (linear, angular) for the point `p`.
    fn column(&self, p: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        match self.kind {
            JointKind::Prismatic => (self.axis, Vector3::zeros()),
            _ => (self.axis.cross(&(p - self.origin)), self.axis),
        }
    }
}

/// A URDF's joints and the arm chain `base` → `tip`.
#[derive(Debug, Clone)]
pub struct Chain {
    /// Every joint of the URDF, in the file's order.
    pub joints: Vec<UrdfJoint>,
    /// The URDF's robot name.
    pub robot_name: String,
    base: String,
    tip: String,
    /// Child link → index of the joint leading to it.
    parent_joint: HashMap<String, usize>,
    /// Joints from `base` to `tip`, base first.
    steps: Vec<usize>,
    /// For each step: the arm index of its value (movable steps only).
    step_q: Vec<Option<usize>>,
    /// Arm index → joint index.
    arm: Vec<usize>,
}

impl Chain {
    /// Reads the URDF and extracts the chain `base` → `tip`; joint values come in the chain's
    /// order (base first).
    pub fn from_urdf_str(urdf: &str, base: &str, tip: &str) -> Result<Chain, KinematicsError> {
        Self::load(urdf, base, tip, None)
    }

    /// Reads the URDF and extracts the chain `base` → `tip`, whose movable joints must be
    /// exactly `arm_joints` (in any order; `arm_joints` is the order joint values use).
    pub fn from_urdf_str_ordered(
        urdf: &str,
        base: &str,
        tip: &str,
        arm_joints: &[String],
    ) -> Result<Chain, KinematicsError> {
        Self::load(urdf, base, tip, Some(arm_joints))
    }

    fn load(urdf: &str, base: &str, tip: &str, arm_joints: Option<&[String]>) -> Result<Chain, KinematicsError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| KinematicsError::Parse(e.to_string()))?;
        let joints = robot
            .joints
            .iter()
            .map(|j| UrdfJoint::from_urdf(j).ok_or_else(|| KinematicsError::UnsupportedJoint(j.name.clone())))
            .collect::<Result<Vec<_>, _>>()?;
        let parent_joint: HashMap<String, usize> =
            joints.iter().enumerate().map(|(i, j)| (j.child.clone(), i)).collect();
        let links: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        for link in [base, tip] {
            if !links.iter().any(|l| l == link) {
                let known = links.iter().take(12).cloned().collect::<Vec<_>>().join(", ");
                return Err(KinematicsError::UnknownLink { link: link.into(), known });
            }
        }
        let steps = steps_between(&joints, &parent_joint, base, tip)?;
        let movable: Vec<String> =
            steps.iter().filter(|&&i| joints[i].kind != JointKind::Fixed).map(|&i| joints[i].name.clone()).collect();
        let order = arm_joints.map_or_else(|| movable.clone(), <[String]>::to_vec);
        let mismatch = || KinematicsError::JointMismatch {
            base: base.into(),
            tip: tip.into(),
            chain: movable.clone(),
            config: order.clone(),
        };
        if movable.len() != order.len() || movable.iter().any(|m| !order.contains(m)) {
            return Err(mismatch());
        }
        let step_q = steps
            .iter()
            .map(|&i| (joints[i].kind != JointKind::Fixed).then(|| order.iter().position(|a| *a == joints[i].name)))
            .map(Option::flatten)
            .collect();
        let arm = order
            .iter()
            .map(|a| steps.iter().copied().find(|&i| joints[i].name == *a).ok_or_else(mismatch))
            .collect::<Result<Vec<usize>, _>>()?;
        Ok(Chain {
            joints,
            robot_name: robot.name,
            base: base.into(),
            tip: tip.into(),
            parent_joint,
            steps,
            step_q,
            arm,
        })
    }

    /// Number of arm joints.
    pub fn dof(&self) -> usize {
        self.arm.len()
    }

    /// The chain's base link.
    pub fn base(&self) -> &str {
        &self.base
    }

    /// The chain's tip link (the EE frame).
    pub fn tip(&self) -> &str {
        &self.tip
    }

    /// Arm joint names (arm order).
    pub fn joint_names(&self) -> Vec<String> {
        self.arm.iter().map(|&i| self.joints[i].name.clone()).collect()
    }

    /// Lower and upper limits (arm order).
    pub fn limits(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.arm.iter().map(|&i| self.joints[i].lower).collect(),
            self.arm.iter().map(|&i| self.joints[i].upper).collect(),
        )
    }

    /// URDF velocity limits (arm order).
    pub fn velocity_limits(&self) -> Vec<f64> {
        self.arm.iter().map(|&i| self.joints[i].velocity).collect()
    }

    /// Clamps `q` (arm order, [`Chain::dof`] values) into the joint limits; returns whether
    /// anything changed.
    pub fn clamp(&self, q: &mut [f64]) -> bool {
        let mut changed = false;
        for (k, &i) in self.arm.iter().enumerate() {
            let c = q[k].clamp(self.joints[i].lower, self.joints[i].upper);
            changed |= c != q[k];
            q[k] = c;
        }
        changed
    }

    /// Whether a link is in the URDF.
    pub fn has_link(&self, link: &str) -> bool {
        link == self.base || self.parent_joint.contains_key(link)
    }

    /// Base → tip, and each movable joint's frame, at `q`.
    pub(crate) fn frames(&self, q: &[f64]) -> (Isometry3<f64>, Vec<JointFrame>) {
        let mut t = Isometry3::identity();
        let mut frames = Vec::with_capacity(self.arm.len());
        for (s, &i) in self.steps.iter().enumerate() {
            let j = &self.joints[i];
            t *= j.origin;
            if let Some(k) = self.step_q[s] {
                frames.push(JointFrame {
                    axis: t.rotation * j.axis,
                    origin: t.translation.vector,
                    index: k,
                    kind: j.kind,
                });
                j.move_frame(&mut t, q[k]);
            }
        }
        (t, frames)
    }

    /// Forward kinematics base → tip (`q` in arm order).
    pub fn fk(&self, q: &[f64]) -> Isometry3<f64> {
        self.frames(q).0
    }

    /// Base → `link` for any link below the base: arm joints from `q`, other movable joints
    /// (fingers) from `others` by name (0 when absent). `None` if `link` is not below the base.
    pub fn link_pose(&self, q: &[f64], others: &HashMap<String, f64>, link: &str) -> Option<Isometry3<f64>> {
        let mut t = Isometry3::identity();
        let mut cur = link.to_string();
        let mut guard = 0;
        while cur != self.base {
            let &i = self.parent_joint.get(&cur)?;
            let j = &self.joints[i];
            let value = match self.arm.iter().position(|&a| a == i) {
                Some(k) => q.get(k).copied().unwrap_or(0.0),
                None => others.get(&j.name).copied().unwrap_or(0.0),
            };
            t = j.origin * j.motion(value) * t;
            cur = j.parent.clone();
            guard += 1;
            if guard > self.joints.len() {
                return None;
            }
        }
        Some(t)
    }

    /// Pose of `tip · tool` and its 6×n geometric Jacobian (rows: linear, angular; base frame).
    pub fn jacobian(&self, q: &[f64], tool: &Isometry3<f64>) -> (Isometry3<f64>, Matrix6xX<f64>) {
        self.jacobian_sized(Dyn(self.dof()), q, tool)
    }

    /// [`Chain::jacobian`] with `dim` columns (static for [`crate::FixedChain`]).
    pub(crate) fn jacobian_sized<D: Dim>(
        &self,
        dim: D,
        q: &[f64],
        tool: &Isometry3<f64>,
    ) -> (Isometry3<f64>, OMatrix<f64, U6, D>)
    where
        DefaultAllocator: Allocator<U6, D>,
    {
        let (tip, frames) = self.frames(q);
        let ee = tip * tool;
        let p = ee.translation.vector;
        let mut jac = OMatrix::<f64, U6, D>::zeros_generic(U6, dim);
        for f in frames {
            let (lin, ang) = f.column(&p);
            jac.fixed_view_mut::<3, 1>(0, f.index).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, f.index).copy_from(&ang);
        }
        (ee, jac)
    }
}

/// The joints from `base` down to `tip`, base first.
fn steps_between(
    joints: &[UrdfJoint],
    parent_joint: &HashMap<String, usize>,
    base: &str,
    tip: &str,
) -> Result<Vec<usize>, KinematicsError> {
    let no_chain = || KinematicsError::NoChain { base: base.into(), tip: tip.into() };
    let mut steps = Vec::new();
    let mut link = tip;
    while link != base {
        let &idx = parent_joint.get(link).ok_or_else(no_chain)?;
        if steps.len() > joints.len() {
            return Err(no_chain());
        }
        steps.push(idx);
        link = &joints[idx].parent;
    }
    steps.reverse();
    Ok(steps)
}
