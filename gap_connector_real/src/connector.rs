//! [`RealConnector`]: the robot as the tools see it — state from the driver's topics, motion
//! through its actions, kinematics from the URDF.
//!
//! - **State.** Arm joints come from the joint state topic (by name); the EE pose is the
//!   URDF's forward kinematics of those joints (no `/tf` round trip, so it is exactly what IK
//!   inverts); the gripper opening is the mean finger joint position mapped onto 0 (closed) …
//!   1 (open).
//! - **Motion.** IK (seeded from the current joints) gives joint goals; a path is timed
//!   ([`crate::trajectory`]) and sent as one `FollowJointTrajectory` goal; the call waits for
//!   the result, then for the measured joints to settle within the tolerance. One motion at a
//!   time: calls queue on a lock (a second goal would preempt the first in ros2_control).
//! - **Cameras.** The newest image that arrived after the call began (so an observation is
//!   never older than the call), depth and `CameraInfo.k`; the camera pose is looked up on tf
//!   and, where its chain reaches an arm link, composed with the URDF FK of that link.
//! - **Cancellation.** The `ToolContext`'s token cancels the running goal (so does dropping
//!   the call); the call returns `ToolError::Cancelled`.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use gap_core::types::{Quaternion, Se3Pose, Vec3};
use gap_core::{FailureKind, NdArray, Provider, RegistryError, ToolContext, ToolError, ToolRegistry, Value};
use gap_msgs::control_msgs::action::{FollowJointTrajectory, GripperCommand as GripperCommandAction};
use gap_msgs::control_msgs::{
    FollowJointTrajectoryFeedback, FollowJointTrajectoryGoal, FollowJointTrajectoryResult, GripperCommand,
    GripperCommandFeedback, GripperCommandGoal, GripperCommandResult,
};
use gap_msgs::sensor_msgs::Image;
use gap_ros::node::GapNode;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use ros2_client::action::GoalStatusEnum;
use tokio::time::Instant;

use crate::action::{Action, ActionError, Ended};
use crate::config::{Config, ConfigError, GripperConfig};
use crate::error::ConnectorError;
use crate::images;
use crate::io::{ImageRx, Joints, Stamped, Streams, wait_for};
use crate::trajectory::{self, Limits, Timed, Timing};
use gap_kinematics::{Chain, IkOptions, KinematicsError};

type ArmAction = Action<FollowJointTrajectoryGoal, FollowJointTrajectoryResult, FollowJointTrajectoryFeedback>;
type GripAction = Action<GripperCommandGoal, GripperCommandResult, GripperCommandFeedback>;

/// Default `tcp_offset` of `robot.go_to_pose` / `robot.solve_ik`, m in the EE frame (tool spec).
pub const DEFAULT_TCP_OFFSET: [f64; 3] = [0.0, 0.0, -0.1];
/// How many times a goal request is sent before the call fails.
const GOAL_ATTEMPTS: usize = 3;
/// Peak-to-mean speed factor of the min-jerk law (for Cartesian speed limits).
const MIN_JERK_PEAK_SPEED: f64 = 1.875;

/// A pose value `{position: {x, y, z}, rotation: {w, x, y, z}}`.
pub fn pose_value(iso: &Isometry3<f64>) -> Value {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Se3Pose { position: Vec3 { x: t.x, y: t.y, z: t.z }, rotation: Quaternion { w: q.w, x: q.i, y: q.j, z: q.k } }
        .to_value()
}

/// An isometry from a pose value (`None` if it is not a pose, not finite, or its quaternion
/// is zero).
pub fn pose_iso(v: &Value) -> Option<Isometry3<f64>> {
    let p = Se3Pose::from_value(v)?;
    let q = nalgebra::Quaternion::new(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z);
    let t = [p.position.x, p.position.y, p.position.z];
    if !(q.norm().is_finite() && q.norm() > 1e-9) || t.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some(Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::from_quaternion(q)))
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s.max(0.0))
}

fn kin_error(config: &Config, e: KinematicsError) -> ConfigError {
    let key = match &e {
        KinematicsError::Parse(_) | KinematicsError::UnsupportedJoint(_) => "urdf",
        KinematicsError::UnknownLink { link, .. } if *link == config.base_frame => "base_frame",
        KinematicsError::UnknownLink { .. } => "ee_frame",
        KinematicsError::NoChain { .. } => "ee_frame",
        KinematicsError::JointMismatch { .. } | KinematicsError::JointCount { .. } => "arm.joints",
        _ => "urdf",
    };
    config.error(key, format!("{e} (URDF {})", config.urdf.display()))
}

pub(crate) struct Inner {
    pub config: Config,
    pub chain: Chain,
    pub names: Vec<String>,
    limits: Limits,
    ik: IkOptions,
    streams: Streams,
    arm: ArmAction,
    gripper: Option<(GripperConfig, GripAction)>,
    arm_lock: tokio::sync::Mutex<()>,
    gripper_lock: tokio::sync::Mutex<()>,
    /// The last gripper result's position (command units), for grippers without joints.
    last_grip: Mutex<Option<f64>>,
}

