//! `gap_msgs`: gap's own interfaces — tools as services (`CallTool`, `ToolCatalog`), graph runs
//! as an action (`RunGraph`) and their events (`NodeEvent`, `NodeEventArray`), and what recordings
//! add: the applied action (`PolicyAction`) and episode markers (`EpisodeEvent`).
//!
//! The service and action marker types are in [`srv`] and [`action`].

use serde::{Deserialize, Serialize};

use crate::Bytes;
use crate::builtin_interfaces::Time;
use crate::std_msgs::Header;

/// `gap_msgs/msg/ToolInfo`: one tool of a [`ToolCatalog`].
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ToolInfo {
    /// `<namespace>.<function>`
    pub name: String,
    pub description: String,
    /// JSON Schema of the argument object.
    pub input_schema_json: String,
    pub tags: Vec<String>,
    /// The CallTool service that runs it, e.g. `/gap/tool/robot/get_ee_pose`.
    pub service: String,
}
crate::message!(ToolInfo, "gap_msgs/msg/ToolInfo", "msg/ToolInfo.msg");

/// `gap_msgs/msg/ToolCatalog`: the tools one node serves (on `/gap/tool_catalog`, transient
/// local).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct ToolCatalog {
    pub stamp: Time,
    /// Fully qualified name of the serving node.
    pub node: String,
    pub tools: Vec<ToolInfo>,
}
crate::message!(ToolCatalog, "gap_msgs/msg/ToolCatalog", "msg/ToolCatalog.msg");

/// `gap_msgs/msg/NodeEvent`: one event of a graph run.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct NodeEvent {
    pub stamp: Time,
    pub run_id: String,
    pub seq: u64,
    /// One of the `EVENT_*` constants.
    pub event_type: String,
    pub node_id: String,
    pub node_name: String,
    pub status: String,
    /// JSON object, `"{}"` when there are no details.
    pub detail_json: String,
}
crate::message!(NodeEvent, "gap_msgs/msg/NodeEvent", "msg/NodeEvent.msg");

impl NodeEvent {
    pub const EVENT_RUN_STARTED: &'static str = "run_started";
    pub const EVENT_RUN_FINISHED: &'static str = "run_finished";
    pub const EVENT_NODE_REGISTERED: &'static str = "node_registered";
    pub const EVENT_EDGE_REGISTERED: &'static str = "edge_registered";
    pub const EVENT_NODE_STARTED: &'static str = "node_started";
    pub const EVENT_INPUTS_RECORDED: &'static str = "inputs_recorded";
    pub const EVENT_REQUEST_RECORDED: &'static str = "request_recorded";
    pub const EVENT_OUTPUT_RECORDED: &'static str = "output_recorded";
    pub const EVENT_ERROR_RECORDED: &'static str = "error_recorded";
    pub const EVENT_NODE_SKIPPED: &'static str = "node_skipped";
    pub const EVENT_CONDITION_EVALUATED: &'static str = "condition_evaluated";
}

/// `gap_msgs/msg/NodeEventArray`: a batch of consecutive events (what `/gap/events` carries).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct NodeEventArray {
    pub header: Header,
    pub run_id: String,
    pub step: u32,
    pub events: Vec<NodeEvent>,
}
crate::message!(NodeEventArray, "gap_msgs/msg/NodeEventArray", "msg/NodeEventArray.msg");

/// `gap_msgs/msg/PolicyAction`: one applied action as a named flat vector (on `/gap/action`).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct PolicyAction {
    /// `stamp`: when the action was applied; `frame_id`: the frame of Cartesian elements.
    pub header: Header,
    /// One of the `SEMANTICS_*` constants.
    pub semantics: String,
    /// Name of each element of `data`.
    pub names: Vec<String>,
    pub data: Vec<f64>,
}
crate::message!(PolicyAction, "gap_msgs/msg/PolicyAction", "msg/PolicyAction.msg");

impl PolicyAction {
    pub const SEMANTICS_JOINT_POSITION: &'static str = "joint_position";
    pub const SEMANTICS_OSC_POSE_DELTA: &'static str = "osc_pose_delta";
}

/// `gap_msgs/msg/EpisodeEvent`: the start or the end of one recorded episode (on `/gap/episode`).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct EpisodeEvent {
    pub header: Header,
    /// [`EpisodeEvent::EVENT_START`] or [`EpisodeEvent::EVENT_END`].
    pub event: String,
    pub episode_index: u32,
    pub task: String,
    pub family: String,
    pub seed: u64,
    /// With `end`: whether the task was achieved.
    pub success: bool,
    /// With `end`: why it ended (`""` when normally).
    pub reason: String,
}
crate::message!(EpisodeEvent, "gap_msgs/msg/EpisodeEvent", "msg/EpisodeEvent.msg");

impl EpisodeEvent {
    pub const EVENT_START: &'static str = "start";
    pub const EVENT_END: &'static str = "end";
}

