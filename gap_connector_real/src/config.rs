//! The connector's YAML config: which joints, topics and actions the driver offers, which URDF
//! describes the arm, and how fast and how patiently to move it.
//!
//! Every section rejects unknown keys (a typo is an error, not a silently ignored setting), and
//! every error names the file and the key (`config/franka_fr3.yaml: motion.velocity_scaling:
//! must be in (0, 1], got 1.5`). Relative paths (`urdf`) are relative to the config file.
//!
//! ```yaml
//! urdf: urdf/fr3.urdf               # relative to this file
//! base_frame: fr3_link0             # the frame of every pose the graph sees
//! ee_frame: fr3_hand                # robot.get_ee_pose and the IK link
//! arm:
//!   joints: [fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6, fr3_joint7]
//!   joint_states_topic: /joint_states
//!   trajectory_action: /fr3_arm_controller/follow_joint_trajectory
//!   home: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
//! gripper:
//!   action: /fr3_gripper/gripper_action
//!   joints: [fr3_finger_joint1, fr3_finger_joint2]
//!   open_joint_position: 0.04
//!   closed_joint_position: 0.0
//!   open_command: 0.04
//!   closed_command: 0.0
//!   max_effort: 70.0
//! cameras:
//!   - name: wrist
//!     image_topic: /wrist_camera/color/image_raw
//!     depth_topic: /wrist_camera/aligned_depth_to_color/image_raw
//!     info_topic: /wrist_camera/color/camera_info
//!     optical_frame: wrist_camera_color_optical_frame
//! ```
//!
//! The optional sections `motion`, `ik` and `timeouts` have defaults ([`MotionConfig`],
//! [`IkConfig`], [`Timeouts`]).

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Why a config could not be used. Every variant names the file; parse and validation errors
/// also name the key.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{}: cannot read the config: {source}", file.display())]
    Read {
        /// The config file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The YAML does not fit the schema (unknown key, wrong type, missing key).
    #[error("{}: {key}: {detail}", file.display())]
    Parse {
        /// The config file.
        file: PathBuf,
        /// Dotted path of the offending key (`.` for the document itself).
        key: String,
        /// What is wrong, with the line and column.
        detail: String,
    },
    /// A value is out of range or inconsistent with another one or with the URDF.
    #[error("{}: {key}: {detail}", file.display())]
    Invalid {
        /// The config file.
        file: PathBuf,
        /// Dotted path of the offending key.
        key: String,
        /// What is wrong and what would be right.
        detail: String,
    },
}

/// A scalar for every joint, or one value per joint (arm order).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same value for every joint.
    All(f64),
    /// One value per arm joint, in `arm.joints` order.
    Each(Vec<f64>),
}

impl PerJoint {
    /// The values for `n` joints (`None` when a list has the wrong length).
    pub fn expand(&self, n: usize) -> Option<Vec<f64>> {
        match self {
            PerJoint::All(v) => Some(vec![*v; n]),
            PerJoint::Each(v) if v.len() == n => Some(v.clone()),
            PerJoint::Each(_) => None,
        }
    }
}

/// The arm: its joints, its state topic and its trajectory controller.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmConfig {
    /// The arm's joints in order: exactly the movable joints of the URDF chain
    /// `base_frame` → `ee_frame`. `robot.*` joint configurations use this order; the driver
    /// is always addressed by name.
    pub joints: Vec<String>,
    /// `sensor_msgs/JointState` topic (best-effort subscription, so it matches reliable and
    /// best-effort publishers). Messages are merged by joint name, so separate arm and gripper
    /// publishers on one topic work.
    #[serde(default = "default_joint_states")]
    pub joint_states_topic: String,
    /// The `control_msgs/action/FollowJointTrajectory` action of the arm controller.
    pub trajectory_action: String,
    /// `robot.go_home` goes here (arm order, rad). Without it `robot.go_home` only logs a
    /// warning, as the tool spec says real connectors do.
    #[serde(default)]
    pub home: Option<Vec<f64>>,
}

fn default_joint_states() -> String {
    "/joint_states".into()
}