/// The connector: config, kinematics, subscriptions and action clients. Cheap to clone; the
/// registered tools keep it alive.
#[derive(Clone)]
pub struct RealConnector {
    pub(crate) inner: Arc<Inner>,
}

impl RealConnector {
    /// Loads the URDF, checks it against the config, subscribes to the driver's topics and
    /// creates its action clients on `node`. Nothing waits for the driver here: the first tool
    /// call that needs a stream or an action waits for it (bounded by the config's timeouts).
    /// Must run inside a tokio runtime.
    pub fn start(config: Config, node: &GapNode) -> Result<RealConnector, ConnectorError> {
        let urdf = std::fs::read_to_string(&config.urdf)
            .map_err(|e| config.error("urdf", format!("cannot read {}: {e}", config.urdf.display())))?;
        let chain = Chain::from_urdf_str_ordered(&urdf, &config.base_frame, &config.ee_frame, &config.arm.joints)
            .map_err(|e| kin_error(&config, e))?;
        let n = chain.dof();
        if let Some(home) = &config.arm.home {
            let mut clamped = home.clone();
            if chain.clamp(&mut clamped) {
                return Err(config.error("arm.home", format!("{home:?} is outside the URDF's joint limits")).into());
            }
        }
        for (i, c) in config.cameras.iter().enumerate() {
            if let Some(m) = &c.mount
                && m.parent != config.base_frame
                && !chain.has_link(&m.parent)
            {
                return Err(config
                    .error(&format!("cameras[{i}].mount.parent"), format!("`{}` is not a URDF link", m.parent))
                    .into());
            }
        }
        let scaling = config.motion.velocity_scaling;
        let velocity: Vec<f64> = match &config.motion.max_joint_velocity {
            Some(v) => v.expand(n).unwrap_or_else(|| vec![1.0; n]),
            None => chain.velocity_limits(),
        };
        if let Some(k) = velocity.iter().position(|v| !v.is_finite()) {
            return Err(config
                .error(
                    "motion.max_joint_velocity",
                    format!("the URDF gives joint `{}` no velocity limit; set one here", config.arm.joints[k]),
                )
                .into());
        }
        let limits = Limits {
            velocity: velocity.iter().map(|v| v * scaling).collect(),
            acceleration: config.motion.max_joint_acceleration.expand(n).unwrap_or_else(|| vec![3.0; n]),
        };
        let ik = IkOptions {
            position_tolerance_m: config.ik.position_tolerance_m,
            rotation_tolerance_rad: config.ik.rotation_tolerance_rad,
            max_iterations: config.ik.max_iterations,
            restarts: config.ik.restarts,
            damping: config.ik.damping,
            rng_seed: config.ik.seed,
        };
        let mapping = config.service_mapping();
        let streams = Streams::start(node, &config)?;
        let arm = ArmAction::new::<FollowJointTrajectory>(
            node,
            &config.arm.trajectory_action,
            mapping,
            "a ros2_control JointTrajectoryController rejects goals naming joints it does not control or, \
             unless allow_partial_joints_goal, missing some: check arm.joints",
        )?;
        let gripper = match &config.gripper {
            Some(g) => Some((
                g.clone(),
                GripAction::new::<GripperCommandAction>(
                    node,
                    &g.action,
                    mapping,
                    "check gripper.open_command / closed_command against the driver's position range",
                )?,
            )),
            None => None,
        };
        let names = config.arm.joints.clone();
        tracing::info!(
            "real connector for {} ({} joints, {} → {}) on {} and {}",
            config.name.as_deref().unwrap_or(&chain.robot_name),
            n,
            config.base_frame,
            config.ee_frame,
            arm.name,
            gripper.as_ref().map_or("no gripper".to_string(), |(_, a)| a.name.clone()),
        );
        Ok(RealConnector {
            inner: Arc::new(Inner {
                config,
                chain,
                names,
                limits,
                ik,
                streams,
                arm,
                gripper,
                arm_lock: tokio::sync::Mutex::new(()),
                gripper_lock: tokio::sync::Mutex::new(()),
                last_grip: Mutex::new(None),
            }),
        })
    }

    /// The config in use.
    pub fn config(&self) -> &Config {
        &self.inner.config
    }

    /// The kinematic chain in use.
    pub fn chain(&self) -> &Chain {
        &self.inner.chain
    }

    /// The provider the tools register under: `Connector("real:<name>")`.
    pub fn provider(&self) -> Provider {
        let name = self.inner.config.name.clone().unwrap_or_else(|| self.inner.chain.robot_name.clone());
        Provider::Connector(format!("real:{name}"))
    }

