//! The `RunGraph` action server of `executor_node`: a goal names a workflow file (plus inputs,
//! placeholders and a checkpoint mode); the node discovers the tools it needs on the ROS graph,
//! runs it with a trace under its trace root, sends every event as feedback (and on
//! `/gap/events`), and answers with the run's status, end node, outputs and trace directory.
//!
//! One run at a time: a goal that arrives while another runs is rejected. Cancelling the goal
//! cancels the run the way Ctrl-C cancels `run_graph` (running nodes stop, recovery calls run,
//! the trace is finished); the result then has `STATUS_CANCELLED`.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use gap_core::{CancellationToken, ToolRegistry, Value, ValueMap};
use gap_msgs::gap::action::RunGraph;
use gap_msgs::gap::{NodeEvent, RunGraphFeedback, RunGraphGoal, RunGraphResult};
use gap_ros::node::{GapNode, NodeError, Wire};
use gap_ros::remote_tools::RemoteOptions;
use ros2_client::AsyncActionServer;
use ros2_client::action::{ExecutingGoalHandle, GoalEndStatus, GoalId};
use ros2_client::service::ServiceMapping;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

use super::events::node_event;
use super::remote::{attach_remote_tools, tools_named_by};
use crate::checkpoint::CheckpointMode;
use crate::cli::{self, CliError, Finished, Run, Setup};
use crate::error::ExecError;
use crate::trace::{Event, RunObserver};

/// The action's name (remappable).
pub const ACTION_NAME: &str = "/gap/run_graph";

/// How long a finished goal waits for its client to ask for the result.
const RESULT_WAIT: Duration = Duration::from_secs(30);
/// Feedback messages buffered per run; beyond this they are dropped (the trace keeps them all).
const FEEDBACK_BUFFER: usize = 4096;

type Server = AsyncActionServer<Wire<RunGraphGoal>, Wire<RunGraphResult>, Wire<RunGraphFeedback>>;
type GoalHandle = ExecutingGoalHandle<Wire<RunGraphGoal>>;

/// How `executor_node` runs goals (its ROS parameters).
#[derive(Clone, Debug)]
pub struct ExecutorNodeConfig {
    /// Skill registry directories (empty: `GAP_SKILLS_PATH`, the user registry, the shipped skills).
    pub skills: Vec<PathBuf>,
    /// Each run's trace goes to a fresh `run_<stamp>` directory here.
    pub trace_root: PathBuf,
    /// How long a goal waits for the nodes serving its workflow's tools.
    pub discover_timeout: Duration,
    /// The longest one remote tool call may take.
    pub tool_timeout: Duration,
    /// The checkpoint mode of goals that leave it empty.
    pub checkpoints: CheckpointMode,
    pub mapping: ServiceMapping,
}

/// What the server has done, for `/diagnostics`.
#[derive(Debug, Default)]
pub struct ServerStats {
    pub goals_accepted: AtomicU64,
    pub goals_rejected: AtomicU64,
    pub runs_succeeded: AtomicU64,
    pub runs_not_succeeded: AtomicU64,
    pub running: AtomicBool,
}

struct Running {
    goal: GoalId,
    cancel: CancellationToken,
    task: JoinHandle<()>,
}

impl Running {
    fn is_active(&self) -> bool {
        !self.task.is_finished()
    }
}

/// Serves [`ACTION_NAME`] on `node` until `shutdown` fires; a run still going then is cancelled
/// and its result sent before this returns.
pub async fn serve(
    node: GapNode,
    config: ExecutorNodeConfig,
    stats: Arc<ServerStats>,
    shutdown: CancellationToken,
) -> Result<(), NodeError> {
    let server = Arc::new(Server::new(node.action_server::<RunGraph>(ACTION_NAME, config.mapping)?));
    let config = Arc::new(config);
    let mut running: Option<Running> = None;
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => break,
            new = server.receive_new_goal() => {
                let new = match new {
                    Ok(n) => n,
                    Err(e) => { tracing::warn!("run_graph: bad goal request: {e:?}"); continue; }
                };
                let Some(Wire(goal)) = server.get_new_goal(new.clone()) else { continue };
                if running.as_ref().is_some_and(Running::is_active) {
                    tracing::warn!("run_graph: rejected a goal for {}: a run is in progress", goal.workflow_path);
                    stats.goals_rejected.fetch_add(1, Ordering::Relaxed);
                    let _ = server.reject_goal(new).await;
                    continue;
                }
                let Ok(accepted) = server.accept_goal(new).await else { continue };
                let Ok(handle) = server.start_executing_goal(accepted).await else { continue };
                tracing::info!("run_graph: running {}", goal.workflow_path);
                let cancel = CancellationToken::new();
                let goal_id = handle.goal_id();
                stats.goals_accepted.fetch_add(1, Ordering::Relaxed);
                let run = run_goal(node.clone(), server.clone(), handle, goal, config.clone(), cancel.clone());
                let task = tokio::spawn(counted(run, stats.clone()));
                running = Some(Running { goal: goal_id, cancel, task });
            }
            request = server.receive_cancel_request() => {
                let Ok(request) = request else { continue };
                let current = running.as_ref().filter(|r| r.is_active());
                let goals: Vec<GoalId> = request.goals().filter(|g| current.is_some_and(|r| r.goal == *g)).collect();
                let _ = server.respond_to_cancel_requests(&request, goals.iter().copied()).await;
                if let Some(r) = current.filter(|r| goals.contains(&r.goal)) {
                    tracing::info!("run_graph: cancelling the run (recovery runs)");
                    r.cancel.cancel();
                }
            }
        }
    }
    if let Some(r) = running {
        r.cancel.cancel();
        let _ = r.task.await;
    }
    Ok(())
}