/// The gripper: a `control_msgs/action/GripperCommand` action and the joints that measure it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperConfig {
    /// The GripperCommand action.
    pub action: String,
    /// Finger joints in `/joint_states` whose mean position measures the opening. Empty: the
    /// last GripperCommand result's `position` is used instead.
    #[serde(default)]
    pub joints: Vec<String>,
    /// Mean finger joint position when fully open (joint units, usually m per finger).
    pub open_joint_position: f64,
    /// Mean finger joint position when fully closed.
    pub closed_joint_position: f64,
    /// `GripperCommand.position` that opens fully (the driver's units: half the width for
    /// ros2_control's `GripperActionController` on one finger joint and for franka_gripper, the
    /// full width for others).
    pub open_command: f64,
    /// `GripperCommand.position` that closes fully.
    pub closed_command: f64,
    /// `GripperCommand.max_effort` (N); 0 lets the driver choose.
    #[serde(default)]
    pub max_effort: f64,
    /// A goal that ends `stalled` (fingers stopped on an object) counts as done.
    #[serde(default = "yes")]
    pub accept_stalled: bool,
    /// A **close** goal that the driver aborts still counts as done (franka_gripper aborts a
    /// grasp whose final width is outside its epsilon, e.g. when it closes on an object); the
    /// measured opening is returned either way.
    #[serde(default)]
    pub accept_aborted_close: bool,
    /// When the measured fingers (`joints`) have come no closer to the commanded opening by
    /// `stall_tolerance` for this many seconds, the command is done (they rest on an object, or
    /// as far as they go) even if the driver has not ended the goal; the goal is left active
    /// (the driver keeps squeezing) until the next gripper command supersedes it. 0 turns this
    /// off.
    #[serde(default = "default_stall_window")]
    pub stall_window_s: f64,
    /// Progress (joint units) that counts as the fingers still moving toward the target.
    #[serde(default = "default_stall_tolerance")]
    pub stall_tolerance: f64,
}

fn default_stall_window() -> f64 {
    0.4
}

fn default_stall_tolerance() -> f64 {
    0.0005
}

fn yes() -> bool {
    true
}

/// A fixed camera mount, for cameras whose optical frame is not on tf.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountConfig {
    /// Parent frame: a URDF link (moves with the arm) or `base_frame`.
    pub parent: String,
    /// Optical frame origin in the parent frame, m.
    pub position: [f64; 3],
    /// Optical frame orientation in the parent frame, quaternion **w, x, y, z**.
    pub rotation_wxyz: [f64; 4],
}

/// One camera: an RGB `Image`, optionally a depth `Image`, and its `CameraInfo`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// The camera's name in observations and `robot.get_camera_pose`.
    pub name: String,
    /// Colour image (`rgb8`, `bgr8`, `rgba8`, `bgra8` or `mono8`).
    pub image_topic: String,
    /// Depth image registered to the colour image (`32FC1` metres or `16UC1` millimetres).
    #[serde(default)]
    pub depth_topic: Option<String>,
    /// Camera info of the colour image (its `k` gives the intrinsics).
    pub info_topic: String,
    /// The optical frame (z forward, x right, y down; REP 103), looked up on tf.
    pub optical_frame: String,
    /// A fixed mount instead of tf.
    #[serde(default)]
    pub mount: Option<MountConfig>,
}

/// How motions are timed and checked.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    /// Joint speed limits, rad/s (arm order); default: the URDF's `<limit velocity>`.
    pub max_joint_velocity: Option<PerJoint>,
    /// Fraction of the joint speed limits used, in (0, 1].
    pub velocity_scaling: f64,
    /// Joint acceleration limits, rad/s².
    pub max_joint_acceleration: PerJoint,
    /// Peak TCP speed of `robot.go_to_pose_cartesian`, m/s.
    pub max_cartesian_speed: f64,
    /// Peak rotation speed of `robot.go_to_pose_cartesian`, rad/s.
    pub max_cartesian_angular_speed: f64,
    /// Shortest trajectory sent, s.
    pub min_duration_s: f64,
    /// Spacing of the trajectory points sent to the controller, s.
    pub sample_period_s: f64,
    /// Joint tolerance when a tool's `tolerance` is ≤ 0, rad (default 0.01 for 7 joints,
    /// 0.03 otherwise, as the tool spec says).
    pub default_tolerance_rad: Option<f64>,
    /// Cartesian path resolution: a waypoint every this many metres ...
    pub cartesian_step_m: f64,
    /// ... or radians of rotation, whichever gives more.
    pub cartesian_step_rad: f64,
    /// A Cartesian path whose joints jump more than this between waypoints is refused, rad.
    pub max_joint_jump_rad: f64,
    /// `goal_time_tolerance` sent with each goal, s (0: the controller's default).
    pub goal_time_tolerance_s: f64,
}

