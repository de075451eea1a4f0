//! The simulator as a ROS 2 robot driver stack (`ros2 run gap_connector_sim sim_node`).
//!
//! [`run_driver`] puts on an existing [`gap_ros::node::GapNode`] what a real arm's drivers (a
//! ros2_control `JointTrajectoryController`, a gripper action controller, camera drivers,
//! `robot_state_publisher`, a simulator clock) would:
//!
//! | name (default, relative to the node namespace unless absolute; remappable) | type | QoS (`gap_ros::node::qos`) |
//! |---|---|---|
//! | `joint_states` at `joint_state_rate` (50 Hz) | sensor_msgs/msg/JointState (9 joints, position, velocity, effort) | `sensor_data_publisher`: best effort, volatile, keep last 1.1 s of samples |
//! | `<cam>/image_raw`, `<cam>/depth/image_raw` at `camera_rate` (10 Hz) | sensor_msgs/msg/Image (`rgb8`, `32FC1` metres) | `sensor_data_publisher`: best effort, keep last 0.25 s (at least 5) |
//! | `<cam>/camera_info` | sensor_msgs/msg/CameraInfo (plumb_bob, zero distortion) | reliable, keep last 5 |
//! | `/tf` (with every joint state), `/tf_static` (latched) | tf2_msgs/msg/TFMessage | `tf`: reliable keep last 100 / `latched`: reliable transient local keep last 1 |
//! | `/clock` (every update tick) | rosgraph_msgs/msg/Clock | `clock`: best effort keep last 1 (rclcpp `ClockQoS`) |
//! | `<arm_controller>/follow_joint_trajectory` | control_msgs/action/FollowJointTrajectory | `action_server` |
//! | `<gripper_controller>/gripper_cmd` | control_msgs/action/GripperCommand | `action_server` |
//!
//! Cameras are `agentview` and `robot0_eye_in_hand` (the sim's names); frames are described in
//! [`frames`]. All stamps are **sim time** (the `/clock` value); the node runs the physics in
//! real time (`real_time_factor`) in ticks of `update_rate` (100 Hz): each tick is one job on
//! the simulator thread, which renders only when a camera frame is due, and images are encoded
//! and published by a separate task so publishing never holds up the physics. Sim time is
//! paced by the wall clock: a tick held up by a render (two cameras take longer than one tick)
//! or by a busy machine steps the time it missed, and reads a joint state at every sample time
//! in it, so `/joint_states` keeps its rate and its stamps have no gaps (samples may arrive in
//! short bursts). More than 1 s behind, sim time skips ahead instead (logged).
//!
//! **FollowJointTrajectory** follows ros2_control's JTC ([`trajectory`]): joints matched by
//! name; a goal naming an unknown joint, repeating one, or (unless `allow_partial_joints_goal`)
//! missing one is **rejected** at the goal response (as Jazzy's JTC does; the log names the
//! corresponding `INVALID_JOINTS` / `INVALID_GOAL` code); a new goal preempts the active one
//! (canceled, `error_code = INVALID_GOAL`, "Current goal cancelled due to new incoming action.");
//! feedback carries desired/actual/error in the goal's joint order; results are `SUCCESSFUL`,
//! `PATH_TOLERANCE_VIOLATED` or `GOAL_TOLERANCE_VIOLATED`.
//!
//! **GripperCommand**: `position` is, by default, the **finger joint position = half the
//! opening width** (0 … 0.04 m), as ros2_control's `GripperActionController` on
//! `panda_finger_joint1` (MoveIt's Panda config) reads it; `gripper_position:=width` switches to
//! the full opening (0 … 0.08 m, as `franka_gripper`). `max_effort` is ignored (the sim's finger
//! force limit applies). The goal ends `reached_goal` within `gripper_goal_tolerance`, or
//! `stalled` when the fingers stop short (holding an object) — succeeded when
//! `gripper_allow_stalling` (default true), aborted otherwise.
//!
//! The entry point takes a node the caller created (`GapNode` runs its spinner), so the
//! simulator's tools can be served on the same node: `sim_node` also serves every `robot.*`,
//! `sim.*` and `perception.*` tool as a `gap_msgs/srv/CallTool` service with a `ToolCatalog`
//! on `/gap/tool_catalog` (`gap_ros::tool_server::serve_registry`); the `serve_tools`
//! parameter narrows that to some namespaces (as `gap_connector_real`'s driver:
//! `[sim, perception]`, so `robot.*` is served once, by the real connector). The command line, name
//! resolution, remapping, parameters and QoS profiles are gap_ros's. No ROS install is needed:
//! DDS is `ros2-client`/`rustdds`.

