//! Panda kinematics from the shipped URDF (`assets/panda.urdf`): forward kinematics, the
//! geometric Jacobian and damped-least-squares IK, all in the robot base frame, with nalgebra.
//!
//! MuJoCo is not involved here: the same chain is what the scene builds its bodies from, and a test
//! checks that both agree to 1e-6.

use nalgebra::{Isometry3, Matrix6, SMatrix, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Result, SimError};
use crate::pose::rotation_error;

/// Number of arm joints.
pub const ARM_DOF: usize = 7;

/// The Panda URDF shipped with the crate.
pub const PANDA_URDF: &str = include_str!("../assets/panda.urdf");

/// Joint configuration of the arm, radians.
pub type ArmJoints = [f64; ARM_DOF];

/// A 6×7 geometric Jacobian: rows 0..3 linear, 3..6 angular (base frame).
pub type ArmJacobian = SMatrix<f64, 6, ARM_DOF>;

/// One joint of the URDF as the scene and the kinematics use it.
#[derive(Debug, Clone)]
pub struct ChainJoint {
    /// URDF joint name.
    pub name: String,
    /// Parent link.
    pub parent: String,
    /// Child link.
    pub child: String,
    /// Joint origin: parent link → child link at zero position.
    pub origin: Isometry3<f64>,
    /// Axis in the child frame (zero for fixed joints).
    pub axis: Vector3<f64>,
    /// Kind.
    pub kind: JointKind,
    /// Lower limit (rad or m).
    pub lower: f64,
    /// Upper limit (rad or m).
    pub upper: f64,
}

/// URDF joint kinds we support.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis`.
    Revolute,
    /// Translation along `axis`.
    Prismatic,
    /// Rigid.
    Fixed,
}

/// IK settings.
#[derive(Debug, Clone)]
pub struct IkOptions {
    /// Position tolerance, metres.
    pub position_tolerance_m: f64,
    /// Orientation tolerance, radians.
    pub rotation_tolerance_rad: f64,
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Attempts from random seeds after the given seed fails.
    pub restarts: usize,
    /// Damping λ of the least-squares step.
    pub damping: f64,
    /// Seed of the restart generator (restarts are deterministic).
    pub rng_seed: u64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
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
#[derive(Debug, Clone)]
pub struct IkSolution {
    /// Joint positions within limits.
    pub joints: ArmJoints,
    /// Remaining position error, metres.
    pub position_error_m: f64,
    /// Remaining orientation error, radians.
    pub rotation_error_rad: f64,
    /// Iterations used (over all attempts).
    pub iterations: usize,
}

/// The arm chain base → `panda_hand`, plus the hand → TCP and finger joints.
#[derive(Debug, Clone)]
pub struct ArmKinematics {
    /// All joints of the URDF, in parent-before-child order.
    pub joints: Vec<ChainJoint>,
    /// Indices into `joints` of the chain base → hand (revolute and fixed).
    chain: Vec<usize>,
    /// Indices into `joints` of the 7 revolute joints.
    arm: [usize; ARM_DOF],
    /// `panda_hand` → `panda_hand_tcp`.
    pub hand_to_tcp: Isometry3<f64>,
    /// Home configuration (Franka's ready pose).
    pub home: ArmJoints,
}

/// Franka's "ready" configuration.
pub const PANDA_HOME: ArmJoints = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// World-frame (axis, origin) of each arm joint.
type JointAxes = [(Vector3<f64>, Vector3<f64>); ARM_DOF];

fn origin_of(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *pose.xyz;
    let [r, p, yw] = *pose.rpy;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yw))
}

impl ArmKinematics {
    /// Loads the shipped Panda URDF.
    pub fn panda() -> Result<Self> {
        Self::from_urdf_str(PANDA_URDF, "panda_link0", "panda_hand", "panda_hand_tcp")
    }

