//! FollowJointTrajectory semantics of ros2_control's `JointTrajectoryController` (Jazzy), as pure
//! functions: goal validation (joints matched by **name**), sampling (linear between points,
//! cubic Hermite where both ends carry velocities, the first segment starting from the state
//! the goal found), and the tolerance checks that decide the result's `error_code`.

use gap_msgs::control_msgs::{FollowJointTrajectoryGoal, FollowJointTrajectoryResult};

use crate::kinematics::{ARM_DOF, ArmJoints};

/// Why a goal is rejected (the goal response says `accepted: false`; the text is logged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GoalRejection {
    /// A joint the controller does not command (`INVALID_JOINTS` in the result codes).
    #[error("incoming joint `{0}` doesn't match the controller's joints")]
    UnknownJoint(String),
    /// A joint listed twice.
    #[error("joint `{0}` is listed twice")]
    DuplicateJoint(String),
    /// Not every controller joint is in the goal and partial goals are off.
    #[error(
        "joints on incoming trajectory don't match the controller joints (missing {0:?}; allow_partial_joints_goal is false)"
    )]
    PartialGoal(Vec<String>),
    /// Anything else `INVALID_GOAL` covers: empty trajectory, wrong sizes, non-finite values,
    /// times not strictly increasing, a multi-DOF trajectory.
    #[error("{0}")]
    Invalid(String),
}

impl GoalRejection {
    /// The FollowJointTrajectory result code this rejection corresponds to.
    pub fn error_code(&self) -> i32 {
        match self {
            GoalRejection::UnknownJoint(_) | GoalRejection::DuplicateJoint(_) | GoalRejection::PartialGoal(_) => {
                FollowJointTrajectoryResult::INVALID_JOINTS
            }
            GoalRejection::Invalid(_) => FollowJointTrajectoryResult::INVALID_GOAL,
        }
    }
}

/// One point, expanded to all 7 arm joints (controller order).
#[derive(Debug, Clone, PartialEq)]
pub struct Knot {
    /// Seconds after the trajectory start.
    pub t: f64,
    /// Positions, controller order.
    pub q: ArmJoints,
    /// Velocities, if the point carried them.
    pub v: Option<ArmJoints>,
}

/// A validated goal, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The goal's joint names, in the goal's order (feedback uses this order).
    pub goal_joints: Vec<String>,
    /// For each goal joint, its controller index.
    pub index: Vec<usize>,
    /// The knots.
    pub knots: Vec<Knot>,
    /// Absolute start time (sim seconds); `None` = start when accepted.
    pub start_stamp: Option<f64>,
    /// Per controller joint: path tolerance (rad, `None` = unchecked).
    pub path_tol: [Option<f64>; ARM_DOF],
    /// Per controller joint: goal tolerance (rad, `None` = unchecked).
    pub goal_tol: [Option<f64>; ARM_DOF],
    /// Seconds after the end the goal may take to settle into tolerance.
    pub goal_time_tol: f64,
}

/// Controller defaults that a goal may override.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Goal position tolerance per joint, rad (0 = unchecked).
    pub goal: f64,
    /// Seconds allowed after the trajectory end to get within the goal tolerance.
    pub goal_time: f64,
}

fn tol_from(goal_value: f64, default: Option<f64>) -> Option<f64> {
    if goal_value > 0.0 {
        Some(goal_value)
    } else if goal_value < 0.0 {
        None
    } else {
        default
    }
}