pub mod frames;
pub mod trajectory;

mod driver;

pub(crate) use driver::{WRIST_CAMERA, camera_info, depth_image, rgb_image};

pub use driver::{DriverStats, run_driver};

use gap_ros::args::ArgsError;
use gap_ros::node::NodeError;
use gap_ros::params::ParamDecl;
use ros2_client::ParameterValue;
use ros2_client::ServiceMapping;

use crate::error::SimError;

/// What can stop the driver.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// A bad command line.
    #[error("invalid arguments: {0}")]
    Args(String),
    /// A bad `--ros-args` section or parameters file.
    #[error(transparent)]
    RosArgs(#[from] ArgsError),
    /// A parameter with a bad value.
    #[error("parameter `{name}`: {detail}")]
    Param {
        /// Parameter name.
        name: String,
        /// What is wrong.
        detail: String,
    },
    /// Creating the node or one of its entities failed.
    #[error(transparent)]
    Node(#[from] NodeError),
    /// Using a DDS entity failed.
    #[error("ROS 2 / DDS: {0}")]
    Dds(String),
    /// The simulator failed or stopped.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// A bad command line or parameter is a usage failure (exit 2), anything else a run failure.
impl From<DriverError> for gap_ros::process::Failure {
    fn from(e: DriverError) -> Self {
        match e {
            DriverError::Args(_) | DriverError::RosArgs(_) | DriverError::Param { .. } => Self::Usage(e.to_string()),
            other => Self::Run(other.to_string()),
        }
    }
}

/// What `GripperCommand.position` means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperPosition {
    /// Finger joint position, half the opening (ros2_control `GripperActionController`). Default.
    HalfWidth,
    /// Full opening between the fingers (`franka_gripper`).
    Width,
}

/// The driver's settings; each is a node parameter of the same name.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverConfig {
    /// `joint_state_rate` (Hz): `/joint_states` and `/tf`.
    pub joint_state_rate: f64,
    /// `camera_rate` (Hz): images and camera infos.
    pub camera_rate: f64,
    /// `update_rate` (Hz): physics ticks (and `/clock`); raised to `joint_state_rate` if lower.
    pub update_rate: f64,
    /// `real_time_factor`: sim seconds per wall second.
    pub real_time_factor: f64,
    /// `cameras`: which cameras to publish.
    pub cameras: Vec<String>,
    /// `publish_depth`: also publish `<cam>/depth/image_raw`.
    pub publish_depth: bool,
    /// `publish_clock`: publish `/clock`.
    pub publish_clock: bool,
    /// `arm_controller`: namespace of the FollowJointTrajectory action.
    pub arm_controller: String,
    /// `gripper_controller`: namespace of the GripperCommand action.
    pub gripper_controller: String,
    /// `gripper_position`: `half_width` (default) or `width`.
    pub gripper_position: GripperPosition,
    /// `gripper_allow_stalling`: a stalled gripper goal succeeds (else aborts).
    pub gripper_allow_stalling: bool,
    /// `gripper_goal_tolerance`: in the action's position units.
    pub gripper_goal_tolerance: f64,
    /// `goal_tolerance` (rad): default per-joint goal tolerance (0 = unchecked).
    pub goal_tolerance: f64,
    /// `goal_time_tolerance` (s): default time allowed after the end to reach tolerance.
    pub goal_time_tolerance: f64,
    /// `allow_partial_joints_goal`: accept goals that name only some arm joints.
    pub allow_partial_joints_goal: bool,
    /// `service_mapping`: `enhanced` (Fast DDS, default), `cyclone` or `basic`, for the action servers
    /// and the tool services (`sim_node` defaults it from `RMW_IMPLEMENTATION`).
    pub service_mapping: ServiceMapping,
    /// `serve_tools`: the tool namespaces `sim_node` serves over CallTool (default all of
    /// [`TOOL_NAMESPACES`]; `[]` serves none). As the driver of `gap_connector_real`, which
    /// serves its own `robot.*`, run it with `[sim, perception]` so no tool name is served twice.
    pub serve_tools: Vec<String>,
    /// `managed`: start as an unconfigured lifecycle node; sensors, controllers and tools only
    /// while active (`gap_ros::lifecycle`). Default false: active from the start.
    pub managed: bool,
}