    /// Loads a URDF and extracts the chain `base` → `hand`, which must contain 7 revolute joints.
    pub fn from_urdf_str(urdf: &str, base: &str, hand: &str, tcp: &str) -> Result<Self> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| SimError::Urdf(e.to_string()))?;
        let mut joints = Vec::new();
        for j in &robot.joints {
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                _ => {
                    return Err(SimError::Urdf(format!("joint {} has an unsupported type", j.name)));
                }
            };
            let axis = Vector3::from(*j.axis.xyz);
            joints.push(ChainJoint {
                name: j.name.clone(),
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                origin: origin_of(&j.origin),
                axis: if kind == JointKind::Fixed { Vector3::zeros() } else { axis.normalize() },
                kind,
                lower: j.limit.lower,
                upper: j.limit.upper,
            });
        }
        // Walk hand → base through parents.
        let mut chain = Vec::new();
        let mut link = hand.to_string();
        while link != base {
            let idx = joints
                .iter()
                .position(|j| j.child == link)
                .ok_or_else(|| SimError::Urdf(format!("no joint leads to link {link} (from {base})")))?;
            chain.push(idx);
            link = joints[idx].parent.clone();
        }
        chain.reverse();
        let revolute: Vec<usize> = chain.iter().copied().filter(|&i| joints[i].kind == JointKind::Revolute).collect();
        let arm: [usize; ARM_DOF] = revolute.clone().try_into().map_err(|_| {
            SimError::Urdf(format!("chain {base} → {hand} has {} revolute joints, expected 7", revolute.len()))
        })?;
        let hand_to_tcp = joints
            .iter()
            .find(|j| j.parent == hand && j.child == tcp)
            .map(|j| j.origin)
            .ok_or_else(|| SimError::Urdf(format!("no fixed joint {hand} → {tcp}")))?;
        Ok(Self { joints, chain, arm, hand_to_tcp, home: PANDA_HOME })
    }

    /// Names of the 7 arm joints, in order.
    pub fn arm_joint_names(&self) -> Vec<String> {
        self.arm.iter().map(|&i| self.joints[i].name.clone()).collect()
    }

    /// Lower and upper limits of the arm joints.
    pub fn limits(&self) -> ([f64; ARM_DOF], [f64; ARM_DOF]) {
        let mut lo = [0.0; ARM_DOF];
        let mut hi = [0.0; ARM_DOF];
        for (k, &i) in self.arm.iter().enumerate() {
            lo[k] = self.joints[i].lower;
            hi[k] = self.joints[i].upper;
        }
        (lo, hi)
    }

    /// Clamps a configuration into the joint limits.
    pub fn clamp(&self, q: &mut ArmJoints) {
        let (lo, hi) = self.limits();
        for k in 0..ARM_DOF {
            q[k] = q[k].clamp(lo[k], hi[k]);
        }
    }

    /// Base → hand transform, and the world-frame axis/origin of each arm joint.
    fn frames(&self, q: &ArmJoints) -> (Isometry3<f64>, JointAxes) {
        let mut t = Isometry3::identity();
        let mut axes: JointAxes = [(Vector3::zeros(), Vector3::zeros()); ARM_DOF];
        let mut k = 0;
        for &i in &self.chain {
            let j = &self.joints[i];
            t *= j.origin;
            if j.kind == JointKind::Revolute {
                axes[k] = (t.rotation * j.axis, t.translation.vector);
                t *= UnitQuaternion::from_scaled_axis(j.axis * q[k]);
                k += 1;
            }
        }
        (t, axes)
    }

    /// Forward kinematics: base → `panda_hand`.
    pub fn fk_hand(&self, q: &ArmJoints) -> Isometry3<f64> {
        self.frames(q).0
    }

    /// Forward kinematics: base → TCP (between the fingertips).
    pub fn fk_tcp(&self, q: &ArmJoints) -> Isometry3<f64> {
        self.fk_hand(q) * self.hand_to_tcp
    }

    /// Pose of the point `hand * tool` and its geometric Jacobian (base frame).
    pub fn jacobian(&self, q: &ArmJoints, tool: &Isometry3<f64>) -> (Isometry3<f64>, ArmJacobian) {
        let (hand, axes) = self.frames(q);
        let ee = hand * tool;
        let p = ee.translation.vector;
        let mut jac = ArmJacobian::zeros();
        for (k, (z, o)) in axes.iter().enumerate() {
            let lin = z.cross(&(p - o));
            jac.fixed_view_mut::<3, 1>(0, k).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, k).copy_from(z);
        }
        (ee, jac)
    }

    /// Damped least-squares IK for `hand * tool` to reach `target` (base frame), seeded from
    /// `seed`, then from the home pose and deterministic random restarts.
    pub fn solve_ik(
        &self,
        target: &Isometry3<f64>,
        tool: &Isometry3<f64>,
        seed: &ArmJoints,
        opts: &IkOptions,
    ) -> Result<IkSolution> {
        let (lo, hi) = self.limits();
        let mut rng = ChaCha8Rng::seed_from_u64(opts.rng_seed);
        let mut best: Option<IkSolution> = None;
        let mut total_iters = 0;
        for attempt in 0..(opts.restarts + 2) {
            let start = match attempt {
                0 => *seed,
                1 => self.home,
                _ => {
                    let mut q = [0.0; ARM_DOF];
                    for k in 0..ARM_DOF {
                        q[k] = rng.random_range(lo[k]..hi[k]);
                    }
                    q
                }
            };
            let sol = self.dls(target, tool, start, seed, opts);
            total_iters += sol.iterations;
            let ok = sol.position_error_m <= opts.position_tolerance_m
                && sol.rotation_error_rad <= opts.rotation_tolerance_rad;
            let better = best.as_ref().is_none_or(|b| {
                sol.position_error_m + 0.1 * sol.rotation_error_rad < b.position_error_m + 0.1 * b.rotation_error_rad
            });
            if better {
                best = Some(sol);
            }
            if ok {
                let mut s = best.take().unwrap_or_else(|| unreachable_solution(seed));
                s.iterations = total_iters;
                return Ok(s);
            }
        }
        let b = best.unwrap_or_else(|| unreachable_solution(seed));
        Err(SimError::Unreachable {
            detail: format!(
                "best residual {:.4} m, {:.4} rad after {} restarts",
                b.position_error_m,
                b.rotation_error_rad,
                opts.restarts + 1
            ),
        })
    }

    /// One DLS attempt from `seed` with no restarts, returned even when it did not converge
    /// (joint limits respected). Used for small per-step policy targets.
    pub fn ik_best_effort(
        &self,
        target: &Isometry3<f64>,
        tool: &Isometry3<f64>,
        seed: &ArmJoints,
        opts: &IkOptions,
    ) -> IkSolution {
        self.dls(target, tool, *seed, seed, opts)
    }

    /// Runs DLS from `start`; a weak null-space term pulls toward `rest`.
    fn dls(
        &self,
        target: &Isometry3<f64>,
        tool: &Isometry3<f64>,
        start: ArmJoints,
        rest: &ArmJoints,
        opts: &IkOptions,
    ) -> IkSolution {
        let (lo, hi) = self.limits();
        let mut q = start;
        self.clamp(&mut q);
        let lambda2 = opts.damping * opts.damping;
        let mut pe = f64::INFINITY;
        let mut re = f64::INFINITY;
        let mut iters = 0;
        for it in 0..opts.max_iterations {
            iters = it + 1;
            let (ee, jac) = self.jacobian(&q, tool);
            let dp = target.translation.vector - ee.translation.vector;
            let dr = rotation_error(&target.rotation, &ee.rotation);
            pe = dp.norm();
            re = dr.norm();
            if pe <= opts.position_tolerance_m && re <= opts.rotation_tolerance_rad {
                break;
            }
            let mut err = Vector6::zeros();
            // Limit the step so the linearisation stays valid.
            let scale_p = (0.1 / pe.max(1e-12)).min(1.0);
            let scale_r = (0.5 / re.max(1e-12)).min(1.0);
            err.fixed_rows_mut::<3>(0).copy_from(&(dp * scale_p));
            err.fixed_rows_mut::<3>(3).copy_from(&(dr * scale_r));
            // Less damping close to the goal, so the last millimetre converges quickly.
            let lam2 = if pe < 1e-2 && re < 1e-1 { lambda2 * 0.01 } else { lambda2 };
            let jjt: Matrix6<f64> = jac * jac.transpose() + Matrix6::identity() * lam2;
            let Some(inv) = jjt.try_inverse() else { break };
            let jpinv = jac.transpose() * inv;
            let mut dq = jpinv * err;
            // Null-space pull toward the rest posture, with a small gain.
            let null = SMatrix::<f64, ARM_DOF, ARM_DOF>::identity() - jpinv * jac;
            let mut bias = SMatrix::<f64, ARM_DOF, 1>::zeros();
            for k in 0..ARM_DOF {
                bias[k] = 0.05 * (rest[k] - q[k]);
            }
            // Only while far from the goal: the damped projector is not exact.
            if pe > 1e-2 {
                dq += null * bias;
            }
            for k in 0..ARM_DOF {
                q[k] = (q[k] + dq[k]).clamp(lo[k], hi[k]);
            }
        }
        IkSolution { joints: q, position_error_m: pe, rotation_error_rad: re, iterations: iters }
    }
}