    /// The driver's streams as `/diagnostics` reports them: OK while joint states arrive, WARN
    /// when none came for a second, ERROR when none ever came; with each camera's image age.
    pub fn driver_status(&self) -> gap_ros::diagnostics::Status {
        use gap_ros::diagnostics::Status;
        let joints = self.inner.streams.joints.borrow().clone();
        let age = joints.received.map(|t| t.elapsed());
        let mut status = match age {
            None => Status::error("no joint states from the driver yet"),
            Some(a) if a > std::time::Duration::from_secs(1) => {
                Status::warn(format!("no joint states for {:.1} s", a.as_secs_f64()))
            }
            Some(_) => Status::ok("driver streams arriving"),
        };
        status = status.with("joint_states received", joints.seq).with(
            "joint_states age (s)",
            age.map(|a| format!("{:.3}", a.as_secs_f64())).unwrap_or_else(|| "never".into()),
        );
        let mut cameras: Vec<_> = self.inner.streams.cameras.iter().collect();
        cameras.sort_by(|a, b| a.0.cmp(b.0));
        for (name, cam) in cameras {
            let age = cam.rgb.borrow().as_ref().map(|img| img.received.elapsed().as_secs_f64());
            status = status.with(
                format!("{name} image age (s)"),
                age.map(|a| format!("{a:.3}")).unwrap_or_else(|| "never".into()),
            );
        }
        status
    }

    /// Registers the `robot.*` tools (never `sim.*`); returns their names.
    pub fn register_tools(&self, registry: &mut ToolRegistry) -> Result<Vec<String>, RegistryError> {
        let provider = self.provider();
        let mut names = Vec::new();
        for tool in crate::tools::robot_tools(self) {
            names.push(tool.descriptor().name.clone());
            registry.register(tool, provider.clone())?;
        }
        Ok(names)
    }
}

/// Starts the connector for `config` on `node` and registers its `robot.*` tools into
/// `registry` under a connector provider.
pub fn attach(config: Config, node: &GapNode, registry: &mut ToolRegistry) -> Result<RealConnector, ConnectorError> {
    let connector = RealConnector::start(config, node)?;
    connector.register_tools(registry)?;
    Ok(connector)
}

fn action_error(tool: &str, e: ActionError, timeout_s: f64) -> ToolError {
    match e {
        ActionError::Cancelled => ToolError::Cancelled,
        ActionError::Timeout { action, .. } => {
            ToolError::Timeout { what: format!("{tool}: waiting for the result of {action}"), secs: timeout_s }
        }
        other => ToolError::failed(tool, other.to_string()),
    }
}

fn fjt_code_name(code: i32) -> &'static str {
    match code {
        FollowJointTrajectoryResult::SUCCESSFUL => "SUCCESSFUL",
        FollowJointTrajectoryResult::INVALID_GOAL => "INVALID_GOAL",
        FollowJointTrajectoryResult::INVALID_JOINTS => "INVALID_JOINTS",
        FollowJointTrajectoryResult::OLD_HEADER_TIMESTAMP => "OLD_HEADER_TIMESTAMP",
        FollowJointTrajectoryResult::PATH_TOLERANCE_VIOLATED => "PATH_TOLERANCE_VIOLATED",
        FollowJointTrajectoryResult::GOAL_TOLERANCE_VIOLATED => "GOAL_TOLERANCE_VIOLATED",
        _ => "unknown error code",
    }
}

/// The first image on `rx` that arrived after `since`; after `timeout` the newest one (with a
/// warning), or an error when none ever came.
async fn fresh_image(
    tool: &str,
    rx: &ImageRx,
    topic: &str,
    since: Instant,
    timeout: Duration,
) -> Result<Arc<Stamped<Image>>, ToolError> {
    match wait_for(rx, timeout, |v| v.as_ref().is_some_and(|s| s.received >= since)).await {
        Ok(Some(s)) => Ok(s),
        Err(Some(s)) => {
            tracing::warn!("{tool}: no new image on {topic} within {timeout:?}; using the newest one");
            Ok(s)
        }
        _ => Err(ToolError::failed(
            tool,
            format!("no image on {topic} within {timeout:?} (is the camera driver running?)"),
        )),
    }
}

/// Whether a gripper has stopped making progress toward its target: its closest approach has
/// not improved by `tolerance` for `window`, and it moved at all or 2 s have passed since the
/// command (a gripper that has not started yet is not "done"). Progress, not speed: fingers
/// squeezing an object may keep vibrating (the sim's do, by a few millimetres at up to
/// 0.6 m/s) and never look still.
#[derive(Debug, Clone)]
pub struct GripProgress {
    target: f64,
    tolerance: f64,
    window: Duration,
    started: Instant,
    first: Option<f64>,
    best: Option<(f64, Instant)>,
}

impl GripProgress {
    /// Progress toward `target` (joint units) of a command sent at `started`.
    pub fn new(target: f64, tolerance: f64, window: Duration, started: Instant) -> Self {
        GripProgress { target, tolerance, window, started, first: None, best: None }
    }

