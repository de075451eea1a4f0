//! The simulator's Panda: the shipped URDF (`assets/panda.urdf`) as a 7-joint
//! [`gap_kinematics::FixedChain`] base → `panda_hand`, plus the hand → TCP transform and the home
//! configuration, with the arm's joints as `[f64; 7]`. FK, the Jacobian and IK are
//! `gap_kinematics`' (the real connector uses the same code on its configured URDF).
//!
//! MuJoCo is not involved here: the same chain is what the scene builds its bodies from, and a test
//! checks that both agree to 1e-6.

use nalgebra::{Isometry3, SMatrix};

use gap_kinematics::{Chain, FixedChain};
pub use gap_kinematics::{IkOptions, JointKind, UrdfJoint};

use crate::error::{Result, SimError};

/// Number of arm joints.
pub const ARM_DOF: usize = 7;

/// The Panda URDF shipped with the crate.
pub const PANDA_URDF: &str = include_str!("../assets/panda.urdf");

/// Joint configuration of the arm, radians.
pub type ArmJoints = [f64; ARM_DOF];

/// A 6×7 geometric Jacobian: rows 0..3 linear, 3..6 angular (base frame).
pub type ArmJacobian = SMatrix<f64, 6, ARM_DOF>;

/// A converged (or best-effort) IK answer for the arm.
pub type IkSolution = gap_kinematics::IkSolution<ArmJoints>;

/// The arm chain base → `panda_hand`, plus the hand → TCP transform and the home pose.
#[derive(Debug, Clone)]
pub struct ArmKinematics {
    arm: FixedChain<ARM_DOF>,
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

impl ArmKinematics {
    /// Loads the shipped Panda URDF.
    pub fn panda() -> Result<Self> {
        Self::from_urdf_str(PANDA_URDF, "panda_link0", "panda_hand", "panda_hand_tcp")
    }

    /// Loads a URDF and extracts the chain `base` → `hand`, which must contain 7 movable joints,
    /// and the fixed joint `hand` → `tcp`.
    pub fn from_urdf_str(urdf: &str, base: &str, hand: &str, tcp: &str) -> Result<Self> {
        let urdf_error = |e: gap_kinematics::KinematicsError| SimError::Urdf(e.to_string());
        let chain = Chain::from_urdf_str(urdf, base, hand).map_err(urdf_error)?;
        let hand_to_tcp = chain
            .joints
            .iter()
            .find(|j| j.parent == hand && j.child == tcp)
            .map(|j| j.origin)
            .ok_or_else(|| SimError::Urdf(format!("no fixed joint {hand} → {tcp}")))?;
        let arm = FixedChain::new(chain).map_err(urdf_error)?;
        Ok(Self { arm, hand_to_tcp, home: PANDA_HOME })
    }

    /// All joints of the URDF (arm, fixed and finger joints), in the file's order.
    pub fn joints(&self) -> &[UrdfJoint] {
        &self.arm.chain().joints
    }

    /// Names of the 7 arm joints, in order.
    pub fn arm_joint_names(&self) -> Vec<String> {
        self.arm.chain().joint_names()
    }

    /// Lower and upper limits of the arm joints.
    pub fn limits(&self) -> ([f64; ARM_DOF], [f64; ARM_DOF]) {
        self.arm.limits()
    }

    /// Clamps a configuration into the joint limits.
    pub fn clamp(&self, q: &mut ArmJoints) {
        self.arm.clamp(q);
    }

    /// Forward kinematics: base → `panda_hand`.
    pub fn fk_hand(&self, q: &ArmJoints) -> Isometry3<f64> {
        self.arm.fk(q)
    }

    /// Forward kinematics: base → TCP (between the fingertips).
    pub fn fk_tcp(&self, q: &ArmJoints) -> Isometry3<f64> {
        self.fk_hand(q) * self.hand_to_tcp
    }

    /// Pose of the point `hand * tool` and its geometric Jacobian (base frame).
    pub fn jacobian(&self, q: &ArmJoints, tool: &Isometry3<f64>) -> (Isometry3<f64>, ArmJacobian) {
        self.arm.jacobian(q, tool)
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
        self.arm.solve_ik(target, tool, seed, Some(&self.home), opts).map_err(|f| SimError::Unreachable {
            detail: format!(
                "best residual {:.4} m, {:.4} rad after {} restarts",
                f.position_error_m,
                f.rotation_error_rad,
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
        self.arm.ik_best_effort(target, tool, seed, opts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