fn unreachable_solution(seed: &ArmJoints) -> IkSolution {
    IkSolution { joints: *seed, position_error_m: f64::INFINITY, rotation_error_rad: f64::INFINITY, iterations: 0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urdf_chain_loads() {
        let k = ArmKinematics::panda().expect("urdf");
        assert_eq!(k.arm_joint_names().len(), 7);
        assert_eq!(k.arm_joint_names()[0], "panda_joint1");
        // Home pose: hand roughly 0.3 m in front, pointing down.
        let hand = k.fk_hand(&PANDA_HOME);
        let z = hand.rotation * Vector3::z();
        assert!(z.z < -0.99, "hand z axis {z:?}");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let k = ArmKinematics::panda().expect("urdf");
        let q = [0.1, -0.5, 0.2, -2.0, 0.3, 1.8, 0.4];
        let tool = k.hand_to_tcp;
        let (p0, jac) = k.jacobian(&q, &tool);
        let h = 1e-7;
        for c in 0..ARM_DOF {
            let mut q1 = q;
            q1[c] += h;
            let p1 = k.fk_hand(&q1) * tool;
            let dp = (p1.translation.vector - p0.translation.vector) / h;
            let dr = rotation_error(&p1.rotation, &p0.rotation) / h;
            for r in 0..3 {
                assert!((dp[r] - jac[(r, c)]).abs() < 1e-5);
                assert!((dr[r] - jac[(r + 3, c)]).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn ik_recovers_fk_targets_and_rejects_unreachable() {
        let k = ArmKinematics::panda().expect("urdf");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (lo, hi) = k.limits();
        for _ in 0..10 {
            let mut q = [0.0; ARM_DOF];
            for i in 0..ARM_DOF {
                q[i] = rng.random_range(lo[i] * 0.8..hi[i] * 0.8);
            }
            let target = k.fk_hand(&q);
            let sol =
                k.solve_ik(&target, &Isometry3::identity(), &PANDA_HOME, &IkOptions::default()).expect("reachable");
            let got = k.fk_hand(&sol.joints);
            assert!((got.translation.vector - target.translation.vector).norm() < 2e-4);
        }
        let far = Isometry3::translation(2.0, 0.0, 0.5);
        let err = k.solve_ik(&far, &Isometry3::identity(), &PANDA_HOME, &IkOptions::default());
        assert!(matches!(err, Err(SimError::Unreachable { .. })));
    }
}
