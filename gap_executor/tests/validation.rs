//! The validation corpus (`tests/validation/`) and the no-panic property test.
//!
//! `invalid/` holds one workflow per rule variant: each breaks exactly one rule, so loading and
//! validating it reports that code (possibly several times) and no other error. `valid/` holds the
//! spec's examples (§11–§13, scripts translated to Rhai) and the minimal workflow every invalid
//! entry is a mutation of, each as `workflow.json` and `workflow.yaml`. `registry/` is the skill
//! registry the corpus is validated with (the `SK2`–`SK4` entries break the contract of its
//! `corpus-greeting` bundle). `docs/validation.md` documents every code.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use gap_core::{FnTool, Provider, Tool, ToolDescriptor, ToolRegistry, Value};
use gap_executor::skills::{Layer, RegistryRoot, SkillRegistry};
use gap_executor::validate::{ValidationContext, validate};
use gap_executor::workflow::{Workflow, load_path, load_text};
use gap_executor::{Issue, Issues};
use indexmap::IndexMap;
use serde_json::{Value as J, json};

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/validation")
}

fn tool(name: &str, schema: J) -> Arc<dyn Tool> {
    Arc::new(FnTool::new(ToolDescriptor::new(name, "test tool").with_schema(schema), |_, _| {
        Box::pin(async { Ok(Value::Null) })
    }))
}

/// The tools the corpus calls: `test.echo` (any arguments), `test.move` (a strict schema), and the
/// connector and bundle tools of the spec examples.
fn registry() -> ToolRegistry {
    let mut r = ToolRegistry::new();
    let none = json!({"type": "object", "properties": {}, "additionalProperties": false});
    let builtin = [
        ("test.echo", json!({"type": "object"})),
        (
            "test.move",
            json!({
                "type": "object",
                "properties": {
                    "pose": {"type": "object"},
                    "speed": {"type": "number"},
                    "mode": {"type": "string", "enum": ["linear", "joint"]}
                },
                "required": ["pose"],
                "additionalProperties": false
            }),
        ),
    ];
    for (name, schema) in builtin {
        r.register(tool(name, schema), Provider::Builtin).expect("register builtin");
    }
    let robot = [
        ("robot.get_observation", none.clone()),
        (
            "robot.get_camera_pose",
            json!({
                "type": "object",
                "properties": {"camera_name": {"type": "string"}},
                "required": ["camera_name"],
                "additionalProperties": false
            }),
        ),
        (
            "robot.get_ee_pose",
            json!({"type": "object", "properties": {"arm_id": {"type": "integer"}}, "additionalProperties": false}),
        ),
        (
            "robot.open_gripper",
            json!({
                "type": "object",
                "properties": {"settle_steps": {"type": "integer"}},
                "additionalProperties": false
            }),
        ),
        ("robot.close_gripper", none.clone()),
        ("robot.go_home", none),
        (
            "robot.go_to_pose",
            json!({
                "type": "object",
                "properties": {
                    "pose": {"type": "object"},
                    "tolerance": {"type": "number"},
                    "max_steps": {"type": "integer"}
                },
                "required": ["pose"],
                "additionalProperties": false
            }),
        ),
    ];
    for (name, schema) in robot {
        r.register(tool(name, schema), Provider::Connector("test-robot".into())).expect("register connector");
    }
    let obb = json!({
        "type": "object",
        "properties": {"points": {"type": "array"}},
        "required": ["points"],
        "additionalProperties": false
    });
    r.register(tool("geometry.filter_and_compute_obb", obb), Provider::Bundle("geometry".into()))
        .expect("register bundle");
    r
}

/// The corpus's skill registry (`tests/validation/registry`).
fn skills() -> SkillRegistry {
    let root = RegistryRoot { name: "corpus".into(), path: corpus().join("registry"), layer: Layer::Flag };
    let reg = SkillRegistry::load(vec![root]);
    assert!(reg.failures.is_empty() && reg.get("corpus-greeting").is_some(), "{:?}", reg.failures);
    reg
}

fn context<'a>(registry: &'a ToolRegistry, skills: &'a SkillRegistry) -> ValidationContext<'a> {
    ValidationContext { registry: Some(registry), initial_inputs: &[], check_scripts: true, skills: Some(skills) }
}

/// Loads and validates: the loader's issues when it refuses the text, else the validator's.
fn check_text(text: &str, is_yaml: bool, dir: &Path, cx: ValidationContext<'_>) -> Issues {
    match load_text(text, is_yaml, dir.to_path_buf(), &IndexMap::new()) {
        Ok(wf) => validate(&wf, cx),
        Err(issues) => issues,
    }
}

fn check_file(file: &Path, cx: ValidationContext<'_>) -> Issues {
    match load_path(file, &IndexMap::new()) {
        Ok(wf) => validate(&wf, cx),
        Err(issues) => issues,
    }
}

