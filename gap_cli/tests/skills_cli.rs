//! `gap skills`, `gap tools` and `gap check` through the binary, on the shipped registry and on
//! temporary ones. The user registry file and `GAP_SKILLS_PATH` are isolated per test.

use std::path::Path;
use std::process::{Command, Output};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

/// Runs `gap ARGS` from the repository root with no user registries.
fn gap(args: &[&str]) -> (Output, String, String) {
    let home = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_gap"))
        .args(args)
        .current_dir(repo())
        .env_remove("GAP_SKILLS_PATH")
        .env("XDG_CONFIG_HOME", home.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    (out, stdout, stderr)
}

fn bundle(root: &Path, kind: &str, name: &str, front: &str) {
    let dir = root.join(kind).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("SKILL.md"), format!("---\nname: {name}\n{front}---\nBody.\n")).unwrap();
}

const SHIPPED: [&str; 5] =
    ["perceiving-objects", "perceiving-next-item", "grasping-top-down", "transporting-objects", "placing-in-container"];

#[test]
fn skills_list_shows_the_shipped_bundles() {
    let (out, stdout, stderr) = gap(&["skills", "list"]);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(stdout.starts_with("NAME"), "{stdout}");
    for name in SHIPPED {
        let line = stdout.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("{name} missing:\n{stdout}"));
        assert!(line.contains(" skill ") && line.trim_end().ends_with("shipped"), "{line}");
    }
}

#[test]
fn skills_list_with_an_empty_registry_fails() {
    let empty = tempfile::tempdir().unwrap();
    let (out, _, stderr) = gap(&["skills", "list", "--skills", empty.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr.contains("no bundles found"), "{stderr}");
}

#[test]
fn skills_show_prints_the_contract() {
    let (out, stdout, stderr) = gap(&["skills", "show", "grasping-top-down"]);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    for part in ["kind: skill", "grasped:", "missed:", "target_obb: OrientedBoundingBox", "skill:grasping-top-down"] {
        assert!(stdout.contains(part), "{part} missing:\n{stdout}");
    }
    let (out, _, stderr) = gap(&["skills", "show", "grasping-top-dwn"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr.contains("did you mean 'grasping-top-down'"), "{stderr}");
}

#[test]
fn skills_check_passes_shipped_and_fails_broken_bundles() {
    let (out, stdout, stderr) = gap(&["skills", "check"]);
    assert_eq!(out.status.code(), Some(0), "{stdout}{stderr}");
    assert!(!stdout.contains("FAIL") && !stdout.contains("WARN"), "{stdout}");
    assert_eq!(stdout.lines().filter(|l| l.starts_with("ok ")).count(), SHIPPED.len(), "{stdout}");

    let reg = tempfile::tempdir().unwrap();
    bundle(reg.path(), "tools", "good-tool", "description: Fine. Use when testing.\n");
    bundle(reg.path(), "tools", "bad-tool", "description: Bad. Use when testing.\ngap: {requires: {gpus: true}}\n");
    bundle(reg.path(), "skills", "no-graph", "description: Lacks a subgraph. Use when testing.\n");
    let (out, stdout, _) = gap(&["skills", "check", "--skills", reg.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    let fail = stdout.lines().find(|l| l.starts_with("FAIL bad-tool")).unwrap_or_else(|| panic!("{stdout}"));
    assert!(fail.contains("SKILL.md") && fail.contains("key 'gap.requires.gpus'"), "{fail}");
    assert!(stdout.lines().any(|l| l.starts_with("FAIL no-graph") && l.contains("subgraph.json")), "{stdout}");
    assert!(stdout.lines().any(|l| l.starts_with("ok   good-tool")), "{stdout}");
}

#[test]
fn tools_list_and_show_cover_the_simulator() {
    let (out, stdout, stderr) = gap(&["tools", "list"]);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let line = stdout.lines().find(|l| l.starts_with("robot.go_to_pose ")).unwrap_or_else(|| panic!("{stdout}"));
    assert!(line.contains("sim_step") && line.contains("connector 'sim'"), "{line}");
    assert!(stdout.lines().any(|l| l.starts_with("perception.locate_object") && l.contains("perception")), "{stdout}");

    let (out, stdout, stderr) = gap(&["tools", "show", "robot.go_to_pose"]);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["input_schema"]["required"][0], "pose", "{json}");
    let (out, _, stderr) = gap(&["tools", "show", "robot.go_to_pos"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr.contains("did you mean 'robot.go_to_pose'"), "{stderr}");
}

#[test]
fn tools_list_includes_bundle_catalog_entries() {
    let reg = tempfile::tempdir().unwrap();
    bundle(
        reg.path(),
        "tools",
        "geometry",
        "description: Boxes. Use when testing.\nmetadata: {tags: [geometry]}\ngap:\n  tools:\n    - geometry.fit_obb: Fits a box.\n",
    );
    let (out, stdout, stderr) = gap(&["tools", "list", "--no-sim", "--skills", reg.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let line = stdout.lines().find(|l| l.starts_with("geometry.fit_obb")).unwrap_or_else(|| panic!("{stdout}"));
    assert!(line.contains("geometry") && line.contains("bundle 'geometry'"), "{line}");
}

#[test]
fn check_explains_what_cannot_run_here() {
    let (out, stdout, stderr) = gap(&["check"]);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    for name in SHIPPED {
        let line = stdout.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("{name}:\n{stdout}"));
        assert!(line.contains(" yes"), "{line}");
    }
    let reg = tempfile::tempdir().unwrap();
    bundle(
        reg.path(),
        "tools",
        "vlm",
        "description: Asks. Use when testing.\ngap:\n  requires: {env_any: [GAP_TEST_UNSET_KEY_A, GAP_TEST_UNSET_KEY_B]}\n",
    );
    let (out, stdout, _) = gap(&["check", "--skills", reg.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0));
    let line = stdout.lines().find(|l| l.starts_with("vlm")).unwrap_or_else(|| panic!("{stdout}"));
    assert!(line.contains(" no ") && line.contains("set one of GAP_TEST_UNSET_KEY_A, GAP_TEST_UNSET_KEY_B"), "{line}");
}

#[test]
fn a_skill_reference_to_a_missing_skill_is_k1() {
    let wf = tempfile::tempdir().unwrap();
    std::fs::write(
        wf.path().join("workflow.json"),
        r#"{"version": 3,
            "nodes": {"g": {"type": "subgraph", "ref": "skill:grasping-sideways"}, "done": {"type": "end", "status": "success"}},
            "edges": [["START", "g"]],
            "conditional_edges": {"g": {"router_field": "exit", "mapping": {"grasped": "done"}}}}"#,
    )
    .unwrap();
    let (out, _, stderr) = gap(&["run", wf.path().to_str().unwrap(), "--validate-only"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr.lines().any(|l| l.starts_with("K1 nodes.g.ref: skill 'grasping-sideways' is not in any registry")),
        "{stderr}"
    );
}
