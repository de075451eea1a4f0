//! The connector tools: every `robot.*` and `sim.*` tool of the spec (tools-and-skills §3),
//! plus `sim.get_task` (the parsed instruction) and the privileged oracle `sim.get_object_pose`.
//!
//! Each tool is a descriptor (JSON-Schema arguments with defaults, `additionalProperties:
//! false`, guard tags) and a plain function that runs on the simulator thread. Parameter names
//! and defaults follow the spec exactly; zero or negative tolerances and step counts mean "use
//! the default". `arm_id` must be 0 (one arm).

use std::path::PathBuf;
use std::sync::Arc;

use gap_core::robot_surface::{self, Call};
use gap_core::{FnTool, Tool, ToolDescriptor, ToolError, Value, ValueMap};
use serde_json::json;

use crate::camera::RenderRequest;
use crate::connector::{SimHandle, SimState};
use crate::pose::Pose;
use crate::sim::Sim;
use crate::values::{arm_value, camera_value, pose_from, pose_value, tool_error};

/// Guard tag of the motion and stepping tools.
pub const SIM_STEP: &str = "sim_step";
/// Guard tag of `robot.solve_ik`.
pub const PLANNING: &str = "planning";
/// Tag of ground-truth oracles, kept out of LLM catalogs.
pub const PRIVILEGED: &str = "privileged";

/// What the simulator reads from a call beyond [`Call`]'s shared vocabulary.
trait SimCall {
    /// A pose argument as the simulator's [`Pose`].
    fn pose(&self, key: &str) -> Result<Pose, ToolError>;
    /// A simulator error as this tool's error.
    fn sim_error(&self, e: crate::error::SimError) -> ToolError;
}

impl SimCall for Call {
    fn pose(&self, key: &str) -> Result<Pose, ToolError> {
        pose_from(self.value(key)?).ok_or_else(|| {
            self.arg_error(format!("'{key}' must be a pose {{position: {{x, y, z}}, rotation: {{w, x, y, z}}}}"))
        })
    }

    fn sim_error(&self, e: crate::error::SimError) -> ToolError {
        tool_error(&self.tool, e)
    }
}

/// A tool body: runs on the simulator thread.
pub(crate) type ToolBody = fn(&mut SimState, &Call) -> Result<Value, ToolError>;

/// Wraps a body as an async tool: the call becomes a job on the simulator thread, with the
/// node's cancel token installed as the motion interrupt.
pub(crate) fn sim_tool(handle: &SimHandle, descriptor: ToolDescriptor, body: ToolBody) -> Arc<dyn Tool> {
    let handle = handle.clone();
    let name = descriptor.name.clone();
    Arc::new(FnTool::new(descriptor, move |ctx, args| {
        let handle = handle.clone();
        let tool = name.clone();
        let call = Call { tool: name.clone(), args };
        Box::pin(async move {
            let token = ctx.cancel_token().clone();
            let job = move |state: &mut SimState| {
                state.sim.set_interrupt(Some(Box::new(move || token.is_cancelled())));
                let out = body(state, &call);
                state.sim.set_interrupt(None);
                out
            };
            let out = handle.run(job).await.map_err(|e| tool_error(&tool, e))?;
            ctx.raise_if_cancelled()?;
            out
        })
    }))
}

/// A JSON-Schema argument object with no extra properties.
fn pose_prop(text: &str) -> serde_json::Value {
    robot_surface::pose_arg(text, "world")
}

/// Every connector tool, in catalog order.
pub(crate) fn connector_tools(handle: &SimHandle) -> Vec<Arc<dyn Tool>> {
    let mut defs = getters();
    defs.extend(motions());
    defs.extend(sim_tools());
    defs.into_iter().map(|(d, body)| sim_tool(handle, d, body)).collect()
}