/// Validates `goal` against the controller joints `joints` and builds its [`Plan`]. Missing
/// joints (with `allow_partial`) hold `hold` (the current command).
pub fn plan(
    goal: &FollowJointTrajectoryGoal,
    joints: &[String],
    hold: &ArmJoints,
    allow_partial: bool,
    defaults: Tolerances,
) -> Result<Plan, GoalRejection> {
    let inv = |s: String| GoalRejection::Invalid(s);
    let traj = &goal.trajectory;
    if !goal.multi_dof_trajectory.joint_names.is_empty() || !goal.multi_dof_trajectory.points.is_empty() {
        return Err(inv("multi-DOF trajectories are not supported by this controller".into()));
    }
    if traj.joint_names.is_empty() {
        return Err(inv("empty joint names on incoming trajectory".into()));
    }
    if traj.points.is_empty() {
        return Err(inv("empty trajectory received".into()));
    }
    let mut index = Vec::with_capacity(traj.joint_names.len());
    for (i, name) in traj.joint_names.iter().enumerate() {
        if traj.joint_names[..i].contains(name) {
            return Err(GoalRejection::DuplicateJoint(name.clone()));
        }
        let k = joints.iter().position(|j| j == name).ok_or_else(|| GoalRejection::UnknownJoint(name.clone()))?;
        if k >= ARM_DOF {
            return Err(GoalRejection::UnknownJoint(name.clone()));
        }
        index.push(k);
    }
    if !allow_partial && index.len() != joints.len().min(ARM_DOF) {
        let missing = joints.iter().take(ARM_DOF).filter(|j| !traj.joint_names.contains(j)).cloned().collect();
        return Err(GoalRejection::PartialGoal(missing));
    }
    let n = index.len();
    let mut knots: Vec<Knot> = Vec::with_capacity(traj.points.len());
    for (p_i, p) in traj.points.iter().enumerate() {
        let t = p.time_from_start.as_secs_f64();
        if p.positions.len() != n {
            return Err(inv(format!("point {p_i}: {} positions for {n} joints", p.positions.len())));
        }
        if !(p.velocities.is_empty() || p.velocities.len() == n) {
            return Err(inv(format!("point {p_i}: {} velocities for {n} joints", p.velocities.len())));
        }
        if !(p.accelerations.is_empty() || p.accelerations.len() == n) {
            return Err(inv(format!("point {p_i}: {} accelerations for {n} joints", p.accelerations.len())));
        }
        if p.positions.iter().chain(&p.velocities).chain(&p.accelerations).any(|v| !v.is_finite()) || !t.is_finite() {
            return Err(inv(format!("point {p_i}: non-finite values")));
        }
        if t < 0.0 {
            return Err(inv(format!("point {p_i}: negative time_from_start")));
        }
        if let Some(prev) = knots.last()
            && t <= prev.t
        {
            return Err(inv(format!("time between points {} and {p_i} is not strictly increasing", p_i - 1)));
        }
        let mut q = knots.last().map_or(*hold, |k| k.q);
        for (j, &k) in index.iter().enumerate() {
            q[k] = p.positions[j];
        }
        let v = (!p.velocities.is_empty()).then(|| {
            let mut v = [0.0; ARM_DOF];
            for (j, &k) in index.iter().enumerate() {
                v[k] = p.velocities[j];
            }
            v
        });
        knots.push(Knot { t, q, v });
    }
    let stamp = traj.header.stamp.as_secs_f64();
    let default_goal = (defaults.goal > 0.0).then_some(defaults.goal);
    let mut path_tol = [None; ARM_DOF];
    let mut goal_tol = [None; ARM_DOF];
    for &k in &index {
        goal_tol[k] = default_goal;
    }
    for t in &goal.path_tolerance {
        if let Some(k) = joints.iter().take(ARM_DOF).position(|j| *j == t.name) {
            path_tol[k] = tol_from(t.position, None);
        }
    }
    for t in &goal.goal_tolerance {
        if let Some(k) = joints.iter().take(ARM_DOF).position(|j| *j == t.name) {
            goal_tol[k] = tol_from(t.position, default_goal);
        }
    }
    let gt = goal.goal_time_tolerance.as_secs_f64();
    Ok(Plan {
        goal_joints: traj.joint_names.clone(),
        index,
        knots,
        start_stamp: (stamp > 0.0).then_some(stamp),
        path_tol,
        goal_tol,
        goal_time_tol: if gt > 0.0 { gt } else { defaults.goal_time },
    })
}

/// A plan in execution: the state it started from and when.
#[derive(Debug, Clone, PartialEq)]
pub struct Running {
    /// The plan.
    pub plan: Plan,
    /// Sim time the trajectory's `time_from_start` counts from.
    pub t0: f64,
    /// The commanded joints when the goal was accepted.
    pub from: ArmJoints,
}

fn hermite(q0: f64, v0: f64, q1: f64, v1: f64, h: f64, s: f64) -> (f64, f64) {
    let (s2, s3) = (s * s, s * s * s);
    let q = (2.0 * s3 - 3.0 * s2 + 1.0) * q0
        + (s3 - 2.0 * s2 + s) * h * v0
        + (-2.0 * s3 + 3.0 * s2) * q1
        + (s3 - s2) * h * v1;
    let dq = ((6.0 * s2 - 6.0 * s) * q0
        + (3.0 * s2 - 4.0 * s + 1.0) * h * v0
        + (-6.0 * s2 + 6.0 * s) * q1
        + (3.0 * s2 - 2.0 * s) * h * v1)
        / h;
    (q, dq)
}

impl Running {
    /// Duration of the trajectory, seconds after `t0`.
    pub fn duration(&self) -> f64 {
        self.plan.knots.last().map_or(0.0, |k| k.t)
    }

