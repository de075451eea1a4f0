//! Kinematics from a URDF: the chain `base_frame` → `ee_frame`, forward kinematics of any link,
//! the geometric Jacobian, and damped-least-squares IK with joint limits and restarts — with
//! nalgebra, for any number of revolute or prismatic joints.
//!
//! The URDF is read with `urdf-rs`; only joints (type, parent, child, origin, axis, limits) are
//! used — links' geometry and inertia are ignored. Joint values are in **arm order**, the order of
//! the config's `arm.joints`, which may differ from the chain order; names decide.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector, Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};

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
}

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
    /// Lower limit (rad or m; `-inf` for continuous joints).
    pub lower: f64,
    /// Upper limit.
    pub upper: f64,
    /// Velocity limit (rad/s or m/s; `inf` when the URDF gives none).
    pub velocity: f64,
}

impl UrdfJoint {
    /// The joint's own motion at position `q`.
    fn motion(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute => {
                Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_scaled_axis(self.axis * q))
            }
            JointKind::Prismatic => {
                Isometry3::from_parts(Translation3::from(self.axis * q), UnitQuaternion::identity())
            }
            JointKind::Fixed => Isometry3::identity(),
        }
    }
}

/// IK settings.
#[derive(Debug, Clone, PartialEq)]
pub struct IkOptions {
    /// Position tolerance, m.
    pub position_tolerance_m: f64,
    /// Orientation tolerance, rad.
    pub rotation_tolerance_rad: f64,
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Attempts from random configurations after the seed and the home configuration fail.
    pub restarts: usize,
    /// Damping λ of the least-squares step.
    pub damping: f64,
    /// Seed of the restart generator.
    pub rng_seed: u64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            position_tolerance_m: 1e-4,
            rotation_tolerance_rad: 1e-3,
            max_iterations: 150,
            restarts: 8,
            damping: 0.02,
            rng_seed: 7,
        }
    }
}

/// A converged IK answer.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint positions (arm order), within the limits.
    pub joints: Vec<f64>,
    /// Remaining position error, m.
    pub position_error_m: f64,
    /// Remaining orientation error, rad.
    pub rotation_error_rad: f64,
    /// Iterations used over all attempts.
    pub iterations: usize,
}

/// IK did not converge: the best attempt's residual.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("best residual {position_error_m:.4} m, {rotation_error_rad:.4} rad after {attempts} attempts")]
pub struct IkFailure {
    /// Best remaining position error, m.
    pub position_error_m: f64,
    /// Best remaining orientation error, rad.
    pub rotation_error_rad: f64,
    /// Attempts made.
    pub attempts: usize,
}

/// Rotation error `target · current⁻¹` as an axis-angle vector (base frame), rad.
pub fn rotation_error(target: &UnitQuaternion<f64>, current: &UnitQuaternion<f64>) -> Vector3<f64> {
    (target * current.inverse()).scaled_axis()
}