/// Runs a goal's task, keeping `stats` up to date.
async fn counted(run: impl std::future::Future<Output = bool>, stats: Arc<ServerStats>) {
    stats.running.store(true, Ordering::Relaxed);
    let succeeded = run.await;
    stats.running.store(false, Ordering::Relaxed);
    let counter = if succeeded { &stats.runs_succeeded } else { &stats.runs_not_succeeded };
    counter.fetch_add(1, Ordering::Relaxed);
}

/// Runs one goal to its result; whether the run succeeded.
async fn run_goal(
    node: GapNode,
    server: Arc<Server>,
    handle: GoalHandle,
    goal: RunGraphGoal,
    config: Arc<ExecutorNodeConfig>,
    cancel: CancellationToken,
) -> bool {
    let started = Instant::now();
    let trace_dir = cli::new_run_dir(&config.trace_root);
    let (feedback, sender) = FeedbackSender::start(server.clone(), handle.clone(), cli::run_id_of(Some(&trace_dir)));
    let result = match execute_goal(&node, &goal, &config, trace_dir, cancel, feedback).await {
        Ok(finished) => result_of(&finished),
        Err(failure) => failure.into_result(started.elapsed()),
    };
    // The observers (and with them the feedback channel) are gone once the run has finished.
    let _ = tokio::time::timeout(Duration::from_secs(2), sender).await;
    let status = match result.status {
        RunGraphResult::STATUS_SUCCESS => GoalEndStatus::Succeeded,
        RunGraphResult::STATUS_CANCELLED => GoalEndStatus::Canceled,
        _ => GoalEndStatus::Aborted,
    };
    tracing::info!(
        "run_graph: {} ended: {}{}",
        goal.workflow_path,
        RunGraphResult::status_word(result.status),
        if result.error.is_empty() { String::new() } else { format!(" ({})", result.error) }
    );
    let succeeded = result.status == RunGraphResult::STATUS_SUCCESS;
    match tokio::time::timeout(RESULT_WAIT, server.send_result_response(handle, status, Wire(result))).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => tracing::warn!("run_graph: sending the result failed: {e:?}"),
        Err(_) => tracing::warn!("run_graph: no client asked for the result within {RESULT_WAIT:?}"),
    }
    succeeded
}

/// Why a goal ended before its graph ran.
#[derive(Debug)]
enum GoalFailure {
    /// The goal or its workflow is invalid: `STATUS_INVALID`.
    Invalid(String),
    /// The run could not be set up (tools missing, trace unwritable): `STATUS_ERROR`.
    Setup(String),
}

impl GoalFailure {
    fn into_result(self, elapsed: Duration) -> RunGraphResult {
        let (status, error) = match self {
            GoalFailure::Invalid(e) => (RunGraphResult::STATUS_INVALID, e),
            GoalFailure::Setup(e) => (RunGraphResult::STATUS_ERROR, e),
        };
        RunGraphResult { status, error, duration_s: elapsed.as_secs_f64(), ..Default::default() }
    }
}

impl From<CliError> for GoalFailure {
    fn from(e: CliError) -> Self {
        match e {
            CliError::Usage(m) | CliError::Failed(m) => GoalFailure::Invalid(m),
        }
    }
}

async fn execute_goal(
    node: &GapNode,
    goal: &RunGraphGoal,
    config: &ExecutorNodeConfig,
    trace_dir: PathBuf,
    cancel: CancellationToken,
    feedback: Arc<FeedbackSender>,
) -> Result<Finished, GoalFailure> {
    let mode = checkpoint_mode(&goal.checkpoints, config.checkpoints)?;
    let inputs = goal_inputs(&goal.inputs_json)?;
    let (wf, skills) = cli::load_workflow(goal.workflow_path.as_ref(), &goal.set, &config.skills)?;
    let mut registry = ToolRegistry::new();
    let options = RemoteOptions { call_timeout: config.tool_timeout, mapping: config.mapping, ..Default::default() };
    attach_remote_tools(
        node,
        &tools_named_by(&wf),
        &Default::default(),
        config.discover_timeout,
        options,
        &mut registry,
    )
    .await
    .map_err(|e| GoalFailure::Setup(e.to_string()))?;
    if let Some(skills) = &skills {
        // Tool bundles implemented in this binary (geometry) need no node to serve them.
        crate::bundle::register_in_process(&mut registry, skills).map_err(|e| GoalFailure::Setup(e.to_string()))?;
    }
    let setup = Setup {
        registry: Arc::new(registry),
        world: None,
        bundles: Vec::new(),
        policies: None,
        ros: Some(node.clone().into()),
    };
    let run = Run { wf, inputs, mode, skills, trace_dir: Some(trace_dir), quiet: true };
    cli::execute(run, &setup, cancel, vec![feedback], None).await.map_err(|e| match e {
        CliError::Usage(m) | CliError::Failed(m) => GoalFailure::Setup(m),
    })
}