/// Every rule code with a corpus entry. S4, SK1 and K2 are tested in `skill_refs.rs` (they
/// need skill references or bundles of their own).
const ALL_CODES: [&str; 41] = [
    "L1", "L2", "L3", "L4", "L5", "L6", "L7", "L8", "L9", "W1", "W2", "W3", "W4", "W5", "W6", "W7", "W8", "W9", "W10",
    "S1", "S2", "S3", "S5", "S6", "S7", "S8", "S9", "S10", "S11", "S12", "S13", "S14", "T1", "T2", "R1", "R2", "R3",
    "K1", "SK2", "SK3", "SK4",
];

/// `(file under invalid/, code, path of the issue)`. An empty path is the file itself.
const CASES: &[(&str, &str, &str)] = &[
    ("L1_bad_json.json", "L1", ""),
    ("L1_bad_yaml.yaml", "L1", ""),
    ("L2_root_unknown_key.json", "L2", "metadata"),
    ("L2_node_unknown_key.json", "L2", "subgraphs.work_sg.nodes.step.timeout"),
    ("L2_subgraph_unknown_key.json", "L2", "subgraphs.work_sg.description"),
    ("L2_recovery_unknown_key.json", "L2", "nodes.done.recovery.0.args"),
    ("L2_conditional_unknown_key.json", "L2", "conditional_edges.work.default"),
    ("L2_exit_unknown_key.json", "L2", "subgraphs.work_sg.exit.on_error"),
    ("L3_tool_node_missing_tool.json", "L3", "subgraphs.work_sg.nodes.step.tool"),
    ("L3_node_missing_type.json", "L3", "subgraphs.work_sg.nodes.ok.type"),
    ("L3_end_missing_status.json", "L3", "nodes.done.status"),
    ("L3_subgraph_missing_exit.json", "L3", "subgraphs.work_sg.exit"),
    ("L3_subgraph_node_missing_ref.json", "L3", "nodes.work.ref"),
    ("L3_subgraph_missing_nodes.json", "L3", "subgraphs.work_sg.nodes"),
    ("L3_conditional_missing_mapping.json", "L3", "conditional_edges.work.mapping"),
    ("L3_recovery_missing_tool.json", "L3", "nodes.done.recovery.0.tool"),
    ("L4_root_not_object.json", "L4", ""),
    ("L4_edge_not_pair.json", "L4", "edges.0"),
    ("L4_streaming_not_bool.json", "L4", "subgraphs.work_sg.nodes.step.streaming"),
    ("L4_empty_nodes.json", "L4", "subgraphs.work_sg.nodes"),
    ("L4_inputs_not_object.json", "L4", "subgraphs.work_sg.nodes.step.inputs"),
    ("L4_output_not_ref.json", "L4", "subgraphs.work_sg.outputs.text"),
    ("L4_timeout_not_positive.json", "L4", "subgraphs.work_sg.nodes.step.timeout_s"),
    ("L4_empty_tool_name.json", "L4", "subgraphs.work_sg.nodes.step.tool"),
    ("L4_router_field_not_string.json", "L4", "conditional_edges.work.router_field"),
    ("L4_empty_mapping.json", "L4", "conditional_edges.work.mapping"),
    ("L4_success_values_not_list.json", "L4", "subgraphs.work_sg.exit.success_values"),
    ("L5_node_type_service.json", "L5", "subgraphs.work_sg.nodes.step.type"),
    ("L5_node_type_skill.json", "L5", "subgraphs.work_sg.nodes.step.type"),
    ("L5_node_type_policy.json", "L5", "subgraphs.work_sg.nodes.step.type"),
    ("L5_recovery_service.json", "L5", "nodes.done.recovery.0"),
    ("L5_recovery_method.json", "L5", "nodes.done.recovery.0"),
    ("L5_exit_values.json", "L5", "subgraphs.work_sg.exit.values"),
    ("L6_top_start.json", "L6", "nodes.START"),
    ("L6_top_end.json", "L6", "nodes.END"),
    ("L6_top_in.json", "L6", "nodes.in"),
    ("L6_subgraph_in.json", "L6", "subgraphs.work_sg.nodes.in"),
    ("L6_subgraph_start.json", "L6", "subgraphs.work_sg.nodes.START"),
    ("L6_dotted_name.json", "L6", "subgraphs.work_sg.nodes.step.one"),
    ("L6_hash_name.json", "L6", "subgraphs.work_sg.nodes.step#1"),
    ("L6_empty_name.json", "L6", "subgraphs.work_sg.nodes."),
    ("L7_streaming_noop.json", "L7", "subgraphs.work_sg.nodes.ok.streaming"),
    ("L7_streaming_subgraph_node.json", "L7", "nodes.work.streaming"),
    ("L7_streaming_end.json", "L7", "nodes.done.streaming"),
    ("L7_streaming_router.json", "L7", "subgraphs.work_sg.nodes.pick.streaming"),
    ("L8_unknown_node_type.json", "L8", "subgraphs.work_sg.nodes.step.type"),
    ("L8_end_bad_status.json", "L8", "nodes.done.status"),
    ("L8_subgraph_in_subgraph.json", "L8", "subgraphs.work_sg.nodes.nested.type"),
    ("L8_end_in_subgraph.json", "L8", "subgraphs.work_sg.nodes.stop.type"),
    ("L9_unfilled_placeholder.json", "L9", "subgraphs.work_sg.nodes.step.inputs.text"),
    ("W1_version_2.json", "W1", "version"),
    ("W1_version_missing.json", "W1", "version"),
    ("W1_version_string.json", "W1", "version"),
    ("W2_no_start_edge.json", "W2", "edges"),
    ("W3_edge_unknown_target.json", "W3", "edges.1"),
    ("W3_edge_unknown_source.json", "W3", "edges.1"),
    ("W4_unreachable_node.json", "W4", "nodes.orphan"),
    ("W5_no_outgoing.json", "W5", "nodes.idle"),
    ("W6_unknown_source.json", "W6", "conditional_edges.ghost"),
    ("W6_unknown_target.json", "W6", "conditional_edges.work.mapping.ok"),
    ("W7_unknown_subgraph.json", "W7", "nodes.work.ref"),
    ("W8_no_producer.json", "W8", "subgraphs.work_sg.inputs.target"),
    ("W9_no_end_node.json", "W9", "nodes"),
    ("W10_unmapped_exit.json", "W10", "conditional_edges.work.mapping"),
    ("K1_unknown_skill.json", "K1", "nodes.work.ref"),
    ("S1_no_start_edge.json", "S1", "subgraphs.work_sg.edges"),
    ("S2_unreachable_node.json", "S2", "subgraphs.work_sg.nodes.spare"),
    ("S3_streaming_with_edge.json", "S3", "subgraphs.work_sg.nodes.watch"),
    ("S3_streaming_with_conditional.json", "S3", "subgraphs.work_sg.nodes.watch"),
    ("S5_ref_unknown_node.json", "S5", "subgraphs.work_sg.nodes.step.inputs.text"),
    ("S5_ref_bare_in.json", "S5", "subgraphs.work_sg.nodes.step.inputs.text"),
    ("S5_ref_undeclared_input.json", "S5", "subgraphs.work_sg.nodes.step.inputs.text"),
    ("S5_ref_in_list.json", "S5", "subgraphs.work_sg.nodes.step.inputs.text"),
    ("S5_top_ref_unknown_node.json", "S5", "nodes.work.inputs.seed"),
    ("S5_edge_unknown_target.json", "S5", "subgraphs.work_sg.edges.3"),
    ("S5_mapping_unknown_target.json", "S5", "subgraphs.work_sg.conditional_edges.step.mapping.bad"),
    ("S5_conditional_unknown_source.json", "S5", "subgraphs.work_sg.conditional_edges.ghost"),
    ("S6_output_unknown_node.json", "S6", "subgraphs.work_sg.outputs.text"),
    ("S7_empty_success_values.json", "S7", "subgraphs.work_sg.exit.success_values"),
    ("S7_missing_success_values.json", "S7", "subgraphs.work_sg.exit.success_values"),
    ("S8_non_router_without_field.json", "S8", "subgraphs.work_sg.conditional_edges.step.router_field"),
    ("S8_top_subgraph_without_field.json", "S8", "conditional_edges.work.router_field"),
    ("S8_router_with_field.json", "S8", "subgraphs.work_sg.conditional_edges.pick.router_field"),
    ("S9_on_error_is_node.json", "S9", "subgraphs.work_sg.on_error"),
    ("S10_on_error_is_mapping_target.json", "S10", "subgraphs.work_sg.on_error"),
    ("S11_null_field_value_not_noop.json", "S11", "subgraphs.work_sg.exit.success_values.1"),
    ("S11_null_field_value_undeclared.json", "S11", "subgraphs.work_sg.exit.success_values.1"),
    ("S11_field_value_is_node.json", "S11", "subgraphs.work_sg.exit.success_values.0"),
    ("S12_start_entry_reads_producer.json", "S12", "subgraphs.work_sg.nodes.b"),
    ("S12_join_race.json", "S12", "subgraphs.work_sg.nodes.c"),
    ("S13_no_outgoing.json", "S13", "subgraphs.work_sg.nodes.step"),
    ("S14_unknown_input_type.json", "S14", "subgraphs.work_sg.inputs.target"),
    ("T1_unknown_param.json", "T1", "subgraphs.work_sg.nodes.step.inputs"),
    ("T1_missing_required.json", "T1", "subgraphs.work_sg.nodes.step.inputs"),
    ("T1_wrong_literal_type.json", "T1", "subgraphs.work_sg.nodes.step.inputs"),
    ("T1_enum_mismatch.json", "T1", "subgraphs.work_sg.nodes.step.inputs"),
    ("T1_recovery_bad_args.json", "T1", "nodes.done.recovery.0.inputs"),
    ("T2_unregistered_tool.json", "T2", "subgraphs.work_sg.nodes.step.tool"),
    ("T2_unregistered_recovery_tool.json", "T2", "nodes.done.recovery.0.tool"),
    ("R1_missing_script.json", "R1", "subgraphs.work_sg.nodes.step.script"),
    ("R1_escaping_path.json", "R1", "subgraphs.work_sg.nodes.step.script"),
    ("R2_syntax_error.json", "R2", "subgraphs.work_sg.nodes.step.script"),
    ("R3_no_run.json", "R3", "subgraphs.work_sg.nodes.step.script"),
    ("R3_run_wrong_arity.json", "R3", "subgraphs.work_sg.nodes.step.script"),
    ("SK2_no_canonical_script.json", "SK2", "subgraphs.work_sg.skill"),
    ("SK3_unknown_input.json", "SK3", "subgraphs.work_sg.nodes.greet.inputs"),
    ("SK3_missing_required_input.json", "SK3", "subgraphs.work_sg.nodes.greet.inputs"),
    ("SK4_unknown_output_field.json", "SK4", "subgraphs.work_sg.outputs.greeting"),
];

