//! The error every tool call can return.
//!
//! Graph authors route on failures with a subgraph's `on_error` exit, so a tool never panics on
//! bad input: it returns a [`ToolError`]. Two kinds are *terminal*: a guard limit
//! ([`ToolError::GuardLimitExceeded`]) and cancellation end the run, and neither `on_error` nor a
//! script can catch them.

/// What a failed operation was trying to do; mirrors the reference system's error classes so
/// traces read the same (`PerceptionFailed: ...`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FailureKind {
    /// A generic tool failure (`ToolError`).
    Tool,
    Perception,
    Planning,
    Grasp,
    Validation,
    Verification,
}

impl FailureKind {
    pub fn type_name(self) -> &'static str {
        match self {
            FailureKind::Tool => "ToolError",
            FailureKind::Perception => "PerceptionFailed",
            FailureKind::Planning => "PlanningFailed",
            FailureKind::Grasp => "GraspFailed",
            FailureKind::Validation => "ValidationFailed",
            FailureKind::Verification => "VerificationFailed",
        }
    }

    /// Parses a type name as sent by an out-of-process bundle (`{"type": "PerceptionFailed"}`).
    pub fn from_type_name(name: &str) -> FailureKind {
        match name {
            "PerceptionFailed" => FailureKind::Perception,
            "PlanningFailed" => FailureKind::Planning,
            "GraspFailed" => FailureKind::Grasp,
            "ValidationFailed" => FailureKind::Validation,
            "VerificationFailed" => FailureKind::Verification,
            _ => FailureKind::Tool,
        }
    }
}

/// Why a tool call failed.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum ToolError {
    /// The tool ran and failed (unreachable pose, object not found, bundle crashed, ...).
    #[error("{tool}: {detail}")]
    Failed { tool: String, kind: FailureKind, detail: String },

    /// The arguments do not fit the tool's input schema.
    #[error("{tool}: {detail}")]
    Argument { tool: String, detail: String },

    /// No tool of that name is registered.
    #[error("unknown tool '{name}'{}", suggestion.as_ref().map(|s| format!(" (did you mean '{s}'?)")).unwrap_or_default())]
    UnknownTool { name: String, suggestion: Option<String> },

    /// A guard category reached its limit; terminal.
    #[error("guard limit exceeded for {category} calls ({count}/{limit}) at '{tool}'")]
    GuardLimitExceeded { category: String, tool: String, count: u64, limit: u64 },

    /// The run or the node was cancelled; terminal.
    #[error("cancelled")]
    Cancelled,

    /// An operation took longer than allowed.
    #[error("{what} timed out after {secs:.3} s")]
    Timeout { what: String, secs: f64 },

    /// A stream has produced no value yet.
    #[error("stream '{stream}' unavailable: {detail}")]
    StreamUnavailable { stream: String, detail: String },
}

impl ToolError {
    /// A generic failure of `tool`.
    pub fn failed(tool: impl Into<String>, detail: impl Into<String>) -> Self {
        ToolError::Failed { tool: tool.into(), kind: FailureKind::Tool, detail: detail.into() }
    }

    /// A failure of a given kind (perception, planning, ...).
    pub fn of_kind(kind: FailureKind, tool: impl Into<String>, detail: impl Into<String>) -> Self {
        ToolError::Failed { tool: tool.into(), kind, detail: detail.into() }
    }

    pub fn argument(tool: impl Into<String>, detail: impl Into<String>) -> Self {
        ToolError::Argument { tool: tool.into(), detail: detail.into() }
    }

    /// Terminal errors end the run: `on_error` exits and script `try` blocks do not catch them.
    pub fn is_terminal(&self) -> bool {
        matches!(self, ToolError::GuardLimitExceeded { .. } | ToolError::Cancelled)
    }

    /// The error class name shown in traces (`ToolError`, `PerceptionFailed`, `TaskCancelled`, ...).
    pub fn type_name(&self) -> &'static str {
        match self {
            ToolError::Failed { kind, .. } => kind.type_name(),
            ToolError::Argument { .. } => "ToolArgumentError",
            ToolError::UnknownTool { .. } => "UnknownTool",
            ToolError::GuardLimitExceeded { .. } => "GuardLimitExceeded",
            ToolError::Cancelled => "TaskCancelled",
            ToolError::Timeout { .. } => "Timeout",
            ToolError::StreamUnavailable { .. } => "StreamUnavailable",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tool_error_text_is_tool_colon_detail() {
        let e = ToolError::of_kind(FailureKind::Planning, "robot.solve_ik", "Target pose is unreachable");
        assert_eq!(e.to_string(), "robot.solve_ik: Target pose is unreachable");
        assert_eq!(e.type_name(), "PlanningFailed");
        assert!(!e.is_terminal());
    }

    #[test]
    fn guard_and_cancel_are_terminal() {
        let g =
            ToolError::GuardLimitExceeded { category: "sim_step".into(), tool: "sim.step".into(), count: 3, limit: 2 };
        assert!(g.is_terminal());
        assert!(ToolError::Cancelled.is_terminal());
        assert!(g.to_string().contains("(3/2)"));
    }

    #[test]
    fn unknown_tool_suggests() {
        let e = ToolError::UnknownTool { name: "robot.go_hom".into(), suggestion: Some("robot.go_home".into()) };
        assert_eq!(e.to_string(), "unknown tool 'robot.go_hom' (did you mean 'robot.go_home'?)");
    }
}