/// The tool namespaces `sim_node` can serve.
pub const TOOL_NAMESPACES: [&str; 3] = ["robot", "sim", "perception"];

/// What each parameter does, as `ros2 param describe` shows it.
const PARAM_DOCS: [(&str, &str); 18] = [
    ("joint_state_rate", "Hz of /joint_states and /tf"),
    ("camera_rate", "Hz of the camera images and camera infos"),
    ("update_rate", "Hz of physics ticks and /clock (raised to joint_state_rate if lower)"),
    ("real_time_factor", "sim seconds per wall second"),
    ("cameras", "which cameras publish <cam>/image_raw and <cam>/camera_info"),
    ("publish_depth", "also publish <cam>/depth/image_raw (32FC1, metres)"),
    ("publish_clock", "publish /clock from the sim clock"),
    ("arm_controller", "namespace of the FollowJointTrajectory action (<name>/follow_joint_trajectory)"),
    ("gripper_controller", "namespace of the GripperCommand action (<name>/gripper_cmd)"),
    ("gripper_position", "GripperCommand position unit: half_width (ros2_control) or width (franka_gripper)"),
    ("gripper_allow_stalling", "a gripper goal that stalls on an object succeeds instead of aborting"),
    ("gripper_goal_tolerance", "gripper goal tolerance, in the action's position units"),
    ("goal_tolerance", "default per-joint goal tolerance of trajectories, rad (0: unchecked)"),
    ("goal_time_tolerance", "seconds allowed after a trajectory's end to reach the goal tolerance"),
    ("allow_partial_joints_goal", "accept trajectories that name only some arm joints"),
    ("service_mapping", "DDS service mapping: enhanced (Fast DDS), cyclone or basic"),
    ("serve_tools", "tool namespaces served over CallTool (robot, sim, perception)"),
    ("managed", "start as an unconfigured lifecycle node; publish and serve only while active"),
];

impl DriverConfig {
    /// The parameters as declarations for the node: typed, described, and read-only (the
    /// driver reads them once, at start).
    pub fn declarations(&self) -> Vec<ParamDecl> {
        self.parameters()
            .into_iter()
            .map(|(name, value)| {
                let doc = PARAM_DOCS.iter().find(|(n, _)| *n == name).map(|(_, d)| *d).unwrap_or_default();
                ParamDecl::new(name, value).description(doc).read_only()
            })
            .collect()
    }

    /// The `gap_ros::tool_server::serve_registry` filter for [`DriverConfig::serve_tools`]
    /// (`None`: serve nothing).
    pub fn tool_filter(&self) -> Option<Vec<String>> {
        (!self.serve_tools.is_empty()).then(|| self.serve_tools.iter().map(|ns| format!("{ns}.*")).collect())
    }
}

impl Default for DriverConfig {
    fn default() -> Self {
        DriverConfig {
            joint_state_rate: 50.0,
            camera_rate: 10.0,
            update_rate: 100.0,
            real_time_factor: 1.0,
            cameras: crate::scene::CAMERAS.iter().map(|s| s.to_string()).collect(),
            publish_depth: true,
            publish_clock: true,
            arm_controller: "panda_arm_controller".into(),
            gripper_controller: "panda_hand_controller".into(),
            gripper_position: GripperPosition::HalfWidth,
            gripper_allow_stalling: true,
            gripper_goal_tolerance: 0.002,
            goal_tolerance: 0.02,
            goal_time_tolerance: 1.0,
            allow_partial_joints_goal: false,
            service_mapping: ServiceMapping::Enhanced,
            serve_tools: TOOL_NAMESPACES.iter().map(|s| s.to_string()).collect(),
            managed: false,
        }
    }
}

