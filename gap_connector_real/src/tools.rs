//! The `robot.*` tools: the names, argument schemas (names, types, defaults, required) and
//! output shapes of `gap_connector_sim`'s `robot.*` tools, so graphs written against the sim run
//! unchanged (a test compares the schemas with sim_node's catalog). No `sim.*` tool exists
//! here.
//!
//! Where the sim counts control steps, a real arm is timed by its limits:
//! - `max_steps`, `max_steps_per_waypoint` and `settle_steps` are accepted and ignored — the
//!   duration comes from the joint velocity/acceleration limits ([`crate::trajectory`]), the
//!   waiting from the config's timeouts, the gripper's end from its action;
//! - `tolerance` (≤ 0: `motion.default_tolerance_rad`) is checked on the measured joints after
//!   the controller reports success;
//! - `robot.go_home` moves to `arm.home` when the config has one, else it is the spec's
//!   "no-op that logs a warning on real hardware".

use std::sync::Arc;

use gap_core::robot_surface::{self, Call};
use gap_core::{FnTool, Tool, ToolContext, ToolDescriptor, ToolError, Value};
use nalgebra::{Isometry3, Translation3};
use serde_json::json;
use tokio::time::Instant;

use crate::connector::{DEFAULT_TCP_OFFSET, Grip, Inner, RealConnector, pose_iso, pose_value};

/// Guard tag of the motion tools (the name the executor's guards use, shared with the sim).
pub const SIM_STEP: &str = "sim_step";
/// Guard tag of `robot.solve_ik`.
pub const PLANNING: &str = "planning";

/// What the real connector reads from a call beyond [`Call`]'s shared vocabulary.
trait RealCall {
    /// A pose argument as an isometry (base frame).
    fn pose(&self, key: &str) -> Result<Isometry3<f64>, ToolError>;
    /// `tcp_offset`, with null meaning the default `[0, 0, -0.1]`.
    fn offset(&self) -> Result<[f64; 3], ToolError>;
    /// A tolerance argument; ≤ 0 means the config's default.
    fn tolerance(&self, inner: &Inner, key: &str) -> Result<f64, ToolError>;
    /// Joint positions (arm order) from `{positions, names?}` or a bare list; with names,
    /// matched by name. Values outside the URDF limits are clamped (as the sim does), with a
    /// warning.
    fn joints(&self, inner: &Inner, v: &Value) -> Result<Vec<f64>, ToolError>;
}

impl RealCall for Call {
    fn pose(&self, key: &str) -> Result<Isometry3<f64>, ToolError> {
        pose_iso(self.value(key)?).ok_or_else(|| {
            self.arg_error(format!(
                "'{key}' must be a pose {{position: {{x, y, z}}, rotation: {{w, x, y, z}}}} with a non-zero quaternion"
            ))
        })
    }

    fn offset(&self) -> Result<[f64; 3], ToolError> {
        match self.tcp_offset()? {
            None => Ok(DEFAULT_TCP_OFFSET),
            Some(o) if o.iter().all(|v| v.is_finite()) => Ok(o),
            Some(_) => Err(self.tcp_offset_error()),
        }
    }

    fn tolerance(&self, inner: &Inner, key: &str) -> Result<f64, ToolError> {
        let t = self.f64(key)?;
        Ok(if t > 0.0 { t } else { inner.config.default_tolerance_rad() })
    }

    fn joints(&self, inner: &Inner, v: &Value) -> Result<Vec<f64>, ToolError> {
        let positions = v.get("positions").unwrap_or(v);
        let q = positions.to_f64_vec().ok_or_else(|| {
            self.arg_error("a joint configuration is {positions: [..], names?: [..]} or a list of numbers")
        })?;
        let mut q = match v.get("names").and_then(Value::as_list) {
            None => q,
            Some(names) => {
                if names.len() != q.len() {
                    return Err(self.arg_error(format!("{} names for {} positions", names.len(), q.len())));
                }
                inner
                    .names
                    .iter()
                    .map(|arm| {
                        names
                            .iter()
                            .position(|n| n.as_str() == Some(arm.as_str()))
                            .map(|i| q[i])
                            .ok_or_else(|| self.arg_error(format!("joint '{arm}' is missing from names {names:?}")))
                    })
                    .collect::<Result<_, _>>()?
            }
        };
        let n = inner.chain.dof();
        if q.len() != n {
            return Err(self.arg_error(format!("expected {n} joint values, got {}", q.len())));
        }
        if q.iter().any(|x| !x.is_finite()) {
            return Err(self.arg_error(format!("non-finite joint values {q:?}")));
        }
        if inner.chain.clamp(&mut q) {
            tracing::warn!("{}: joint targets clamped into the joint limits: {q:?}", self.tool);
        }
        Ok(q)
    }
}