fn getters() -> Vec<(ToolDescriptor, ToolBody)> {
    vec![
        (
            robot_surface::describe(
                "robot.get_observation",
                "Renders every camera (rgb uint8 HxWx3, depth float32 HxW m, segmentation int32 HxW body ids, intrinsics 3x3, camera-to-world pose) and reads the arm state",
                json!({}),
                &[],
                &[],
            ),
            get_observation,
        ),
        (
            robot_surface::describe(
                "robot.get_camera_pose",
                "Camera-to-world pose of a camera (OpenCV optical axes: z forward, y down)",
                json!({"camera_name": {"type": "string", "description": "agentview or robot0_eye_in_hand"}}),
                &["camera_name"],
                &[],
            ),
            get_camera_pose,
        ),
        (
            robot_surface::describe(
                "robot.get_ee_pose",
                "World pose of the end effector (the panda_hand frame, the IK link)",
                json!({"arm_id": robot_surface::arm_arg()}),
                &[],
                &[],
            ),
            get_ee_pose,
        ),
        (
            robot_surface::describe(
                "robot.get_gripper",
                "Measured gripper opening as a fraction: 0 fully closed, 1 fully open",
                json!({"arm_id": robot_surface::arm_arg()}),
                &[],
                &[],
            ),
            get_gripper,
        ),
        (
            robot_surface::describe(
                "robot.get_gripper_pose",
                "World pose of the gripper (same as robot.get_ee_pose)",
                json!({"arm_id": robot_surface::arm_arg()}),
                &[],
                &[],
            ),
            get_ee_pose,
        ),
    ]
}

fn motions() -> Vec<(ToolDescriptor, ToolBody)> {
    vec![
        (
            robot_surface::describe(
                "robot.go_to_pose",
                "IK, then a blocking joint move: the hand goes to pose * T(tcp_offset). z_approach > 0 first goes that far above the target. nonblocking sets the servo targets and returns after one control step. Unreachable poses fail with PlanningFailed",
                json!({
                    "pose": pose_prop("target pose"),
                    "tolerance": {"type": "number", "default": 0.0, "description": "joint tolerance, rad (<= 0: 0.01)"},
                    "max_steps": {"type": "integer", "default": 0, "description": "control-step budget (<= 0: 120)"},
                    "tcp_offset": robot_surface::tcp_offset_arg(),
                    "arm_id": robot_surface::arm_arg(),
                    "z_approach": {"type": "number", "default": 0.0, "description": "pre-approach height above the target, m"},
                    "nonblocking": {"type": "boolean", "default": false},
                }),
                &["pose"],
                &[SIM_STEP],
            ),
            go_to_pose,
        ),
        (
            robot_surface::describe(
                "robot.go_to_pose_cartesian",
                "Straight-line Cartesian move of the panda_hand frame (the IK link) to pose; fails with PlanningFailed before moving if any waypoint is unreachable",
                json!({"pose": pose_prop("target pose of the panda_hand frame"), "arm_id": robot_surface::arm_arg()}),
                &["pose"],
                &[SIM_STEP],
            ),
            go_to_pose_cartesian,
        ),
        (
            robot_surface::describe(
                "robot.move_to_joints",
                "Blocking joint-space move to a joint configuration ({positions, names?} or a list of 7 angles, rad; names match joints by name)",
                json!({
                    "joint_config": {"type": ["object", "array"]},
                    "tolerance": {"type": "number", "default": 0.0, "description": "rad (<= 0: 0.01)"},
                    "max_steps": {"type": "integer", "default": 0, "description": "control steps (<= 0: 120)"},
                }),
                &["joint_config"],
                &[SIM_STEP],
            ),
            move_to_joints,
        ),
        (
            robot_surface::describe(
                "robot.execute_trajectory",
                "Runs joint waypoints in order ({waypoints: [joint config...]} or a list), each as a blocking joint move; subsample keeps every n-th waypoint and the last",
                json!({
                    "trajectory": {"type": ["object", "array"]},
                    "subsample": {"type": "integer", "default": 0, "description": "<= 0: 1"},
                    "tolerance": {"type": "number", "default": 0.0, "description": "rad (<= 0: 0.01)"},
                    "max_steps_per_waypoint": {"type": "integer", "default": 0, "description": "<= 0: 120"},
                }),
                &["trajectory"],
                &[SIM_STEP],
            ),
            execute_trajectory,
        ),
        (
            robot_surface::describe(
                "robot.go_home",
                "Blocking move to the home (Franka ready) configuration",
                json!({}),
                &[],
                &[SIM_STEP],
            ),
            go_home,
        ),
        (
            robot_surface::describe(
                "robot.open_gripper",
                "Opens the gripper for up to settle_steps control steps; returns the measured opening fraction",
                json!({"settle_steps": {"type": "integer", "default": 40}, "arm_id": robot_surface::arm_arg()}),
                &[],
                &[SIM_STEP],
            ),
            open_gripper,
        ),
        (
            robot_surface::describe(
                "robot.close_gripper",
                "Closes the gripper for up to settle_steps control steps; returns the measured opening fraction (about object width / 8 cm when holding something)",
                json!({"settle_steps": {"type": "integer", "default": 60}, "arm_id": robot_surface::arm_arg()}),
                &[],
                &[SIM_STEP],
            ),
            close_gripper,
        ),
        (
            robot_surface::describe(
                "robot.solve_ik",
                "Inverse kinematics for pose * T(tcp_offset), seeded from the current joints; does not move. Unreachable poses fail with PlanningFailed",
                json!({"pose": pose_prop("target pose"), "tcp_offset": robot_surface::tcp_offset_arg(), "arm_id": robot_surface::arm_arg()}),
                &["pose"],
                &[PLANNING],
            ),
            solve_ik,
        ),
    ]
}