fn bad_type(name: &str, want: &str, v: &ParameterValue) -> DriverError {
    DriverError::Param { name: name.into(), detail: format!("{v:?} is not {want}") }
}

/// A number (a double, an integer or a numeric string) that is finite and > `min_exclusive`.
fn param_f64(name: &str, v: &ParameterValue, min_exclusive: f64) -> Result<f64, DriverError> {
    let x = match v {
        ParameterValue::Double(x) => *x,
        ParameterValue::Integer(i) => *i as f64,
        ParameterValue::String(s) => s.trim().parse().map_err(|_| bad_type(name, "a number", v))?,
        _ => return Err(bad_type(name, "a number", v)),
    };
    if !x.is_finite() || x <= min_exclusive {
        return Err(DriverError::Param {
            name: name.into(),
            detail: format!("{x} must be finite and > {min_exclusive}"),
        });
    }
    Ok(x)
}

/// A boolean (or `true`/`false`/`yes`/`no`/`on`/`off` text, or 0/1).
fn param_bool(name: &str, v: &ParameterValue) -> Result<bool, DriverError> {
    match v {
        ParameterValue::Boolean(b) => Ok(*b),
        ParameterValue::Integer(0) => Ok(false),
        ParameterValue::Integer(1) => Ok(true),
        ParameterValue::String(s) => match s.trim().to_ascii_lowercase().as_str() {
            "true" | "1" | "yes" | "on" => Ok(true),
            "false" | "0" | "no" | "off" => Ok(false),
            _ => Err(bad_type(name, "a boolean", v)),
        },
        _ => Err(bad_type(name, "a boolean", v)),
    }
}

fn param_string(name: &str, v: &ParameterValue) -> Result<String, DriverError> {
    match v {
        ParameterValue::String(s) => Ok(s.trim().to_string()),
        _ => Err(bad_type(name, "a string", v)),
    }
}

/// A string array (or one name as a string).
fn param_list(name: &str, v: &ParameterValue) -> Result<Vec<String>, DriverError> {
    match v {
        ParameterValue::StringArray(items) => Ok(items.iter().map(|s| s.trim().to_string()).collect()),
        ParameterValue::String(s) if !s.trim().is_empty() => Ok(vec![s.trim().to_string()]),
        _ => Err(bad_type(name, "a list of names", v)),
    }
}