type Body = fn(Arc<Inner>, ToolContext, Call) -> futures::future::BoxFuture<'static, Result<Value, ToolError>>;

fn tool(connector: &RealConnector, descriptor: ToolDescriptor, body: Body) -> Arc<dyn Tool> {
    let inner = connector.inner.clone();
    let name = descriptor.name.clone();
    Arc::new(FnTool::new(descriptor, move |ctx, args| {
        let call = Call { tool: name.clone(), args };
        body(inner.clone(), ctx, call)
    }))
}

fn pose_prop(text: &str) -> serde_json::Value {
    robot_surface::pose_arg(text, "base")
}

/// Every `robot.*` tool, in the sim's catalog order.
pub(crate) fn robot_tools(c: &RealConnector) -> Vec<Arc<dyn Tool>> {
    let d = descriptors();
    let bodies: [Body; 13] = [
        |i, _, c| Box::pin(get_observation(i, c)),
        |i, _, c| Box::pin(get_camera_pose(i, c)),
        |i, _, c| Box::pin(get_ee_pose(i, c)),
        |i, _, c| Box::pin(get_gripper(i, c)),
        |i, _, c| Box::pin(get_ee_pose(i, c)),
        |i, x, c| Box::pin(go_to_pose(i, x, c)),
        |i, x, c| Box::pin(go_to_pose_cartesian(i, x, c)),
        |i, x, c| Box::pin(move_to_joints(i, x, c)),
        |i, x, c| Box::pin(execute_trajectory(i, x, c)),
        |i, x, c| Box::pin(go_home(i, x, c)),
        |i, x, c| Box::pin(gripper(i, x, c, Grip::Open)),
        |i, x, c| Box::pin(gripper(i, x, c, Grip::Close)),
        |i, _, c| Box::pin(solve_ik(i, c)),
    ];
    d.into_iter().zip(bodies).map(|(desc, body)| tool(c, desc, body)).collect()
}