fn sim_tools() -> Vec<(ToolDescriptor, ToolBody)> {
    vec![
        (
            robot_surface::describe(
                "sim.reset",
                "Reloads the connector's task family and task with a new layout seed (0: the connector's own seed) and returns the first observation",
                json!({"seed": {"type": "integer", "default": 0}}),
                &[],
                &[],
            ),
            reset,
        ),
        (
            robot_surface::describe(
                "sim.step",
                "Advances one control step holding the arm; gripper_fraction >= 0 sets the gripper target first (0 closed, 1 open)",
                json!({"gripper_fraction": {"type": "number", "default": -1.0}}),
                &[],
                &[SIM_STEP],
            ),
            step,
        ),
        (
            robot_surface::describe(
                "sim.check_success",
                "Whether the task is completed (every target rests inside the basket): {task_completed, reward, targets_in_basket, targets}",
                json!({}),
                &[],
                &[],
            ),
            check_success,
        ),
        (
            robot_surface::describe(
                "sim.apply_policy_action",
                "One 20 Hz OSC_POSE action [dx, dy, dz, drx, dry, drz, gripper], each in -1..1 (0.05 m, 0.5 rad per unit; gripper +1 closes)",
                json!({"action": {"type": "array", "items": {"type": "number"}}}),
                &["action"],
                &[SIM_STEP],
            ),
            apply_policy_action,
        ),
        (
            robot_surface::describe(
                "sim.enable_video",
                "Starts or stops recording one agentview frame per control step",
                json!({"enabled": {"type": "boolean", "default": true}, "clear": {"type": "boolean", "default": true}}),
                &[],
                &[],
            ),
            enable_video,
        ),
        (
            robot_surface::describe(
                "sim.save_video",
                "Writes the recorded frames: H.264 .mp4 when ffmpeg is on PATH, otherwise an animated GIF next to the requested path (extension .gif); file_path says which. Encoder errors give success: false",
                json!({
                    "output_path": {"type": "string"},
                    "fps": {"type": "integer", "default": 20},
                    "clear": {"type": "boolean", "default": false},
                }),
                &["output_path"],
                &[],
            ),
            save_video,
        ),
        (
            robot_surface::describe(
                "sim.get_task",
                "The task as given to the robot: {instruction, targets, container, target?, family, task_id, seed}: the instruction text; targets, the scene names of the objects it is about (names only, no poses; for tabletop/clean_table every object on the table); container, the scene name of where they go; target, the one object of a single-object task, parsed from the instruction; family, task_id and seed, the task instance the scene was built from",
                json!({}),
                &[],
                &[],
            ),
            get_task,
        ),
        (
            robot_surface::describe(
                "sim.get_object_pose",
                "Ground-truth world pose and half extents of a scene body (privileged: for tests and oracles, not for policies)",
                json!({"object": {"type": "string"}}),
                &["object"],
                &[PRIVILEGED],
            ),
            get_object_pose,
        ),
        (
            robot_surface::describe(
                "sim.get_world",
                "The checkpoint snapshot of the world (bodies, containers, contacts, robot, the episode's earlier snapshots) as {world}; privileged: what checkpoints read when the simulator runs in another process",
                json!({}),
                &[],
                &[PRIVILEGED],
            ),
            get_world,
        ),
    ]
}

/// Renders every camera with RGB, depth and segmentation, plus the arm state.
pub(crate) fn observation(sim: &mut Sim, tool: &str) -> Result<Value, ToolError> {
    let req = RenderRequest { rgb: true, depth: true, segmentation: true };
    let mut cameras = Vec::new();
    for name in sim.camera_names() {
        let frame = sim.render(name, req).map_err(|e| tool_error(tool, e))?;
        cameras.push(camera_value(&frame, tool)?);
    }
    Ok(Value::map([("cameras", Value::List(cameras)), ("arms", Value::List(vec![arm_value(sim)]))]))
}

fn get_observation(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    observation(&mut st.sim, &c.tool)
}

