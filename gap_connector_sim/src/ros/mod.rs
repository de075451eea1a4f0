//! The simulator as a ROS 2 robot driver stack (`ros2 run gap_connector_sim sim_node`).
//!
//! [`run_driver`] puts on an existing `ros2_client::Node` what a real arm's drivers (a
//! ros2_control `JointTrajectoryController`, a gripper action controller, camera drivers,
//! `robot_state_publisher`, a simulator clock) would:
//!
//! | name (default, relative to the node namespace unless absolute) | type | QoS |
//! |---|---|---|
//! | `joint_states` at `joint_state_rate` (50 Hz) | sensor_msgs/msg/JointState (9 joints, position, velocity, effort) | sensor data: best effort, keep last 5 |
//! | `<cam>/image_raw`, `<cam>/depth/image_raw` at `camera_rate` (10 Hz) | sensor_msgs/msg/Image (`rgb8`, `32FC1` metres) | sensor data |
//! | `<cam>/camera_info` | sensor_msgs/msg/CameraInfo (plumb_bob, zero distortion) | reliable, keep last 5 |
//! | `/tf` (with every joint state), `/tf_static` (latched) | tf2_msgs/msg/TFMessage | reliable keep last 100 / reliable transient local keep last 1 |
//! | `/clock` (every update tick) | rosgraph_msgs/msg/Clock | best effort keep last 1 (rclcpp `ClockQoS`) |
//! | `<arm_controller>/follow_joint_trajectory` | control_msgs/action/FollowJointTrajectory | action defaults |
//! | `<gripper_controller>/gripper_cmd` | control_msgs/action/GripperCommand | action defaults |
//!
//! Cameras are `agentview` and `robot0_eye_in_hand` (the sim's names); frames are described in
//! [`frames`]. All stamps are **sim time** (the `/clock` value); the node runs the physics in
//! real time (`real_time_factor`) in ticks of `update_rate` (100 Hz): each tick is one job on
//! the simulator thread, which renders only when a camera frame is due, and images are encoded
//! and published by a separate task so publishing never holds up the physics.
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
//! The entry point takes a node the caller created (and whose spinner it runs), so gap_ros's
//! tool services can share the node. No ROS install is needed: DDS is `ros2-client`/`rustdds`.

pub mod args;
pub mod frames;
pub mod trajectory;

mod driver;

pub use driver::run_driver;

use ros2_client::ParameterValue;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// A gap_msgs type as a ros2-client [`ros2_client::Message`] (the orphan rule keeps the trait
/// impl off the gap_msgs types themselves). Serialized exactly as the inner value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Wire<T>(pub T);

impl<T: Serialize + DeserializeOwned> ros2_client::Message for Wire<T> {}

/// What can stop the driver.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// A bad command line.
    #[error("invalid arguments: {0}")]
    Args(String),
    /// A parameter with a bad value.
    #[error("parameter `{name}`: {detail}")]
    Param {
        /// Parameter name.
        name: String,
        /// What is wrong.
        detail: String,
    },
    /// Creating or using a DDS entity failed.
    #[error("ROS 2 / DDS: {0}")]
    Dds(String),
    /// The simulator failed or stopped.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// What `GripperCommand.position` means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperPosition {
    /// Finger joint position, half the opening (ros2_control `GripperActionController`). Default.
    HalfWidth,
    /// Full opening between the fingers (`franka_gripper`).
    Width,
}

/// Which DDS mapping the action services use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mapping {
    /// Fast DDS / rmw_fastrtps (the Jazzy default). Default.
    Enhanced,
    /// rmw_cyclonedds.
    Cyclone,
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
    /// `service_mapping`: `enhanced` (Fast DDS, default) or `cyclone`.
    pub service_mapping: Mapping,
    /// Remap rules (`from`, `to`) applied to every topic and action name.
    pub remaps: Vec<(String, String)>,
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
            service_mapping: Mapping::Enhanced,
            remaps: Vec::new(),
        }
    }
}

fn parse_f64(name: &str, v: &str, min_exclusive: f64) -> Result<f64, DriverError> {
    let x: f64 = v
        .trim()
        .parse()
        .map_err(|_| DriverError::Param { name: name.into(), detail: format!("`{v}` is not a number") })?;
    if !x.is_finite() || x <= min_exclusive {
        return Err(DriverError::Param {
            name: name.into(),
            detail: format!("{x} must be finite and > {min_exclusive}"),
        });
    }
    Ok(x)
}

