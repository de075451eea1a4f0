//! Runs a workflow against a fresh simulator connector and judges the trial by
//! `sim.check_success` (shared by the graph tests and the `sweep` example).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use gap_connector_sim::{SimConnector, SimSpec};
use gap_core::{CancellationToken, ToolContext, ToolRegistry, Value, ValueMap};
use gap_executor::checkpoint::CheckpointMode;
use gap_executor::skills::SkillRegistry;
use gap_executor::skills::refs::load_with_skills;
use gap_executor::trace::Trace;
use gap_executor::{Executor, ExecutorOptions};

/// The hand-written pick-and-place graph of `examples/pick_place`.
pub fn pick_place_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pick_place")
}

/// What one trial did.
#[derive(Debug)]
#[allow(dead_code)] // Some fields are only read by the sweep example or through Debug.
pub struct Trial {
    pub spec: String,
    /// `sim.check_success` after the run.
    pub success: bool,
    /// Whether the graph reached its success end node.
    pub graph_success: bool,
    /// Where a failed trial went wrong: the first node that raised, else the last subgraph
    /// exit (`grasp:missed`), else the end node.
    pub failed_at: Option<String>,
    /// Checkpoint name → passed.
    pub checkpoints: Vec<(String, bool)>,
    pub wall: Duration,
    pub error: Option<String>,
    /// The run was cancelled (its token fired).
    pub cancelled: bool,
    /// Gripper opening fraction after the run (and its recovery calls).
    pub gripper_after: f64,
    /// How far the hand ended from where it started (home), metres.
    pub hand_from_start_m: f64,
}

/// Starts a connector for `spec`, runs the workflow in `dir` (no placeholders, no inputs), writes
/// the trace under `trace_dir`, and asks `sim.check_success`.
pub fn run_trial(rt: &tokio::runtime::Runtime, spec: &str, dir: &Path, trace_dir: &Path) -> Result<Trial, String> {
    run_trial_with(rt, spec, dir, trace_dir, CancellationToken::new())
}

/// [`run_trial`] with the run's cancel token (fire it to stop the run as Ctrl-C would).
pub fn run_trial_with(
    rt: &tokio::runtime::Runtime,
    spec: &str,
    dir: &Path,
    trace_dir: &Path,
    cancel: CancellationToken,
) -> Result<Trial, String> {
    let started = Instant::now();
    let connector = SimConnector::start(SimSpec::parse(spec).map_err(|e| e.to_string())?).map_err(|e| e.to_string())?;
    let mut registry = ToolRegistry::new();
    connector.register_tools(&mut registry).map_err(|e| e.to_string())?;
    let registry = Arc::new(registry);
    let skills = Arc::new(SkillRegistry::from_env(&[]).map_err(|e| e.to_string())?);
    let wf = load_with_skills(dir, &Default::default(), &skills).map_err(|e| e.to_string())?;
    let trace = Arc::new(Trace::create(trace_dir, &wf, vec![]).map_err(|e| e.to_string())?);
    let options = ExecutorOptions { checkpoints: CheckpointMode::Warn, skills: Some(skills), ..Default::default() };
    let exec = Executor::with_world(registry.clone(), options, Some(connector.world_source()));
    let call = |name: &str| {
        let ctx = ToolContext::new("judge", registry.clone(), CancellationToken::new());
        rt.block_on(registry.call(ctx, name, ValueMap::new())).map_err(|e| format!("{name}: {e}"))
    };
    let hand_at_start = hand_position(&call("robot.get_ee_pose")?);
    let outcome = rt.block_on(exec.execute(Arc::new(wf), ValueMap::new(), trace.clone(), cancel));
    let judged = call("sim.check_success")?;
    let success = judged.get("task_completed") == Some(&Value::Bool(true));
    let hand_at_end = hand_position(&call("robot.get_ee_pose")?);
    let gripper_after = call("robot.get_gripper")?.get("position").and_then(Value::as_f64).unwrap_or(f64::NAN);
    Ok(Trial {
        spec: spec.to_string(),
        success,
        graph_success: outcome.success,
        failed_at: (!success).then(|| failure_point(&trace, outcome.end_node.as_deref())),
        checkpoints: outcome.checkpoint_results.iter().map(|c| (c.name.clone(), c.passed)).collect(),
        wall: started.elapsed(),
        error: outcome.error.map(|e| e.to_string()),
        cancelled: outcome.cancelled,
        gripper_after,
        hand_from_start_m: (0..3).map(|i| (hand_at_end[i] - hand_at_start[i]).powi(2)).sum::<f64>().sqrt(),
    })
}

/// The position of a `{pose}` result.
fn hand_position(v: &Value) -> [f64; 3] {
    let p = v.get("pose").and_then(|p| p.get("position"));
    ["x", "y", "z"].map(|k| p.and_then(|p| p.get(k)).and_then(Value::as_f64).unwrap_or(f64::NAN))
}

/// The first node that raised, else the last subgraph exit, else the end node.
fn failure_point(trace: &Trace, end: Option<&str>) -> String {
    let events = trace.events();
    let raised = events.iter().find(|e| {
        e.event_type == "node_finished"
            && e.status.as_deref() == Some("error")
            && e.node_name.as_deref().is_some_and(|n| n.contains('.'))
    });
    if let Some(name) = raised.and_then(|e| e.node_name.clone()) {
        return name;
    }
    let exited = events.iter().rev().find(|e| e.event_type == "subgraph_exited");
    if let Some(e) = exited {
        let sg = e.detail["sg_name"].as_str().unwrap_or("?");
        let exit = e.detail["exit_value"].as_str().unwrap_or("?");
        return format!("{sg}:{exit}");
    }
    end.unwrap_or("no end node").to_string()
}
