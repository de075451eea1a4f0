//! The "must show": `examples/pick_place`, unchanged, runs against `sim_node` acting as
//! a robot driver, with every `robot.*` tool served by this connector — in process
//! ([`gap_connector_real::attach`]) and as the deployment shape (`real_connector_node`, its
//! tools called over CallTool) — and `sim.check_success` says the task is completed.
//!
//! `sim_node` runs with `serve_tools:=[sim,perception]`: it is the driver (joint states,
//! cameras, tf, FollowJointTrajectory, GripperCommand) and serves only `sim.get_task`,
//! `sim.check_success` and `perception.locate_object`. No world snapshot reaches the executor,
//! so checkpoints are skipped, as on a real robot.

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use gap_connector_real::{Config, attach};
use gap_core::{CancellationToken, Provider, ToolRegistry, Value, ValueMap};
use gap_executor::checkpoint::CheckpointMode;
use gap_executor::skills::SkillRegistry;
use gap_executor::skills::refs::load_with_skills;
use gap_executor::trace::{Event, RunObserver, Trace};
use gap_executor::{Executor, ExecutorOptions, RunOutcome};
use gap_ros::node::GapNode;
use gap_ros::remote_tools::{self, RemoteOptions};

use crate::common::*;

/// The task sim_node loads (`GAP_REAL_E2E_TASK` overrides it, to try others).
fn task() -> String {
    std::env::var("GAP_REAL_E2E_TASK").unwrap_or_else(|_| "tabletop/pick_place/1:1".into())
}

/// Prints finished nodes as they happen (shows where a slow or failing run is).
struct Progress(Instant);

impl RunObserver for Progress {
    fn on_event(&self, e: &Event) {
        let name = e.node_name.as_deref().unwrap_or("");
        let t = self.0.elapsed().as_secs_f64();
        match e.event_type.as_str() {
            "node_finished" => eprintln!("  {t:6.2} s  [{}] {name}", e.status.as_deref().unwrap_or("?")),
            "error_recorded" => {
                eprintln!("  {t:6.2} s        {}", e.detail.get("error").and_then(|v| v.as_str()).unwrap_or(""))
            }
            "subgraph_exited" => eprintln!(
                "  {t:6.2} s  -> {name} exit '{}'",
                e.detail.get("exit_value").and_then(|v| v.as_str()).unwrap_or("")
            ),
            _ => {}
        }
    }
}

/// `sim.*` and `perception.*` of sim_node (and, for the node variant, `robot.*` of
/// real_connector_node) as remote tools; long per-call timeouts for motions.
async fn register_remote(registry: &mut ToolRegistry, node: &GapNode, node_name: &str, probe: &str) {
    let catalog = catalog_of(node, node_name, probe, Duration::from_secs(120)).await;
    let options = RemoteOptions { call_timeout: Duration::from_secs(90), ..Default::default() };
    remote_tools::register_remote(registry, node, &catalog.tools, Provider::Builtin, options).expect("register remote");
}

/// Runs the example with `registry`, judges with `sim.check_success`.
async fn run_pick_place(registry: Arc<ToolRegistry>, traces: &Path) -> (RunOutcome, bool) {
    let skills = Arc::new(SkillRegistry::from_env(&[root().join("skills")]).expect("skills"));
    let wf = load_with_skills(&root().join("examples/pick_place"), &Default::default(), &skills).expect("workflow");
    let started = Instant::now();
    let trace = Arc::new(Trace::create(traces, &wf, vec![Arc::new(Progress(started))]).expect("trace"));
    let options = ExecutorOptions { checkpoints: CheckpointMode::Warn, skills: Some(skills), ..Default::default() };
    let exec = Executor::new(registry.clone(), options);
    let outcome = exec.execute(Arc::new(wf), ValueMap::new(), trace, CancellationToken::new()).await;
    let judged = call(&registry, "sim.check_success", serde_json::json!({})).await.expect("sim.check_success");
    let completed = judged.get("task_completed") == Some(&Value::Bool(true));
    eprintln!(
        "pick_place: graph {} (end {:?}, failed at {:?}, error {:?}) in {:.1} s; sim.check_success {judged:?}",
        if outcome.success { "succeeded" } else { "failed" },
        outcome.end_node,
        outcome.failed_node,
        outcome.error.as_ref().map(ToString::to_string),
        started.elapsed().as_secs_f64()
    );
    (outcome, completed)
}

/// In process: `attach` registers `robot.*` next to sim_node's remote `sim.*`/`perception.*`.
#[test]
fn pick_place_runs_on_the_real_connector_in_process() {
    let rt = runtime();
    let domain = domain();
    let t0 = Instant::now();
    let _sim = start_sim_node(domain.id, &["--sim", &task(), "--ros-args", "-p", "serve_tools:=[sim,perception]"]);
    let traces = tempfile::tempdir().unwrap();
    let (outcome, completed) = rt.block_on(async {
        let node = client_node(domain.id, "pick_place_in_process");
        let mut registry = ToolRegistry::new();
        attach(Config::load(&sim_config_path()).unwrap(), &node, &mut registry).expect("attach");
        register_remote(&mut registry, &node, "/sim_node", "sim.check_success").await;
        assert!(!registry.contains("robot.get_task"));
        assert!(matches!(registry.provider("robot.go_to_pose"), Some(Provider::Connector(p)) if p == "real:sim_panda"));
        run_pick_place(Arc::new(registry), traces.path()).await
    });
    eprintln!("in-process end to end: {:.1} s including sim_node start", t0.elapsed().as_secs_f64());
    assert!(outcome.success, "the graph failed: {outcome:?}");
    assert!(completed, "sim.check_success: the task is not completed");
    assert!(outcome.checkpoint_results.is_empty(), "no world snapshot, so no checkpoints");
}

/// Deployment shape: `real_connector_node` serves `robot.*` over CallTool; the test process
/// only holds remote tools.
#[test]
fn pick_place_runs_through_real_connector_node() {
    let rt = runtime();
    let domain = domain();
    let t0 = Instant::now();
    let _sim = start_sim_node(domain.id, &["--sim", &task(), "--ros-args", "-p", "serve_tools:=[sim,perception]"]);
    let _real = start_real_node(domain.id, &sim_config_path());
    let traces = tempfile::tempdir().unwrap();
    let (outcome, completed) = rt.block_on(async {
        let node = client_node(domain.id, "pick_place_remote");
        let mut registry = ToolRegistry::new();
        register_remote(&mut registry, &node, "/real_connector_node", "robot.go_to_pose").await;
        register_remote(&mut registry, &node, "/sim_node", "sim.check_success").await;
        let robot: Vec<&str> = registry.names().filter(|n| n.starts_with("robot.")).collect();
        assert_eq!(robot.len(), 13, "{robot:?}");
        run_pick_place(Arc::new(registry), traces.path()).await
    });
    eprintln!("real_connector_node end to end: {:.1} s including both nodes' start", t0.elapsed().as_secs_f64());
    assert!(outcome.success, "the graph failed: {outcome:?}");
    assert!(completed, "sim.check_success: the task is not completed");
}
