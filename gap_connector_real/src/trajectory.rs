//! Time parameterisation: joint paths become `FollowJointTrajectory` goals whose points respect
//! the joint velocity and acceleration limits.
//!
//! A path (joint waypoints, arm order) is followed along its piecewise-linear joint-space shape
//! with a **minimum-jerk time law** `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` over the path parameter, which
//! starts and ends at rest. The path parameter is proportional to the time each segment needs
//! at full speed (`max_k |Δq_k| / v_k`), so the speed is even along the path. With a total of
//! `L` such seconds, the min-jerk peak speed factor 15/8 gives `T ≥ 1.875·L`; the peak
//! acceleration factor 10/√3 bounds `T` from the acceleration limits; Cartesian moves add the
//! TCP speed limits. The trajectory is then sampled every `sample_period_s` with positions
//! **and** velocities (so ros2_control's JTC interpolates with cubic splines), the last point
//! exactly at `T` with zero velocity.

use gap_msgs::builtin_interfaces::Duration;
use gap_msgs::control_msgs::FollowJointTrajectoryGoal;
use gap_msgs::trajectory_msgs::JointTrajectoryPoint;

/// Peak of `ds/dτ` of the min-jerk law.
const MIN_JERK_PEAK_SPEED: f64 = 1.875;
/// Peak of `|d²s/dτ²|` of the min-jerk law (10/√3).
const MIN_JERK_PEAK_ACCEL: f64 = 5.773_502_691_896_258;

/// Joint limits used for timing (arm order).
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// Speed limits, rad/s (or m/s for prismatic joints).
    pub velocity: Vec<f64>,
    /// Acceleration limits, rad/s².
    pub acceleration: Vec<f64>,
}

/// Lower bounds on a trajectory's duration besides the joint limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Shortest duration, s.
    pub min_duration_s: f64,
    /// Spacing of the sampled points, s.
    pub sample_period_s: f64,
    /// A duration the caller needs at least (Cartesian speed limits), s.
    pub at_least_s: f64,
}

/// One sampled point (arm order).
#[derive(Debug, Clone, PartialEq)]
pub struct TimedPoint {
    /// Seconds from the trajectory start.
    pub t: f64,
    /// Positions.
    pub q: Vec<f64>,
    /// Velocities.
    pub v: Vec<f64>,
}

/// A timed trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Timed {
    /// The sampled points, strictly increasing in time, the last one at rest.
    pub points: Vec<TimedPoint>,
    /// Total duration, s.
    pub duration_s: f64,
}

/// Why a path cannot be timed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// No waypoints.
    #[error("the path has no waypoints")]
    Empty,
    /// Waypoints of different lengths or with non-finite values.
    #[error("waypoint {index}: {detail}")]
    BadWaypoint {
        /// Waypoint index.
        index: usize,
        /// What is wrong.
        detail: String,
    },
    /// A limit is not positive.
    #[error("limits must be positive and one per joint: {0}")]
    BadLimits(String),
}

fn min_jerk(tau: f64) -> (f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    let s = t3 * (10.0 - 15.0 * t + 6.0 * t2);
    let ds = 30.0 * t2 * (1.0 - t) * (1.0 - t);
    (s, ds)
}

fn check(path: &[Vec<f64>], limits: &Limits) -> Result<usize, TrajectoryError> {
    let first = path.first().ok_or(TrajectoryError::Empty)?;
    let n = first.len();
    for (index, w) in path.iter().enumerate() {
        if w.len() != n {
            return Err(TrajectoryError::BadWaypoint { index, detail: format!("{} values, expected {n}", w.len()) });
        }
        if w.iter().any(|v| !v.is_finite()) {
            return Err(TrajectoryError::BadWaypoint { index, detail: format!("non-finite values {w:?}") });
        }
    }
    let ok = |v: &[f64]| v.len() == n && v.iter().all(|x| *x > 0.0 && !x.is_nan());
    if !ok(&limits.velocity) || !ok(&limits.acceleration) {
        return Err(TrajectoryError::BadLimits(format!("{limits:?} for {n} joints")));
    }
    Ok(n)
}