impl DriverConfig {
    /// Sets parameter `name` from its typed value (`-p name:=value`, `--params-file`, as
    /// parsed by `gap_ros::args`). `use_sim_time` is accepted and ignored (this node *is* the
    /// clock).
    pub fn set_param(&mut self, name: &str, value: &ParameterValue) -> Result<(), DriverError> {
        match name {
            "joint_state_rate" => self.joint_state_rate = param_f64(name, value, 0.0)?,
            "camera_rate" => self.camera_rate = param_f64(name, value, 0.0)?,
            "update_rate" => self.update_rate = param_f64(name, value, 0.0)?,
            "real_time_factor" => self.real_time_factor = param_f64(name, value, 0.0)?,
            "cameras" => {
                let cams = param_list(name, value)?;
                if let Some(bad) = cams.iter().find(|c| !crate::scene::CAMERAS.contains(&c.as_str())) {
                    return Err(DriverError::Param {
                        name: name.into(),
                        detail: format!("unknown camera `{bad}` (known: {:?})", crate::scene::CAMERAS),
                    });
                }
                self.cameras = cams;
            }
            "publish_depth" => self.publish_depth = param_bool(name, value)?,
            "publish_clock" => self.publish_clock = param_bool(name, value)?,
            "arm_controller" => self.arm_controller = param_string(name, value)?,
            "gripper_controller" => self.gripper_controller = param_string(name, value)?,
            "gripper_position" => {
                self.gripper_position = match param_string(name, value)?.as_str() {
                    "half_width" => GripperPosition::HalfWidth,
                    "width" => GripperPosition::Width,
                    other => {
                        return Err(DriverError::Param {
                            name: name.into(),
                            detail: format!("`{other}`: expected half_width or width"),
                        });
                    }
                }
            }
            "gripper_allow_stalling" => self.gripper_allow_stalling = param_bool(name, value)?,
            "gripper_goal_tolerance" => self.gripper_goal_tolerance = param_f64(name, value, 0.0)?,
            "goal_tolerance" => self.goal_tolerance = param_f64(name, value, -1.0)?.max(0.0),
            "goal_time_tolerance" => self.goal_time_tolerance = param_f64(name, value, 0.0)?,
            "allow_partial_joints_goal" => self.allow_partial_joints_goal = param_bool(name, value)?,
            "service_mapping" => {
                self.service_mapping = match param_string(name, value)?.as_str() {
                    "enhanced" | "fastdds" => ServiceMapping::Enhanced,
                    "cyclone" => ServiceMapping::Cyclone,
                    "basic" => ServiceMapping::Basic,
                    other => {
                        return Err(DriverError::Param {
                            name: name.into(),
                            detail: format!("`{other}`: expected enhanced, cyclone or basic"),
                        });
                    }
                }
            }
            "serve_tools" => {
                let namespaces = match value {
                    ParameterValue::StringArray(items) => items.iter().map(|s| s.trim().to_string()).collect(),
                    ParameterValue::String(s) if s.trim().is_empty() => Vec::new(),
                    other => param_list(name, other)?,
                };
                if let Some(bad) = namespaces.iter().find(|n| !TOOL_NAMESPACES.contains(&n.as_str())) {
                    return Err(DriverError::Param {
                        name: name.into(),
                        detail: format!("unknown tool namespace `{bad}` (known: {TOOL_NAMESPACES:?})"),
                    });
                }
                self.serve_tools = namespaces;
            }
            "use_sim_time" => {
                param_bool(name, value)?;
            }
            "managed" => self.managed = param_bool(name, value)?,
            // gap_ros::diagnostics reads its own (`diagnostic_updater.period`, ...).
            n if n.starts_with("diagnostic_updater.") => {}
            other => return Err(DriverError::Param { name: other.into(), detail: "unknown parameter".into() }),
        }
        Ok(())
    }