fn get_camera_pose(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let pose = st.sim.camera_pose(c.str("camera_name")?).map_err(|e| c.sim_error(e))?;
    Ok(Value::map([("pose", pose_value(&pose))]))
}

fn get_ee_pose(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    Ok(Value::map([("pose", pose_value(&st.sim.ee_pose()))]))
}

fn get_gripper(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    Ok(gripper_value(&st.sim))
}

fn gripper_value(sim: &Sim) -> Value {
    Value::map([("position", Value::from(sim.gripper_fraction()))])
}

fn go_to_pose(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    let pose = c.pose("pose")?;
    let offset = c.tcp_offset()?;
    if c.bool("nonblocking")? {
        let q = st.sim.solve_ik(&pose, offset).map_err(|e| c.sim_error(e))?;
        st.sim.command_joints(&q).map_err(|e| c.sim_error(e))?;
        return Ok(Value::Null);
    }
    st.sim
        .go_to_pose(&pose, offset, c.f64("z_approach")?, c.f64("tolerance")?, c.steps("max_steps")?)
        .map_err(|e| c.sim_error(e))?;
    Ok(Value::Null)
}

fn go_to_pose_cartesian(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    let pose = c.pose("pose")?;
    st.sim.go_to_pose_cartesian(&pose, 0).map_err(|e| c.sim_error(e))?;
    Ok(Value::Null)
}

/// Joint positions from `{positions, names?}` or a bare list; with names, matched by name.
fn joint_positions(c: &Call, v: &Value, arm_names: &[String]) -> Result<Vec<f64>, ToolError> {
    let positions = v.get("positions").unwrap_or(v);
    let q = positions
        .to_f64_vec()
        .ok_or_else(|| c.arg_error("a joint configuration is {positions: [..], names?: [..]} or a list of numbers"))?;
    let Some(names) = v.get("names").and_then(Value::as_list) else {
        return Ok(q);
    };
    if names.len() != q.len() {
        return Err(c.arg_error(format!("{} names for {} positions", names.len(), q.len())));
    }
    arm_names
        .iter()
        .map(|arm| {
            names
                .iter()
                .position(|n| n.as_str() == Some(arm.as_str()))
                .map(|i| q[i])
                .ok_or_else(|| c.arg_error(format!("joint '{arm}' is missing from names {names:?}")))
        })
        .collect()
}

fn arm_joint_names(sim: &Sim) -> Vec<String> {
    sim.kinematics().arm_joint_names()
}

fn move_to_joints(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let q = joint_positions(c, c.value("joint_config")?, &arm_joint_names(&st.sim))?;
    st.sim.move_to_joints(&q, c.f64("tolerance")?, c.steps("max_steps")?).map_err(|e| c.sim_error(e))?;
    Ok(Value::Null)
}

fn execute_trajectory(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let traj = c.value("trajectory")?;
    let waypoints =
        traj.get("waypoints").unwrap_or(traj).as_list().ok_or_else(|| {
            c.arg_error("'trajectory' must be {waypoints: [joint config..]} or a list of joint configs")
        })?;
    let names = arm_joint_names(&st.sim);
    let waypoints: Vec<Vec<f64>> = waypoints.iter().map(|w| joint_positions(c, w, &names)).collect::<Result<_, _>>()?;
    st.sim
        .execute_trajectory(&waypoints, c.steps("subsample")?, c.f64("tolerance")?, c.steps("max_steps_per_waypoint")?)
        .map_err(|e| c.sim_error(e))?;
    Ok(Value::Null)
}

fn go_home(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    st.sim.go_home().map_err(|e| c.sim_error(e))?;
    Ok(Value::Null)
}

fn open_gripper(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    st.sim.open_gripper(c.steps("settle_steps")?);
    Ok(gripper_value(&st.sim))
}

fn close_gripper(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    st.sim.close_gripper(c.steps("settle_steps")?);
    Ok(gripper_value(&st.sim))
}

fn solve_ik(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    c.check_arm()?;
    let q = st.sim.solve_ik(&c.pose("pose")?, c.tcp_offset()?).map_err(|e| c.sim_error(e))?;
    let names: Vec<Value> = arm_joint_names(&st.sim).into_iter().map(Value::from).collect();
    let joint_config = Value::map([("positions", Value::from(q.to_vec())), ("names", Value::List(names))]);
    Ok(Value::map([("joint_config", joint_config), ("success", Value::Bool(true))]))
}

