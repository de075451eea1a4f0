//! `skill:` references: inlining a skill bundle's subgraph, running it with scripts from the
//! bundle directory, and the rules that need a skill registry (K1, K2, SK1, S4, W8 on skills).

use std::path::Path;
use std::sync::Arc;

use gap_core::{CancellationToken, ValueMap};
use gap_executor::skills::refs::inline_skill_refs;
use gap_executor::skills::{Layer, RegistryRoot, SkillRegistry};
use gap_executor::trace::Trace;
use gap_executor::validate::{ValidationContext, validate};
use gap_executor::workflow::{self, Workflow};
use gap_executor::{Executor, ExecutorOptions, Issues};
use serde_json::{Value as J, json};

use crate::support::{Log, registry};

/// A skill `echo-back`: runs `scripts/say.rhai` from its bundle on `in.word`, exits `said`.
fn echo_skill(root: &Path, front_gap: &str, subgraph: J) {
    let dir = root.join("skills").join("echo-back");
    std::fs::create_dir_all(dir.join("scripts")).unwrap();
    std::fs::write(
        dir.join("SKILL.md"),
        format!("---\nname: echo-back\ndescription: Says a word back. Use when testing skills.\ngap:\n{front_gap}---\nBody.\n"),
    )
    .unwrap();
    std::fs::write(dir.join("subgraph.json"), serde_json::to_vec_pretty(&subgraph).unwrap()).unwrap();
    std::fs::write(dir.join("scripts/say.rhai"), "fn run(ctx, inputs) { #{ said: `${inputs.word}!` } }").unwrap();
}

fn echo_subgraph() -> J {
    json!({
        "inputs": {"word": "str"},
        "outputs": {"reply": {"$ref": "say.said"}},
        "nodes": {"say": {"type": "script", "script": "scripts/say.rhai", "inputs": {"word": {"$ref": "in.word"}}}, "said": {"type": "noop"}},
        "edges": [["START", "say"], ["say", "said"], ["said", "END"]],
        "exit": {"router_field": null, "success_values": ["said"]},
        "on_error": "failed"
    })
}

fn workflow_using(reference: &str, mapping: J) -> J {
    json!({
        "version": 3,
        "nodes": {
            "talk": {"type": "subgraph", "ref": reference},
            "done": {"type": "end", "status": "success"},
            "failed": {"type": "end", "status": "failure"}
        },
        "edges": [["START", "talk"]],
        "conditional_edges": {"talk": {"router_field": "exit", "mapping": mapping}}
    })
}

fn load_registry(root: &Path) -> SkillRegistry {
    SkillRegistry::load(vec![RegistryRoot { name: "test".into(), path: root.into(), layer: Layer::Flag }])
}

fn load(wf: J, skills: &SkillRegistry) -> (Workflow, Issues) {
    let mut wf = workflow::load_value(wf, std::env::temp_dir()).unwrap();
    let issues = inline_skill_refs(&mut wf, skills);
    (wf, issues)
}

fn check(wf: &Workflow, skills: &SkillRegistry, inputs: &[String]) -> Issues {
    validate(
        wf,
        ValidationContext { registry: None, initial_inputs: inputs, check_scripts: true, skills: Some(skills) },
    )
}

fn codes(issues: &Issues) -> Vec<(&'static str, bool)> {
    issues.0.iter().map(|i| (i.code, i.is_error())).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_skill_subgraph_runs_with_scripts_from_its_bundle() {
    let reg_dir = tempfile::tempdir().unwrap();
    echo_skill(reg_dir.path(), "  exit_conditions: {said: Said it., failed: Raised.}\n", echo_subgraph());
    let skills = load_registry(reg_dir.path());
    let (wf, inlined) = load(workflow_using("skill:echo-back", json!({"said": "done", "failed": "failed"})), &skills);
    assert!(inlined.0.is_empty(), "{inlined}");
    assert_eq!(wf.subgraphs["echo-back"].dir.as_deref(), Some(skills.get("echo-back").unwrap().dir.as_path()));
    let issues = check(&wf, &skills, &["word".into()]);
    assert!(issues.0.is_empty(), "{issues}");

    let log = Arc::new(Log::default());
    let options = ExecutorOptions { skills: Some(Arc::new(skills)), ..ExecutorOptions::default() };
    let exec = Executor::new(Arc::new(registry(&log)), options);
    let inputs: ValueMap = [("word".to_string(), gap_core::Value::from("hi"))].into_iter().collect();
    let outcome =
        exec.execute(Arc::new(wf), inputs, Arc::new(Trace::in_memory(vec![])), CancellationToken::new()).await;
    assert!(outcome.success, "{:?}", outcome.error);
    assert_eq!(outcome.outputs["echo-back"]["reply"], gap_core::Value::from("hi!"));
}

#[test]
fn skill_inputs_need_producers_and_exits_need_routes() {
    let reg_dir = tempfile::tempdir().unwrap();
    echo_skill(reg_dir.path(), "  requires: {}\n", echo_subgraph());
    let skills = load_registry(reg_dir.path());
    let (wf, _) = load(workflow_using("skill:echo-back", json!({"said": "done"})), &skills);
    let issues = check(&wf, &skills, &[]);
    assert_eq!(codes(&issues), vec![("W8", true), ("W10", true)], "{issues}");
    assert!(issues.0[1].message.contains("'failed'"), "{issues}");
}

#[test]
fn unknown_broken_and_non_skill_bundles_are_k1() {
    let reg_dir = tempfile::tempdir().unwrap();
    echo_skill(reg_dir.path(), "  requires: {}\n", echo_subgraph());
    let broken = reg_dir.path().join("skills/broken-one");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("SKILL.md"), "---\nname: broken-one\ndescription: x\ngap: {requires: {cpu: 1}}\n---\n")
        .unwrap();
    let tool = reg_dir.path().join("tools/geometry");
    std::fs::create_dir_all(&tool).unwrap();
    std::fs::write(tool.join("SKILL.md"), "---\nname: geometry\ndescription: Boxes. Use when testing.\n---\n").unwrap();
    let skills = load_registry(reg_dir.path());
    let mapping = json!({"said": "done", "failed": "failed"});
    for (reference, expected) in [
        ("skill:echo-bak", "did you mean 'skill:echo-back'?"),
        ("skill:broken-one", "gap.requires.cpu"),
        ("skill:geometry", "is a tool bundle, not a skill"),
    ] {
        let (wf, inlined) = load(workflow_using(reference, mapping.clone()), &skills);
        assert!(inlined.0.is_empty());
        let issues = check(&wf, &skills, &["word".into()]);
        assert_eq!(codes(&issues), vec![("K1", true)], "{issues}");
        assert_eq!(issues.0[0].path, "nodes.talk.ref");
        assert!(issues.0[0].message.contains(expected), "{issues}");
    }
}