/// Codes that cannot be provoked alone: without an edge out of START nothing inside the subgraph
/// is reachable, so S1 always comes with S2 for every node (as in the Python validator).
const IMPLIED: &[(&str, &[&str])] = &[("S1", &["S2"])];

/// Warning-only codes: the entry must have no error at all and warn with exactly this code.
const WARNINGS: [&str; 1] = ["T2"];

/// Checks that `issue` prints as `CODE path: message` (`CODE (warning) path: message` for a
/// warning), on one line, with the path `<workflow>` only when the file itself is at fault.
fn line_form(issue: &Issue) -> Result<(), String> {
    let line = issue.to_string();
    let fail = |why: &str| Err(format!("{why}: {line:?}"));
    if line.contains('\n') {
        return fail("more than one line");
    }
    let letters = issue.code.bytes().take_while(u8::is_ascii_uppercase).count();
    let code_ok = (1..=2).contains(&letters)
        && issue.code.len() > letters
        && issue.code[letters..].bytes().all(|b| b.is_ascii_digit());
    if !code_ok {
        return fail("code is not one or two letters and a number");
    }
    let tag = if issue.is_error() { "" } else { " (warning)" };
    let Some(rest) = line.strip_prefix(&format!("{}{tag} ", issue.code)) else {
        return fail("does not start with the code");
    };
    let shown = if issue.path.is_empty() { "<workflow>" } else { issue.path.as_str() };
    let Some(message) = rest.strip_prefix(shown).and_then(|m| m.strip_prefix(": ")) else {
        return fail("the path is not followed by ': '");
    };
    if message.trim().is_empty() {
        return fail("empty message");
    }
    Ok(())
}