    /// Adds the measured position at `now`; returns whether the gripper has stopped.
    pub fn update(&mut self, now: Instant, position: f64) -> bool {
        let start = *self.first.get_or_insert(position);
        let err = (position - self.target).abs();
        match self.best {
            Some((b, _)) if err > b - self.tolerance => {}
            _ => self.best = Some((err, now)),
        }
        let since_progress = self.best.map_or(Duration::ZERO, |(_, at)| now.duration_since(at));
        let moved = (position - start).abs() > 2.0 * self.tolerance || now.duration_since(self.started) > GRIP_START;
        since_progress >= self.window && moved
    }
}

/// How long a gripper may take to start moving before "no progress" counts as stopped.
const GRIP_START: Duration = Duration::from_secs(2);

/// Which way a gripper command goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Grip {
    Open,
    Close,
}

impl Inner {
    /// The newest joint state that names every arm joint (waits up to `state_wait_s`).
    pub async fn joints(&self, tool: &str) -> Result<Joints, ToolError> {
        let names = &self.names;
        let timeout = secs(self.config.timeouts.state_wait_s);
        wait_for(&self.streams.joints, timeout, |j| j.positions(names).is_some()).await.map_err(|last| {
            let mut seen: Vec<&String> = last.position.keys().collect();
            seen.sort();
            ToolError::failed(
                tool,
                format!(
                    "no joint state naming all of {names:?} on {} within {:.1} s (joints seen: {seen:?}); is the driver \
                     running and do arm.joints match its joint names?",
                    self.config.arm.joint_states_topic, self.config.timeouts.state_wait_s
                ),
            )
        })
    }

    /// Current arm joints (arm order).
    pub async fn arm_joints(&self, tool: &str) -> Result<Vec<f64>, ToolError> {
        let j = self.joints(tool).await?;
        j.positions(&self.names).ok_or_else(|| ToolError::failed(tool, "the joint state lost an arm joint"))
    }

    /// Base → EE at the current joints.
    pub async fn ee_pose(&self, tool: &str) -> Result<Isometry3<f64>, ToolError> {
        Ok(self.chain.fk(&self.arm_joints(tool).await?))
    }

    fn gripper_config(&self, tool: &str) -> Result<&(GripperConfig, GripAction), ToolError> {
        self.gripper.as_ref().ok_or_else(|| ToolError::failed(tool, "this robot has no gripper in its config"))
    }

    /// Opening fraction from a joint state (or the last gripper result).
    fn fraction_of(&self, joints: &Joints) -> Option<f64> {
        let (g, _) = self.gripper.as_ref()?;
        let mean = if g.joints.is_empty() {
            let last = (*self.last_grip.lock().unwrap_or_else(|p| p.into_inner()))?;
            let f = (last - g.closed_command) / (g.open_command - g.closed_command);
            return Some(f.clamp(0.0, 1.0));
        } else {
            let p = joints.positions(&g.joints)?;
            p.iter().sum::<f64>() / p.len() as f64
        };
        Some(((mean - g.closed_joint_position) / (g.open_joint_position - g.closed_joint_position)).clamp(0.0, 1.0))
    }

    /// The measured gripper opening, 0 closed … 1 open.
    pub async fn gripper_fraction(&self, tool: &str) -> Result<f64, ToolError> {
        let (g, _) = self.gripper_config(tool)?;
        if g.joints.is_empty() {
            return self.fraction_of(&Joints::default()).ok_or_else(|| {
                ToolError::failed(tool, "gripper.joints is empty and no gripper command has finished yet")
            });
        }
        let timeout = secs(self.config.timeouts.state_wait_s);
        let joints =
            wait_for(&self.streams.joints, timeout, |j| j.positions(&g.joints).is_some()).await.map_err(|_| {
                ToolError::failed(
                    tool,
                    format!("no joint state names the gripper joints {:?} (gripper.joints)", g.joints),
                )
            })?;
        self.fraction_of(&joints).ok_or_else(|| ToolError::failed(tool, "gripper joints missing"))
    }

    /// `robot.*` IK: the EE frame to `target` (base frame), seeded from `seed`.
    pub fn ik(&self, tool: &str, target: &Isometry3<f64>, seed: &[f64]) -> Result<Vec<f64>, ToolError> {
        self.chain
            .solve_ik(target, &Isometry3::identity(), seed, self.config.arm.home.as_deref(), &self.ik)
            .map(|s| s.joints)
            .map_err(|e| ToolError::of_kind(FailureKind::Planning, tool, format!("Target pose is unreachable: {e}")))
    }

    fn timing(&self, at_least_s: f64) -> Timing {
        Timing {
            min_duration_s: self.config.motion.min_duration_s,
            sample_period_s: self.config.motion.sample_period_s,
            at_least_s,
        }
    }