/// Request of `gap_msgs/srv/CallTool`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct CallToolRequest {
    /// `<namespace>.<function>`; may be empty (the service name says which tool).
    pub tool: String,
    /// JSON object of arguments; `""` means `{}`.
    pub args_json: String,
    /// Optional msgpack map merged over `args_json` (for images and other large arrays).
    pub args_msgpack: Bytes,
    /// Idempotency key: `""` = none; else unique per call of one client, and a server answers
    /// a repeat of an answered or running `(client, call_id)` with that call's response.
    pub call_id: String,
}

/// Response of `gap_msgs/srv/CallTool`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct CallToolResponse {
    pub ok: bool,
    pub result_json: String,
    pub result_msgpack: Bytes,
    /// When `!ok`: a gap error class (`ToolError`, `PerceptionFailed`, ... or one of the
    /// `ERROR_*` constants).
    pub error_type: String,
    pub error_message: String,
}

impl CallToolResponse {
    pub const ERROR_ARGUMENT: &'static str = "ArgumentError";
    pub const ERROR_UNKNOWN_TOOL: &'static str = "UnknownTool";
    pub const ERROR_GUARD_LIMIT: &'static str = "GuardLimitExceeded";
    pub const ERROR_CANCELLED: &'static str = "Cancelled";
    pub const ERROR_TIMEOUT: &'static str = "Timeout";
    pub const ERROR_STREAM_UNAVAILABLE: &'static str = "StreamUnavailable";
    pub const ERROR_BAD_REQUEST: &'static str = "BadRequest";

    /// A successful response with a JSON result.
    pub fn success(result_json: impl Into<String>) -> Self {
        CallToolResponse { ok: true, result_json: result_json.into(), ..Default::default() }
    }

    /// A failed response.
    pub fn failure(error_type: impl Into<String>, error_message: impl Into<String>) -> Self {
        CallToolResponse {
            ok: false,
            error_type: error_type.into(),
            error_message: error_message.into(),
            ..Default::default()
        }
    }
}

/// Goal of `gap_msgs/action/RunGraph`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct RunGraphGoal {
    pub workflow_path: String,
    /// JSON object of graph inputs; `""` means `{}`.
    pub inputs_json: String,
    /// Placeholder values, each `key=value` (as `run_graph --set`).
    pub set: Vec<String>,
    /// `off`, `warn`, `raise`, or `""` for the default.
    pub checkpoints: String,
}

/// Result of `gap_msgs/action/RunGraph`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct RunGraphResult {
    /// One of the `STATUS_*` constants.
    pub status: u8,
    pub success: bool,
    pub end_node: String,
    pub failed_node: String,
    /// The exit value: the end node's outputs as a JSON object.
    pub outputs_json: String,
    pub error: String,
    pub trace_dir: String,
    pub run_id: String,
    pub duration_s: f64,
}

impl RunGraphResult {
    pub const STATUS_SUCCESS: u8 = 0;
    pub const STATUS_FAILURE: u8 = 1;
    pub const STATUS_ERROR: u8 = 2;
    pub const STATUS_CANCELLED: u8 = 3;
    pub const STATUS_INVALID: u8 = 4;

    /// The status word `run_graph --json` prints for a status code (`success`, `failure`,
    /// `error`, `cancelled`, `invalid`).
    pub fn status_word(status: u8) -> &'static str {
        match status {
            Self::STATUS_SUCCESS => "success",
            Self::STATUS_FAILURE => "failure",
            Self::STATUS_CANCELLED => "cancelled",
            Self::STATUS_INVALID => "invalid",
            _ => "error",
        }
    }

    /// The status code of a status word; unknown words are `STATUS_ERROR`.
    pub fn status_from_word(word: &str) -> u8 {
        match word {
            "success" => Self::STATUS_SUCCESS,
            "failure" => Self::STATUS_FAILURE,
            "cancelled" => Self::STATUS_CANCELLED,
            "invalid" => Self::STATUS_INVALID,
            _ => Self::STATUS_ERROR,
        }
    }
}

/// Feedback of `gap_msgs/action/RunGraph`: one event of the run.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct RunGraphFeedback {
    pub event: NodeEvent,
}

/// The service types (markers implementing [`crate::Service`]).
pub mod srv {
    pub use super::{CallToolRequest, CallToolResponse};

    /// `gap_msgs/srv/CallTool`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct CallTool;
    crate::service!(CallTool, CallToolRequest, CallToolResponse, "gap_msgs/srv/CallTool", "srv/CallTool.srv");
}

/// The action types (markers implementing [`crate::Action`]).
pub mod action {
    pub use super::{RunGraphFeedback, RunGraphGoal, RunGraphResult};

    /// `gap_msgs/action/RunGraph`
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct RunGraph;
    crate::action!(
        RunGraph,
        RunGraphGoal,
        RunGraphResult,
        RunGraphFeedback,
        "gap_msgs/action/RunGraph",
        "action/RunGraph.action"
    );
}
