//! Damped-least-squares IK with joint limits and deterministic restarts.
//!
//! An attempt runs up to `max_iterations` damped least-squares steps from a start
//! configuration: the step toward the target is capped (0.1 m, 0.5 rad) so the linearisation
//! holds, the damping drops a hundredfold near the goal so the last millimetre converges, each
//! step is clamped into the joint limits, and while the tip is far from the goal a weak
//! null-space term pulls toward the seed. Attempts start from the seed, then the home
//! configuration (if any), then `restarts` configurations drawn uniformly inside the limits
//! (±π for unlimited joints) from ChaCha8 seeded with `rng_seed`. The first converged attempt
//! ends the search; the answer is the best attempt so far (scored position + 0.1 · rotation).
//!
//! These are the simulator's IK semantics, and its success rates and benchmarks depend on them
//! bit for bit (`gap_connector_sim/tests/ik_golden.rs`).

use nalgebra::{
    DefaultAllocator, Dim, Isometry3, Matrix6, OMatrix, OVector, U1, U6, UnitQuaternion, Vector3, Vector6,
    allocator::Allocator,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::chain::Chain;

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
    /// Seed of the restart generator (restarts are deterministic).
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

/// An IK answer: converged from [`Chain::solve_ik`], or the best effort of one attempt.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution<J = Vec<f64>> {
    /// Joint positions (arm order), within the limits.
    pub joints: J,
    /// Remaining position error, m.
    pub position_error_m: f64,
    /// Remaining orientation error, rad.
    pub rotation_error_rad: f64,
    /// Iterations used (over all attempts for [`Chain::solve_ik`]).
    pub iterations: usize,
}

impl IkSolution {
    /// The same answer with the joints converted (e.g. into an array).
    pub(crate) fn map_joints<J>(self, f: impl FnOnce(Vec<f64>) -> J) -> IkSolution<J> {
        IkSolution {
            joints: f(self.joints),
            position_error_m: self.position_error_m,
            rotation_error_rad: self.rotation_error_rad,
            iterations: self.iterations,
        }
    }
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

impl Chain {
    /// IK for `tip · tool` to reach `target` (base frame), from `seed` (the current joints),
    /// then `home`, then the restarts (module docs). `seed` and `home` have [`Chain::dof`]
    /// values in arm order.
    pub fn solve_ik(
        &self,
        target: &Isometry3<f64>,
        tool: &Isometry3<f64>,
        seed: &[f64],
        home: Option<&[f64]>,
        opts: &IkOptions,
    ) -> Result<IkSolution, IkFailure> {
        Solver { chain: self, dim: nalgebra::Dyn(self.dof()), target, tool, opts }.solve(seed, home)
    }

    /// One attempt from `seed` with no restarts, returned even when it did not converge (joint
    /// limits respected): for small per-step targets.
    pub fn ik_best_effort(
        &self,
        target: &Isometry3<f64>,
        tool: &Isometry3<f64>,
        seed: &[f64],
        opts: &IkOptions,
    ) -> IkSolution {
        Solver { chain: self, dim: nalgebra::Dyn(self.dof()), target, tool, opts }.attempt(seed.to_vec(), seed)
    }
}

/// One IK problem, with matrices of `dim` columns (static or dynamic: the same arithmetic).
pub(crate) struct Solver<'a, D> {
    pub chain: &'a Chain,
    pub dim: D,
    pub target: &'a Isometry3<f64>,
    pub tool: &'a Isometry3<f64>,
    pub opts: &'a IkOptions,
}

fn converged(s: &IkSolution, opts: &IkOptions) -> bool {
    s.position_error_m <= opts.position_tolerance_m && s.rotation_error_rad <= opts.rotation_tolerance_rad
}

fn score(s: &IkSolution) -> f64 {
    s.position_error_m + 0.1 * s.rotation_error_rad
}