/// The descriptors, in the sim's catalog order.
pub fn descriptors() -> Vec<ToolDescriptor> {
    vec![
        robot_surface::describe(
            "robot.get_observation",
            "Newest camera images that arrived after the call began (rgb uint8 HxWx3, depth float32 HxW m, intrinsics 3x3, camera-to-base pose of the optical frame) and the arm state",
            json!({}),
            &[],
            &[],
        ),
        robot_surface::describe(
            "robot.get_camera_pose",
            "Camera-to-base pose of a camera's optical frame (z forward, y down), from tf and the arm's FK",
            json!({"camera_name": {"type": "string", "description": "a camera of the connector's config"}}),
            &["camera_name"],
            &[],
        ),
        robot_surface::describe(
            "robot.get_ee_pose",
            "Pose of the end effector (the config's ee_frame, the IK link) in the base frame, from the joint states and the URDF",
            json!({"arm_id": robot_surface::arm_arg()}),
            &[],
            &[],
        ),
        robot_surface::describe(
            "robot.get_gripper",
            "Measured gripper opening as a fraction: 0 fully closed, 1 fully open",
            json!({"arm_id": robot_surface::arm_arg()}),
            &[],
            &[],
        ),
        robot_surface::describe(
            "robot.get_gripper_pose",
            "Pose of the gripper in the base frame (same as robot.get_ee_pose)",
            json!({"arm_id": robot_surface::arm_arg()}),
            &[],
            &[],
        ),
        robot_surface::describe(
            "robot.go_to_pose",
            "IK, then a blocking FollowJointTrajectory move: the EE frame goes to pose * T(tcp_offset). z_approach > 0 first goes that far above the target. nonblocking returns once the goal is accepted. Unreachable poses fail with PlanningFailed before the arm moves",
            json!({
                "pose": pose_prop("target pose"),
                "tolerance": {"type": "number", "default": 0.0, "description": "joint tolerance checked after the move, rad (<= 0: the config's default)"},
                "max_steps": {"type": "integer", "default": 0, "description": "accepted for sim compatibility; the duration comes from the joint limits"},
                "tcp_offset": robot_surface::tcp_offset_arg(),
                "arm_id": robot_surface::arm_arg(),
                "z_approach": {"type": "number", "default": 0.0, "description": "pre-approach height above the target, m"},
                "nonblocking": {"type": "boolean", "default": false},
            }),
            &["pose"],
            &[SIM_STEP],
        ),
        robot_surface::describe(
            "robot.go_to_pose_cartesian",
            "Straight-line Cartesian move of the EE frame (the IK link) to pose; fails with PlanningFailed before moving if any waypoint is unreachable",
            json!({"pose": pose_prop("target pose of the EE frame"), "arm_id": robot_surface::arm_arg()}),
            &["pose"],
            &[SIM_STEP],
        ),
        robot_surface::describe(
            "robot.move_to_joints",
            "Blocking joint-space move to a joint configuration ({positions, names?} or a list of joint angles in the config's order, rad; names match joints by name)",
            json!({
                "joint_config": {"type": ["object", "array"]},
                "tolerance": {"type": "number", "default": 0.0, "description": "rad (<= 0: the config's default)"},
                "max_steps": {"type": "integer", "default": 0, "description": "accepted for sim compatibility"},
            }),
            &["joint_config"],
            &[SIM_STEP],
        ),
        robot_surface::describe(
            "robot.execute_trajectory",
            "Runs joint waypoints in order ({waypoints: [joint config...]} or a list) as one trajectory that stops at each; subsample keeps every n-th waypoint and the last",
            json!({
                "trajectory": {"type": ["object", "array"]},
                "subsample": {"type": "integer", "default": 0, "description": "<= 0: 1"},
                "tolerance": {"type": "number", "default": 0.0, "description": "rad (<= 0: the config's default)"},
                "max_steps_per_waypoint": {"type": "integer", "default": 0, "description": "accepted for sim compatibility"},
            }),
            &["trajectory"],
            &[SIM_STEP],
        ),
        robot_surface::describe(
            "robot.go_home",
            "Blocking move to the config's home configuration (arm.home); without one, logs a warning and does nothing",
            json!({}),
            &[],
            &[SIM_STEP],
        ),
        robot_surface::describe(
            "robot.open_gripper",
            "Opens the gripper (GripperCommand) and waits for the action's result; returns the measured opening fraction",
            json!({"settle_steps": {"type": "integer", "default": 40, "description": "accepted for sim compatibility"}, "arm_id": robot_surface::arm_arg()}),
            &[],
            &[SIM_STEP],
        ),
        robot_surface::describe(
            "robot.close_gripper",
            "Closes the gripper (GripperCommand) and waits for the action's result; returns the measured opening fraction (about object width / full opening when holding something)",
            json!({"settle_steps": {"type": "integer", "default": 60, "description": "accepted for sim compatibility"}, "arm_id": robot_surface::arm_arg()}),
            &[],
            &[SIM_STEP],
        ),
        robot_surface::describe(
            "robot.solve_ik",
            "Inverse kinematics for pose * T(tcp_offset), seeded from the current joints; does not move. Unreachable poses fail with PlanningFailed",
            json!({"pose": pose_prop("target pose"), "tcp_offset": robot_surface::tcp_offset_arg(), "arm_id": robot_surface::arm_arg()}),
            &["pose"],
            &[PLANNING],
        ),
    ]
}

async fn get_observation(inner: Arc<Inner>, c: Call) -> Result<Value, ToolError> {
    let since = Instant::now();
    let frames =
        futures::future::join_all(inner.config.cameras.iter().map(|cam| inner.camera_frame(&c.tool, &cam.name, since)));
    let cameras = frames.await.into_iter().collect::<Result<Vec<Value>, ToolError>>()?;
    let arm = inner.arm_value(&c.tool).await?;
    Ok(Value::map([("cameras", Value::List(cameras)), ("arms", Value::List(vec![arm]))]))
}

