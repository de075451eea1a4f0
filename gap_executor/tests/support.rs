//! Shared test fixtures: a registry of test tools and workflow directories on disk.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use gap_core::{CancellationToken, FnTool, Provider, ToolDescriptor, ToolError, ToolRegistry, Value, ValueMap};
use gap_executor::trace::Trace;
use gap_executor::{Executor, ExecutorOptions, RunOutcome, workflow};
use serde_json::json;

/// What the test tools saw.
#[derive(Default)]
pub struct Log {
    pub calls: Mutex<Vec<String>>,
    pub cancelled: Mutex<Vec<String>>,
}

impl Log {
    pub fn calls(&self) -> Vec<String> {
        self.calls.lock().unwrap().clone()
    }
    pub fn cancelled(&self) -> Vec<String> {
        self.cancelled.lock().unwrap().clone()
    }
}

fn now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64()
}

fn schema(props: serde_json::Value, required: &[&str]) -> serde_json::Value {
    json!({"type": "object", "properties": props, "required": required, "additionalProperties": false})
}

/// `test.sleep(secs, tag)` (cancellable), `test.fail(message)`, `test.echo(..)`, `test.noop()`,
/// `test.step()` (sim_step-tagged) and connector tools `robot.open_gripper`, `robot.go_home`.
pub fn registry(log: &Arc<Log>) -> ToolRegistry {
    let mut r = ToolRegistry::new();
    let l = log.clone();
    r.register(
        Arc::new(FnTool::new(
            ToolDescriptor::new("test.sleep", "Sleeps, checking the cancel token")
                .with_schema(schema(json!({"secs": {"type": "number"}, "tag": {}}), &["secs"])),
            move |ctx, args| {
                let l = l.clone();
                Box::pin(async move {
                    let secs = args["secs"].as_f64().unwrap_or(0.0);
                    let tag = args.get("tag").cloned().unwrap_or_default();
                    let started = now();
                    tokio::select! {
                        _ = tokio::time::sleep(Duration::from_secs_f64(secs)) => {}
                        _ = ctx.cancel_token().cancelled() => {
                            l.cancelled.lock().unwrap().push(ctx.node_id().to_string());
                            return Err(ToolError::Cancelled);
                        }
                    }
                    l.calls.lock().unwrap().push(ctx.node_id().to_string());
                    Ok(Value::map([("tag", tag), ("started", started.into()), ("finished", now().into())]))
                })
            },
        )),
        Provider::Builtin,
    )
    .unwrap();
    r.register(
        Arc::new(FnTool::blocking(
            ToolDescriptor::new("test.fail", "Always fails")
                .with_schema(schema(json!({"message": {"type": "string", "default": "boom"}}), &[])),
            |_, args| Err(ToolError::failed("test.fail", args["message"].as_str().unwrap_or("boom"))),
        )),
        Provider::Builtin,
    )
    .unwrap();
    let l = log.clone();
    r.register(
        Arc::new(FnTool::blocking(
            ToolDescriptor::new("test.echo", "Returns its arguments")
                .with_schema(json!({"type": "object", "additionalProperties": true})),
            move |ctx, args| {
                l.calls.lock().unwrap().push(ctx.node_id().to_string());
                Ok(Value::Map(args))
            },
        )),
        Provider::Builtin,
    )
    .unwrap();
    r.register(
        Arc::new(FnTool::new(ToolDescriptor::new("test.noop", "Does nothing"), |_, _| {
            Box::pin(async { Ok(Value::Null) })
        })),
        Provider::Builtin,
    )
    .unwrap();
    r.register(
        Arc::new(FnTool::new(ToolDescriptor::new("test.step", "A guarded step").with_tags(["sim_step"]), |_, _| {
            Box::pin(async { Ok(Value::Null) })
        })),
        Provider::Builtin,
    )
    .unwrap();
    for name in ["robot.open_gripper", "robot.go_home"] {
        let l = log.clone();
        let tool = name.to_string();
        r.register(
            Arc::new(FnTool::blocking(
                ToolDescriptor::new(name, "recovery")
                    .with_schema(json!({"type": "object", "additionalProperties": true})),
                move |_, _| {
                    l.calls.lock().unwrap().push(tool.clone());
                    Ok(Value::Null)
                },
            )),
            Provider::Connector("test".into()),
        )
        .unwrap();
    }
    r
}

