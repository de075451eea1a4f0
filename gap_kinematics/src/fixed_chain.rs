//! [`FixedChain`]: a [`Chain`] whose number of joints is a compile-time constant `N`. Joint
//! values are `[f64; N]` and the IK's matrices have static sizes (on the stack); otherwise it is
//! the same arithmetic as the chain's own methods. The simulator's 7-joint arm uses it.

use nalgebra::{Const, Isometry3, SMatrix};

use crate::chain::{Chain, KinematicsError};
use crate::ik::{IkFailure, IkOptions, IkSolution, Solver};

/// A chain with exactly `N` movable joints.
#[derive(Debug, Clone)]
pub struct FixedChain<const N: usize> {
    chain: Chain,
}

fn array<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|k| v[k])
}

impl<const N: usize> FixedChain<N> {
    /// Wraps `chain`, which must have `N` movable joints.
    pub fn new(chain: Chain) -> Result<FixedChain<N>, KinematicsError> {
        if chain.dof() != N {
            return Err(KinematicsError::JointCount {
                base: chain.base().into(),
                tip: chain.tip().into(),
                found: chain.dof(),
                expected: N,
            });
        }
        Ok(FixedChain { chain })
    }

    /// The chain (names, all URDF joints, link poses, …).
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// Lower and upper limits (arm order).
    pub fn limits(&self) -> ([f64; N], [f64; N]) {
        let (lo, hi) = self.chain.limits();
        (array(&lo), array(&hi))
    }

    /// Clamps `q` into the joint limits; returns whether anything changed.
    pub fn clamp(&self, q: &mut [f64; N]) -> bool {
        self.chain.clamp(q)
    }

    /// Forward kinematics base → tip.
    pub fn fk(&self, q: &[f64; N]) -> Isometry3<f64> {
        self.chain.fk(q)
    }

    /// Pose of `tip · tool` and its 6×N geometric Jacobian (rows: linear, angular; base frame).
    pub fn jacobian(&self, q: &[f64; N], tool: &Isometry3<f64>) -> (Isometry3<f64>, SMatrix<f64, 6, N>) {
        self.chain.jacobian_sized(Const::<N>, q, tool)
    }

    /// [`Chain::solve_ik`] with array joints.
    pub fn solve_ik(
        &self,
        target: &Isometry3<f64>,
        tool: &Isometry3<f64>,
        seed: &[f64; N],
        home: Option<&[f64; N]>,
        opts: &IkOptions,
    ) -> Result<IkSolution<[f64; N]>, IkFailure> {
        let solver = Solver { chain: &self.chain, dim: Const::<N>, target, tool, opts };
        solver.solve(seed, home.map(|h| h.as_slice())).map(|s| s.map_joints(|q| array(&q)))
    }

    /// [`Chain::ik_best_effort`] with array joints.
    pub fn ik_best_effort(
        &self,
        target: &Isometry3<f64>,
        tool: &Isometry3<f64>,
        seed: &[f64; N],
        opts: &IkOptions,
    ) -> IkSolution<[f64; N]> {
        let solver = Solver { chain: &self.chain, dim: Const::<N>, target, tool, opts };
        solver.attempt(seed.to_vec(), seed).map_joints(|q| array(&q))
    }
}
