//! The main job end to end: the example graph on the embedded simulator, through the binaries.

use std::path::Path;
use std::process::Command;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

#[test]
fn example_pick_place_succeeds_through_gap_run() {
    let out_dir = tempfile::tempdir().unwrap();
    let trace = out_dir.path().join("trace");
    let out = Command::new(env!("CARGO_BIN_EXE_gap"))
        .args([
            "run",
            "examples/pick_place",
            "--sim",
            "tabletop/pick_place/3:7",
            "--json",
            "-q",
            "--checkpoints",
            "raise",
        ])
        .arg("--trace-dir")
        .arg(&trace)
        .current_dir(repo())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let last = String::from_utf8_lossy(&out.stdout).lines().last().unwrap_or_default().to_string();
    let result: serde_json::Value = serde_json::from_str(&last).unwrap();
    assert_eq!(result["task_check"]["task_completed"], true, "{result}");
    let passed: Vec<bool> =
        result["checkpoint_results"].as_array().unwrap().iter().map(|c| c["passed"].as_bool().unwrap()).collect();
    assert!(!passed.is_empty() && passed.iter().all(|p| *p));
    assert!(trace.join("node_data/verify.snapshot/assets/output_cameras_agentview_rgb.png").is_file());
    // The scripts of the skills the graph used are part of the trace.
    assert!(trace.join("skills/grasping-top-down/scripts/plan_grasp.rhai").is_file());
}

#[test]
fn sweep_reports_success_rate_and_writes_a_summary() {
    let out_dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_gap"))
        .args(["sweep", "examples/pick_place", "--sim", "tabletop/posvar", "--seeds", "2", "--workers", "2", "--out"])
        .arg(out_dir.path())
        .current_dir(repo())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("success 2/2 = 100.0% (sim.check_success)"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.path().join("sweep_summary.json")).unwrap()).unwrap();
    assert_eq!(summary["summary"]["trials"], 2);
    assert_eq!(summary["trials"][0]["seed"], 1);
    assert!(out_dir.path().join("seed_001/dag_trace.json").is_file());
}

#[test]
fn bad_sim_spec_is_one_readable_line() {
    let out = Command::new(env!("CARGO_BIN_EXE_gap"))
        .args(["run", "examples/pick_place", "--sim", "tabletop/juggling", "--no-trace"])
        .current_dir(repo())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.lines().any(|l| l.starts_with("error: --sim tabletop/juggling:") && l.contains("tabletop/pick_place")),
        "{stderr}"
    );
}

/// `gap run` registers the in-process `geometry` tools of the shipped registry: a graph fits a
/// box to the points `perception.locate_object` measured and plans grasps on it.
#[test]
fn a_graph_on_the_simulator_calls_the_in_process_geometry_tools() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("workflow.json"),
        r#"{
  "version": 3,
  "meta": {"name": "measure_ketchup"},
  "nodes": {
    "measure": {"type": "subgraph", "ref": "measure_sg"},
    "done": {"type": "end", "status": "success"},
    "failed": {"type": "end", "status": "failure"}
  },
  "edges": [["START", "measure"]],
  "conditional_edges": {"measure": {"router_field": "exit", "mapping": {"measured": "done", "failed": "failed"}}},
  "subgraphs": {
    "measure_sg": {
      "skill": "generic",
      "outputs": {"obb": {"$ref": "fit.obb"}, "located": {"$ref": "locate.obb"}, "grasp": {"$ref": "grasp.candidates.0"}},
      "nodes": {
        "locate": {"type": "tool", "tool": "perception.locate_object", "inputs": {"object": "ketchup"}},
        "fit": {"type": "tool", "tool": "geometry.points_to_obb", "inputs": {"points": {"$ref": "locate.points"}, "upright": true}},
        "grasp": {"type": "tool", "tool": "geometry.grasp_candidates", "inputs": {"obb": {"$ref": "fit.obb"}}},
        "measured": {"type": "noop"}
      },
      "edges": [["START", "locate"], ["locate", "fit"], ["fit", "grasp"], ["grasp", "measured"], ["measured", "END"]],
      "exit": {"router_field": null, "success_values": ["measured"]},
      "on_error": "failed"
    }
  }
}"#,
    )
    .unwrap();
    let home = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_gap"))
        .arg("run")
        .arg(dir.path())
        .args(["--sim", "tabletop/pick_place/0:0", "--json", "-q", "--no-trace"])
        .current_dir(repo())
        .env_remove("GAP_SKILLS_PATH")
        .env("XDG_CONFIG_HOME", home.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let result: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or_default()).unwrap();
    let outputs = &result["outputs"]["measure_sg"];
    let (fit, located) = (&outputs["obb"], &outputs["located"]);
    for axis in ["x", "y"] {
        let d = fit["center"][axis].as_f64().unwrap() - located["center"][axis].as_f64().unwrap();
        assert!(d.abs() < 0.005, "{axis}: {result}");
        let e = fit["extent"][axis].as_f64().unwrap() - located["extent"][axis].as_f64().unwrap();
        assert!(e.abs() < 0.005, "{axis}: {result}");
    }
    let width = outputs["grasp"]["width"].as_f64().unwrap();
    assert!(width > 0.0 && width <= 0.08, "{result}");
}