fn codes<'a>(issues: impl Iterator<Item = &'a Issue>) -> BTreeSet<&'static str> {
    issues.map(|i| i.code).collect()
}

/// Why the entry does not report exactly its code, if it does not.
fn case_problem(file: &str, code: &str, path: &str, issues: &Issues) -> Option<String> {
    let errors = codes(issues.errors());
    let warnings = codes(issues.warnings());
    let (got, want): (BTreeSet<&str>, BTreeSet<&str>) = if WARNINGS.contains(&code) {
        if !errors.is_empty() {
            return Some(format!("{file}: expected no errors, got {errors:?}\n{issues}"));
        }
        (warnings, BTreeSet::from([code]))
    } else {
        let implied = IMPLIED.iter().find(|(c, _)| *c == code).map(|(_, also)| *also).unwrap_or(&[]);
        (errors, std::iter::once(code).chain(implied.iter().copied()).collect())
    };
    if got != want {
        return Some(format!("{file}: expected codes {want:?}, got {got:?}\n{issues}"));
    }
    if !issues.0.iter().any(|i| i.code == code && i.path == path) {
        return Some(format!("{file}: no {code} issue at path '{path}'\n{issues}"));
    }
    for issue in &issues.0 {
        if let Err(e) = line_form(issue) {
            return Some(format!("{file}: {e}"));
        }
        if !path.is_empty() && issue.path.is_empty() {
            return Some(format!("{file}: a field is at fault but the issue has no path: {issue}"));
        }
    }
    None
}

#[test]
fn every_corpus_entry_reports_exactly_its_code() {
    let registry = registry();
    let skills = skills();
    let dir = corpus().join("invalid");
    let problems: Vec<String> = CASES
        .iter()
        .filter_map(|(file, code, path)| {
            let issues = check_file(&dir.join(file), context(&registry, &skills));
            case_problem(file, code, path, &issues)
        })
        .collect();
    assert!(problems.is_empty(), "{} of {} entries failed:\n\n{}", problems.len(), CASES.len(), problems.join("\n\n"));
}

#[test]
fn the_corpus_covers_every_code_and_lists_every_file() {
    let dir = corpus().join("invalid");
    let on_disk: BTreeSet<String> = std::fs::read_dir(&dir)
        .expect("read tests/validation/invalid")
        .map(|e| e.expect("dir entry"))
        .filter(|e| e.path().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    let listed: BTreeSet<String> = CASES.iter().map(|(f, _, _)| f.to_string()).collect();
    assert_eq!(on_disk, listed, "every file in invalid/ is listed in CASES and vice versa");
    assert_eq!(listed.len(), CASES.len(), "no file is listed twice");
    for (file, code, _) in CASES {
        assert!(file.starts_with(&format!("{code}_")), "{file} is named after its code {code}");
    }
    let covered: BTreeSet<&str> = CASES.iter().map(|(_, c, _)| *c).collect();
    let all: BTreeSet<&str> = ALL_CODES.into_iter().collect();
    assert_eq!(covered, all, "every rule code has a corpus entry");
}

fn valid_dirs() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(corpus().join("valid"))
        .expect("read tests/validation/valid")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    dirs
}