/// A small deterministic generator (SplitMix64) for IK restarts.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A URDF's joints and the arm chain `base` → `tip`.
#[derive(Debug, Clone)]
pub struct Chain {
    /// Every joint of the URDF.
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
    /// Reads the URDF and extracts the chain `base` → `tip`, whose movable joints must be
    /// exactly `arm_joints` (in any order; `arm_joints` is the order joint values use).
    pub fn from_urdf_str(urdf: &str, base: &str, tip: &str, arm_joints: &[String]) -> Result<Chain, KinematicsError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| KinematicsError::Parse(e.to_string()))?;
        let mut joints = Vec::with_capacity(robot.joints.len());
        for j in &robot.joints {
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                _ => return Err(KinematicsError::UnsupportedJoint(j.name.clone())),
            };
            let [x, y, z] = *j.origin.xyz;
            let [r, p, yw] = *j.origin.rpy;
            let origin = Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yw));
            let axis = Vector3::from(*j.axis.xyz);
            let axis =
                if kind == JointKind::Fixed || axis.norm() < 1e-12 { Vector3::zeros() } else { axis.normalize() };
            let continuous = matches!(j.joint_type, urdf_rs::JointType::Continuous);
            let (lower, upper) = if continuous || j.limit.lower >= j.limit.upper {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else {
                (j.limit.lower, j.limit.upper)
            };
            joints.push(UrdfJoint {
                name: j.name.clone(),
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                origin,
                axis,
                kind,
                lower,
                upper,
                velocity: if j.limit.velocity > 0.0 { j.limit.velocity } else { f64::INFINITY },
            });
        }
        let parent_joint: HashMap<String, usize> =
            joints.iter().enumerate().map(|(i, j)| (j.child.clone(), i)).collect();
        let links: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        for link in [base, tip] {
            if !links.iter().any(|l| l == link) {
                let known = links.iter().take(12).cloned().collect::<Vec<_>>().join(", ");
                return Err(KinematicsError::UnknownLink { link: link.into(), known });
            }
        }
        let no_chain = || KinematicsError::NoChain { base: base.into(), tip: tip.into() };
        let mut steps = Vec::new();
        let mut link = tip.to_string();
        while link != base {
            let &idx = parent_joint.get(&link).ok_or_else(no_chain)?;
            if steps.len() > joints.len() {
                return Err(no_chain());
            }
            steps.push(idx);
            link = joints[idx].parent.clone();
        }
        steps.reverse();
        let movable: Vec<String> =
            steps.iter().filter(|&&i| joints[i].kind != JointKind::Fixed).map(|&i| joints[i].name.clone()).collect();
        let mismatch = || KinematicsError::JointMismatch {
            base: base.into(),
            tip: tip.into(),
            chain: movable.clone(),
            config: arm_joints.to_vec(),
        };
        if movable.len() != arm_joints.len() || movable.iter().any(|m| !arm_joints.contains(m)) {
            return Err(mismatch());
        }
        let step_q = steps
            .iter()
            .map(|&i| {
                (joints[i].kind != JointKind::Fixed).then(|| arm_joints.iter().position(|a| *a == joints[i].name))
            })
            .map(|o| o.flatten())
            .collect();
        let arm = arm_joints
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

    /// Clamps `q` into the joint limits; returns whether anything changed.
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

    /// Base → tip and each movable step's (world axis, origin, arm index, kind).
    #[allow(clippy::type_complexity)]
    fn frames(&self, q: &[f64]) -> (Isometry3<f64>, Vec<(Vector3<f64>, Vector3<f64>, usize, JointKind)>) {
        let mut t = Isometry3::identity();
        let mut axes = Vec::with_capacity(self.arm.len());
        for (s, &i) in self.steps.iter().enumerate() {
            let j = &self.joints[i];
            t *= j.origin;
            if let Some(k) = self.step_q[s] {
                axes.push((t.rotation * j.axis, t.translation.vector, k, j.kind));
                t *= j.motion(q[k]);
            }
        }
        (t, axes)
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

    /// Pose of the tip and its 6×n geometric Jacobian (rows: linear, angular; base frame).
    pub fn jacobian(&self, q: &[f64]) -> (Isometry3<f64>, DMatrix<f64>) {
        let (tip, axes) = self.frames(q);
        let p = tip.translation.vector;
        let mut jac = DMatrix::zeros(6, self.arm.len());
        for (z, o, k, kind) in axes {
            let (lin, ang) = match kind {
                JointKind::Prismatic => (z, Vector3::zeros()),
                _ => (z.cross(&(p - o)), z),
            };
            for r in 0..3 {
                jac[(r, k)] = lin[r];
                jac[(r + 3, k)] = ang[r];
            }
        }
        (tip, jac)
    }

    /// IK for the tip to reach `target` (base frame): damped least squares from `seed` (the
    /// current joints), then from `home`, then from deterministic random configurations; joint
    /// limits are respected at every step and a weak null-space pull keeps the answer near the
    /// seed.
    pub fn solve_ik(
        &self,
        target: &Isometry3<f64>,
        seed: &[f64],
        home: Option<&[f64]>,
        opts: &IkOptions,
    ) -> Result<IkSolution, IkFailure> {
        let (lo, hi) = self.limits();
        let mut rng = SplitMix(opts.rng_seed);
        let mut best: Option<IkSolution> = None;
        let mut iterations = 0;
        let attempts = opts.restarts + 1 + usize::from(home.is_some());
        for attempt in 0..attempts {
            let start: Vec<f64> = match (attempt, home) {
                (0, _) => seed.to_vec(),
                (1, Some(h)) => h.to_vec(),
                _ => (0..self.dof())
                    .map(|k| {
                        let (a, b) = (lo[k].max(-std::f64::consts::PI), hi[k].min(std::f64::consts::PI));
                        a + rng.next_f64() * (b - a)
                    })
                    .collect(),
            };
            let sol = self.dls(target, start, seed, opts);
            iterations += sol.iterations;
            let converged = sol.position_error_m <= opts.position_tolerance_m
                && sol.rotation_error_rad <= opts.rotation_tolerance_rad;
            if converged {
                return Ok(IkSolution { iterations, ..sol });
            }
            let score = |s: &IkSolution| s.position_error_m + 0.1 * s.rotation_error_rad;
            if best.as_ref().is_none_or(|b| score(&sol) < score(b)) {
                best = Some(sol);
            }
        }
        let (pe, re) = best.map_or((f64::INFINITY, f64::INFINITY), |b| (b.position_error_m, b.rotation_error_rad));
        Err(IkFailure { position_error_m: pe, rotation_error_rad: re, attempts })
    }

    /// One DLS attempt from `start` (returned even if it did not converge).
    fn dls(&self, target: &Isometry3<f64>, start: Vec<f64>, rest: &[f64], opts: &IkOptions) -> IkSolution {
        let n = self.dof();
        let (lo, hi) = self.limits();
        let mut q = start;
        self.clamp(&mut q);
        let lambda2 = opts.damping * opts.damping;
        let (mut pe, mut re) = (f64::INFINITY, f64::INFINITY);
        let mut iterations = 0;
        for it in 0..opts.max_iterations {
            iterations = it + 1;
            let (tip, jac) = self.jacobian(&q);
            let dp = target.translation.vector - tip.translation.vector;
            let dr = rotation_error(&target.rotation, &tip.rotation);
            pe = dp.norm();
            re = dr.norm();
            if pe <= opts.position_tolerance_m && re <= opts.rotation_tolerance_rad {
                break;
            }
            // Limit the step so the linearisation holds.
            let scale_p = (0.1 / pe.max(1e-12)).min(1.0);
            let scale_r = (0.5 / re.max(1e-12)).min(1.0);
            let mut err = Vector6::zeros();
            err.fixed_rows_mut::<3>(0).copy_from(&(dp * scale_p));
            err.fixed_rows_mut::<3>(3).copy_from(&(dr * scale_r));
            let err = DVector::from_column_slice(err.as_slice());
            // Less damping near the goal so the last millimetre converges quickly.
            let lam2 = if pe < 1e-2 && re < 1e-1 { lambda2 * 0.01 } else { lambda2 };
            let jjt = &jac * jac.transpose() + DMatrix::identity(6, 6) * lam2;
            let Some(inv) = jjt.try_inverse() else { break };
            let jpinv = jac.transpose() * inv;
            let mut dq = &jpinv * err;
            if pe > 1e-2 {
                // Null-space pull toward the rest posture, only far from the goal (the damped
                // projector is not exact).
                let null = DMatrix::identity(n, n) - &jpinv * &jac;
                let bias = DVector::from_iterator(n, (0..n).map(|k| 0.05 * (rest[k] - q[k])));
                dq += null * bias;
            }
            for k in 0..n {
                q[k] = (q[k] + dq[k]).clamp(lo[k], hi[k]);
            }
        }
        IkSolution { joints: q, position_error_m: pe, rotation_error_rad: re, iterations }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

    fn panda(urdf: &str) -> Chain {
        let names: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
        Chain::from_urdf_str(urdf, "panda_link0", "panda_hand", &names).unwrap()
    }

    const SIM_URDF: &str = include_str!("../config/urdf/sim_panda.urdf");
    const HOME: [f64; 7] = [0.0, -FRAC_PI_4, 0.0, -3.0 * FRAC_PI_4, 0.0, FRAC_PI_2, FRAC_PI_4];

    #[test]
    fn chain_loads_and_rejects_mismatched_joints() {
        let c = panda(SIM_URDF);
        assert_eq!(c.dof(), 7);
        assert_eq!(c.robot_name, "panda");
        let hand = c.fk(&HOME);
        assert!((hand.rotation * Vector3::z()).z < -0.99, "home points down");
        let wrong: Vec<String> = (1..=6).map(|i| format!("panda_joint{i}")).collect();
        let e = Chain::from_urdf_str(SIM_URDF, "panda_link0", "panda_hand", &wrong).unwrap_err();
        assert!(matches!(e, KinematicsError::JointMismatch { .. }), "{e}");
        let e = Chain::from_urdf_str(SIM_URDF, "panda_link0", "tool9", &wrong).unwrap_err();
        assert!(matches!(e, KinematicsError::UnknownLink { .. }), "{e}");
        let e = Chain::from_urdf_str(SIM_URDF, "panda_hand", "panda_link0", &wrong).unwrap_err();
        assert!(matches!(e, KinematicsError::NoChain { .. }), "{e}");
        assert!(matches!(Chain::from_urdf_str("<robot", "a", "b", &wrong), Err(KinematicsError::Parse(_))));
    }

    #[test]
    fn arm_order_may_differ_from_chain_order() {
        let c = panda(SIM_URDF);
        let mut names = c.joint_names();
        names.reverse();
        let r = Chain::from_urdf_str(SIM_URDF, "panda_link0", "panda_hand", &names).unwrap();
        let mut q = HOME.to_vec();
        q[0] = 0.4;
        q[3] = -1.9;
        let mut rq = q.clone();
        rq.reverse();
        let (a, b) = (c.fk(&q), r.fk(&rq));
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        assert_eq!(r.limits().0[0], c.limits().0[6]);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let c = panda(SIM_URDF);
        let q = [0.1, -0.5, 0.2, -2.0, 0.3, 1.8, 0.4];
        let (p0, jac) = c.jacobian(&q);
        let h = 1e-7;
        for col in 0..7 {
            let mut q1 = q;
            q1[col] += h;
            let p1 = c.fk(&q1);
            let dp = (p1.translation.vector - p0.translation.vector) / h;
            let dr = rotation_error(&p1.rotation, &p0.rotation) / h;
            for r in 0..3 {
                assert!((dp[r] - jac[(r, col)]).abs() < 1e-5);
                assert!((dr[r] - jac[(r + 3, col)]).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn link_pose_matches_fk_and_follows_fingers() {
        let c = panda(SIM_URDF);
        let q = [0.2, -0.3, 0.1, -2.1, 0.2, 1.7, 0.3];
        let none = HashMap::new();
        let hand = c.link_pose(&q, &none, "panda_hand").unwrap();
        assert!((hand.translation.vector - c.fk(&q).translation.vector).norm() < 1e-12);
        let tcp = c.link_pose(&q, &none, "panda_hand_tcp").unwrap();
        assert!(((hand.inverse() * tcp).translation.vector - Vector3::new(0.0, 0.0, 0.1034)).norm() < 1e-12);
        let fingers = HashMap::from([("panda_finger_joint1".to_string(), 0.03)]);
        let left = c.link_pose(&q, &fingers, "panda_leftfinger").unwrap();
        assert!(((hand.inverse() * left).translation.vector - Vector3::new(0.0, 0.03, 0.0584)).norm() < 1e-12);
        assert!(c.link_pose(&q, &none, "nowhere").is_none());
    }

    #[test]
    fn ik_round_trips_fk_and_reports_unreachable_targets() {
        let c = panda(SIM_URDF);
        let (lo, hi) = c.limits();
        let mut rng = SplitMix(3);
        for _ in 0..20 {
            let q: Vec<f64> = (0..7).map(|k| lo[k] * 0.8 + rng.next_f64() * 0.8 * (hi[k] - lo[k])).collect();
            let target = c.fk(&q);
            let sol = c.solve_ik(&target, &HOME, Some(&HOME), &IkOptions::default()).expect("reachable");
            let got = c.fk(&sol.joints);
            assert!((got.translation.vector - target.translation.vector).norm() < 2e-4);
            assert!(got.rotation.angle_to(&target.rotation) < 2e-3);
            let (lo, hi) = c.limits();
            assert!(sol.joints.iter().enumerate().all(|(k, v)| *v >= lo[k] && *v <= hi[k]));
        }
        // Seeded at the answer, IK stays there.
        let q = [0.3, -0.4, 0.1, -2.2, 0.1, 1.9, 0.6];
        let sol = c.solve_ik(&c.fk(&q), &q, None, &IkOptions::default()).unwrap();
        assert!(sol.joints.iter().zip(q).all(|(a, b)| (a - b).abs() < 1e-6), "{sol:?}");
        let far = Isometry3::translation(2.0, 0.0, 0.5);
        let e = c.solve_ik(&far, &HOME, Some(&HOME), &IkOptions::default()).unwrap_err();
        assert!(e.position_error_m > 0.5 && e.attempts == 10, "{e}");
    }
}
