//! `gap generate` end to end: the offline template and the replay provider write a workflow
//! directory that the unchanged runtime runs on the simulator; an instruction outside every
//! skill gets one "missing capability" line and no graph.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

fn gap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gap")).args(args).current_dir(repo()).output().unwrap()
}

fn generate(instruction: &str, extra: &[&str], out: &Path) -> Output {
    let mut args = vec!["generate", instruction, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    gap(&args)
}

fn fixture(name: &str) -> PathBuf {
    repo().join("gap_agent/tests/fixtures").join(name)
}

/// `gap run` (run_graph's command line, shared) on the simulator; the final JSON line.
fn run_on_sim(dir: &Path, sim: &str) -> serde_json::Value {
    let trace = dir.join("../run_trace");
    let out = gap(&[
        "run",
        dir.to_str().unwrap(),
        "--sim",
        sim,
        "--json",
        "-q",
        "--checkpoints",
        "raise",
        "--trace-dir",
        trace.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

fn checkpoints(result: &serde_json::Value) -> Vec<(String, bool)> {
    result["checkpoint_results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["name"].as_str().unwrap().to_string(), c["passed"].as_bool().unwrap()))
        .collect()
}

fn read(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn template_pick_place_runs_on_the_simulator() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("wf");
    let out = generate("pick up the ketchup and place it in the basket", &["--provider", "template"], &dir);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("wrote "));
    let wf = read(dir.join("workflow.json"));
    assert!(wf.contains("\"ketchup\"") && !wf.contains("{{"), "{wf}");
    let verdicts = read(dir.join("agent_traces/verdicts.jsonl"));
    assert!(verdicts.contains("\"valid\":true"), "{verdicts}");
    // tabletop/pick_place:3 is task 0 (the simulator's own target is the alphabet soup), seed 3;
    // the ketchup is on the table too, and the graph moves the object the instruction names.
    let result = run_on_sim(&dir, "tabletop/pick_place:3");
    assert_eq!(result["status"], "success", "{result}");
    assert_eq!(result["end_node"], "done", "{result}");
    let passed = checkpoints(&result);
    assert!(passed.contains(&("is_in".to_string(), true)), "{passed:?}");
    assert!(passed.iter().all(|(_, ok)| *ok), "{passed:?}");
    // On task 2, whose own target is the ketchup, the simulator's check agrees.
    let result = run_on_sim(&dir, "tabletop/pick_place/2:3");
    assert_eq!(result["status"], "success", "{result}");
    assert_eq!(result["task_check"]["task_completed"], true, "{result}");
}

#[test]
fn an_instruction_outside_every_skill_is_declined_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    for (dir, extra) in [
        ("template", vec!["--provider", "template"]),
        ("replay", vec!["--provider", "replay", "--trace", fixture("hosted_fold_towel").to_str().unwrap()]),
    ] {
        let dir = tmp.path().join(dir);
        let extra: Vec<&str> = extra.iter().map(|s| &**s).collect();
        let out = generate("fold the towel", &extra, &dir);
        assert_eq!(out.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.starts_with("error: missing capability: "), "{stderr}");
        assert!(!dir.join("workflow.json").exists());
        let summary = read(dir.join("agent_traces/summary.json"));
        assert!(summary.contains("\"declined\""), "{summary}");
    }
}

/// The replayed trace (hand-written, standing for a hosted model's answers) gives the same
/// directory every time; it validates after the one repair it records, and runs.
#[test]
fn replay_is_deterministic_and_the_result_validates_and_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let trace = fixture("hosted_pick_place");
    let trace = trace.to_str().unwrap();
    let dirs: Vec<PathBuf> = (0..2).map(|i| tmp.path().join(format!("gen{i}"))).collect();
    for dir in &dirs {
        let out = generate(
            "pick up the ketchup and place it in the basket",
            &["--provider", "replay", "--trace", trace],
            dir,
        );
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(String::from_utf8_lossy(&out.stdout).contains("(1 repair,"));
    }
    for file in ["workflow.json", "scripts/task/bind.rhai", "scripts/verify/judge.rhai", "checkpoints/verify.rhai"] {
        assert_eq!(read(dirs[0].join(file)), read(dirs[1].join(file)), "{file}");
    }
    let verdicts: Vec<serde_json::Value> =
        read(dirs[0].join("agent_traces/verdicts.jsonl")).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(verdicts.len(), 2);
    assert_eq!(verdicts[0]["errors"][0]["code"], "S5");
    assert_eq!(verdicts[0]["errors"][0]["path"], "subgraphs.verify.nodes.look_target.inputs.object");
    assert_eq!(verdicts[1]["valid"], true);
    // The repair prompt carried the validator's codes and paths.
    let calls = read(dirs[0].join("agent_traces/calls.jsonl"));
    let repair: serde_json::Value = serde_json::from_str(calls.lines().last().unwrap()).unwrap();
    assert_eq!(repair["stage"], "repair");
    let prompt = repair["request"]["messages"][1]["content"].as_str().unwrap();
    assert!(prompt.contains("S5 subgraphs.verify.nodes.look_target.inputs.object:"), "{prompt}");
    let check = gap(&["run", dirs[0].to_str().unwrap(), "--validate-only"]);
    assert_eq!(check.status.code(), Some(0), "{}", String::from_utf8_lossy(&check.stderr));
    let result = run_on_sim(&dirs[0], "tabletop/pick_place/2:3");
    assert_eq!((result["status"].as_str(), result["end_node"].as_str()), (Some("success"), Some("done")), "{result}");
    assert_eq!(result["task_check"]["task_completed"], true, "{result}");
    assert!(checkpoints(&result).contains(&("target_in_container".to_string(), true)));
}

#[test]
fn usage_errors_are_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("keep.txt"), "x").unwrap();
    let out = generate("clear the table", &["--provider", "template"], tmp.path());
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is not empty (use --force"));
    let out = generate("clear the table", &["--provider", "nope"], &tmp.path().join("a"));
    assert_eq!(out.status.code(), Some(2));
    let out = generate("clear the table", &["--provider", "replay"], &tmp.path().join("b"));
    assert_eq!(out.status.code(), Some(2));
    let out = Command::new(env!("CARGO_BIN_EXE_gap"))
        .args(["generate", "clear the table", "--provider", "anthropic", "--out"])
        .arg(tmp.path().join("c"))
        .env_remove("ANTHROPIC_API_KEY")
        .current_dir(repo())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        stderr.trim(),
        "error: anthropic: the API key is missing: set ANTHROPIC_API_KEY (or --provider template: the offline generator, not an LLM)"
    );
    let out = generate("clear the table", &["--provider", "template", "--force"], tmp.path());
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(tmp.path().join("keep.txt").is_file() && tmp.path().join("scripts/budget.rhai").is_file());
}

/// `--response-format` and `--stream` reach the provider layer; what no endpoint can do is a
/// usage error in one line, before any request.
#[test]
fn bad_response_format_and_anthropic_streaming_are_usage_errors() {
    let tmp = tempfile::tempdir().unwrap();
    for (extra, expected) in [
        (
            vec!["--provider", "openai", "--base-url", "http://127.0.0.1:9", "--response-format", "yaml"],
            "unknown --response-format 'yaml'",
        ),
        (
            vec!["--provider", "anthropic", "--base-url", "http://127.0.0.1:9", "--stream"],
            "--stream is for OpenAI-compatible endpoints",
        ),
    ] {
        let out = generate("pick up the ketchup and place it in the basket", &extra, &tmp.path().join("out"));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(expected), "{stderr}");
    }
}
