//! The trace layout is a stability guarantee: this golden test pins it.
//! Set `GAP_UPDATE_GOLDEN=1` to rewrite `tests/golden/` after an intended change.

use std::path::Path;
use std::sync::Arc;

use futures::future::BoxFuture;
use gap_core::world::{WorldSource, stub_world};
use gap_core::{CancellationToken, FnTool, NdArray, Provider, ToolDescriptor, Value, ValueMap};
use gap_executor::checkpoint::CheckpointMode;
use gap_executor::trace::Trace;
use gap_executor::{Executor, ExecutorOptions, workflow};
use serde_json::json;

use crate::support::{Log, in_subgraph, registry, workflow_dir};

fn files(root: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push(path.strip_prefix(root).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

fn check_golden(name: &str, actual: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(name);
    if std::env::var("GAP_UPDATE_GOLDEN").is_ok() {
        std::fs::write(&path, actual).unwrap();
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_default();
    assert_eq!(actual, expected, "{} changed; if intended, rerun with GAP_UPDATE_GOLDEN=1", path.display());
}

struct Stub;

impl WorldSource for Stub {
    fn snapshot(&self) -> BoxFuture<'_, Option<gap_core::world::World>> {
        Box::pin(async { Some(stub_world(&["ketchup"], &["basket"])) })
    }
}

const CHECKPOINTS: &str = r#"
fn checkpoints() {
    [
        #{ name: "in_basket", predicate: "in_basket", rationale: "the object is in the basket" },
        #{ name: "held", predicate: "held" },
    ]
}
fn in_basket(world, outputs) { world.body(outputs.target).is_in(world.body("basket"), false) }
fn held(world) { world.body("ketchup").is_grasped() }
"#;

async fn run_layout_workflow(mode: CheckpointMode) -> (tempfile::TempDir, tempfile::TempDir, gap_executor::RunOutcome) {
    let log = Arc::new(Log::default());
    let mut reg = registry(&log);
    reg.register(
        Arc::new(FnTool::blocking(ToolDescriptor::new("test.camera", "an image"), |ctx, _| {
            let rgb = NdArray::from_u8(vec![8, 8, 3], vec![200; 192]).unwrap();
            let depth = NdArray::from_f32(vec![8, 8], &[0.5; 64]).unwrap();
            let sub = ctx.registry().clone();
            let _ = sub;
            Ok(Value::map([(
                "cameras",
                Value::List(vec![Value::map([
                    ("name", "agentview".into()),
                    ("rgb", Value::Array(rgb)),
                    ("depth", Value::Array(depth)),
                ])]),
            )]))
        })),
        Provider::Builtin,
    )
    .unwrap();
    let wf = in_subgraph(
        json!({
            "look": {"type": "tool", "tool": "test.camera"},
            "think": {"type": "script", "script": "scripts/think.rhai", "inputs": {"obs": {"$ref": "look"}}}
        }),
        json!([["START", "look"], ["look", "think"], ["think", "finished"], ["finished", "END"]]),
        json!({"outputs": {"target": {"$ref": "think.target"}}}),
    );
    let think = "fn run(ctx, inputs) { ctx.tool(\"test.echo\", #{ hello: \"world\" }); #{ target: \"ketchup\", cams: inputs.obs.cameras.len() } }";
    let dir = workflow_dir(wf, &[("think.rhai", think)]);
    std::fs::create_dir_all(dir.path().join("checkpoints")).unwrap();
    std::fs::write(dir.path().join("checkpoints/sg.rhai"), CHECKPOINTS).unwrap();
    let wf = workflow::load_path(dir.path(), &Default::default()).unwrap();
    let trace_dir = tempfile::tempdir().unwrap();
    let trace = Arc::new(Trace::create(trace_dir.path(), &wf, vec![]).unwrap());
    let exec = Executor::with_world(
        Arc::new(reg),
        ExecutorOptions { checkpoints: mode, ..Default::default() },
        Some(Arc::new(Stub)),
    );
    let outcome = exec.execute(Arc::new(wf), ValueMap::new(), trace, CancellationToken::new()).await;
    (dir, trace_dir, outcome)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn trace_layout_is_stable() {
    let (_wf, trace_dir, outcome) = run_layout_workflow(CheckpointMode::Warn).await;
    assert!(outcome.success, "{:?}", outcome.error);
    check_golden("trace_files.txt", &(files(trace_dir.path()).join("\n") + "\n"));

    let dag: serde_json::Value =
        serde_json::from_slice(&std::fs::read(trace_dir.path().join("dag_trace.json")).unwrap()).unwrap();
    let top_keys: Vec<&String> = dag.as_object().unwrap().keys().collect();
    let node_keys: Vec<&String> = dag["nodes"][0].as_object().unwrap().keys().collect();
    let edge_keys: Vec<&String> = dag["edges"][0].as_object().unwrap().keys().collect();
    let event_keys: Vec<&String> = dag["events"][0].as_object().unwrap().keys().collect();
    let nodes: Vec<String> = dag["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| {
            format!(
                "{} {} {} {}",
                n["id"].as_str().unwrap(),
                n["name"].as_str().unwrap(),
                n["node_type"].as_str().unwrap(),
                n["status"].as_str().unwrap()
            )
        })
        .collect();
    let events: Vec<String> = dag["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| format!("{} {}", e["event_type"].as_str().unwrap(), e["node_name"].as_str().unwrap_or("-")))
        .collect();
    let summary = format!(
        "top: {top_keys:?}\nnode: {node_keys:?}\nedge: {edge_keys:?}\nevent: {event_keys:?}\n\nnodes:\n{}\n\nevents:\n{}\n",
        nodes.join("\n"),
        events.join("\n")
    );
    check_golden("dag_trace_shape.txt", &summary);

    let inputs: serde_json::Value = serde_json::from_slice(
        &std::fs::read(trace_dir.path().join("node_data/sg.think/resolved_inputs.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(inputs["obs"]["cameras"][0]["rgb"], "<ndarray shape=(8, 8, 3) dtype=uint8>");
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(trace_dir.path().join("node_data/sg.look/request.meta.json")).unwrap())
            .unwrap();
    assert_eq!(meta, json!({"tool": "test.camera"}));
    let events_lines = std::fs::read_to_string(trace_dir.path().join("events.jsonl")).unwrap().lines().count();
    assert_eq!(events_lines, dag["events"].as_array().unwrap().len());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn checkpoints_warn_records_and_raise_fails() {
    let (_wf, _t, warn) = run_layout_workflow(CheckpointMode::Warn).await;
    assert!(warn.success);
    let verdicts: Vec<(String, bool)> = warn.checkpoint_results.iter().map(|r| (r.name.clone(), r.passed)).collect();
    assert_eq!(verdicts, [("in_basket".to_string(), true), ("held".to_string(), false)]);

    let (_wf, _t, raise) = run_layout_workflow(CheckpointMode::Raise).await;
    assert!(!raise.success);
    let err = raise.error.map(|e| e.to_string()).unwrap_or_default();
    assert!(
        err.contains("VerificationFailed") || err.contains("checkpoints failed: subgraph 'sg': held failed"),
        "{err}"
    );

    let (_wf, _t, off) = run_layout_workflow(CheckpointMode::Off).await;
    assert!(off.success && off.checkpoint_results.is_empty());
}