#[test]
fn valid_workflows_have_no_issues_in_json_and_yaml() {
    let registry = registry();
    let skills = skills();
    let dirs = valid_dirs();
    assert_eq!(dirs.len(), 4, "minimal plus the spec's three examples: {dirs:?}");
    for dir in dirs {
        let mut sources = Vec::new();
        for name in ["workflow.json", "workflow.yaml"] {
            let file = dir.join(name);
            let wf: Workflow =
                load_path(&file, &IndexMap::new()).unwrap_or_else(|e| panic!("{}:\n{e}", file.display()));
            let issues = validate(&wf, context(&registry, &skills));
            assert!(issues.0.is_empty(), "{}: expected no issues (not even warnings):\n{issues}", file.display());
            let bare = validate(&wf, ValidationContext::default());
            assert!(!bare.has_errors(), "{}: without a registry:\n{bare}", file.display());
            sources.push(wf.source);
        }
        assert_eq!(sources[0], sources[1], "{}: workflow.json and workflow.yaml differ", dir.display());
        // A directory argument picks workflow.json.
        assert!(load_path(&dir, &IndexMap::new()).is_ok(), "{}", dir.display());
    }
}

#[test]
fn without_a_registry_unregistered_tools_are_not_reported() {
    let dir = corpus().join("invalid");
    for file in ["T1_unknown_param.json", "T2_unregistered_tool.json"] {
        let issues = check_file(&dir.join(file), ValidationContext::default());
        assert!(issues.0.is_empty(), "{file}: tool checks need a registry:\n{issues}");
    }
}

/// The minimal workflow of the corpus, as JSON.
fn minimal() -> J {
    let text = std::fs::read_to_string(corpus().join("valid/minimal/workflow.json")).expect("read minimal");
    serde_json::from_str(&text).expect("minimal is JSON")
}

#[test]
fn five_validator_problems_are_all_reported() {
    let mut wf = minimal();
    // W3: an edge to an undeclared node.
    wf["edges"].as_array_mut().expect("edges").push(json!(["work", "ghost"]));
    let sg = &mut wf["subgraphs"]["work_sg"];
    // S5: a ref to an undeclared node.
    sg["nodes"]["step"]["inputs"]["text"] = json!({"$ref": "nobody.text"});
    // S9: on_error is a node name.
    sg["on_error"] = json!("ok");
    // S14: an unknown input type (bound to an output of the same name, so W8 holds).
    sg["inputs"] = json!({"target": "Pose6D"});
    sg["outputs"] = json!({"target": {"$ref": "step"}});
    // T1: a tool node missing a required parameter.
    sg["nodes"]["move"] = json!({"type": "tool", "tool": "test.move", "inputs": {"speed": 1.0}});
    sg["edges"].as_array_mut().expect("edges").push(json!(["step", "move"]));
    sg["edges"].as_array_mut().expect("edges").push(json!(["move", "END"]));

    let registry = registry();
    let skills = skills();
    let issues = check_text(&wf.to_string(), false, &corpus(), context(&registry, &skills));
    let got = codes(issues.errors());
    assert_eq!(got, BTreeSet::from(["W3", "S5", "S9", "S14", "T1"]), "\n{issues}");
    for issue in &issues.0 {
        line_form(issue).expect("line form");
        assert!(!issue.path.is_empty(), "{issue}");
    }
}

#[test]
fn every_loader_problem_is_reported_not_just_the_first() {
    let mut wf = minimal();
    wf["version"] = json!(2); // W1
    wf["metadata"] = json!({}); // L2
    let sg = &mut wf["subgraphs"]["work_sg"];
    sg["nodes"]["step"].as_object_mut().expect("step").remove("tool"); // L3
    sg["exit"] = json!({"router_field": null, "values": ["ok"]}); // L5
    sg["nodes"]["a.b"] = json!({"type": "noop"}); // L6
    sg["nodes"]["ok"]["streaming"] = json!(true); // L7
    sg["nodes"]["inner"] = json!({"type": "end", "status": "success"}); // L8

    let err = load_text(&wf.to_string(), false, corpus(), &IndexMap::new()).expect_err("the loader refuses it");
    let got = codes(err.errors());
    assert_eq!(got, BTreeSet::from(["W1", "L2", "L3", "L5", "L6", "L7", "L8"]), "\n{err}");
    assert_eq!(err.0.len(), 7, "one issue per problem:\n{err}");
    for issue in &err.0 {
        line_form(issue).expect("line form");
        assert!(!issue.path.is_empty(), "{issue}");
    }
}

