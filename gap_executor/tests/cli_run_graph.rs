//! The `run_graph` binary: exit codes, output lines, traces, Ctrl-C.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use serde_json::json;

use crate::support::{echo_bundle, workflow_dir};

fn run_graph(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_run_graph")).args(args).current_dir(cwd).output().unwrap()
}

fn last_line(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).lines().last().unwrap_or_default().to_string()
}

fn echo_bundle_dir() -> (tempfile::TempDir, String) {
    let (tmp, dir) = echo_bundle();
    (tmp, dir.display().to_string())
}

fn echo_workflow(tool: &str, inputs: serde_json::Value) -> serde_json::Value {
    json!({
        "version": 3,
        "meta": {"name": "cli_test"},
        "nodes": {
            "body": {"type": "subgraph", "ref": "sg"},
            "done": {"type": "end", "status": "success"},
            "failed": {"type": "end", "status": "failure", "recovery": [{"tool": "echo-tools.echo", "inputs": {"why": "recovery"}}]}
        },
        "edges": [["START", "body"]],
        "conditional_edges": {"body": {"router_field": "exit", "mapping": {"ok": "done", "error": "failed"}}},
        "subgraphs": {"sg": {
            "skill": "generic",
            "outputs": {"said": {"$ref": "say.text"}},
            "nodes": {"say": {"type": "tool", "tool": tool, "inputs": inputs}, "ok": {"type": "noop"}},
            "edges": [["START", "say"], ["say", "ok"], ["ok", "END"]],
            "exit": {"router_field": null, "success_values": ["ok"]},
            "on_error": "error"
        }}
    })
}

#[test]
fn success_prints_status_and_trace_dir_last() {
    let (_b, bundle) = echo_bundle_dir();
    let wf = workflow_dir(echo_workflow("echo-tools.echo", json!({"text": "{{greeting}}"})), &[]);
    let trace = wf.path().join("trace");
    let out = run_graph(
        &[
            wf.path().to_str().unwrap(),
            "--tools",
            &bundle,
            "--set",
            "greeting=hello",
            "--trace-dir",
            trace.to_str().unwrap(),
            "-q",
        ],
        wf.path(),
    );
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let line = last_line(&out);
    assert!(
        line.starts_with("status: success at end node 'done'")
            && line.ends_with(&format!("trace: {}", trace.display())),
        "{line}"
    );
    let output: serde_json::Value =
        serde_json::from_slice(&std::fs::read(trace.join("node_data/sg.say/output.json")).unwrap()).unwrap();
    assert_eq!(output, json!({"text": "hello"}));
}

#[test]
fn json_mode_reports_outputs() {
    let (_b, bundle) = echo_bundle_dir();
    let wf = workflow_dir(echo_workflow("echo-tools.echo", json!({"text": {"$ref": "in.word"}})), &[]);
    let mut wf_json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(wf.path().join("workflow.json")).unwrap()).unwrap();
    wf_json["subgraphs"]["sg"]["inputs"] = json!({"word": "str"});
    std::fs::write(wf.path().join("workflow.json"), wf_json.to_string()).unwrap();
    let out = run_graph(
        &[wf.path().to_str().unwrap(), "--tools", &bundle, "--inputs", "word=\"hi\"", "--no-trace", "--json", "-q"],
        wf.path(),
    );
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let result: serde_json::Value = serde_json::from_str(&last_line(&out)).unwrap();
    assert_eq!(result["status"], "success");
    assert_eq!(result["outputs"]["sg"]["said"], "hi");
    assert_eq!(result["trace_dir"], serde_json::Value::Null);
}

#[test]
fn invalid_workflow_exits_1_with_one_line_per_issue() {
    let wf = workflow_dir(
        json!({"version": 3, "nodes": {"x": {"type": "teleport"}, "START": {"type": "noop"}}, "extra": 1}),
        &[],
    );
    let out = run_graph(&[wf.path().to_str().unwrap(), "--validate-only"], wf.path());
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    for expected in [
        "L2 extra: unknown key 'extra'",
        "L8 nodes.x.type: unknown node type 'teleport'",
        "L6 nodes.START: 'START' is a reserved name",
    ] {
        assert!(stderr.contains(expected), "missing {expected:?} in:\n{stderr}");
    }
    assert_eq!(last_line(&out), "status: error");
}

#[test]
fn validate_only_accepts_a_valid_workflow_and_warns_on_unknown_tools() {
    let wf = workflow_dir(echo_workflow("echo-tools.echo", json!({"text": "x"})), &[]);
    let out = run_graph(&[wf.path().to_str().unwrap(), "--validate-only"], wf.path());
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("T2 (warning) subgraphs.sg.nodes.say.tool"));
    assert_eq!(last_line(&out), "status: valid (0 errors, 2 warnings)");
}

#[test]
fn usage_errors_exit_2() {
    let wf = workflow_dir(echo_workflow("echo-tools.echo", json!({})), &[]);
    let out = run_graph(&[wf.path().to_str().unwrap(), "--inputs", "novalue"], wf.path());
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--inputs expects KEY=VALUE, got 'novalue'"));
    let out = run_graph(&[wf.path().to_str().unwrap(), "--checkpoints", "sometimes"], wf.path());
    assert_eq!(out.status.code(), Some(2));
    let out = run_graph(&[], wf.path());
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn missing_workflow_is_one_readable_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_graph(&["nowhere/workflow.json"], dir.path());
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("L1 <workflow>: nowhere/workflow.json does not exist"), "{stderr}");
}

#[test]
fn sigint_runs_recovery_and_leaves_a_complete_trace() {
    stop_signal_runs_recovery_and_leaves_a_complete_trace("-INT");
}

#[test]
fn sigterm_runs_recovery_and_leaves_a_complete_trace() {
    stop_signal_runs_recovery_and_leaves_a_complete_trace("-TERM");
}

fn stop_signal_runs_recovery_and_leaves_a_complete_trace(signal: &str) {
    let (_b, bundle) = echo_bundle_dir();
    let wf = workflow_dir(echo_workflow("echo-tools.slow", json!({"secs": 30})), &[]);
    let trace = wf.path().join("trace");
    let child = Command::new(env!("CARGO_BIN_EXE_run_graph"))
        .args([wf.path().to_str().unwrap(), "--tools", &bundle, "--trace-dir", trace.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the slow call is under way.
    let started = std::time::Instant::now();
    while !trace.join("node_data/sg.say/request.meta.json").exists() {
        assert!(started.elapsed() < Duration::from_secs(30), "the run never reached the slow node");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(100));
    Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(last_line(&out).starts_with("status: cancelled"), "{}", last_line(&out));
    let dag: serde_json::Value = serde_json::from_slice(&std::fs::read(trace.join("dag_trace.json")).unwrap()).unwrap();
    assert_eq!(dag["status"], "cancelled");
    let recovery = trace.join("node_data/failed.recovery/calls/000_echo/response.json");
    let response: serde_json::Value = serde_json::from_slice(&std::fs::read(recovery).unwrap()).unwrap();
    assert_eq!(response["ok"], true);
}