/// A workflow directory with `workflow.json` and `scripts/<name>` files.
pub fn workflow_dir(wf: serde_json::Value, scripts: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("workflow.json"), serde_json::to_vec_pretty(&wf).unwrap()).unwrap();
    for (name, text) in scripts {
        let path = dir.path().join("scripts").join(name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }
    dir
}

pub struct Ran {
    pub outcome: RunOutcome,
    #[allow(dead_code)]
    pub trace: Arc<Trace>,
    pub trace_dir: PathBuf,
    _dirs: (tempfile::TempDir, tempfile::TempDir),
}

impl Ran {
    pub fn dag(&self) -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(self.trace_dir.join("dag_trace.json")).unwrap()).unwrap()
    }
    pub fn node(&self, name: &str) -> serde_json::Value {
        self.dag()["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["name"] == name)
            .cloned()
            .unwrap_or_else(|| panic!("no node {name} in trace"))
    }
    pub fn output(&self, node: &str) -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(self.trace_dir.join("node_data").join(node).join("output.json")).unwrap())
            .unwrap()
    }
    pub fn error(&self) -> String {
        self.outcome.error.as_ref().map(|e| e.to_string()).unwrap_or_default()
    }
}

/// Runs a workflow JSON (plus scripts) with the test registry.
pub async fn run(wf: serde_json::Value, scripts: &[(&str, &str)], log: &Arc<Log>, options: ExecutorOptions) -> Ran {
    run_with(wf, scripts, registry(log), options, ValueMap::new(), CancellationToken::new()).await
}

pub async fn run_with(
    wf: serde_json::Value,
    scripts: &[(&str, &str)],
    registry: ToolRegistry,
    options: ExecutorOptions,
    inputs: ValueMap,
    cancel: CancellationToken,
) -> Ran {
    let dir = workflow_dir(wf, scripts);
    let wf =
        workflow::load_path(dir.path(), &Default::default()).unwrap_or_else(|e| panic!("workflow does not load:\n{e}"));
    let trace_root = tempfile::tempdir().unwrap();
    let trace_dir = trace_root.path().join("trace");
    let trace = Arc::new(Trace::create(&trace_dir, &wf, vec![]).unwrap());
    let exec = Executor::new(Arc::new(registry), options);
    let outcome = exec.execute(Arc::new(wf), inputs, trace.clone(), cancel).await;
    Ran { outcome, trace, trace_dir, _dirs: (dir, trace_root) }
}

/// Wraps inner nodes as the single subgraph `sg` of a workflow that ends at `done`/`failed`.
pub fn in_subgraph(nodes: serde_json::Value, edges: serde_json::Value, extra: serde_json::Value) -> serde_json::Value {
    let mut sg = json!({
        "skill": "generic",
        "nodes": nodes,
        "edges": edges,
        "exit": {"router_field": null, "success_values": ["finished"]},
    });
    for (k, v) in extra.as_object().cloned().unwrap_or_default() {
        sg[k] = v;
    }
    sg["nodes"]["finished"] = json!({"type": "noop"});
    json!({
        "version": 3,
        "nodes": {
            "body": {"type": "subgraph", "ref": "sg"},
            "done": {"type": "end", "status": "success"},
            "failed": {"type": "end", "status": "failure", "recovery": [{"tool": "robot.open_gripper"}, {"tool": "robot.go_home"}]}
        },
        "edges": [["START", "body"]],
        "conditional_edges": {"body": {"router_field": "exit", "mapping": {"finished": "done", "error": "failed"}}},
        "subgraphs": {"sg": sg}
    })
}

pub fn repo_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

/// The Python test bundle, copied so its command uses the project venv's Python
/// (`scripts/setup_python.sh`). Returns the temp dir (keep it alive) and the bundle directory.
pub fn echo_bundle() -> (tempfile::TempDir, PathBuf) {
    let python = repo_root().join(".deps/venv/bin/python");
    assert!(python.is_file(), "{} is missing: run scripts/setup_python.sh", python.display());
    let src = repo_root().join("gap_executor/tests/bundles/echo-tools");
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("echo-tools");
    std::fs::create_dir(&dir).unwrap();
    std::fs::copy(src.join("server.py"), dir.join("server.py")).unwrap();
    let manifest = std::fs::read_to_string(src.join("SKILL.md"))
        .unwrap()
        .replace("[python3, server.py]", &format!("[\"{}\", server.py]", python.display()));
    std::fs::write(dir.join("SKILL.md"), manifest).unwrap();
    (tmp, dir)
}