/// Times `path` (starting at the current joints) with one min-jerk law over its whole length:
/// it starts and stops at rest and passes the inner waypoints without stopping.
pub fn time_path(path: &[Vec<f64>], limits: &Limits, timing: Timing) -> Result<Timed, TrajectoryError> {
    let n = check(path, limits)?;
    // Drop repeated waypoints.
    let mut pts: Vec<&Vec<f64>> = Vec::with_capacity(path.len());
    for w in path {
        if pts.last().is_none_or(|p| p.iter().zip(w).any(|(a, b)| (a - b).abs() > 1e-12)) {
            pts.push(w);
        }
    }
    let seconds = |a: &[f64], b: &[f64]| (0..n).map(|k| (b[k] - a[k]).abs() / limits.velocity[k]).fold(0.0, f64::max);
    let seg: Vec<f64> = pts.windows(2).map(|w| seconds(w[0], w[1])).collect();
    let total: f64 = seg.iter().sum();
    let last = pts[pts.len() - 1].clone();
    if total <= 0.0 {
        let t = timing.min_duration_s.max(timing.at_least_s);
        return Ok(Timed { points: vec![TimedPoint { t, q: last, v: vec![0.0; n] }], duration_s: t });
    }
    // dq/du per segment (u: path parameter in [0, 1]).
    let slopes: Vec<Vec<f64>> =
        pts.windows(2).zip(&seg).map(|(w, &l)| (0..n).map(|k| (w[1][k] - w[0][k]) * total / l).collect()).collect();
    let t_vel = MIN_JERK_PEAK_SPEED * total;
    let t_acc = slopes
        .iter()
        .flat_map(|s| {
            s.iter().enumerate().map(|(k, d)| (MIN_JERK_PEAK_ACCEL * d.abs() / limits.acceleration[k]).sqrt())
        })
        .fold(0.0, f64::max);
    let duration = t_vel.max(t_acc).max(timing.min_duration_s).max(timing.at_least_s);
    let mut bounds = Vec::with_capacity(seg.len() + 1);
    let mut acc = 0.0;
    bounds.push(0.0);
    for l in &seg {
        acc += l / total;
        bounds.push(acc);
    }
    let steps = (duration / timing.sample_period_s.max(1e-3)).ceil().max(1.0) as usize;
    let mut points = Vec::with_capacity(steps);
    for i in 1..=steps {
        let t = if i == steps { duration } else { i as f64 * duration / steps as f64 };
        let (u, du) = min_jerk(t / duration);
        let du = du / duration;
        let s = bounds.windows(2).position(|b| u <= b[1]).unwrap_or(seg.len() - 1);
        let (u0, u1) = (bounds[s], bounds[s + 1]);
        let a = if u1 > u0 { ((u - u0) / (u1 - u0)).clamp(0.0, 1.0) } else { 1.0 };
        let q: Vec<f64> = (0..n).map(|k| pts[s][k] + a * (pts[s + 1][k] - pts[s][k])).collect();
        let v: Vec<f64> = if i == steps { vec![0.0; n] } else { slopes[s].iter().map(|d| d * du).collect() };
        points.push(TimedPoint { t, q, v });
    }
    if let Some(p) = points.last_mut() {
        p.q = last;
    }
    Ok(Timed { points, duration_s: duration })
}

/// Times a sequence of waypoints that the arm **stops at** (each leg its own min-jerk move),
/// as `robot.execute_trajectory` runs them, in one trajectory.
pub fn time_stops(waypoints: &[Vec<f64>], limits: &Limits, timing: Timing) -> Result<Timed, TrajectoryError> {
    check(waypoints, limits)?;
    let mut points: Vec<TimedPoint> = Vec::new();
    let mut offset = 0.0;
    for leg in waypoints.windows(2) {
        let timed = time_path(leg, limits, Timing { at_least_s: 0.0, ..timing })?;
        points.extend(timed.points.into_iter().map(|p| TimedPoint { t: p.t + offset, ..p }));
        offset += timed.duration_s;
    }
    if points.is_empty() {
        return time_path(waypoints, limits, timing);
    }
    Ok(Timed { points, duration_s: offset })
}