#[test]
fn placeholders_filled_with_set_values_load() {
    let text = std::fs::read_to_string(corpus().join("invalid/L9_unfilled_placeholder.json")).expect("read L9");
    let values: IndexMap<String, String> = [("greeting".to_string(), "hi".to_string())].into_iter().collect();
    let wf = load_text(&text, false, corpus(), &values).expect("filled placeholders load");
    let registry = registry();
    let issues = validate(&wf, context(&registry, &skills()));
    assert!(issues.0.is_empty(), "\n{issues}");
}

#[test]
fn a_missing_file_or_an_empty_directory_is_l1() {
    let empty = tempfile::tempdir().expect("tempdir");
    for path in [empty.path().to_path_buf(), empty.path().join("nope.json")] {
        let err = load_path(&path, &IndexMap::new()).expect_err("nothing to load");
        assert_eq!(codes(err.0.iter()), BTreeSet::from(["L1"]), "{}: {err}", path.display());
        line_form(&err.0[0]).expect("line form");
    }
}

/// Known gap, reported and left to script.rs: `check_script` compiles with `Engine::new_raw()`
/// and its default expression-depth limits, while the runtime engine allows `(128, 64)`. So R2
/// rejects a script the runtime runs, and the executor then refuses the workflow.
#[test]
fn r2_accepts_every_script_the_runtime_compiles() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::create_dir(dir.path().join("scripts")).expect("mkdir");
    let nested = format!("{}1{}", "(".repeat(20), ")".repeat(20));
    let script = format!("fn run(ctx, inputs) {{\n    #{{ x: {nested} }}\n}}\n");
    std::fs::write(dir.path().join("scripts/deep.rhai"), script).expect("write script");
    // The runtime compiles and runs it ...
    let rt = tokio::runtime::Runtime::new().expect("tokio runtime");
    let scripts = gap_executor::script::ScriptRuntime::new(Default::default());
    let ctx = gap_core::ToolContext::new("step", Arc::new(ToolRegistry::new()), gap_core::CancellationToken::new());
    let out = scripts.run_blocking(
        &dir.path().join("scripts/deep.rhai"),
        "deep",
        ctx,
        Default::default(),
        rt.handle().clone(),
    );
    assert!(out.is_ok(), "the runtime rejects it too: {:?}", out.err().map(|e| e.to_string()));
    // ... so validation must accept it.
    let mut wf = minimal();
    wf["subgraphs"]["work_sg"]["nodes"]["step"] = json!({"type": "script", "script": "scripts/deep.rhai"});
    let registry = registry();
    let issues = check_text(&wf.to_string(), false, dir.path(), context(&registry, &skills()));
    assert!(issues.0.is_empty(), "\n{issues}");
}

/// Property test: no text, however mangled, makes `load_text` or `validate` panic.
mod no_panics {
    use super::*;
    use proptest::prelude::*;
    use proptest::sample::Index;

    #[derive(Clone, Debug, PartialEq)]
    enum Seg {
        Key(String),
        At(usize),
    }