impl Default for MotionConfig {
    fn default() -> Self {
        MotionConfig {
            max_joint_velocity: None,
            velocity_scaling: 0.5,
            max_joint_acceleration: PerJoint::All(3.0),
            max_cartesian_speed: 0.15,
            max_cartesian_angular_speed: 0.9,
            min_duration_s: 0.3,
            sample_period_s: 0.05,
            default_tolerance_rad: None,
            cartesian_step_m: 0.005,
            cartesian_step_rad: 0.05,
            max_joint_jump_rad: 0.35,
            goal_time_tolerance_s: 0.0,
        }
    }
}

/// The numerical IK (damped least squares, [`gap_kinematics::IkOptions`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IkConfig {
    /// Position tolerance, m.
    pub position_tolerance_m: f64,
    /// Orientation tolerance, rad.
    pub rotation_tolerance_rad: f64,
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Random restarts after the current joints and `arm.home` fail.
    pub restarts: usize,
    /// Damping λ.
    pub damping: f64,
    /// Seed of the restart generator (restarts are deterministic).
    pub seed: u64,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            position_tolerance_m: 1e-4,
            rotation_tolerance_rad: 1e-3,
            max_iterations: 150,
            restarts: 8,
            damping: 0.02,
            seed: 7,
        }
    }
}

/// How long to wait for the driver.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Timeouts {
    /// For an action server to be discovered, s.
    pub server_wait_s: f64,
    /// For one goal response (a goal is sent up to three times), s.
    pub goal_response_s: f64,
    /// After a trajectory's duration, before the goal is cancelled and the call fails, s.
    pub motion_margin_s: f64,
    /// After a successful result, for the joints to settle within tolerance, s.
    pub settle_s: f64,
    /// For a gripper goal, s.
    pub gripper_s: f64,
    /// For fresh camera images, s.
    pub observation_s: f64,
    /// For a joint state naming every arm joint, s.
    pub state_wait_s: f64,
}

impl Default for Timeouts {
    fn default() -> Self {
        Timeouts {
            server_wait_s: 10.0,
            goal_response_s: 3.0,
            motion_margin_s: 5.0,
            settle_s: 1.5,
            gripper_s: 10.0,
            observation_s: 3.0,
            state_wait_s: 5.0,
        }
    }
}

/// The whole config file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// A name for logs and the tool provider (default: the URDF's robot name).
    #[serde(default)]
    pub name: Option<String>,
    /// The URDF; relative paths are relative to the config file (resolved by [`Config::load`]).
    pub urdf: PathBuf,
    /// The frame every pose of the graph is expressed in: the URDF link the kinematic chain
    /// starts at (REP 105 `base_link`-like; the sim's world frame).
    pub base_frame: String,
    /// The end-effector link: `robot.get_ee_pose` reports it and IK places it.
    pub ee_frame: String,
    /// The arm.
    pub arm: ArmConfig,
    /// The gripper (absent: gripper tools fail with a clear error).
    #[serde(default)]
    pub gripper: Option<GripperConfig>,
    /// Cameras for `robot.get_observation` and `robot.get_camera_pose`.
    #[serde(default)]
    pub cameras: Vec<CameraConfig>,
    /// Motion timing and checks.
    #[serde(default)]
    pub motion: MotionConfig,
    /// IK settings.
    #[serde(default)]
    pub ik: IkConfig,
    /// Timeouts.
    #[serde(default)]
    pub timeouts: Timeouts,
    /// DDS service mapping of the action clients: `enhanced` (Fast DDS, the Jazzy default),
    /// `cyclone` or `basic`; default from `RMW_IMPLEMENTATION`.
    #[serde(default)]
    pub service_mapping: Option<String>,
    /// The file this config came from (set by [`Config::load`]; used in error messages).
    #[serde(skip)]
    pub source: PathBuf,
}

/// Splits a serde_yaml_ng message `path: detail at line L column C` into the key path and the
/// rest. serde_yaml_ng prefixes nested errors with the dotted path of the key.
fn split_key(message: &str) -> (String, String) {
    // The path never contains spaces; the detail always does.
    match message.split_once(": ") {
        Some((key, rest)) if !key.contains(' ') && !key.is_empty() => (key.to_string(), rest.to_string()),
        _ => (".".to_string(), message.to_string()),
    }
}