    /// The parameters with their current values, for declaring them on the node (so
    /// `ros2 param list/get` show them).
    pub fn parameters(&self) -> Vec<(String, ParameterValue)> {
        use ParameterValue as P;
        vec![
            ("joint_state_rate", P::Double(self.joint_state_rate)),
            ("camera_rate", P::Double(self.camera_rate)),
            ("update_rate", P::Double(self.update_rate)),
            ("real_time_factor", P::Double(self.real_time_factor)),
            ("cameras", P::StringArray(self.cameras.clone())),
            ("publish_depth", P::Boolean(self.publish_depth)),
            ("publish_clock", P::Boolean(self.publish_clock)),
            ("arm_controller", P::String(self.arm_controller.clone())),
            ("gripper_controller", P::String(self.gripper_controller.clone())),
            (
                "gripper_position",
                P::String(
                    match self.gripper_position {
                        GripperPosition::HalfWidth => "half_width",
                        GripperPosition::Width => "width",
                    }
                    .into(),
                ),
            ),
            ("gripper_allow_stalling", P::Boolean(self.gripper_allow_stalling)),
            ("gripper_goal_tolerance", P::Double(self.gripper_goal_tolerance)),
            ("goal_tolerance", P::Double(self.goal_tolerance)),
            ("goal_time_tolerance", P::Double(self.goal_time_tolerance)),
            ("allow_partial_joints_goal", P::Boolean(self.allow_partial_joints_goal)),
            (
                "service_mapping",
                P::String(
                    match self.service_mapping {
                        ServiceMapping::Enhanced => "enhanced",
                        ServiceMapping::Cyclone => "cyclone",
                        ServiceMapping::Basic => "basic",
                    }
                    .into(),
                ),
            ),
            ("serve_tools", P::StringArray(self.serve_tools.clone())),
            ("managed", P::Boolean(self.managed)),
        ]
        .into_iter()
        .map(|(n, v): (&str, ParameterValue)| (n.to_string(), v))
        .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A parameter as `-p name:=text` gives it.
    fn set(c: &mut DriverConfig, name: &str, text: &str) -> Result<(), DriverError> {
        c.set_param(name, &gap_ros::args::parse_param_value(name, text)?)
    }

    #[test]
    fn params_parse_and_reject_bad_values() {
        let mut c = DriverConfig::default();
        set(&mut c, "joint_state_rate", "100").unwrap();
        set(&mut c, "camera_rate", "5.5").unwrap();
        set(&mut c, "cameras", "[agentview]").unwrap();
        set(&mut c, "gripper_position", "width").unwrap();
        set(&mut c, "publish_depth", "false").unwrap();
        set(&mut c, "publish_clock", "no").unwrap();
        set(&mut c, "service_mapping", "cyclone").unwrap();
        set(&mut c, "use_sim_time", "true").unwrap();
        assert_eq!(c.joint_state_rate, 100.0);
        assert_eq!(c.camera_rate, 5.5);
        assert_eq!(c.cameras, vec!["agentview".to_string()]);
        assert_eq!(c.gripper_position, GripperPosition::Width);
        assert!(!c.publish_depth && !c.publish_clock);
        assert_eq!(c.service_mapping, ServiceMapping::Cyclone);
        set(&mut c, "cameras", "robot0_eye_in_hand").unwrap();
        assert_eq!(c.cameras, vec!["robot0_eye_in_hand".to_string()]);
        assert!(set(&mut c, "joint_state_rate", "-3").is_err());
        assert!(set(&mut c, "joint_state_rate", "fast").is_err());
        assert!(set(&mut c, "publish_depth", "maybe").is_err());
        assert!(set(&mut c, "arm_controller", "3").is_err());
        assert!(set(&mut c, "cameras", "[nope]").is_err());
        assert!(set(&mut c, "bogus", "1").is_err());
        assert_eq!(c.parameters().len(), 18);
        assert!(c.declarations().iter().all(|d| !d.description.is_empty() && d.read_only), "every one documented");
        let p = c.parameters();
        assert!(p.contains(&("service_mapping".to_string(), ParameterValue::String("cyclone".into()))));
    }

    /// docs/nodes.md lists every parameter sim_node declares.
    #[test]
    fn the_node_reference_lists_every_parameter() {
        let doc =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/nodes.md")).expect("docs/nodes.md");
        let mut decls = DriverConfig::default().declarations();
        decls.extend(gap_ros::diagnostics::DiagnosticsOptions::new("").parameters());
        decls.push(ParamDecl::use_sim_time());
        let unlisted = gap_ros::testing::unlisted_parameters(&doc, "sim_node", &decls);
        assert!(unlisted.is_empty(), "docs/nodes.md does not list sim_node's {unlisted:?}");
    }

    #[test]
    fn serve_tools_selects_namespaces() {
        let mut c = DriverConfig::default();
        assert_eq!(c.tool_filter(), Some(vec!["robot.*".into(), "sim.*".into(), "perception.*".into()]));
        set(&mut c, "serve_tools", "[sim, perception]").unwrap();
        assert_eq!(c.tool_filter(), Some(vec!["sim.*".to_string(), "perception.*".to_string()]));
        set(&mut c, "serve_tools", "sim").unwrap();
        assert_eq!(c.serve_tools, vec!["sim".to_string()]);
        set(&mut c, "serve_tools", "[]").unwrap();
        assert_eq!(c.tool_filter(), None);
        let e = set(&mut c, "serve_tools", "[robot, policy]").unwrap_err().to_string();
        assert!(e.contains("unknown tool namespace `policy`"), "{e}");
        assert!(c.parameters().contains(&("serve_tools".to_string(), ParameterValue::StringArray(vec![]))));
    }
}