async fn get_camera_pose(inner: Arc<Inner>, c: Call) -> Result<Value, ToolError> {
    let pose = inner.camera_pose(&c.tool, c.str("camera_name")?).await?;
    Ok(Value::map([("pose", pose_value(&pose))]))
}

async fn get_ee_pose(inner: Arc<Inner>, c: Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    Ok(Value::map([("pose", pose_value(&inner.ee_pose(&c.tool).await?))]))
}

async fn get_gripper(inner: Arc<Inner>, c: Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    Ok(Value::map([("position", Value::from(inner.gripper_fraction(&c.tool).await?))]))
}

async fn go_to_pose(inner: Arc<Inner>, ctx: ToolContext, c: Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    let pose = c.pose("pose")?;
    let [x, y, z] = c.offset()?;
    let hand = pose * Translation3::new(x, y, z);
    let up = c.f64("z_approach")?;
    let above = (up > 0.0).then(|| Translation3::new(0.0, 0.0, up) * hand);
    let tolerance = c.tolerance(&inner, "tolerance")?;
    let blocking = !c.bool("nonblocking")?;
    inner.go_to(&ctx, &c.tool, &hand, above, tolerance, blocking).await?;
    Ok(Value::Null)
}

async fn go_to_pose_cartesian(inner: Arc<Inner>, ctx: ToolContext, c: Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    let pose = c.pose("pose")?;
    inner.move_cartesian(&ctx, &c.tool, &pose).await?;
    Ok(Value::Null)
}

async fn move_to_joints(inner: Arc<Inner>, ctx: ToolContext, c: Call) -> Result<Value, ToolError> {
    let q = c.joints(&inner, c.value("joint_config")?)?;
    let tolerance = c.tolerance(&inner, "tolerance")?;
    inner.move_to(&ctx, &c.tool, q, tolerance).await?;
    Ok(Value::Null)
}

async fn execute_trajectory(inner: Arc<Inner>, ctx: ToolContext, c: Call) -> Result<Value, ToolError> {
    let traj = c.value("trajectory")?;
    let list =
        traj.get("waypoints").unwrap_or(traj).as_list().ok_or_else(|| {
            c.arg_error("'trajectory' must be {waypoints: [joint config..]} or a list of joint configs")
        })?;
    if list.is_empty() {
        return Err(c.arg_error("the trajectory has no waypoints"));
    }
    let sub = usize::try_from(c.value("subsample")?.as_i64().unwrap_or(0)).unwrap_or(0).max(1);
    let last = list.len() - 1;
    let waypoints = list
        .iter()
        .enumerate()
        .filter(|(i, _)| i % sub == 0 || *i == last)
        .map(|(_, w)| c.joints(&inner, w))
        .collect::<Result<Vec<_>, _>>()?;
    let tolerance = c.tolerance(&inner, "tolerance")?;
    inner.move_through(&ctx, &c.tool, waypoints, tolerance).await?;
    Ok(Value::Null)
}

async fn go_home(inner: Arc<Inner>, ctx: ToolContext, c: Call) -> Result<Value, ToolError> {
    match inner.config.arm.home.clone() {
        Some(home) => {
            let tolerance = inner.config.default_tolerance_rad();
            inner.move_to(&ctx, &c.tool, home, tolerance).await?;
        }
        None => tracing::warn!("robot.go_home: the config has no arm.home; not moving"),
    }
    Ok(Value::Null)
}

async fn gripper(inner: Arc<Inner>, ctx: ToolContext, c: Call, way: Grip) -> Result<Value, ToolError> {
    c.check_arm()?;
    let fraction = inner.grip(&ctx, &c.tool, way).await?;
    Ok(Value::map([("position", Value::from(fraction))]))
}

async fn solve_ik(inner: Arc<Inner>, c: Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    let [x, y, z] = c.offset()?;
    let target = c.pose("pose")? * Translation3::new(x, y, z);
    let seed = inner.arm_joints(&c.tool).await?;
    let q = inner.ik(&c.tool, &target, &seed)?;
    let names: Vec<Value> = inner.names.iter().map(|n| Value::from(n.as_str())).collect();
    let joint_config = Value::map([("positions", Value::from(q)), ("names", Value::List(names))]);
    Ok(Value::map([("joint_config", joint_config), ("success", Value::Bool(true))]))
}