fn reset(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let seed = c.value("seed")?.as_i64().unwrap_or(0);
    let seed = match u64::try_from(seed) {
        Ok(0) => st.start_seed(),
        Ok(s) => s,
        Err(_) => return Err(c.arg_error(format!("seed {seed} must be >= 0"))),
    };
    st.reset(seed).map_err(|e| c.sim_error(e))?;
    Ok(Value::map([("observation", observation(&mut st.sim, &c.tool)?)]))
}

fn step(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let g = c.f64("gripper_fraction")?;
    let out = st.sim.step((g >= 0.0).then_some(g)).map_err(|e| c.sim_error(e))?;
    Ok(Value::map([
        ("observation", observation(&mut st.sim, &c.tool)?),
        ("reward", Value::from(out.reward)),
        ("terminated", Value::Bool(out.terminated)),
        ("truncated", Value::Bool(false)),
    ]))
}

fn check_success(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let s = st.sim.check_success().map_err(|e| c.sim_error(e))?;
    Ok(Value::map([
        ("task_completed", Value::Bool(s.task_completed)),
        ("reward", Value::from(s.reward)),
        ("targets_in_basket", Value::from(s.targets_in_basket)),
        ("targets", Value::from(s.targets)),
    ]))
}

fn apply_policy_action(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let action = c.value("action")?.to_f64_vec().ok_or_else(|| c.arg_error("'action' must be a list of 7 numbers"))?;
    let action: Vec<f32> = action.iter().map(|&v| v as f32).collect();
    st.sim.apply_policy_action(&action).map_err(|e| c.sim_error(e))?;
    Ok(Value::Null)
}

fn enable_video(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    st.sim.enable_video(c.bool("enabled")?, c.bool("clear")?);
    Ok(Value::Null)
}

fn save_video(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let path = PathBuf::from(c.str("output_path")?);
    let fps = u32::try_from(c.steps("fps")?).unwrap_or(0);
    let report = st.sim.save_video(&path, fps, c.bool("clear")?);
    let mut out = ValueMap::new();
    out.insert("success".into(), Value::Bool(report.success));
    out.insert("file_path".into(), Value::from(report.file_path.display().to_string()));
    out.insert("num_frames".into(), Value::from(report.num_frames));
    if let Some(e) = report.error {
        out.insert("error".into(), Value::from(e));
    }
    Ok(Value::Map(out))
}

/// `(target, container)` body names from "pick up the X and place it in the Y".
pub fn parse_instruction(instruction: &str) -> Option<(String, String)> {
    let rest = instruction.trim().strip_prefix("pick up the ")?;
    let (object, container) = rest.split_once(" and place it in the ")?;
    let slug = |s: &str| s.trim().trim_end_matches('.').replace(' ', "_");
    let (object, container) = (slug(object), slug(container));
    (!object.is_empty() && !container.is_empty()).then_some((object, container))
}

fn get_task(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let task = st.sim.task().ok_or_else(|| c.sim_error(crate::error::SimError::NoTask))?;
    let instruction = task.instruction.clone();
    let targets = Value::List(task.targets.iter().map(|&t| Value::from(t)).collect());
    let mut out = ValueMap::new();
    out.insert("instruction".into(), Value::from(instruction.as_str()));
    out.insert("family".into(), Value::from(task.family.name()));
    out.insert("task_id".into(), Value::from(task.task_id));
    out.insert("seed".into(), Value::Int(i64::try_from(task.seed).unwrap_or(i64::MAX)));
    if task.targets.len() == 1 {
        let (target, container) = parse_instruction(&instruction)
            .ok_or_else(|| ToolError::failed(&c.tool, format!("cannot parse the instruction '{instruction}'")))?;
        out.insert("target".into(), Value::from(target));
        out.insert("targets".into(), targets);
        out.insert("container".into(), Value::from(container));
    } else {
        out.insert("targets".into(), targets);
        out.insert("container".into(), Value::from(crate::world_view::BASKET));
    }
    Ok(Value::Map(out))
}

fn get_world(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let world = serde_json::to_value(st.core_world()).map_err(|e| ToolError::failed(&c.tool, e.to_string()))?;
    Ok(Value::map([("world", Value::from(world))]))
}

fn get_object_pose(st: &mut SimState, c: &Call) -> Result<Value, ToolError> {
    let b = st.sim.body_state_by_name(c.str("object")?).map_err(|e| c.sim_error(e))?;
    let half = b.half_extents.unwrap_or_else(|| std::array::from_fn(|i| (b.aabb.max[i] - b.aabb.min[i]) / 2.0));
    Ok(Value::map([
        ("pose", pose_value(&Pose::new(b.position, b.quaternion_wxyz))),
        ("half_extents", crate::values::vec3_value(half)),
    ]))
}
