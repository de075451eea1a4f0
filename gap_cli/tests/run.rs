//! `gap run` behaves like `run_graph`.

use std::process::Command;

fn gap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gap"))
}

#[test]
fn gap_without_subcommand_exits_1() {
    let out = gap().output().unwrap();
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn gap_run_executes_a_workflow_and_writes_a_trace() {
    let dir = tempfile::tempdir().unwrap();
    let wf = serde_json::json!({
        "version": 3,
        "nodes": {"only": {"type": "end", "status": "success"}},
        "edges": [["START", "only"]]
    });
    std::fs::write(dir.path().join("workflow.yaml"), serde_json::to_string(&wf).unwrap()).unwrap();
    let out = gap().args(["run", "workflow.yaml", "-q"]).current_dir(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap();
    assert!(last.starts_with("status: success at end node 'only'") && last.contains("trace: outputs/run_"), "{last}");
    let runs: Vec<_> = std::fs::read_dir(dir.path().join("outputs")).unwrap().collect();
    assert_eq!(runs.len(), 1);
}

#[test]
fn gap_run_failure_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let wf = serde_json::json!({
        "version": 3,
        "nodes": {"nope": {"type": "end", "status": "failure"}},
        "edges": [["START", "nope"]]
    });
    std::fs::write(dir.path().join("workflow.json"), wf.to_string()).unwrap();
    let out = gap().args(["run", ".", "--no-trace", "-q"]).current_dir(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("status: failure at end node 'nope'"));
}