#[test]
fn unusable_skill_subgraphs_are_k2() {
    let reg_dir = tempfile::tempdir().unwrap();
    let mut bad = echo_subgraph();
    bad["nodes"]["say"]["timeout"] = json!(3);
    echo_skill(reg_dir.path(), "  requires: {}\n", bad);
    let skills = load_registry(reg_dir.path());
    let (_, inlined) = load(workflow_using("skill:echo-back", json!({"said": "done"})), &skills);
    assert_eq!(codes(&inlined), vec![("K2", true)], "{inlined}");
    assert!(inlined.0[0].message.contains("subgraph.json") && inlined.0[0].message.contains("L2"), "{inlined}");

    let reg_dir = tempfile::tempdir().unwrap();
    echo_skill(reg_dir.path(), "  requires: {}\n", echo_subgraph());
    let skills = load_registry(reg_dir.path());
    let mut wf = workflow_using("skill:echo-back", json!({"said": "done"}));
    wf["subgraphs"] = json!({"echo-back": echo_subgraph()});
    let (_, inlined) = load(wf, &skills);
    assert_eq!(codes(&inlined), vec![("K2", true)], "{inlined}");
}

#[test]
fn sk1_checks_exits_against_exit_conditions() {
    let reg_dir = tempfile::tempdir().unwrap();
    echo_skill(reg_dir.path(), "  exit_conditions: {spoken: Said it.}\n", echo_subgraph());
    let skills = load_registry(reg_dir.path());
    let (wf, _) = load(workflow_using("skill:echo-back", json!({"said": "done", "failed": "failed"})), &skills);
    let issues = check(&wf, &skills, &["word".into()]);
    // router_field null: the success value and on_error outside exit_conditions are warnings.
    assert_eq!(codes(&issues), vec![("SK1", false), ("SK1", false)], "{issues}");

    let mut routed = echo_subgraph();
    routed["exit"] = json!({"router_field": "said", "success_values": ["hi!"]});
    routed["nodes"].as_object_mut().unwrap().remove("said");
    routed["edges"] = json!([["START", "say"], ["say", "END"]]);
    echo_skill(reg_dir.path(), "  exit_conditions: {spoken: Said it., failed: Raised.}\n", routed);
    let skills = load_registry(reg_dir.path());
    let (wf, _) = load(workflow_using("skill:echo-back", json!({"hi!": "done", "failed": "failed"})), &skills);
    let issues = check(&wf, &skills, &["word".into()]);
    assert_eq!(codes(&issues), vec![("SK1", true)], "{issues}");
    assert_eq!(issues.0[0].path, "subgraphs.echo-back.exit.success_values.0");
}

#[test]
fn s4_streaming_must_match_the_bundle_contract() {
    let reg_dir = tempfile::tempdir().unwrap();
    let dir = reg_dir.path().join("tools/camera-feed");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("SKILL.md"),
        "---\nname: camera-feed\ndescription: Frames. Use when testing.\ngap: {streaming: true}\n---\n",
    )
    .unwrap();
    let skills = load_registry(reg_dir.path());
    let wf = json!({
        "version": 3,
        "nodes": {"work": {"type": "subgraph", "ref": "sg"}, "done": {"type": "end", "status": "success"}},
        "edges": [["START", "work"]],
        "conditional_edges": {"work": {"router_field": "exit", "mapping": {"ok": "done"}}},
        "subgraphs": {"sg": {
            "nodes": {"feed": {"type": "tool", "tool": "camera-feed.run"}, "ok": {"type": "noop"}},
            "edges": [["START", "feed"], ["feed", "ok"], ["ok", "END"]],
            "exit": {"router_field": null, "success_values": ["ok"]}
        }}
    });
    let (wf, _) = load(wf, &skills);
    let issues = check(&wf, &skills, &[]);
    assert_eq!(codes(&issues), vec![("S4", true)], "{issues}");
}
