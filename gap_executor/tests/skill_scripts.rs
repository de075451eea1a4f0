//! Unit tests of a shipped skill's scripts with fake tools (no simulator), as bundle authors
//! write them: `gap_core::testing::FakeTools` + `gap_executor::script::run_script_file`.

use gap_core::testing::FakeTools;
use gap_core::{Value, ValueMap};
use gap_executor::script::run_script_file;
use serde_json::json;

use crate::support::repo_root;

fn plan_grasp() -> std::path::PathBuf {
    repo_root().join("skills/skills/grasping-top-down/scripts/plan_grasp.rhai")
}

fn obb(x: f64, y: f64, top: f64) -> serde_json::Value {
    json!({"center": {"x": x, "y": y, "z": top / 2.0}, "extent": {"x": 0.03, "y": 0.02, "z": top / 2.0},
           "orientation": {"w": 1.0, "x": 0.0, "y": 0.0, "z": 0.0}})
}

fn inputs(pairs: serde_json::Value) -> ValueMap {
    match Value::from(&pairs) {
        Value::Map(m) => m,
        _ => ValueMap::new(),
    }
}

const HAND: &str =
    r#"{"position": {"x": 0.3, "y": 0.0, "z": 0.5}, "rotation": {"w": 0.0, "x": 1.0, "y": 0.0, "z": 0.0}}"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plan_grasp_grips_below_the_top_of_the_box() {
    let hand: serde_json::Value = serde_json::from_str(HAND).unwrap();
    let fakes = FakeTools::new();
    let out =
        run_script_file(&plan_grasp(), inputs(json!({"obb": obb(0.5, 0.1, 0.12), "hand": hand})), fakes.registry())
            .await
            .unwrap();
    let grasp_z = out["grasp_z"].as_f64().unwrap();
    assert!((grasp_z - (0.12 - 0.025)).abs() < 1e-9, "{grasp_z}");
    assert_eq!(out["source"], Value::from("agentview"));
    assert!(fakes.calls().is_empty(), "no camera refinement without target/camera");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plan_grasp_refines_with_the_wrist_camera_and_falls_back_when_it_fails() {
    let hand: serde_json::Value = serde_json::from_str(HAND).unwrap();
    let closer = Value::from(&json!({"obb": obb(0.505, 0.1, 0.10)}));
    let fakes = FakeTools::new().answer("perception.locate_object", closer);
    let args =
        json!({"obb": obb(0.5, 0.1, 0.12), "hand": hand.clone(), "target": "ketchup", "camera": "robot0_eye_in_hand"});
    let out = run_script_file(&plan_grasp(), inputs(args.clone()), fakes.registry()).await.unwrap();
    assert_eq!(out["source"], Value::from("robot0_eye_in_hand"));
    let call = &fakes.calls_to("perception.locate_object")[0];
    assert_eq!(call["object"], Value::from("ketchup"));

    let failing = FakeTools::new().fail("perception.locate_object", "object not visible");
    let out = run_script_file(&plan_grasp(), inputs(args), failing.registry()).await.unwrap();
    assert_eq!(out["source"], Value::from("agentview"), "a failed closer look keeps the first box");
    assert_eq!(failing.calls().len(), 1);
}

fn find_next() -> std::path::PathBuf {
    repo_root().join("skills/skills/perceiving-next-item/scripts/find_next.rhai")
}

/// A yaw-aligned box as `perception.locate_object` returns it.
fn seen(center: [f64; 3], extent: [f64; 3], yaw: f64) -> Value {
    Value::from(&json!({"obb": {
        "center": {"x": center[0], "y": center[1], "z": center[2]},
        "extent": {"x": extent[0], "y": extent[1], "z": extent[2]},
        "orientation": {"w": (yaw / 2.0).cos(), "x": 0.0, "y": 0.0, "z": (yaw / 2.0).sin()}
    }}))
}

/// The basket of the tabletop scene (walls included) at (0.55, 0.28).
fn basket() -> Value {
    seen([0.55, 0.28, 0.04], [0.12, 0.12, 0.04], 0.0)
}