    /// The JSON documents the mutations start from, with the directory their scripts live in.
    fn seeds() -> &'static [(PathBuf, J)] {
        static SEEDS: std::sync::LazyLock<Vec<(PathBuf, J)>> = std::sync::LazyLock::new(|| {
            valid_dirs()
                .into_iter()
                .map(|dir| {
                    let text = std::fs::read_to_string(dir.join("workflow.json")).expect("read seed");
                    (dir, serde_json::from_str(&text).expect("seed is JSON"))
                })
                .collect()
        });
        &SEEDS
    }

    fn all_paths(j: &J, at: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
        out.push(at.clone());
        match j {
            J::Object(m) => {
                for (k, v) in m {
                    at.push(Seg::Key(k.clone()));
                    all_paths(v, at, out);
                    at.pop();
                }
            }
            J::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    at.push(Seg::At(i));
                    all_paths(v, at, out);
                    at.pop();
                }
            }
            _ => {}
        }
    }

    fn get<'a>(j: &'a J, path: &[Seg]) -> Option<&'a J> {
        path.iter().try_fold(j, |j, seg| match seg {
            Seg::Key(k) => j.get(k.as_str()),
            Seg::At(i) => j.get(*i),
        })
    }

    fn get_mut<'a>(j: &'a mut J, path: &[Seg]) -> Option<&'a mut J> {
        path.iter().try_fold(j, |j, seg| match seg {
            Seg::Key(k) => j.get_mut(k.as_str()),
            Seg::At(i) => j.get_mut(*i),
        })
    }

    /// Paths of object members whose parent key is `nodes` (node definitions).
    fn is_node(path: &[Seg]) -> bool {
        path.len() >= 2 && path[path.len() - 2] == Seg::Key("nodes".into()) && matches!(path.last(), Some(Seg::Key(_)))
    }

    #[derive(Clone, Debug)]
    enum Mutation {
        /// Removes a member or an element.
        Drop(Index),
        /// Moves a member to another key.
        RenameKey(Index, String),
        /// Replaces any value (the root included) with a value of another shape.
        Retype(Index, J),
        /// Sets a node's `type`.
        SwapNodeType(Index, String),
        /// Points a `$ref` somewhere random.
        Reref(Index, String),
        /// Renames a node.
        RenameNode(Index, String),
        /// Sets a string anywhere (edge endpoints, mapping targets, `ref`, `script`...).
        Restring(Index, String),
    }

    fn pick<'a>(paths: &'a [Vec<Seg>], idx: &Index, keep: impl Fn(&[Seg]) -> bool) -> Option<&'a [Seg]> {
        let candidates: Vec<&Vec<Seg>> = paths.iter().filter(|p| keep(p)).collect();
        (!candidates.is_empty()).then(|| candidates[idx.index(candidates.len())].as_slice())
    }

    fn rename(j: &mut J, path: &[Seg], new: &str) {
        let Some((Seg::Key(old), parent)) = path.split_last() else { return };
        if let Some(J::Object(m)) = get_mut(j, parent)
            && let Some(v) = m.remove(old)
        {
            m.insert(new.to_string(), v);
        }
    }

    fn apply(j: &mut J, m: &Mutation) {
        let mut paths = Vec::new();
        all_paths(j, &mut Vec::new(), &mut paths);
        match m {
            Mutation::Drop(idx) => {
                if let Some((last, parent)) = pick(&paths, idx, |p| !p.is_empty()).and_then(<[Seg]>::split_last) {
                    match (get_mut(j, parent), last) {
                        (Some(J::Object(o)), Seg::Key(k)) => {
                            o.remove(k);
                        }
                        (Some(J::Array(a)), Seg::At(i)) if *i < a.len() => {
                            a.remove(*i);
                        }
                        _ => {}
                    }
                }
            }
            Mutation::RenameKey(idx, new) => {
                if let Some(p) = pick(&paths, idx, |p| matches!(p.last(), Some(Seg::Key(_)))) {
                    rename(j, p, new);
                }
            }
            Mutation::Retype(idx, value) => {
                if let Some(p) = pick(&paths, idx, |_| true)
                    && let Some(slot) = get_mut(j, p)
                {
                    *slot = value.clone();
                }
            }
            Mutation::SwapNodeType(idx, ty) => {
                if let Some(p) = pick(&paths, idx, is_node)
                    && let Some(J::Object(node)) = get_mut(j, p)
                {
                    node.insert("type".into(), J::String(ty.clone()));
                }
            }
            Mutation::Reref(idx, target) => {
                if let Some(p) = pick(&paths, idx, |p| p.last() == Some(&Seg::Key("$ref".into())))
                    && let Some(slot) = get_mut(j, p)
                {
                    *slot = J::String(target.clone());
                }
            }
            Mutation::RenameNode(idx, new) => {
                if let Some(p) = pick(&paths, idx, is_node) {
                    rename(j, p, new);
                }
            }
            Mutation::Restring(idx, s) => {
                let strings: Vec<Vec<Seg>> =
                    paths.iter().filter(|p| get(j, p).is_some_and(J::is_string)).cloned().collect();
                if let Some(p) = pick(&strings, idx, |_| true)
                    && let Some(slot) = get_mut(j, p)
                {
                    *slot = J::String(s.clone());
                }
            }
        }
    }

    /// How the mutated document becomes text.
    #[derive(Clone, Debug)]
    enum Text {
        Json,
        /// JSON cut after a fraction of its bytes.
        TruncatedJson(Index),
        /// JSON with the first member of some object written twice (`{"a": x, "a": 1, ...}`).
        DuplicateKey(Index, J),
        Yaml,
        TruncatedYaml(Index),
    }

    fn truncate(text: &str, idx: &Index) -> String {
        let mut cut = idx.index(text.len() + 1);
        while !text.is_char_boundary(cut) {
            cut -= 1;
        }
        text[..cut].to_string()
    }

    /// Writes `j` as JSON text, repeating the first key of the object at `target` with `extra`.
    fn write_with_duplicate(j: &J, at: &mut Vec<Seg>, target: &[Seg], extra: &J, out: &mut String) {
        match j {
            J::Object(m) => {
                out.push('{');
                let mut first = true;
                let mut sep = |out: &mut String| {
                    if !std::mem::take(&mut first) {
                        out.push(',');
                    }
                };
                if at.as_slice() == target
                    && let Some(k) = m.keys().next()
                {
                    sep(out);
                    out.push_str(&format!("{}:{extra}", J::String(k.clone())));
                }
                for (k, v) in m {
                    sep(out);
                    out.push_str(&format!("{}:", J::String(k.clone())));
                    at.push(Seg::Key(k.clone()));
                    write_with_duplicate(v, at, target, extra, out);
                    at.pop();
                }
                out.push('}');
            }
            J::Array(a) => {
                out.push('[');
                for (i, v) in a.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    at.push(Seg::At(i));
                    write_with_duplicate(v, at, target, extra, out);
                    at.pop();
                }
                out.push(']');
            }
            other => out.push_str(&other.to_string()),
        }
    }

    fn render(j: &J, how: &Text) -> (String, bool) {
        let json = || serde_json::to_string(j).expect("serialize JSON");
        let yaml = || serde_yaml_ng::to_string(j).expect("serialize YAML");
        match how {
            Text::Json => (json(), false),
            Text::TruncatedJson(idx) => (truncate(&json(), idx), false),
            Text::DuplicateKey(idx, extra) => {
                let mut paths = Vec::new();
                all_paths(j, &mut Vec::new(), &mut paths);
                let objects: Vec<Vec<Seg>> =
                    paths.into_iter().filter(|p| get(j, p).is_some_and(J::is_object)).collect();
                let target = pick(&objects, idx, |_| true).map(<[Seg]>::to_vec).unwrap_or_default();
                let mut out = String::new();
                write_with_duplicate(j, &mut Vec::new(), &target, extra, &mut out);
                (out, false)
            }
            Text::Yaml => (yaml(), true),
            Text::TruncatedYaml(idx) => (truncate(&yaml(), idx), true),
        }
    }

    /// Names and paths that exercise the reserved-name, ref-grammar and placeholder code.
    fn word() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("START".to_string()),
            Just("END".to_string()),
            Just("in".to_string()),
            Just(String::new()),
            Just("in.observation_stream".to_string()),
            Just("in.".to_string()),
            Just(".".to_string()),
            Just("a..b".to_string()),
            Just("frame.cameras.-1.name".to_string()),
            Just("x.99999999999999999999".to_string()),
            Just("{{x}}".to_string()),
            Just("{{missing}}".to_string()),
            Just("scripts/../workflow.json".to_string()),
            "[a-z_]{1,8}",
            "[a-zA-Z0-9_.#{} -]{0,16}",
            "\\PC{0,8}",
        ]
    }

    fn node_type() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("tool"),
            Just("script"),
            Just("router"),
            Just("subgraph"),
            Just("noop"),
            Just("end"),
            Just("service"),
            Just("skill"),
            Just("policy"),
            Just("bogus"),
        ]
        .prop_map(str::to_string)
    }

    fn value() -> impl Strategy<Value = J> {
        let leaf = prop_oneof![
            Just(J::Null),
            any::<bool>().prop_map(J::Bool),
            any::<i64>().prop_map(J::from),
            (-1e6f64..1e6).prop_map(J::from),
            word().prop_map(J::String),
        ];
        leaf.prop_recursive(2, 8, 3, |inner| {
            prop_oneof![
                prop::collection::vec(inner.clone(), 0..3).prop_map(J::Array),
                prop::collection::vec((word(), inner), 0..3).prop_map(|kv| J::Object(kv.into_iter().collect())),
                word().prop_map(|r| json!({"$ref": r})),
            ]
        })
    }

    fn mutation() -> impl Strategy<Value = Mutation> {
        prop_oneof![
            1 => any::<Index>().prop_map(Mutation::Drop),
            1 => (any::<Index>(), word()).prop_map(|(i, s)| Mutation::RenameKey(i, s)),
            1 => (any::<Index>(), value()).prop_map(|(i, v)| Mutation::Retype(i, v)),
            1 => (any::<Index>(), node_type()).prop_map(|(i, t)| Mutation::SwapNodeType(i, t)),
            2 => (any::<Index>(), word()).prop_map(|(i, s)| Mutation::Reref(i, s)),
            1 => (any::<Index>(), word()).prop_map(|(i, s)| Mutation::RenameNode(i, s)),
            3 => (any::<Index>(), word()).prop_map(|(i, s)| Mutation::Restring(i, s)),
        ]
    }

    fn text() -> impl Strategy<Value = Text> {
        prop_oneof![
            3 => Just(Text::Json),
            1 => any::<Index>().prop_map(Text::TruncatedJson),
            1 => (any::<Index>(), value()).prop_map(|(i, v)| Text::DuplicateKey(i, v)),
            1 => Just(Text::Yaml),
            1 => any::<Index>().prop_map(Text::TruncatedYaml),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn load_and_validate_never_panic(
            seed in any::<Index>(),
            mutations in prop::collection::vec(mutation(), 1..4),
            how in text(),
        ) {
            let seeds = seeds();
            let (dir, doc) = &seeds[seed.index(seeds.len())];
            let mut doc = doc.clone();
            for m in &mutations {
                apply(&mut doc, m);
            }
            let (text, is_yaml) = render(&doc, &how);
            let values: IndexMap<String, String> = [("x".to_string(), "3".to_string())].into_iter().collect();
            let registry = registry();
            let issues = match load_text(&text, is_yaml, dir.clone(), &values) {
                Ok(wf) => {
                    validate(&wf, ValidationContext::default());
                    validate(&wf, context(&registry, &skills()))
                }
                Err(issues) => issues,
            };
            for issue in &issues.0 {
                // Every finding still prints on one line as `CODE path: message`.
                let form = line_form(issue);
                prop_assert!(form.is_ok(), "{:?}", form);
            }
            // The mutated document through the other entry point too.
            let _ = gap_executor::workflow::load_value(doc, dir.clone());
        }
    }
}