fn parse_bool(name: &str, v: &str) -> Result<bool, DriverError> {
    match v.trim().to_ascii_lowercase().as_str() {
        "true" | "1" | "yes" | "on" => Ok(true),
        "false" | "0" | "no" | "off" => Ok(false),
        _ => Err(DriverError::Param { name: name.into(), detail: format!("`{v}` is not a boolean") }),
    }
}

fn parse_list(v: &str) -> Vec<String> {
    v.trim()
        .trim_start_matches('[')
        .trim_end_matches(']')
        .split(',')
        .map(|s| s.trim().trim_matches(|c| c == '\'' || c == '"').to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

impl DriverConfig {
    /// Sets parameter `name` from its command-line text (`-p name:=value`). `use_sim_time` is
    /// accepted and ignored (this node *is* the clock).
    pub fn set_param(&mut self, name: &str, value: &str) -> Result<(), DriverError> {
        let s = |v: &str| v.trim().trim_matches(|c| c == '\'' || c == '"').to_string();
        match name {
            "joint_state_rate" => self.joint_state_rate = parse_f64(name, value, 0.0)?,
            "camera_rate" => self.camera_rate = parse_f64(name, value, 0.0)?,
            "update_rate" => self.update_rate = parse_f64(name, value, 0.0)?,
            "real_time_factor" => self.real_time_factor = parse_f64(name, value, 0.0)?,
            "cameras" => {
                let cams = parse_list(value);
                if let Some(bad) = cams.iter().find(|c| !crate::scene::CAMERAS.contains(&c.as_str())) {
                    return Err(DriverError::Param {
                        name: name.into(),
                        detail: format!("unknown camera `{bad}` (known: {:?})", crate::scene::CAMERAS),
                    });
                }
                self.cameras = cams;
            }
            "publish_depth" => self.publish_depth = parse_bool(name, value)?,
            "publish_clock" => self.publish_clock = parse_bool(name, value)?,
            "arm_controller" => self.arm_controller = s(value),
            "gripper_controller" => self.gripper_controller = s(value),
            "gripper_position" => {
                self.gripper_position = match s(value).as_str() {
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
            "gripper_allow_stalling" => self.gripper_allow_stalling = parse_bool(name, value)?,
            "gripper_goal_tolerance" => self.gripper_goal_tolerance = parse_f64(name, value, 0.0)?,
            "goal_tolerance" => self.goal_tolerance = parse_f64(name, value, -1.0)?.max(0.0),
            "goal_time_tolerance" => self.goal_time_tolerance = parse_f64(name, value, 0.0)?,
            "allow_partial_joints_goal" => self.allow_partial_joints_goal = parse_bool(name, value)?,
            "service_mapping" => {
                self.service_mapping = match s(value).as_str() {
                    "enhanced" | "fastdds" => Mapping::Enhanced,
                    "cyclone" => Mapping::Cyclone,
                    other => {
                        return Err(DriverError::Param {
                            name: name.into(),
                            detail: format!("`{other}`: expected enhanced or cyclone"),
                        });
                    }
                }
            }
            "use_sim_time" => {
                parse_bool(name, value)?;
            }
            other => return Err(DriverError::Param { name: other.into(), detail: "unknown parameter".into() }),
        }
        Ok(())
    }

    /// The parameters with their current values, for declaring them on the node (so
    /// `ros2 param list/get` show them).
    pub fn parameters(&self) -> Vec<(&'static str, ParameterValue)> {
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
                        Mapping::Enhanced => "enhanced",
                        Mapping::Cyclone => "cyclone",
                    }
                    .into(),
                ),
            ),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_parse_and_reject_bad_values() {
        let mut c = DriverConfig::default();
        c.set_param("joint_state_rate", "100").unwrap();
        c.set_param("cameras", "[agentview]").unwrap();
        c.set_param("gripper_position", "width").unwrap();
        c.set_param("publish_depth", "false").unwrap();
        assert_eq!(c.joint_state_rate, 100.0);
        assert_eq!(c.cameras, vec!["agentview".to_string()]);
        assert_eq!(c.gripper_position, GripperPosition::Width);
        assert!(!c.publish_depth);
        assert!(c.set_param("joint_state_rate", "-3").is_err());
        assert!(c.set_param("joint_state_rate", "fast").is_err());
        assert!(c.set_param("cameras", "[nope]").is_err());
        assert!(c.set_param("bogus", "1").is_err());
        assert_eq!(c.parameters().len(), 16);
    }
}