impl Config {
    /// Reads, parses and checks a config file (the URDF path becomes absolute; the URDF itself
    /// is checked by [`crate::RealConnector::start`], or by [`Config::check_urdf`]).
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read { file: path.into(), source })?;
        Config::from_yaml(&text, path)
    }

    /// Parses and checks config text as if it came from `path` (relative paths resolve against
    /// its directory).
    pub fn from_yaml(text: &str, path: &Path) -> Result<Config, ConfigError> {
        let mut config: Config = serde_yaml_ng::from_str(text).map_err(|e| {
            let (key, detail) = split_key(&e.to_string());
            ConfigError::Parse { file: path.into(), key, detail }
        })?;
        config.source = path.to_path_buf();
        if config.urdf.is_relative() {
            let dir = path.parent().unwrap_or(Path::new("."));
            config.urdf = dir.join(&config.urdf);
        }
        config.check()?;
        Ok(config)
    }

    fn invalid(&self, key: &str, detail: impl Into<String>) -> ConfigError {
        ConfigError::Invalid { file: self.source.clone(), key: key.into(), detail: detail.into() }
    }

    /// Checks values that serde cannot: ranges, lengths, duplicates, names.
    pub fn check(&self) -> Result<(), ConfigError> {
        let n = self.arm.joints.len();
        if n == 0 {
            return Err(self.invalid("arm.joints", "list at least one joint"));
        }
        if let Some(d) = first_duplicate(&self.arm.joints) {
            return Err(self.invalid("arm.joints", format!("joint `{d}` is listed twice")));
        }
        for (key, name) in [
            ("base_frame", &self.base_frame),
            ("ee_frame", &self.ee_frame),
            ("arm.joint_states_topic", &self.arm.joint_states_topic),
            ("arm.trajectory_action", &self.arm.trajectory_action),
        ] {
            if name.trim().is_empty() {
                return Err(self.invalid(key, "must not be empty"));
            }
        }
        if let Some(home) = &self.arm.home {
            if home.len() != n {
                return Err(self.invalid("arm.home", format!("{} values for {n} joints", home.len())));
            }
            if home.iter().any(|v| !v.is_finite()) {
                return Err(self.invalid("arm.home", "values must be finite"));
            }
        }
        if let Some(g) = &self.gripper {
            if g.action.trim().is_empty() {
                return Err(self.invalid("gripper.action", "must not be empty"));
            }
            let values = [
                ("gripper.open_joint_position", g.open_joint_position),
                ("gripper.closed_joint_position", g.closed_joint_position),
                ("gripper.open_command", g.open_command),
                ("gripper.closed_command", g.closed_command),
                ("gripper.max_effort", g.max_effort),
                ("gripper.stall_window_s", g.stall_window_s),
                ("gripper.stall_tolerance", g.stall_tolerance),
            ];
            for (key, v) in values {
                if !v.is_finite() {
                    return Err(self.invalid(key, "must be finite"));
                }
            }
            if (g.open_joint_position - g.closed_joint_position).abs() < 1e-9 {
                return Err(self.invalid(
                    "gripper.open_joint_position",
                    "must differ from gripper.closed_joint_position (the opening fraction divides by it)",
                ));
            }
            for (key, v) in [
                ("gripper.max_effort", g.max_effort),
                ("gripper.stall_window_s", g.stall_window_s),
                ("gripper.stall_tolerance", g.stall_tolerance),
            ] {
                if v < 0.0 {
                    return Err(self.invalid(key, "must be >= 0"));
                }
            }
            if let Some(d) = first_duplicate(&g.joints) {
                return Err(self.invalid("gripper.joints", format!("joint `{d}` is listed twice")));
            }
            if let Some(j) = g.joints.iter().find(|j| self.arm.joints.contains(j)) {
                return Err(self.invalid("gripper.joints", format!("`{j}` is an arm joint")));
            }
        }
        let names: Vec<String> = self.cameras.iter().map(|c| c.name.clone()).collect();
        if let Some(d) = first_duplicate(&names) {
            return Err(self.invalid("cameras", format!("camera `{d}` is listed twice")));
        }
        for (i, c) in self.cameras.iter().enumerate() {
            for (key, v) in [
                ("name", &c.name),
                ("image_topic", &c.image_topic),
                ("info_topic", &c.info_topic),
                ("optical_frame", &c.optical_frame),
            ] {
                if v.trim().is_empty() {
                    return Err(self.invalid(&format!("cameras[{i}].{key}"), "must not be empty"));
                }
            }
            if let Some(m) = &c.mount {
                let q = m.rotation_wxyz;
                let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
                if !(norm.is_finite() && norm > 1e-6) || m.position.iter().any(|v| !v.is_finite()) {
                    return Err(self.invalid(
                        &format!("cameras[{i}].mount"),
                        "position must be finite and rotation_wxyz a non-zero quaternion",
                    ));
                }
            }
        }
        let m = &self.motion;
        if !(m.velocity_scaling > 0.0 && m.velocity_scaling <= 1.0) {
            return Err(
                self.invalid("motion.velocity_scaling", format!("must be in (0, 1], got {}", m.velocity_scaling))
            );
        }
        if let Some(v) = &m.max_joint_velocity {
            check_per_joint(self, "motion.max_joint_velocity", v, n)?;
        }
        check_per_joint(self, "motion.max_joint_acceleration", &m.max_joint_acceleration, n)?;
        let positive = [
            ("motion.max_cartesian_speed", m.max_cartesian_speed),
            ("motion.max_cartesian_angular_speed", m.max_cartesian_angular_speed),
            ("motion.min_duration_s", m.min_duration_s),
            ("motion.sample_period_s", m.sample_period_s),
            ("motion.cartesian_step_m", m.cartesian_step_m),
            ("motion.cartesian_step_rad", m.cartesian_step_rad),
            ("motion.max_joint_jump_rad", m.max_joint_jump_rad),
            ("ik.position_tolerance_m", self.ik.position_tolerance_m),
            ("ik.rotation_tolerance_rad", self.ik.rotation_tolerance_rad),
            ("ik.damping", self.ik.damping),
            ("timeouts.server_wait_s", self.timeouts.server_wait_s),
            ("timeouts.goal_response_s", self.timeouts.goal_response_s),
            ("timeouts.motion_margin_s", self.timeouts.motion_margin_s),
            ("timeouts.settle_s", self.timeouts.settle_s),
            ("timeouts.gripper_s", self.timeouts.gripper_s),
            ("timeouts.observation_s", self.timeouts.observation_s),
            ("timeouts.state_wait_s", self.timeouts.state_wait_s),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(self.invalid(key, format!("must be a positive number, got {v}")));
            }
        }
        if let Some(t) = m.default_tolerance_rad
            && !(t.is_finite() && t > 0.0)
        {
            return Err(self.invalid("motion.default_tolerance_rad", format!("must be a positive number, got {t}")));
        }
        if !(m.goal_time_tolerance_s.is_finite() && m.goal_time_tolerance_s >= 0.0) {
            return Err(self.invalid("motion.goal_time_tolerance_s", "must be >= 0"));
        }
        if self.ik.max_iterations == 0 {
            return Err(self.invalid("ik.max_iterations", "must be at least 1"));
        }
        if let Some(s) = &self.service_mapping
            && !matches!(s.as_str(), "enhanced" | "fastdds" | "cyclone" | "basic")
        {
            return Err(self.invalid("service_mapping", format!("`{s}`: expected enhanced, cyclone or basic")));
        }
        Ok(())
    }

    /// The joint tolerance used when a tool's `tolerance` is ≤ 0.
    pub fn default_tolerance_rad(&self) -> f64 {
        self.motion.default_tolerance_rad.unwrap_or(if self.arm.joints.len() == 7 { 0.01 } else { 0.03 })
    }

    /// The service mapping of the action clients (`RMW_IMPLEMENTATION` decides when unset).
    pub fn service_mapping(&self) -> ros2_client::ServiceMapping {
        match self.service_mapping.as_deref() {
            Some("cyclone") => ros2_client::ServiceMapping::Cyclone,
            Some("basic") => ros2_client::ServiceMapping::Basic,
            Some(_) => ros2_client::ServiceMapping::Enhanced,
            None => gap_ros::tool_server::service_mapping_from_env(),
        }
    }

    /// An error about `key` of this config (for checks made against the URDF or the driver).
    pub fn error(&self, key: &str, detail: impl Into<String>) -> ConfigError {
        self.invalid(key, detail)
    }
}