    fn timed(&self, tool: &str, path: &[Vec<f64>], stops: bool, at_least_s: f64) -> Result<Timed, ToolError> {
        let t = if stops {
            trajectory::time_stops(path, &self.limits, self.timing(at_least_s))
        } else {
            trajectory::time_path(path, &self.limits, self.timing(at_least_s))
        };
        t.map_err(|e| ToolError::argument(tool, e.to_string()))
    }

    /// Joint-space move from the current joints to `goal` (one min-jerk leg).
    pub async fn move_to(
        &self,
        ctx: &ToolContext,
        tool: &str,
        goal: Vec<f64>,
        tolerance: f64,
    ) -> Result<(), ToolError> {
        let _motion = self.arm_lock.lock().await;
        let q0 = self.arm_joints(tool).await?;
        let timed = self.timed(tool, &[q0, goal.clone()], false, 0.0)?;
        self.execute(ctx, tool, &timed, &goal, tolerance, true).await
    }

    /// Sends a planned path. `blocking` waits for the result and the settle check; otherwise
    /// the call returns once the goal is accepted (a newer goal supersedes it).
    pub async fn execute(
        &self,
        ctx: &ToolContext,
        tool: &str,
        timed: &Timed,
        goal_q: &[f64],
        tolerance: f64,
        blocking: bool,
    ) -> Result<(), ToolError> {
        let cancel = ctx.cancel_token();
        let t = &self.config.timeouts;
        let wait = t.server_wait_s;
        self.arm.wait_for_server(secs(wait), cancel).await.map_err(|e| action_error(tool, e, wait))?;
        let goal = trajectory::goal(&self.names, timed, self.config.motion.goal_time_tolerance_s);
        let id = self
            .arm
            .send(goal, secs(t.goal_response_s), GOAL_ATTEMPTS, cancel)
            .await
            .map_err(|e| action_error(tool, e, t.goal_response_s))?;
        if !blocking {
            return Ok(());
        }
        let budget = timed.duration_s + self.config.motion.goal_time_tolerance_s + t.motion_margin_s;
        let deadline = Instant::now() + secs(budget);
        let outcome = self
            .arm
            .result(id, secs(timed.duration_s), deadline, cancel)
            .await
            .map_err(|e| action_error(tool, e, budget))?;
        let r = &outcome.result;
        if outcome.status != GoalStatusEnum::Succeeded || r.error_code != FollowJointTrajectoryResult::SUCCESSFUL {
            return Err(ToolError::failed(
                tool,
                format!(
                    "{} ended the trajectory {:?} with error_code {} ({}): {}",
                    self.arm.name,
                    outcome.status,
                    r.error_code,
                    fjt_code_name(r.error_code),
                    r.error_string
                ),
            ));
        }
        self.settle(tool, goal_q, tolerance).await
    }

    /// Waits for a joint state newer than now with every joint within `tolerance` of `goal`.
    async fn settle(&self, tool: &str, goal: &[f64], tolerance: f64) -> Result<(), ToolError> {
        let seq = self.streams.joints.borrow().seq;
        let names = &self.names;
        let error_of = |j: &Joints| {
            j.positions(names).map(|q| {
                q.iter()
                    .zip(goal)
                    .enumerate()
                    .map(|(k, (a, b))| (k, (a - b).abs()))
                    .fold((0, 0.0), |m, e| if e.1 > m.1 { e } else { m })
            })
        };
        let within = |j: &Joints| j.seq > seq && error_of(j).is_some_and(|(_, e)| e <= tolerance);
        match wait_for(&self.streams.joints, secs(self.config.timeouts.settle_s), within).await {
            Ok(_) => Ok(()),
            Err(last) => {
                let (k, e) = error_of(&last).unwrap_or((0, f64::NAN));
                Err(ToolError::failed(
                    tool,
                    format!(
                        "the controller reported success, but joint {} is {e:.4} rad from the goal {:.1} s later \
                         (tolerance {tolerance} rad)",
                        self.names.get(k).map_or("?", String::as_str),
                        self.config.timeouts.settle_s
                    ),
                ))
            }
        }
    }

