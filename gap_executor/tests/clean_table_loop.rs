//! The control flow of `examples/clean_table` with fake tools (no simulator): the loop runs one
//! round per object until nothing is left on the table, and a grasp that keeps missing is retried
//! a bounded number of times.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use gap_core::testing::FakeTools;
use gap_core::{CancellationToken, FailureKind, ToolError, Value, ValueMap};
use gap_executor::skills::refs::load_with_skills;
use gap_executor::skills::{DiscoveryInputs, SkillRegistry};
use gap_executor::trace::Trace;
use gap_executor::{Executor, ExecutorOptions, RunOutcome};
use serde_json::json;

use crate::support::repo_root;

/// Objects of the fake table, largest footprint first (the order the loop picks them in).
const OBJECTS: [(&str, [f64; 3]); 3] =
    [("cream_cheese", [0.045, 0.028, 0.022]), ("milk", [0.032, 0.03, 0.06]), ("ketchup", [0.03, 0.022, 0.06])];

fn v(j: serde_json::Value) -> Value {
    Value::from(&j)
}

fn obb(center: [f64; 3], extent: [f64; 3]) -> Value {
    v(json!({"obb": {"center": {"x": center[0], "y": center[1], "z": center[2]},
                     "extent": {"x": extent[0], "y": extent[1], "z": extent[2]},
                     "orientation": {"w": 1.0, "x": 0.0, "y": 0.0, "z": 0.0}}}))
}

/// A fake robot: the first `placed` objects (by [`OBJECTS`] order) are in the basket, the others
/// on the table. Each close of the gripper grips (`hold` open fraction) or closes on nothing.
fn fake_robot(grasps: Arc<AtomicUsize>, hold: f64) -> FakeTools {
    let seen = grasps.clone();
    let held = Arc::new(std::sync::Mutex::new(0.0));
    let (held_close, held_get) = (held.clone(), held);
    let pose = v(
        json!({"pose": {"position": {"x": 0.3, "y": 0.0, "z": 0.5}, "rotation": {"w": 0.0, "x": 1.0, "y": 0.0, "z": 0.0}}}),
    );
    FakeTools::new()
        .answer(
            "sim.get_task",
            v(json!({"instruction": "put every object on the table into the basket",
                     "targets": ["ketchup", "milk", "cream_cheese"], "container": "basket"})),
        )
        .respond("perception.locate_object", move |args| {
            let name = args.get("object").and_then(Value::as_str).unwrap_or_default();
            if name == "basket" {
                return Ok(obb([0.55, 0.28, 0.04], [0.12, 0.12, 0.04]));
            }
            let placed = seen.load(Ordering::SeqCst);
            let rank = OBJECTS.iter().position(|(n, _)| *n == name);
            let Some(rank) = rank else {
                return Err(ToolError::of_kind(FailureKind::Perception, "perception.locate_object", "not visible"));
            };
            let extent = OBJECTS[rank].1;
            let (x, y) =
                if rank < placed { (0.5 + 0.05 * rank as f64, 0.25) } else { (0.4, -0.3 + 0.15 * rank as f64) };
            Ok(obb([x, y, extent[2]], extent))
        })
        .answer("robot.go_home", Value::Null)
        .answer("robot.open_gripper", v(json!({"position": 1.0})))
        .answer("robot.get_ee_pose", pose)
        .answer("robot.go_to_pose", Value::Null)
        .answer("robot.go_to_pose_cartesian", Value::Null)
        .respond("robot.close_gripper", move |_| {
            if hold > 0.15 {
                grasps.fetch_add(1, Ordering::SeqCst);
            }
            *held_close.lock().unwrap() = hold;
            Ok(v(json!({"position": hold})))
        })
        .respond("robot.get_gripper", move |_| Ok(v(json!({"position": *held_get.lock().unwrap()}))))
        .answer("robot.get_observation", v(json!({"cameras": []})))
        .answer("sim.check_success", v(json!({"task_completed": true, "reward": 1.0})))
}

/// Runs the example; returns the outcome and the subgraph exits in order (`grasping-top-down:missed`).
async fn run(fakes: &FakeTools) -> (RunOutcome, Vec<String>) {
    let inputs = DiscoveryInputs { shipped: Some(repo_root().join("skills")), ..Default::default() };
    let skills = Arc::new(SkillRegistry::discover(&inputs).unwrap());
    let wf = load_with_skills(&repo_root().join("examples/clean_table"), &Default::default(), &skills).unwrap();
    let trace = Arc::new(Trace::in_memory(vec![]));
    let options = ExecutorOptions { skills: Some(skills), ..ExecutorOptions::default() };
    let exec = Executor::new(fakes.registry(), options);
    let outcome = exec.execute(Arc::new(wf), ValueMap::new(), trace.clone(), CancellationToken::new()).await;
    let exits = trace
        .events()
        .iter()
        .filter(|e| e.event_type == "subgraph_exited")
        .map(|e| format!("{}:{}", e.detail["sg_name"].as_str().unwrap(), e.detail["exit_value"].as_str().unwrap()))
        .collect();
    (outcome, exits)
}

fn count(exits: &[String], exit: &str) -> usize {
    exits.iter().filter(|e| *e == exit).count()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_loop_puts_one_object_away_per_round_until_the_table_is_clear() {
    let grasps = Arc::new(AtomicUsize::new(0));
    let fakes = fake_robot(grasps.clone(), 0.5);
    let (outcome, exits) = run(&fakes).await;
    assert!(outcome.success, "{:?} {exits:?}", outcome.error);
    assert_eq!(outcome.end_node.as_deref(), Some("done"));
    assert_eq!(count(&exits, "placing-in-container:placed"), 3, "{exits:?}");
    assert_eq!(count(&exits, "perceiving-next-item:found"), 3, "{exits:?}");
    assert_eq!(exits.iter().rev().nth(1).map(String::as_str), Some("perceiving-next-item:not_found"), "{exits:?}");
    assert_eq!(exits.last().map(String::as_str), Some("verify:succeeded"));
    assert_eq!(grasps.load(Ordering::SeqCst), 3);
    // Each round grasped the object the look picked: the largest footprint left on the table.
    let aimed: Vec<String> = fakes
        .calls_to("perception.locate_object")
        .iter()
        .filter(|a| a.get("camera").and_then(Value::as_str) == Some("robot0_eye_in_hand"))
        .map(|a| a["object"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(aimed, ["cream_cheese", "milk", "ketchup"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_grasp_that_keeps_missing_is_retried_three_times_then_the_run_fails() {
    let fakes = fake_robot(Arc::new(AtomicUsize::new(0)), 0.0);
    let (outcome, exits) = run(&fakes).await;
    assert!(!outcome.success);
    assert_eq!(outcome.end_node.as_deref(), Some("failed"), "{exits:?}");
    assert_eq!(count(&exits, "grasping-top-down:missed"), 3, "{exits:?}");
    assert_eq!(count(&exits, "back_off:clear"), 3, "{exits:?}");
    assert_eq!(count(&exits, "budget:go"), 3, "{exits:?}");
    assert_eq!(exits.last().map(String::as_str), Some("budget:spent"), "{exits:?}");
    assert_eq!(fakes.calls_to("robot.close_gripper").len(), 3);
}