impl<D: Dim> Solver<'_, D>
where
    DefaultAllocator: Allocator<U6, D> + Allocator<D, U6> + Allocator<D, D> + Allocator<D>,
{
    /// Attempts from the seed, the home configuration and the restarts until one converges.
    pub fn solve(&self, seed: &[f64], home: Option<&[f64]>) -> Result<IkSolution, IkFailure> {
        let mut restarts = Restarts::new(self.chain, self.opts.rng_seed);
        let attempts = self.opts.restarts + 1 + usize::from(home.is_some());
        let mut best: Option<IkSolution> = None;
        let mut iterations = 0;
        for attempt in 0..attempts {
            let start = match (attempt, home) {
                (0, _) => seed.to_vec(),
                (1, Some(h)) => h.to_vec(),
                _ => restarts.draw(),
            };
            let sol = self.attempt(start, seed);
            iterations += sol.iterations;
            let ok = converged(&sol, self.opts);
            // Kept unless strictly better (NaN scores never replace).
            let kept = match best.take() {
                Some(b) if score(&sol).partial_cmp(&score(&b)) != Some(std::cmp::Ordering::Less) => b,
                _ => sol,
            };
            if ok {
                return Ok(IkSolution { iterations, ..kept });
            }
            best = Some(kept);
        }
        let (pe, re) = best.map_or((f64::INFINITY, f64::INFINITY), |b| (b.position_error_m, b.rotation_error_rad));
        Err(IkFailure { position_error_m: pe, rotation_error_rad: re, attempts })
    }

    /// One damped-least-squares attempt from `start`; a weak null-space term pulls toward `rest`.
    pub fn attempt(&self, start: Vec<f64>, rest: &[f64]) -> IkSolution {
        let (chain, opts, target, dim) = (self.chain, self.opts, self.target, self.dim);
        let n = chain.dof();
        let (lo, hi) = chain.limits();
        let mut q = start;
        chain.clamp(&mut q);
        let lambda2 = opts.damping * opts.damping;
        let (mut pe, mut re) = (f64::INFINITY, f64::INFINITY);
        let mut iterations = 0;
        for it in 0..opts.max_iterations {
            iterations = it + 1;
            let (ee, jac) = chain.jacobian_sized(dim, &q, self.tool);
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
            let jjt: Matrix6<f64> = &jac * jac.transpose() + Matrix6::identity() * lam2;
            let Some(inv) = jjt.try_inverse() else { break };
            let jpinv: OMatrix<f64, D, U6> = jac.transpose() * inv;
            let mut dq: OVector<f64, D> = &jpinv * err;
            // Null-space pull toward the rest posture, with a small gain, only while far from
            // the goal: the damped projector is not exact.
            if pe > 1e-2 {
                let null = OMatrix::<f64, D, D>::identity_generic(dim, dim) - &jpinv * &jac;
                let bias = OVector::<f64, D>::from_iterator_generic(dim, U1, (0..n).map(|k| 0.05 * (rest[k] - q[k])));
                dq += null * bias;
            }
            for k in 0..n {
                q[k] = (q[k] + dq[k]).clamp(lo[k], hi[k]);
            }
        }
        IkSolution { joints: q, position_error_m: pe, rotation_error_rad: re, iterations }
    }
}

/// Restart configurations: uniform inside each joint's limits (±π when unlimited), ChaCha8.
struct Restarts {
    rng: ChaCha8Rng,
    ranges: Vec<(f64, f64)>,
}

impl Restarts {
    fn new(chain: &Chain, seed: u64) -> Restarts {
        let (lo, hi) = chain.limits();
        let pi = std::f64::consts::PI;
        let bound = |v: f64, unlimited: f64| if v.is_finite() { v } else { unlimited };
        let ranges = lo.iter().zip(&hi).map(|(&l, &h)| (bound(l, -pi), bound(h, pi))).collect();
        Restarts { rng: ChaCha8Rng::seed_from_u64(seed), ranges }
    }

    fn draw(&mut self) -> Vec<f64> {
        self.ranges.iter().map(|&(lo, hi)| self.rng.random_range(lo..hi)).collect()
    }
}
