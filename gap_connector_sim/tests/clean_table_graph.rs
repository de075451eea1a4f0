//! `tabletop/clean_table` and the graphs that use it: `examples/clean_table` (the loop perceive
//! next item → grasp → transport → place, until nothing is left) and `examples/parallel_perceive`
//! (locating every object at once with a router's Send fan-out).

use std::path::{Path, PathBuf};

use gap_connector_sim::{RenderRequest, Sim, SimConfig};

use gap_core::Value;
use serde_json::json;

use crate::common;
use crate::graph_run::run_trial;
use crate::rig::{Rig, at, num};

const FAMILY: &str = "tabletop/clean_table";

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples").join(name)
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime")
}

fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("json")
}

/// Same task and seed give the same state and image; the task names three targets, all resting
/// on the table; a ground-truth script that puts them in the basket one by one completes the task
/// only with the third.
#[test]
fn clean_table_family_is_deterministic_and_solvable() {
    let mut a = Sim::new(SimConfig::default()).expect("sim");
    let mut b = Sim::new(SimConfig::default()).expect("sim");
    for (task, seed) in [(2, 3), (7, 8)] {
        a.reset(FAMILY, task, seed).expect("reset");
        b.reset(FAMILY, task, seed).expect("reset");
        assert_eq!(a.qpos(), b.qpos(), "{task}:{seed}");
        let (ra, rb) =
            (a.render("agentview", RenderRequest::default()), b.render("agentview", RenderRequest::default()));
        assert_eq!(ra.expect("render").rgb, rb.expect("render").rgb, "{task}:{seed}");
        b.reset(FAMILY, task, seed + 1).expect("reset");
        assert_ne!(a.qpos(), b.qpos(), "another seed, the same layout");
    }

    let task = a.reset(FAMILY, 4, 11).expect("reset").clone();
    assert_eq!(task.instruction, "put every object on the table into the basket");
    assert_eq!(task.targets.len(), 3);
    let snap = a.world_snapshot();
    for name in &task.targets {
        let body = snap.body(name).expect("body");
        assert!(body.speed() < 0.02 && body.aabb.min[2].abs() < 0.01, "{name} is not resting on the table");
    }
    // One drop spot per object, far enough apart that no two footprints can touch.
    let spots = [[-0.055, -0.05], [0.055, -0.05], [0.0, 0.055]];
    let mut log = Vec::new();
    for (k, (name, spot)) in task.targets.iter().zip(spots).enumerate() {
        a.go_home().expect("home");
        let trial = common::pick_and_place_at(&mut a, name, spot).expect("scripted pick and place");
        let inside: Vec<bool> = task.targets.iter().map(|t| a.is_in_basket(t).expect("body")).collect();
        log.push(format!("{name}: {trial:?}, in the basket: {inside:?}"));
        let s = a.check_success().expect("check");
        assert_eq!(s.targets, 3);
        assert_eq!(s.targets_in_basket, k + 1, "{}", log.join("\n"));
        assert_eq!(s.task_completed, k == 2, "{}", log.join("\n"));
    }
}

/// `sim.get_task` names the three objects and the basket (no single `target`); `sim.check_success`
/// counts the targets already in the basket.
#[test]
fn clean_table_task_lists_every_target() {
    let rig = Rig::new("tabletop/clean_table/1:4");
    let task = rig.ok("sim.get_task", json!({}));
    assert_eq!(at(&task, "instruction").as_str(), Some("put every object on the table into the basket"));
    assert_eq!(at(&task, "container").as_str(), Some("basket"));
    assert!(task.get("target").is_none(), "{task:?}");
    let targets: Vec<&str> = at(&task, "targets").as_list().expect("list").iter().filter_map(Value::as_str).collect();
    assert_eq!(targets, ["cream_cheese", "butter", "tomato_sauce"]);
    let s = rig.ok("sim.check_success", json!({}));
    assert_eq!(at(&s, "task_completed"), &Value::Bool(false));
    assert_eq!((num(&s, "targets_in_basket"), num(&s, "targets")), (0.0, 3.0));
    // The single-object families list their one target too.
    let single = Rig::new("tabletop/posvar/2:1");
    let task = single.ok("sim.get_task", json!({}));
    assert_eq!(at(&task, "target").as_str(), Some("ketchup"));
    assert_eq!(at(&task, "targets.0").as_str(), Some("ketchup"));
}

/// One seed of `examples/clean_table` clears the table: the loop runs three rounds, the run
/// reaches its success end node and `sim.check_success` agrees.
#[test]
fn clean_table_graph_clears_the_table() {
    let rt = runtime();
    let traces = tempfile::tempdir().expect("tmp");
    let trial = run_trial(&rt, "tabletop/clean_table/3:3", &example("clean_table"), traces.path()).expect("trial runs");
    assert!(trial.success && trial.graph_success, "{trial:?}");
    // Three rounds: the placing skill exited three times, and its `is_in` checkpoint passed each time.
    let is_in: Vec<bool> = trial.checkpoints.iter().filter(|(n, _)| n == "is_in").map(|(_, p)| *p).collect();
    assert_eq!(is_in, [true, true, true], "{trial:?}");
    let perceived = read_json(&traces.path().join("node_data/perceiving-next-item.look/output.json"));
    assert_eq!(perceived["verdict"], "none", "the last look found nothing on the table");
    assert_eq!(perceived["in_container"].as_array().map(Vec::len), Some(3), "{perceived}");
}

/// `examples/parallel_perceive` fans `locate` out over the three objects (traced as
/// `survey.locate#0..2`), locates the basket with the ordinary run, and its boxes agree with the
/// simulator's ground truth.
#[test]
fn parallel_perceive_locates_every_object() {
    let rt = runtime();
    let traces = tempfile::tempdir().expect("tmp");
    let spec = "tabletop/clean_table/5:9";
    let trial = run_trial(&rt, spec, &example("parallel_perceive"), traces.path()).expect("trial runs");
    assert!(trial.graph_success, "{trial:?}");
    for i in 0..3 {
        let copy = traces.path().join(format!("node_data/survey.locate#{i}/output.json"));
        assert_eq!(read_json(&copy)["visible"], true, "{}", copy.display());
    }
    let report = read_json(&traces.path().join("node_data/survey.merge/output.json"));
    let objects = report["objects"].as_array().expect("objects");
    assert_eq!(objects.len(), 3, "{report}");
    assert!(report["unseen"].as_array().is_some_and(Vec::is_empty), "{report}");

    // Ground truth from a fresh simulator on the same task and seed (resets are deterministic).
    let mut sim = Sim::new(SimConfig::default()).expect("sim");
    let task = sim.reset(FAMILY, 5, 9).expect("reset").clone();
    let names: Vec<&str> = objects.iter().map(|o| o["object"].as_str().expect("name")).collect();
    assert_eq!(names, task.targets, "copies report in Send order");
    for o in objects {
        let truth = sim.body_state_by_name(o["object"].as_str().expect("name")).expect("body").position;
        let c = &o["obb"]["center"];
        let (dx, dy) = (c["x"].as_f64().expect("x") - truth[0], c["y"].as_f64().expect("y") - truth[1]);
        assert!(dx.hypot(dy) < 0.02, "{}: seen {c}, truth {truth:?}", o["object"]);
    }
    let basket = sim.basket_cavity();
    let bx = report["container_obb"]["center"]["x"].as_f64().expect("x");
    assert!((bx - (basket.min[0] + basket.max[0]) / 2.0).abs() < 0.02, "{report}");
}
