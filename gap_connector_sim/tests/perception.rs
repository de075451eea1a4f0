//! `perception.locate_object` against ground truth (read only by the test, through the
//! privileged oracle).

use gap_core::{FailureKind, ToolError};
use serde_json::json;

use crate::rig::{Rig, at, num};

/// True half extents sorted (long side first) in XY.
fn xy_half(truth: &gap_core::Value) -> [f64; 2] {
    let (a, b) = (num(truth, "half_extents.x"), num(truth, "half_extents.y"));
    [a.max(b), a.min(b)]
}

#[test]
fn located_boxes_match_ground_truth_for_every_object_of_task_0() {
    let rig = Rig::new("tabletop/pick_place/0:0");
    let world = rig.rt.block_on(rig.connector.world_source().snapshot()).expect("snapshot");
    let placed: Vec<String> = world.body_names().into_iter().filter(|n| n != "basket").collect();
    assert_eq!(placed.len(), 5, "{placed:?}");
    let mut report = Vec::new();
    for object in &placed {
        let found = rig.ok("perception.locate_object", json!({"object": object}));
        let truth = rig.ok("sim.get_object_pose", json!({"object": object}));
        let dx = num(&found, "obb.center.x") - num(&truth, "pose.position.x");
        let dy = num(&found, "obb.center.y") - num(&truth, "pose.position.y");
        let [hx, hy] = xy_half(&truth);
        let (ex, ey) = (num(&found, "obb.extent.x"), num(&found, "obb.extent.y"));
        let top = num(&found, "obb.center.z") + num(&found, "obb.extent.z");
        let true_top = num(&truth, "pose.position.z") + num(&truth, "half_extents.z");
        let n = num(&found, "num_points");
        report.push(format!(
            "{object}: dxy ({dx:+.4}, {dy:+.4}) extent ({ex:.3}, {ey:.3}) vs ({hx:.3}, {hy:.3}) top {top:.3} vs {true_top:.3}, {n} points"
        ));
        assert!(dx.hypot(dy) < 0.015, "{}", report.join("\n"));
        assert!((ex - hx).abs() < 0.01 && (ey - hy).abs() < 0.01, "{}", report.join("\n"));
        assert!((top - true_top).abs() < 0.01, "{}", report.join("\n"));
        let points = at(&found, "points").as_array().expect("points");
        assert_eq!(points.shape(), [n as usize, 3]);
        assert_eq!(points.dtype(), gap_core::DType::F32);
        assert_eq!(at(&found, "camera").as_str(), Some("agentview"));
    }
    println!("{}", report.join("\n"));
    let basket = rig.ok("perception.locate_object", json!({"object": "basket"}));
    let truth = rig.ok("sim.get_object_pose", json!({"object": "basket"}));
    let d = (num(&basket, "obb.center.x") - num(&truth, "pose.position.x"))
        .hypot(num(&basket, "obb.center.y") - num(&truth, "pose.position.y"));
    assert!(d < 0.015, "basket centre off by {d}");
}

/// Hovering above the target, the wrist camera sees its top face and locates it as well.
#[test]
fn the_wrist_camera_locates_the_target_from_above() {
    let rig = Rig::new("tabletop/pick_place/5:2");
    let target = rig.connector.target_name();
    let truth = rig.ok("sim.get_object_pose", json!({"object": target}));
    let hand = rig.ok("robot.get_ee_pose", json!({}));
    let top = num(&truth, "pose.position.z") + num(&truth, "half_extents.z");
    let mut above = at(&hand, "pose").to_json();
    above["position"] =
        json!({"x": num(&truth, "pose.position.x"), "y": num(&truth, "pose.position.y"), "z": top + 0.1});
    rig.ok("robot.go_to_pose", json!({"pose": above, "tcp_offset": [0.0, 0.0, -0.1034]}));
    let found = rig.ok("perception.locate_object", json!({"object": target, "camera": "robot0_eye_in_hand"}));
    let d = (num(&found, "obb.center.x") - num(&truth, "pose.position.x"))
        .hypot(num(&found, "obb.center.y") - num(&truth, "pose.position.y"));
    assert!(d < 0.01, "wrist-camera centre off by {d}: {found:?}");
    let found_top = num(&found, "obb.center.z") + num(&found, "obb.extent.z");
    assert!((found_top - top).abs() < 0.01, "top {found_top} vs {top}");
    let [hx, hy] = xy_half(&truth);
    assert!((num(&found, "obb.extent.x") - hx).abs() < 0.01 && (num(&found, "obb.extent.y") - hy).abs() < 0.01);
}

#[test]
fn invisible_and_unknown_objects_fail_typed() {
    let rig = Rig::new("tabletop/pick_place/0:0");
    // Butter is not part of task 0: it is parked off the table, out of every camera's view.
    let e = rig.call("perception.locate_object", json!({"object": "butter"})).expect_err("parked");
    assert!(matches!(e, ToolError::Failed { kind: FailureKind::Perception, .. }), "{e}");
    let e = rig.call("perception.locate_object", json!({"object": "mustard"})).expect_err("unknown");
    assert!(matches!(e, ToolError::Failed { kind: FailureKind::Tool, .. }), "{e}");
    assert!(e.to_string().contains("ketchup"), "{e}");
    let e = rig.call("perception.locate_object", json!({"object": "milk", "camera": "top"})).expect_err("camera");
    assert!(e.to_string().contains("unknown camera"), "{e}");
}