    /// Desired positions and velocities at sim time `now`; before `t0` the start state holds,
    /// after the end the last point holds.
    pub fn sample(&self, now: f64) -> (ArmJoints, ArmJoints) {
        let t = now - self.t0;
        let knots = &self.plan.knots;
        if t <= 0.0 || knots.is_empty() {
            return (self.from, [0.0; ARM_DOF]);
        }
        let i = knots.iter().position(|k| k.t >= t);
        let Some(i) = i else {
            let last = &knots[knots.len() - 1];
            return (last.q, [0.0; ARM_DOF]);
        };
        let (ta, qa, va) = if i == 0 {
            (0.0, self.from, Some([0.0; ARM_DOF]))
        } else {
            let k = &knots[i - 1];
            (k.t, k.q, k.v)
        };
        let kb = &knots[i];
        let h = kb.t - ta;
        if h <= 0.0 {
            return (kb.q, kb.v.unwrap_or([0.0; ARM_DOF]));
        }
        let s = ((t - ta) / h).clamp(0.0, 1.0);
        let mut q = [0.0; ARM_DOF];
        let mut v = [0.0; ARM_DOF];
        for k in 0..ARM_DOF {
            match (va, kb.v) {
                (Some(va), Some(vb)) => (q[k], v[k]) = hermite(qa[k], va[k], kb.q[k], vb[k], h, s),
                _ => {
                    q[k] = qa[k] + s * (kb.q[k] - qa[k]);
                    v[k] = (kb.q[k] - qa[k]) / h;
                }
            }
        }
        (q, v)
    }

    /// What the controller decides at `now` given the measured joints: keep going, succeed, or
    /// abort with a result code.
    pub fn check(&self, now: f64, desired: &ArmJoints, actual: &ArmJoints) -> Verdict {
        let t = now - self.t0;
        let end = self.duration();
        for k in 0..ARM_DOF {
            if let Some(tol) = self.plan.path_tol[k]
                && t <= end
                && (actual[k] - desired[k]).abs() > tol
            {
                return Verdict::Abort {
                    code: FollowJointTrajectoryResult::PATH_TOLERANCE_VIOLATED,
                    text: format!(
                        "Aborted due to path tolerance violation (joint {k}: error {:.4} rad)",
                        (actual[k] - desired[k]).abs()
                    ),
                };
            }
        }
        if t < end {
            return Verdict::Running;
        }
        let last = self.plan.knots.last().map_or(self.from, |k| k.q);
        let within = (0..ARM_DOF).all(|k| self.plan.goal_tol[k].is_none_or(|tol| (actual[k] - last[k]).abs() <= tol));
        if within {
            return Verdict::Succeeded;
        }
        if t > end + self.plan.goal_time_tol {
            return Verdict::Abort {
                code: FollowJointTrajectoryResult::GOAL_TOLERANCE_VIOLATED,
                text: format!(
                    "Aborted due to goal_time_tolerance exceeding by {:.3} seconds",
                    t - end - self.plan.goal_time_tol
                ),
            };
        }
        Verdict::Running
    }
}

