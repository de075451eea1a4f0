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
