//! The argument vocabulary of the `robot.*` tools every connector serves (the embedded
//! simulator, a real robot through its ROS 2 driver): one schema for a pose, an arm index and a
//! TCP offset, so that a graph written against one connector validates against the other. The
//! tools' descriptions stay with each connector: they say what *that* connector does.
//!
//! [`Call`] reads one call's arguments with the messages both connectors give (a missing
//! parameter, a wrong type, a bad TCP offset, an arm that does not exist).

use serde_json::json;

use crate::types::Vec3;
use crate::{ToolDescriptor, ToolError, Value, ValueMap};

/// One tool call as a connector's body sees it: the tool name (for errors) and the arguments
/// (already checked against the descriptor's schema).
pub struct Call {
    /// The tool's name.
    pub tool: String,
    /// The call's arguments.
    pub args: ValueMap,
}

impl Call {
    /// An argument error of this tool.
    pub fn arg_error(&self, detail: impl Into<String>) -> ToolError {
        ToolError::argument(&self.tool, detail)
    }

    /// The argument `key`, which must be present.
    pub fn value(&self, key: &str) -> Result<&Value, ToolError> {
        self.args.get(key).ok_or_else(|| self.arg_error(format!("missing parameter '{key}'")))
    }

    /// A finite number.
    pub fn f64(&self, key: &str) -> Result<f64, ToolError> {
        self.value(key)?
            .as_f64()
            .filter(|v| v.is_finite())
            .ok_or_else(|| self.arg_error(format!("'{key}' must be a finite number")))
    }

    /// A step count; zero or negative means "the default" (0).
    pub fn steps(&self, key: &str) -> Result<usize, ToolError> {
        let v = self.value(key)?.as_i64();
        let v = v.ok_or_else(|| self.arg_error(format!("'{key}' must be an integer")))?;
        Ok(usize::try_from(v).unwrap_or(0))
    }

    /// A boolean.
    pub fn bool(&self, key: &str) -> Result<bool, ToolError> {
        self.value(key)?.as_bool().ok_or_else(|| self.arg_error(format!("'{key}' must be true or false")))
    }

    /// A string.
    pub fn str(&self, key: &str) -> Result<&str, ToolError> {
        self.value(key)?.as_str().ok_or_else(|| self.arg_error(format!("'{key}' must be a string")))
    }

    /// `tcp_offset` ([`tcp_offset_arg`]): `None` when absent or null (the connector's default),
    /// else `{x, y, z}` / `[x, y, z]` metres in the EE frame.
    pub fn tcp_offset(&self) -> Result<Option<[f64; 3]>, ToolError> {
        match self.args.get("tcp_offset") {
            None | Some(Value::Null) => Ok(None),
            Some(v) => Vec3::from_value(v).map(|p| Some([p.x, p.y, p.z])).ok_or_else(|| self.tcp_offset_error()),
        }
    }

    /// The error of a `tcp_offset` that is not a vector of metres.
    pub fn tcp_offset_error(&self) -> ToolError {
        self.arg_error("'tcp_offset' must be null, {x, y, z} or [x, y, z] (metres)")
    }

    /// `arm_id` ([`arm_arg`]) must be absent or 0.
    pub fn check_arm(&self) -> Result<(), ToolError> {
        match self.args.get("arm_id").map(Value::as_i64) {
            None | Some(Some(0)) => Ok(()),
            Some(other) => Err(self.arg_error(format!(
                "arm_id {} does not exist; this robot has one arm (arm_id 0)",
                other.map_or_else(|| "?".into(), |v| v.to_string())
            ))),
        }
    }
}

/// A tool descriptor with the closed argument schema of [`ToolDescriptor::with_args`] and tags.
pub fn describe(
    name: &str,
    text: &str,
    properties: serde_json::Value,
    required: &[&str],
    tags: &[&str],
) -> ToolDescriptor {
    ToolDescriptor::new(name, text).with_args(properties, required).with_tags(tags.iter().copied())
}

/// A pose argument in `frame` (`world`, `base`): position in metres, quaternion **w, x, y, z**.
pub fn pose_arg(text: &str, frame: &str) -> serde_json::Value {
    json!({"type": "object", "description": format!("{text}: {{position: {{x, y, z}} m, rotation: {{w, x, y, z}}}}, {frame} frame")})
}

/// The arm index (the connectors drive one arm, index 0).
pub fn arm_arg() -> serde_json::Value {
    json!({"type": "integer", "default": 0, "description": "arm index (this robot has arm 0 only)"})
}

/// The offset of the commanded point in the end-effector frame.
pub fn tcp_offset_arg() -> serde_json::Value {
    json!({"type": ["object", "array", "null"], "default": null,
           "description": "offset of the target point in the EE frame, m; null means {x: 0, y: 0, z: -0.1}"})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn described_tools_take_exactly_their_arguments() {
        let d = describe(
            "robot.go_to_pose",
            "moves",
            json!({"pose": pose_arg("target", "world")}),
            &["pose"],
            &["sim_step"],
        );
        assert_eq!(d.input_schema["required"], json!(["pose"]));
        assert_eq!(d.input_schema["additionalProperties"], json!(false));
        assert!(d.has_tag("sim_step"));
        assert!(
            d.input_schema["properties"]["pose"]["description"].as_str().is_some_and(|t| t.ends_with("world frame"))
        );
    }

    fn call(args: serde_json::Value) -> Call {
        let Value::Map(args) = Value::from(args) else { panic!("a map") };
        Call { tool: "robot.go_to_pose".into(), args }
    }

    #[test]
    fn call_arguments_read_with_the_shared_messages() {
        let c = call(json!({"tolerance": 0.5, "steps": -3, "nonblocking": true, "name": "x",
                            "tcp_offset": [0.0, 0.0, -0.2], "arm_id": 0}));
        assert_eq!(c.f64("tolerance").ok(), Some(0.5));
        assert_eq!(c.steps("steps").ok(), Some(0), "negative counts mean the default");
        assert_eq!(c.bool("nonblocking").ok(), Some(true));
        assert_eq!(c.str("name").ok(), Some("x"));
        assert_eq!(c.tcp_offset().ok(), Some(Some([0.0, 0.0, -0.2])));
        assert!(c.check_arm().is_ok());
        let msg = |r: Result<(), ToolError>| r.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(msg(c.f64("speed").map(drop)).ends_with("missing parameter 'speed'"));
        assert!(msg(c.f64("name").map(drop)).ends_with("'name' must be a finite number"));
        assert!(msg(c.bool("name").map(drop)).ends_with("'name' must be true or false"));
        assert!(msg(c.str("tolerance").map(drop)).ends_with("'tolerance' must be a string"));
        assert!(msg(c.steps("name").map(drop)).ends_with("'name' must be an integer"));
        let bad = call(json!({"tcp_offset": "up", "arm_id": 2}));
        assert!(
            msg(bad.tcp_offset().map(drop)).ends_with("'tcp_offset' must be null, {x, y, z} or [x, y, z] (metres)")
        );
        assert!(msg(bad.check_arm()).ends_with("arm_id 2 does not exist; this robot has one arm (arm_id 0)"));
        assert_eq!(call(json!({"tcp_offset": null})).tcp_offset().ok(), Some(None));
    }
}