fn checkpoint_mode(text: &str, default: CheckpointMode) -> Result<CheckpointMode, GoalFailure> {
    match text {
        "" => Ok(default),
        other => other.parse().map_err(|e: String| GoalFailure::Invalid(format!("checkpoints: {e}"))),
    }
}

fn goal_inputs(json: &str) -> Result<ValueMap, GoalFailure> {
    if json.trim().is_empty() {
        return Ok(ValueMap::new());
    }
    match serde_json::from_str::<serde_json::Value>(json) {
        Ok(serde_json::Value::Object(map)) => Ok(map.into_iter().map(|(k, v)| (k, Value::from(v))).collect()),
        Ok(_) => Err(GoalFailure::Invalid("inputs_json must be a JSON object".into())),
        Err(e) => Err(GoalFailure::Invalid(format!("inputs_json is not JSON: {e}"))),
    }
}

/// The action result of a finished run.
fn result_of(f: &Finished) -> RunGraphResult {
    let o = &f.outcome;
    let invalid = matches!(o.error, Some(ExecError::Invalid(_)));
    let status =
        if invalid { RunGraphResult::STATUS_INVALID } else { RunGraphResult::status_from_word(cli::status_word(o)) };
    let outputs: serde_json::Map<String, serde_json::Value> =
        o.outputs.iter().map(|(k, v)| (k.clone(), crate::trace::summarize(&Value::Map(v.clone())))).collect();
    RunGraphResult {
        status,
        success: o.success,
        end_node: o.end_node.clone().unwrap_or_default(),
        failed_node: o.failed_node.clone().unwrap_or_default(),
        outputs_json: serde_json::Value::Object(outputs).to_string(),
        error: o.error.as_ref().map(ToString::to_string).unwrap_or_default(),
        trace_dir: f.trace_dir.as_ref().map(|d| d.display().to_string()).unwrap_or_default(),
        run_id: f.run_id.clone(),
        duration_s: o.duration.as_secs_f64(),
    }
}

/// Sends each event of the run as goal feedback, in order, off the executor's path.
struct FeedbackSender {
    run_id: String,
    tx: mpsc::Sender<NodeEvent>,
}

impl FeedbackSender {
    /// The observer and the task that publishes what it observes (ends when the observer is dropped).
    fn start(server: Arc<Server>, handle: GoalHandle, run_id: String) -> (Arc<Self>, JoinHandle<()>) {
        let (tx, mut rx) = mpsc::channel::<NodeEvent>(FEEDBACK_BUFFER);
        let task = tokio::spawn(async move {
            while let Some(event) = rx.recv().await {
                if let Err(e) = server.publish_feedback(handle.clone(), Wire(RunGraphFeedback { event })).await {
                    tracing::debug!("run_graph feedback: {e:?}");
                }
            }
        });
        (Arc::new(FeedbackSender { run_id, tx }), task)
    }
}

impl RunObserver for FeedbackSender {
    fn on_event(&self, event: &Event) {
        let _ = self.tx.try_send(node_event(&self.run_id, event));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goal_inputs_are_a_json_object_or_nothing() {
        assert!(goal_inputs("").unwrap().is_empty());
        let m = goal_inputs(r#"{"target": "cube", "n": 2}"#).unwrap();
        assert_eq!(m.get("target"), Some(&Value::Str("cube".into())));
        assert!(matches!(goal_inputs("[1]"), Err(GoalFailure::Invalid(m)) if m.contains("JSON object")));
        assert!(matches!(goal_inputs("{"), Err(GoalFailure::Invalid(m)) if m.contains("not JSON")));
    }

    #[test]
    fn an_empty_checkpoint_mode_is_the_nodes_default() {
        assert!(matches!(checkpoint_mode("", CheckpointMode::Raise), Ok(CheckpointMode::Raise)));
        assert!(matches!(checkpoint_mode("off", CheckpointMode::Raise), Ok(CheckpointMode::Off)));
        assert!(matches!(checkpoint_mode("sometimes", CheckpointMode::Off), Err(GoalFailure::Invalid(_))));
    }
}