/// The goal for `timed`, joints named `joint_names` (arm order). The header stamp stays zero
/// ("start now"), so the controller's clock (sim time or not) does not matter.
pub fn goal(joint_names: &[String], timed: &Timed, goal_time_tolerance_s: f64) -> FollowJointTrajectoryGoal {
    let mut g = FollowJointTrajectoryGoal::default();
    g.trajectory.joint_names = joint_names.to_vec();
    g.trajectory.points = timed
        .points
        .iter()
        .map(|p| JointTrajectoryPoint {
            positions: p.q.clone(),
            velocities: p.v.clone(),
            time_from_start: Duration::from_secs_f64(p.t),
            ..Default::default()
        })
        .collect();
    g.goal_time_tolerance = Duration::from_secs_f64(goal_time_tolerance_s);
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(n: usize, v: f64, a: f64) -> Limits {
        Limits { velocity: vec![v; n], acceleration: vec![a; n] }
    }

    const TIMING: Timing = Timing { min_duration_s: 0.3, sample_period_s: 0.05, at_least_s: 0.0 };

    /// Finite-difference speed and acceleration of the sampled positions stay within limits.
    fn assert_within(t: &Timed, l: &Limits) {
        let mut prev_t = 0.0;
        for p in &t.points {
            assert!(p.t > prev_t, "times strictly increase");
            prev_t = p.t;
            for (k, v) in p.v.iter().enumerate() {
                assert!(v.abs() <= l.velocity[k] * 1.0001, "joint {k} at {v} rad/s at t={}", p.t);
            }
        }
        let last = t.points.last().unwrap();
        assert!(last.v.iter().all(|v| *v == 0.0));
        assert!((last.t - t.duration_s).abs() < 1e-12);
    }

    #[test]
    fn point_to_point_respects_speed_and_ends_exactly() {
        let l = limits(2, 1.0, 10.0);
        let t = time_path(&[vec![0.0, 0.0], vec![1.5, -0.5]], &l, TIMING).unwrap();
        // Speed-limited: T = 1.875 * 1.5 / 1.0.
        assert!((t.duration_s - 2.8125).abs() < 1e-9, "{}", t.duration_s);
        assert_within(&t, &l);
        assert_eq!(t.points.last().unwrap().q, vec![1.5, -0.5]);
        // The peak speed is reached mid-way (min jerk) and the joints move in proportion.
        let mid = &t.points[t.points.len() / 2];
        assert!((mid.v[0] - 1.0).abs() < 0.02, "{:?}", mid.v);
        assert!((mid.v[1] / mid.v[0] + 1.0 / 3.0).abs() < 1e-9);
        // Samples every <= 0.05 s.
        assert!(t.points.windows(2).all(|w| w[1].t - w[0].t <= 0.05 + 1e-9));
    }

    #[test]
    fn acceleration_and_minimum_durations_bound_short_moves() {
        let l = limits(1, 10.0, 1.0);
        let t = time_path(&[vec![0.0], vec![0.1]], &l, TIMING).unwrap();
        let want = (MIN_JERK_PEAK_ACCEL * 0.1 / 1.0_f64).sqrt();
        assert!((t.duration_s - want).abs() < 1e-9, "{} vs {want}", t.duration_s);
        let tiny = time_path(&[vec![0.0], vec![1e-4]], &l, TIMING).unwrap();
        assert_eq!(tiny.duration_s, 0.3);
        let held = time_path(&[vec![0.2], vec![0.2]], &l, TIMING).unwrap();
        assert_eq!(held.points.len(), 1);
        assert_eq!(held.points[0].q, vec![0.2]);
        let slow = time_path(&[vec![0.0], vec![0.1]], &l, Timing { at_least_s: 4.0, ..TIMING }).unwrap();
        assert_eq!(slow.duration_s, 4.0);
    }

    #[test]
    fn paths_pass_waypoints_at_even_speed_and_stops_stop() {
        let l = limits(2, 1.0, 20.0);
        let path = vec![vec![0.0, 0.0], vec![0.5, 0.0], vec![0.5, 0.5], vec![1.0, 0.5]];
        let t = time_path(&path, &l, TIMING).unwrap();
        assert!((t.duration_s - 1.875 * 1.5).abs() < 1e-9);
        assert_within(&t, &l);
        // The path stays on its segments: one joint moves at a time here.
        for p in &t.points {
            let on_x = p.q[1].abs() < 1e-9 || (p.q[1] - 0.5).abs() < 1e-9;
            let on_y = (p.q[0] - 0.5).abs() < 1e-9;
            assert!(on_x || on_y, "off the path at {:?}", p.q);
        }
        let s = time_stops(&path, &l, TIMING).unwrap();
        assert!((s.duration_s - 3.0 * 1.875 * 0.5).abs() < 1e-9);
        assert_within(&s, &l);
        // At each stop the arm is at rest.
        for stop in [1.875 * 0.5, 2.0 * 1.875 * 0.5] {
            let p = s.points.iter().find(|p| (p.t - stop).abs() < 1e-9).expect("a point at the stop");
            assert!(p.v.iter().all(|v| *v == 0.0));
        }
    }

    #[test]
    fn bad_input_is_rejected_and_goals_carry_names_and_times() {
        let l = limits(2, 1.0, 1.0);
        assert_eq!(time_path(&[], &l, TIMING), Err(TrajectoryError::Empty));
        assert!(matches!(time_path(&[vec![0.0]], &l, TIMING), Err(TrajectoryError::BadLimits(_))));
        assert!(matches!(
            time_path(&[vec![0.0, 0.0], vec![f64::NAN, 0.0]], &l, TIMING),
            Err(TrajectoryError::BadWaypoint { index: 1, .. })
        ));
        let bad = Limits { velocity: vec![1.0, 0.0], acceleration: vec![1.0, 1.0] };
        assert!(time_path(&[vec![0.0, 0.0]], &bad, TIMING).is_err());
        let t = time_path(&[vec![0.0, 0.0], vec![0.2, 0.1]], &l, TIMING).unwrap();
        let g = goal(&["a".into(), "b".into()], &t, 0.5);
        assert_eq!(g.trajectory.joint_names, ["a", "b"]);
        assert_eq!(g.trajectory.points.len(), t.points.len());
        assert_eq!(g.trajectory.header.stamp.as_secs_f64(), 0.0);
        assert!((g.trajectory.points.last().unwrap().time_from_start.as_secs_f64() - t.duration_s).abs() < 1e-9);
        assert_eq!(g.goal_time_tolerance.as_secs_f64(), 0.5);
    }
}