/// Fake `perception.locate_object` answering from `scene` (name → box); other names are not
/// visible.
fn camera(scene: Vec<(&'static str, Value)>) -> FakeTools {
    FakeTools::new().respond("perception.locate_object", move |args| {
        let object = args.get("object").and_then(Value::as_str).unwrap_or_default();
        scene.iter().find(|(n, _)| *n == object).map(|(_, v)| v.clone()).ok_or_else(|| {
            gap_core::ToolError::of_kind(gap_core::FailureKind::Perception, "perception.locate_object", "not visible")
        })
    })
}

fn num(v: &Value, path: &str) -> f64 {
    path.split('.').try_fold(v, |v, k| v.get(k)).and_then(Value::as_f64).unwrap()
}

fn names(v: &Value) -> Vec<String> {
    v.as_list().unwrap().iter().map(|n| n.as_str().unwrap().to_string()).collect()
}

fn targets(list: &[&str]) -> ValueMap {
    inputs(json!({"targets": list, "container": "basket", "camera": "agentview"}))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn find_next_picks_the_biggest_object_on_the_table_and_a_corner_of_the_empty_basket() {
    let fakes = camera(vec![
        ("basket", basket()),
        ("ketchup", seen([0.45, -0.1, 0.06], [0.03, 0.022, 0.06], 0.3)),
        ("butter", seen([0.60, -0.2, 0.018], [0.045, 0.024, 0.018], -0.5)),
    ]);
    let out = run_script_file(&find_next(), targets(&["ketchup", "butter", "milk"]), fakes.registry()).await.unwrap();
    assert_eq!(out["verdict"], Value::from("found"));
    assert_eq!(out["target"], Value::from("butter"), "the larger footprint goes first");
    assert_eq!(names(&out["on_table"]), ["ketchup", "butter"]);
    assert_eq!(names(&out["unseen"]), ["milk"]);
    assert!(names(&out["in_container"]).is_empty());
    let zone = &out["container_obb"];
    let (x, y) = (num(zone, "center.x"), num(zone, "center.y"));
    // The corner of the cavity nearest the robot base is (-x, -y) of the basket's centre.
    assert!(x < 0.55 - 0.03 && y < 0.28 - 0.03, "drop zone at ({x}, {y})");
    assert!(out["clearance"].as_f64().unwrap() >= 0.0);
    // The zone keeps the basket's floor and rim heights (nothing taller inside yet).
    assert!((num(zone, "center.z") - 0.04).abs() < 1e-9 && (num(zone, "extent.z") - 0.04).abs() < 1e-9);
    assert_eq!(Some(&out["whole_container_obb"]), basket().get("obb"));
    let asked: Vec<String> =
        fakes.calls_to("perception.locate_object").iter().map(|a| a["object"].as_str().unwrap().to_string()).collect();
    assert_eq!(asked, ["basket", "ketchup", "butter", "milk"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn find_next_drops_beside_what_is_already_in_the_basket() {
    let first = seen([0.48, 0.21, 0.06], [0.033, 0.031, 0.065], 0.0);
    let fakes = camera(vec![
        ("basket", basket()),
        ("orange_juice", first.clone()),
        ("cream_cheese", seen([0.5, -0.1, 0.022], [0.045, 0.028, 0.022], 0.0)),
    ]);
    let out =
        run_script_file(&find_next(), targets(&["orange_juice", "cream_cheese"]), fakes.registry()).await.unwrap();
    assert_eq!(out["target"], Value::from("cream_cheese"));
    assert_eq!(names(&out["in_container"]), ["orange_juice"]);
    let zone = &out["container_obb"];
    let (x, y) = (num(zone, "center.x"), num(zone, "center.y"));
    // Clear of the box inside: the footprints (with fingers) do not overlap.
    let apart_x = (x - 0.48).abs() >= 0.045 + 0.033;
    let apart_y = (y - 0.21).abs() >= 0.028 + 0.016 + 0.031;
    assert!(apart_x || apart_y, "drop zone ({x}, {y}) overlaps the juice at (0.48, 0.21)");
    assert!(out["clearance"].as_f64().unwrap() >= 0.0);
    // The zone's top is the juice's top (13 cm), above the 8 cm rim.
    let top = num(zone, "center.z") + num(zone, "extent.z");
    assert!((top - 0.125).abs() < 1e-9, "{top}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn find_next_says_none_when_nothing_is_left_on_the_table() {
    let fakes = camera(vec![
        ("basket", basket()),
        ("milk", seen([0.5, 0.3, 0.07], [0.032, 0.03, 0.06], 0.0)),
        ("butter", seen([0.9, 0.9, -0.7], [0.045, 0.024, 0.018], 0.0)),
    ]);
    let out = run_script_file(&find_next(), targets(&["milk", "butter"]), fakes.registry()).await.unwrap();
    assert_eq!(out["verdict"], Value::from("none"));
    assert!(!out.contains_key("target"));
    assert_eq!(names(&out["in_container"]), ["milk"]);
    assert_eq!(names(&out["fallen"]), ["butter"]);

    let blind = FakeTools::new().fail("perception.locate_object", "not visible");
    let err = run_script_file(&find_next(), targets(&["milk"]), blind.registry()).await.unwrap_err();
    assert!(err.to_string().contains("not visible"), "{err}");
}