    /// Plans a straight line of the EE frame from where it is to `target` (base frame): IK
    /// at each waypoint seeded from the previous one, refused before moving if a waypoint is
    /// unreachable or the joints jump.
    pub fn cartesian_path(
        &self,
        tool: &str,
        q0: &[f64],
        target: &Isometry3<f64>,
    ) -> Result<(Vec<Vec<f64>>, f64), ToolError> {
        let m = &self.config.motion;
        let start = self.chain.fk(q0);
        let dist = (target.translation.vector - start.translation.vector).norm();
        let angle = start.rotation.angle_to(&target.rotation);
        let n = ((dist / m.cartesian_step_m).max(angle / m.cartesian_step_rad).ceil() as usize).max(1);
        let opts = IkOptions { restarts: 0, ..self.ik.clone() };
        let mut path = vec![q0.to_vec()];
        let mut seed = q0.to_vec();
        let planning = |detail: String| ToolError::of_kind(FailureKind::Planning, tool, detail);
        for i in 1..=n {
            let s = i as f64 / n as f64;
            let p = start.translation.vector.lerp(&target.translation.vector, s);
            let r = start.rotation.slerp(&target.rotation, s);
            let wp = Isometry3::from_parts(Translation3::from(p), r);
            let sol = self
                .chain
                .solve_ik(&wp, &Isometry3::identity(), &seed, None, &opts)
                .map_err(|e| planning(format!("Target pose is unreachable: Cartesian waypoint {i}/{n}: {e}")))?;
            let jump = sol.joints.iter().zip(&seed).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            if jump > m.max_joint_jump_rad {
                return Err(planning(format!(
                    "Target pose is unreachable: the Cartesian path jumps {jump:.2} rad at waypoint {i}/{n} \
                     (motion.max_joint_jump_rad {})",
                    m.max_joint_jump_rad
                )));
            }
            seed = sol.joints.clone();
            path.push(sol.joints);
        }
        let at_least = MIN_JERK_PEAK_SPEED * (dist / m.max_cartesian_speed).max(angle / m.max_cartesian_angular_speed);
        Ok((path, at_least))
    }

    /// Straight-line move of the EE frame to `target`.
    pub async fn move_cartesian(
        &self,
        ctx: &ToolContext,
        tool: &str,
        target: &Isometry3<f64>,
    ) -> Result<(), ToolError> {
        let _motion = self.arm_lock.lock().await;
        let q0 = self.arm_joints(tool).await?;
        let (path, at_least) = self.cartesian_path(tool, &q0, target)?;
        let goal = path.last().cloned().unwrap_or(q0);
        let timed = self.timed(tool, &path, false, at_least)?;
        self.execute(ctx, tool, &timed, &goal, self.config.default_tolerance_rad(), true).await
    }

    /// Runs joint waypoints, stopping at each.
    pub async fn move_through(
        &self,
        ctx: &ToolContext,
        tool: &str,
        waypoints: Vec<Vec<f64>>,
        tolerance: f64,
    ) -> Result<(), ToolError> {
        let _motion = self.arm_lock.lock().await;
        let q0 = self.arm_joints(tool).await?;
        let goal = waypoints.last().cloned().unwrap_or_else(|| q0.clone());
        let mut path = vec![q0];
        path.extend(waypoints);
        let timed = self.timed(tool, &path, true, 0.0)?;
        self.execute(ctx, tool, &timed, &goal, tolerance, true).await
    }

    /// IK for `hand` (and first `above`, if given), then joint moves; both IKs are solved
    /// before the arm moves. `blocking = false` sends the last goal and returns.
    pub async fn go_to(
        &self,
        ctx: &ToolContext,
        tool: &str,
        hand: &Isometry3<f64>,
        above: Option<Isometry3<f64>>,
        tolerance: f64,
        blocking: bool,
    ) -> Result<(), ToolError> {
        let _motion = self.arm_lock.lock().await;
        let q0 = self.arm_joints(tool).await?;
        let mut legs = Vec::new();
        let mut seed = q0.clone();
        if let Some(a) = above {
            let q = self.ik(tool, &a, &seed)?;
            legs.push(q.clone());
            seed = q;
        }
        legs.push(self.ik(tool, hand, &seed)?);
        let mut from = q0;
        let count = legs.len();
        for (i, q) in legs.into_iter().enumerate() {
            let timed = self.timed(tool, &[from, q.clone()], false, 0.0)?;
            let last = i + 1 == count;
            self.execute(ctx, tool, &timed, &q, tolerance, blocking || !last).await?;
            from = q;
        }
        Ok(())
    }