fn check_per_joint(config: &Config, key: &str, v: &PerJoint, n: usize) -> Result<(), ConfigError> {
    let values = v.expand(n).ok_or_else(|| config.invalid(key, format!("give one number or a list of {n}")))?;
    if values.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        return Err(config.invalid(key, format!("values must be positive, got {values:?}")));
    }
    Ok(())
}

fn first_duplicate(items: &[String]) -> Option<&str> {
    items.iter().enumerate().find(|(i, x)| items[..*i].contains(x)).map(|(_, x)| x.as_str())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = "
urdf: robot.urdf
base_frame: base
ee_frame: hand
arm:
  joints: [j1, j2]
  trajectory_action: /arm_controller/follow_joint_trajectory
";

    fn parse(text: &str) -> Result<Config, ConfigError> {
        Config::from_yaml(text, Path::new("/cfg/robot.yaml"))
    }

    #[test]
    fn minimal_config_gets_defaults_and_an_absolute_urdf() {
        let c = parse(MINIMAL).unwrap();
        assert_eq!(c.urdf, PathBuf::from("/cfg/robot.urdf"));
        assert_eq!(c.arm.joint_states_topic, "/joint_states");
        assert_eq!(c.motion, MotionConfig::default());
        assert_eq!(c.default_tolerance_rad(), 0.03);
        assert!(c.gripper.is_none() && c.cameras.is_empty());
    }

    #[test]
    fn unknown_keys_name_the_file_and_key() {
        let text = format!("{MINIMAL}motion:\n  velocity_scalin: 0.3\n");
        let e = parse(&text).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("/cfg/robot.yaml: motion: unknown field `velocity_scalin`"), "{msg}");
        assert!(matches!(e, ConfigError::Parse { ref key, .. } if key == "motion"), "{e:?}");
        let e = parse("urdf: x\n").unwrap_err().to_string();
        assert!(e.contains("missing field `base_frame`"), "{e}");
        let text = MINIMAL.replace("joints: [j1, j2]", "joints: 3");
        let e = parse(&text).unwrap_err();
        assert!(matches!(e, ConfigError::Parse { ref key, .. } if key == "arm.joints"), "{e:?}");
    }

    #[test]
    fn bad_values_name_the_key() {
        let cases = [
            ("motion:\n  velocity_scaling: 1.5\n", "motion.velocity_scaling"),
            ("motion:\n  max_joint_velocity: [1, 2, 3]\n", "motion.max_joint_velocity"),
            ("motion:\n  max_joint_acceleration: -1\n", "motion.max_joint_acceleration"),
            ("timeouts:\n  settle_s: 0\n", "timeouts.settle_s"),
            ("service_mapping: zenoh\n", "service_mapping"),
            (
                "gripper:\n  action: /g\n  open_joint_position: 0.04\n  closed_joint_position: 0.04\n  open_command: 1\n  closed_command: 0\n",
                "gripper.open_joint_position",
            ),
            (
                "cameras:\n  - {name: a, image_topic: /a, info_topic: /i, optical_frame: f}\n  - {name: a, image_topic: /b, info_topic: /j, optical_frame: g}\n",
                "cameras",
            ),
        ];
        for (extra, key) in cases {
            let e = parse(&format!("{MINIMAL}{extra}")).unwrap_err();
            match &e {
                ConfigError::Invalid { key: k, file, .. } => {
                    assert_eq!(k, key, "{e}");
                    assert_eq!(file, Path::new("/cfg/robot.yaml"));
                }
                other => panic!("{extra}: expected an Invalid error for {key}, got {other}"),
            }
        }
        let e = parse(&MINIMAL.replace("[j1, j2]", "[j1, j1]")).unwrap_err().to_string();
        assert!(e.contains("arm.joints: joint `j1` is listed twice"), "{e}");
        let e = parse(&format!("{MINIMAL}  home: [0.0]\n")).unwrap_err().to_string();
        assert!(e.contains("arm.home: 1 values for 2 joints"), "{e}");
    }

    #[test]
    fn unreadable_file_names_it() {
        let e = Config::load(Path::new("/nonexistent/robot.yaml")).unwrap_err().to_string();
        assert!(e.starts_with("/nonexistent/robot.yaml: cannot read the config"), "{e}");
    }
}
