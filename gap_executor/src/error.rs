//! Errors of a graph run.

use gap_core::ToolError;

use crate::issue::Issues;

/// Why a node, a scope or a run failed.
#[derive(Clone, Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExecError {
    /// A tool failed (or a guard, cancellation, stream error surfaced through a tool).
    #[error(transparent)]
    Tool(#[from] ToolError),

    /// A script failed to load or raised; names the file and, when known, the line.
    #[error("{file}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Script { file: String, line: Option<usize>, message: String },

    /// The graph itself went wrong at run time: a routing value not in the mapping, a `$ref` to a
    /// node that has not run, a runaway loop, a terminal that is not an end node...
    #[error("{0}")]
    Pipeline(String),

    /// A node ran past its `timeout_s`.
    #[error("node timed out after {secs:.3} s")]
    Timeout { secs: f64 },

    /// A checkpoint in `raise` mode failed; ends the run.
    #[error("checkpoints failed: {0}")]
    Verification(String),

    /// The workflow did not validate.
    #[error("workflow is invalid:\n{0}")]
    Invalid(Issues),

    /// A node failed; wraps the cause with the node's trace id.
    #[error("Node '{node_id}' failed: {}: {source}", source.type_name())]
    Node { node_id: String, source: Box<ExecError> },
}

impl ExecError {
    pub fn pipeline(msg: impl Into<String>) -> Self {
        ExecError::Pipeline(msg.into())
    }

    /// Terminal errors are not caught by `on_error`: guard limits, cancellation, checkpoint raises.
    pub fn is_terminal(&self) -> bool {
        match self {
            ExecError::Tool(t) => t.is_terminal(),
            ExecError::Verification(_) => true,
            ExecError::Node { source, .. } => source.is_terminal(),
            _ => false,
        }
    }

    pub fn is_cancelled(&self) -> bool {
        match self {
            ExecError::Tool(ToolError::Cancelled) => true,
            ExecError::Node { source, .. } => source.is_cancelled(),
            _ => false,
        }
    }

    /// The error class name (`ToolError`, `PerceptionFailed`, `ScriptError`, `PipelineError`...).
    pub fn type_name(&self) -> &'static str {
        match self {
            ExecError::Tool(t) => t.type_name(),
            ExecError::Script { .. } => "ScriptError",
            ExecError::Pipeline(_) => "PipelineError",
            ExecError::Timeout { .. } => "Timeout",
            ExecError::Verification(_) => "VerificationFailed",
            ExecError::Invalid(_) => "GraphValidationError",
            ExecError::Node { source, .. } => source.type_name(),
        }
    }

    /// Wraps the error with a node id, unless it already names one.
    pub fn at_node(self, node_id: &str) -> Self {
        match self {
            e @ ExecError::Node { .. } => e,
            e => ExecError::Node { node_id: node_id.to_string(), source: Box::new(e) },
        }
    }

    /// The innermost node id, if any.
    pub fn node_id(&self) -> Option<&str> {
        match self {
            ExecError::Node { node_id, .. } => Some(node_id),
            _ => None,
        }
    }

    /// The cause without its node wrapper.
    pub fn root(&self) -> &ExecError {
        match self {
            ExecError::Node { source, .. } => source.root(),
            e => e,
        }
    }
}