    /// Sends a GripperCommand and waits; returns the measured opening fraction.
    pub async fn grip(&self, ctx: &ToolContext, tool: &str, way: Grip) -> Result<f64, ToolError> {
        let (g, action) = self.gripper_config(tool)?;
        let _grip = self.gripper_lock.lock().await;
        let cancel = ctx.cancel_token();
        let t = &self.config.timeouts;
        action
            .wait_for_server(secs(t.server_wait_s), cancel)
            .await
            .map_err(|e| action_error(tool, e, t.server_wait_s))?;
        let position = match way {
            Grip::Open => g.open_command,
            Grip::Close => g.closed_command,
        };
        let goal = GripperCommandGoal { command: GripperCommand { position, max_effort: g.max_effort } };
        let id = action
            .send(goal, secs(t.goal_response_s), GOAL_ATTEMPTS, cancel)
            .await
            .map_err(|e| action_error(tool, e, t.goal_response_s))?;
        let started = Instant::now();
        let deadline = started + secs(t.gripper_s);
        let joint_target = match way {
            Grip::Open => g.open_joint_position,
            Grip::Close => g.closed_joint_position,
        };
        let settled = self.finger_stall_check(g, joint_target, started);
        let ended = action
            .result_or_settled(id, secs(t.gripper_s.min(1.0)), deadline, cancel, settled)
            .await
            .map_err(|e| action_error(tool, e, t.gripper_s))?;
        let outcome = match ended {
            Ended::Finished(o) => o,
            Ended::Settled => {
                tracing::debug!("{tool}: the fingers stopped; the goal stays active on {}", action.name);
                return self.gripper_fraction(tool).await;
            }
        };
        let r = outcome.result;
        *self.last_grip.lock().unwrap_or_else(|p| p.into_inner()) = Some(r.position);
        let ok = match outcome.status {
            GoalStatusEnum::Succeeded => g.accept_stalled || !r.stalled || r.reached_goal,
            GoalStatusEnum::Aborted => way == Grip::Close && g.accept_aborted_close,
            _ => false,
        };
        if !ok {
            return Err(ToolError::failed(
                tool,
                format!(
                    "{} ended {:?} (position {:.4}, reached_goal {}, stalled {})",
                    action.name, outcome.status, r.position, r.reached_goal, r.stalled
                ),
            ));
        }
        if outcome.status == GoalStatusEnum::Aborted {
            tracing::info!("{tool}: {} aborted the close (closed on an object?); accepted by config", action.name);
        }
        // Measure on a joint state that arrived after the result.
        if !g.joints.is_empty() {
            let seq = self.streams.joints.borrow().seq;
            let _ = wait_for(&self.streams.joints, Duration::from_millis(500), |j| j.seq > seq).await;
        }
        self.gripper_fraction(tool).await
    }