/// The controller's decision on a running goal.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Keep executing.
    Running,
    /// Reached within the goal tolerances.
    Succeeded,
    /// Stop and hold; the result carries `code` and `text`.
    Abort {
        /// FollowJointTrajectory result code.
        code: i32,
        /// Result error string.
        text: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use gap_msgs::builtin_interfaces::Duration;
    use gap_msgs::trajectory_msgs::JointTrajectoryPoint;

    fn joints() -> Vec<String> {
        let mut v: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
        v.push("panda_finger_joint1".into());
        v.push("panda_finger_joint2".into());
        v
    }

    fn goal(names: &[&str], points: &[(&[f64], f64)]) -> FollowJointTrajectoryGoal {
        let mut g = FollowJointTrajectoryGoal::default();
        g.trajectory.joint_names = names.iter().map(|s| s.to_string()).collect();
        g.trajectory.points = points
            .iter()
            .map(|(q, t)| JointTrajectoryPoint {
                positions: q.to_vec(),
                time_from_start: Duration::from_secs_f64(*t),
                ..Default::default()
            })
            .collect();
        g
    }

    const D: Tolerances = Tolerances { goal: 0.02, goal_time: 1.0 };
    const ALL: [&str; 7] = [
        "panda_joint7",
        "panda_joint1",
        "panda_joint3",
        "panda_joint2",
        "panda_joint5",
        "panda_joint4",
        "panda_joint6",
    ];

    #[test]
    fn matches_joints_by_name_not_order() {
        let g = goal(&ALL, &[(&[7.0, 1.0, 3.0, 2.0, 5.0, 4.0, 6.0], 1.0)]);
        let p = plan(&g, &joints(), &[0.0; 7], false, D).unwrap();
        assert_eq!(p.knots[0].q, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        let r = Running { plan: p, t0: 10.0, from: [0.0; 7] };
        assert_eq!(r.sample(10.5).0[6], 3.5);
        assert_eq!(r.sample(12.0).0, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        assert_eq!(r.sample(9.0).0, [0.0; 7]);
    }

    #[test]
    fn rejects_bad_goals_with_the_jtc_codes() {
        let j = joints();
        let e = plan(&goal(&["panda_joint1", "elbow"], &[(&[0.0, 0.0], 1.0)]), &j, &[0.0; 7], true, D).unwrap_err();
        assert_eq!(e, GoalRejection::UnknownJoint("elbow".into()));
        assert_eq!(e.error_code(), FollowJointTrajectoryResult::INVALID_JOINTS);
        let e = plan(&goal(&["panda_finger_joint1"], &[(&[0.0], 1.0)]), &j, &[0.0; 7], true, D).unwrap_err();
        assert!(matches!(e, GoalRejection::UnknownJoint(_)));
        let e = plan(&goal(&["panda_joint1"], &[(&[0.0], 1.0)]), &j, &[0.0; 7], false, D).unwrap_err();
        assert!(matches!(e, GoalRejection::PartialGoal(ref m) if m.len() == 6));
        assert!(plan(&goal(&["panda_joint1"], &[(&[0.5], 1.0)]), &j, &[0.0; 7], true, D).is_ok());
        let e = plan(&goal(&ALL, &[]), &j, &[0.0; 7], false, D).unwrap_err();
        assert_eq!(e.error_code(), FollowJointTrajectoryResult::INVALID_GOAL);
        assert!(plan(&goal(&ALL, &[(&[0.0; 6], 1.0)]), &j, &[0.0; 7], false, D).is_err());
        assert!(plan(&goal(&ALL, &[(&[f64::NAN; 7], 1.0)]), &j, &[0.0; 7], false, D).is_err());
        assert!(plan(&goal(&ALL, &[(&[0.0; 7], 1.0), (&[0.0; 7], 1.0)]), &j, &[0.0; 7], false, D).is_err());
        let dup = ["panda_joint1", "panda_joint1"];
        assert!(matches!(
            plan(&goal(&dup, &[(&[0.0; 2], 1.0)]), &j, &[0.0; 7], true, D),
            Err(GoalRejection::DuplicateJoint(_))
        ));
    }

    #[test]
    fn verdicts_follow_goal_and_path_tolerances() {
        let g = goal(&ALL, &[(&[1.0; 7], 1.0)]);
        let p = plan(&g, &joints(), &[0.0; 7], false, D).unwrap();
        let r = Running { plan: p, t0: 0.0, from: [0.0; 7] };
        assert_eq!(r.check(0.5, &[0.5; 7], &[0.4; 7]), Verdict::Running);
        assert_eq!(r.check(1.1, &[1.0; 7], &[0.99; 7]), Verdict::Succeeded);
        assert_eq!(r.check(1.5, &[1.0; 7], &[0.9; 7]), Verdict::Running);
        assert!(matches!(r.check(2.1, &[1.0; 7], &[0.9; 7]), Verdict::Abort { code: -5, .. }));
        let mut g2 = g.clone();
        g2.path_tolerance.push(gap_msgs::control_msgs::JointTolerance {
            name: "panda_joint2".into(),
            position: 0.05,
            ..Default::default()
        });
        let r2 = Running { plan: plan(&g2, &joints(), &[0.0; 7], false, D).unwrap(), t0: 0.0, from: [0.0; 7] };
        assert!(matches!(r2.check(0.5, &[0.5; 7], &[0.4; 7]), Verdict::Abort { code: -4, .. }));
    }

    #[test]
    fn hermite_segments_hit_knots_and_velocities() {
        let mut g = goal(&ALL, &[(&[1.0; 7], 1.0), (&[2.0; 7], 2.0)]);
        g.trajectory.points[0].velocities = vec![1.0; 7];
        g.trajectory.points[1].velocities = vec![0.0; 7];
        let r = Running { plan: plan(&g, &joints(), &[0.0; 7], false, D).unwrap(), t0: 0.0, from: [0.0; 7] };
        let (q, v) = r.sample(1.0);
        assert!((q[0] - 1.0).abs() < 1e-12 && (v[0] - 1.0).abs() < 1e-9);
        let (q, _) = r.sample(1.5);
        assert!(q[0] > 1.5 && q[0] < 2.0);
    }
}
