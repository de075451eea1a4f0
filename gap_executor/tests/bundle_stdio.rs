//! A Python tool bundle over stdio-msgpack, called from a graph.

use std::sync::Arc;

use gap_core::{CancellationToken, NdArray, ToolContext, ToolRegistry, Value, ValueMap};
use gap_executor::ExecutorOptions;
use gap_executor::bundle::{StdioBundle, read_manifest};
use serde_json::json;

use crate::support::{Log, echo_bundle, in_subgraph, registry, run_with};

async fn started(reg: &mut ToolRegistry) -> (tempfile::TempDir, Arc<StdioBundle>) {
    let (tmp, dir) = echo_bundle();
    let bundle = StdioBundle::start(&read_manifest(&dir).unwrap()).await.unwrap();
    bundle.register(reg).unwrap();
    (tmp, bundle)
}

fn ctx(reg: &Arc<ToolRegistry>) -> ToolContext {
    ToolContext::new("test", reg.clone(), CancellationToken::new())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn python_bundle_tools_register_and_answer() {
    let mut reg = ToolRegistry::new();
    let (_tmp, bundle) = started(&mut reg).await;
    let names: Vec<&str> = reg.names().collect();
    assert_eq!(
        names,
        ["echo-tools.echo", "echo-tools.array_stats", "echo-tools.fail", "echo-tools.slow", "echo-tools.die"]
    );
    assert_eq!(reg.get("echo-tools.array_stats").unwrap().descriptor().guard_category(), Some("perception"));
    let reg = Arc::new(reg);

    let image = NdArray::from_f32(vec![2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.5]).unwrap();
    let mut args = ValueMap::new();
    args.insert("array".into(), Value::Array(image));
    let out = reg.call(ctx(&reg), "echo-tools.array_stats", args).await.unwrap();
    assert_eq!(out.get("sum"), Some(&Value::Float(21.5)));
    assert_eq!(out.get("dtype"), Some(&Value::from("<f4")));
    let doubled = out.get("doubled").and_then(Value::as_array).unwrap();
    assert_eq!(doubled.shape(), [2, 3]);
    assert_eq!(doubled.to_f32_vec().unwrap(), [2.0, 4.0, 6.0, 8.0, 10.0, 13.0]);

    let err = reg.call(ctx(&reg), "echo-tools.fail", ValueMap::new()).await.unwrap_err();
    assert_eq!(err.type_name(), "PerceptionFailed");
    assert!(err.to_string().contains("echo-tools.fail: PerceptionFailed: nothing found"), "{err}");
    bundle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn calls_are_concurrent_and_matched_by_id() {
    let mut reg = ToolRegistry::new();
    let (_tmp, bundle) = started(&mut reg).await;
    let reg = Arc::new(reg);
    let call = |secs: f64, tag: &str| {
        let reg = reg.clone();
        let mut args = ValueMap::new();
        args.insert("secs".into(), secs.into());
        args.insert("tag".into(), tag.into());
        async move { reg.call(ctx(&reg), "echo-tools.slow", args).await.unwrap() }
    };
    let (slow, fast) = tokio::join!(call(0.4, "slow"), call(0.05, "fast"));
    assert_eq!(slow.get("tag"), Some(&Value::from("slow")));
    assert_eq!(fast.get("tag"), Some(&Value::from("fast")));
    let finished = |v: &Value| v.get("finished").and_then(Value::as_f64).unwrap();
    let started = |v: &Value| v.get("started").and_then(Value::as_f64).unwrap();
    assert!(finished(&fast) < finished(&slow) && started(&slow) < finished(&fast), "calls did not overlap");
    bundle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_bundle_that_dies_mid_call_fails_the_call() {
    let mut reg = ToolRegistry::new();
    let (_tmp, _bundle) = started(&mut reg).await;
    let reg = Arc::new(reg);
    let err = reg.call(ctx(&reg), "echo-tools.die", ValueMap::new()).await.unwrap_err();
    assert!(err.to_string().contains("bundle died mid-call"), "{err}");
    let err = reg.call(ctx(&reg), "echo-tools.echo", ValueMap::new()).await.unwrap_err();
    assert!(err.to_string().contains("is not running"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_graph_calls_the_python_bundle() {
    let log = Arc::new(Log::default());
    let mut reg = registry(&log);
    let (_tmp, bundle) = started(&mut reg).await;
    let wf = in_subgraph(
        json!({
            "ask": {"type": "tool", "tool": "echo-tools.echo", "inputs": {"label": "ketchup", "n": 3}},
            "look": {"type": "tool", "tool": "echo-tools.fail", "inputs": {"message": {"$ref": "ask.label"}}}
        }),
        json!([["START", "ask"], ["ask", "look"], ["look", "finished"], ["finished", "END"]]),
        json!({"on_error": "error", "outputs": {"label": {"$ref": "ask.label"}}}),
    );
    let ran = run_with(wf, &[], reg, ExecutorOptions::default(), ValueMap::new(), CancellationToken::new()).await;
    assert_eq!(ran.outcome.end_node.as_deref(), Some("failed"));
    assert_eq!(ran.output("sg.ask"), json!({"label": "ketchup", "n": 3}));
    assert!(ran.node("sg.look")["error_message"].as_str().unwrap().contains("PerceptionFailed: ketchup"));
    bundle.shutdown().await;
}