    /// A check for [`Action::result_or_settled`]: the fingers (mean of `gripper.joints`) have
    /// stopped closing in on `target` ([`GripProgress`]).
    fn finger_stall_check<'a>(
        &'a self,
        g: &'a GripperConfig,
        target: f64,
        started: Instant,
    ) -> impl FnMut() -> bool + 'a {
        let mut seen_seq = u64::MAX;
        let mut first_stamp: Option<Duration> = None;
        let window = Duration::from_secs_f64(g.stall_window_s.max(0.0));
        let mut progress = GripProgress::new(target, g.stall_tolerance, window, started);
        move || {
            if g.joints.is_empty() || window.is_zero() {
                return false;
            }
            let (seq, mean, stamp) = {
                let j = self.streams.joints.borrow();
                let Some(p) = j.positions(&g.joints) else { return false };
                (j.seq, p.iter().sum::<f64>() / p.len() as f64, j.stamp)
            };
            if seq == seen_seq {
                return false;
            }
            seen_seq = seq;
            // Time on the driver's stamps when it has them: a simulator running slower than
            // real time (a loaded machine) moves the fingers slowly in wall time, not in its own.
            let now = match stamp {
                Some(s) => started + s.saturating_sub(*first_stamp.get_or_insert(s)),
                None => Instant::now(),
            };
            progress.update(now, mean)
        }
    }

    /// Base → the camera's optical frame: a configured mount, or tf (through the URDF FK of
    /// the first arm link on the way up, else between the base and the optical frame).
    pub async fn camera_pose(&self, tool: &str, camera: &str) -> Result<Isometry3<f64>, ToolError> {
        let c = self.config.cameras.iter().find(|c| c.name == camera).ok_or_else(|| {
            let known: Vec<&str> = self.config.cameras.iter().map(|c| c.name.as_str()).collect();
            ToolError::failed(tool, format!("unknown camera '{camera}'; known cameras: {known:?}"))
        })?;
        let joints = self.joints(tool).await?;
        let q = joints.positions(&self.names).unwrap_or_default();
        let base = self.config.base_frame.as_str();
        let link_pose = |link: &str| {
            if link == base { Some(Isometry3::identity()) } else { self.chain.link_pose(&q, &joints.position, link) }
        };
        if let Some(m) = &c.mount {
            let [w, x, y, z] = m.rotation_wxyz;
            let mount = Isometry3::from_parts(
                Translation3::new(m.position[0], m.position[1], m.position[2]),
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
            );
            return link_pose(&m.parent)
                .map(|p| p * mount)
                .ok_or_else(|| ToolError::failed(tool, format!("mount parent `{}` is not below the base", m.parent)));
        }
        let deadline = Instant::now() + secs(self.config.timeouts.observation_s);
        loop {
            let found = {
                let tf = self.streams.tf.lock().unwrap_or_else(|p| p.into_inner());
                let via_arm = tf
                    .up_to(&c.optical_frame, |f| f == base || self.chain.has_link(f))
                    .and_then(|(link, to_optical)| link_pose(&link).map(|p| p * to_optical));
                via_arm.or_else(|| tf.lookup(base, &c.optical_frame))
            };
            if let Some(p) = found {
                return Ok(p);
            }
            if Instant::now() >= deadline {
                return Err(ToolError::failed(
                    tool,
                    format!(
                        "camera '{camera}': no transform {base} → {} on /tf or /tf_static within {:.1} s (publish \
                         the camera mount, or set cameras[].mount)",
                        c.optical_frame, self.config.timeouts.observation_s
                    ),
                ));
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// One camera's frame: images that arrived after `since` (or the newest, with a warning,
    /// when none arrives in time), intrinsics and pose.
    pub async fn camera_frame(&self, tool: &str, camera: &str, since: Instant) -> Result<Value, ToolError> {
        let unknown = || ToolError::failed(tool, format!("unknown camera '{camera}'"));
        let streams = self.streams.cameras.get(camera).ok_or_else(unknown)?;
        let c = self.config.cameras.iter().find(|c| c.name == camera).ok_or_else(unknown)?;
        let timeout = secs(self.config.timeouts.observation_s);
        let rgb = fresh_image(tool, &streams.rgb, &c.image_topic, since, timeout).await?;
        let depth = match (&streams.depth, &c.depth_topic) {
            (Some(rx), Some(topic)) => Some(fresh_image(tool, rx, topic, since, timeout).await?),
            _ => None,
        };
        let info =
            wait_for(&streams.info, timeout, Option::is_some).await.ok().flatten().ok_or_else(|| {
                ToolError::failed(tool, format!("no camera info on {} within {timeout:?}", c.info_topic))
            })?;
        let pose = self.camera_pose(tool, camera).await?;
        let img_err = |e: images::ImageError| ToolError::failed(tool, format!("camera '{camera}': {e}"));
        let mut m = gap_core::ValueMap::new();
        m.insert("name".into(), Value::from(camera));
        m.insert("rgb".into(), images::rgb_array(&rgb.msg).map_err(img_err)?.into());
        if let Some(d) = depth {
            m.insert("depth".into(), images::depth_array(&d.msg).map_err(img_err)?.into());
        }
        let k = NdArray::from_f64(vec![3, 3], &info.msg.k)
            .map_err(|e| ToolError::failed(tool, format!("camera info: {e}")))?;
        m.insert("intrinsics".into(), k.into());
        m.insert("pose".into(), pose_value(&pose));
        Ok(Value::Map(m))
    }

    /// `ArmState{joint_state, gripper_fraction, ee_pose, gripper_qpos}`.
    pub async fn arm_value(&self, tool: &str) -> Result<Value, ToolError> {
        let joints = self.joints(tool).await?;
        let q = joints.positions(&self.names).unwrap_or_default();
        let names: Vec<Value> = self.names.iter().map(|n| Value::from(n.as_str())).collect();
        let joint_state = Value::map([("positions", Value::from(q.clone())), ("names", Value::List(names))]);
        let fraction = self.fraction_of(&joints).map_or(Value::Null, Value::from);
        let qpos = self
            .gripper
            .as_ref()
            .and_then(|(g, _)| joints.positions(&g.joints))
            .map_or_else(|| Value::List(Vec::new()), Value::from);
        Ok(Value::map([
            ("joint_state", joint_state),
            ("gripper_fraction", fraction),
            ("ee_pose", pose_value(&self.chain.fk(&q))),
            ("gripper_qpos", qpos),
        ]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples every 50 ms; returns the first time the check fires.
    fn fires_at(signal: impl Fn(f64) -> f64, target: f64) -> Option<f64> {
        let t0 = Instant::now();
        let mut p = GripProgress::new(target, 0.0005, Duration::from_millis(400), t0);
        (1..=100).map(|i| i as f64 * 0.05).find(|&t| p.update(t0 + Duration::from_secs_f64(t), signal(t)))
    }

    #[test]
    fn grip_progress_sees_fingers_resting_on_an_object() {
        // Closing from 4 cm at 5 cm/s onto an object 2.8 cm wide (half width 0.014 m).
        let closing = |t: f64| (0.04 - 0.05 * t).max(0.014);
        let at = fires_at(closing, 0.0).expect("stops");
        assert!((0.9..=1.0).contains(&at), "fired at {at} s");
        // Vibrating on the object like the sim's fingers (±1.5 mm, 0.9 s period): still stopped.
        let vibrating = |t: f64| 0.0265 + 0.0016 * (t * 7.0).sin() + if t < 0.3 { 0.04 - 0.045 * t } else { 0.0 };
        let at = fires_at(vibrating, 0.0).expect("stops");
        assert!(at < 2.0, "fired at {at} s");
        // Still closing slowly: not stopped.
        assert_eq!(fires_at(|t| 0.04 - 0.005 * t, 0.0), None);
        // Not started yet: only after the start allowance.
        let at = fires_at(|_| 0.04, 0.0).expect("stops eventually");
        assert!(at > 2.0, "fired at {at} s");
    }
}
