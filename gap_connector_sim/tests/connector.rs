//! The connector through a `ToolRegistry`: registration, schemas, every tool, errors,
//! cancellation, determinism, the world source.

use gap_connector_sim::{SimError, SimSpec};
use gap_core::{CancellationToken, FailureKind, Provider, ToolContext, ToolError, Value};
use serde_json::json;

use crate::rig::{Rig, args, at, num};

const ROBOT_TOOLS: [&str; 13] = [
    "robot.get_observation",
    "robot.get_camera_pose",
    "robot.get_ee_pose",
    "robot.get_gripper",
    "robot.get_gripper_pose",
    "robot.go_to_pose",
    "robot.go_to_pose_cartesian",
    "robot.move_to_joints",
    "robot.execute_trajectory",
    "robot.go_home",
    "robot.open_gripper",
    "robot.close_gripper",
    "robot.solve_ik",
];
const SIM_TOOLS: [&str; 6] =
    ["sim.reset", "sim.step", "sim.check_success", "sim.apply_policy_action", "sim.enable_video", "sim.save_video"];

fn kind(e: &ToolError) -> Option<FailureKind> {
    match e {
        ToolError::Failed { kind, .. } => Some(*kind),
        _ => None,
    }
}

/// A pose value.
fn pose(p: [f64; 3], q: [f64; 4]) -> serde_json::Value {
    json!({"position": {"x": p[0], "y": p[1], "z": p[2]}, "rotation": {"w": q[0], "x": q[1], "y": q[2], "z": q[3]}})
}

fn positions(v: &Value) -> Vec<f64> {
    v.to_f64_vec().expect("numbers")
}

#[test]
fn spec_parsing() {
    let s = SimSpec::parse("tabletop/pick_place/3:7").expect("spec");
    assert_eq!((s.family.as_str(), s.task_id, s.seed), ("tabletop/pick_place", 3, 7));
    let s = SimSpec::parse("tabletop/posvar").expect("spec");
    assert_eq!((s.family.as_str(), s.task_id, s.seed), ("tabletop/posvar", 0, 0));
    let s = SimSpec::parse("tabletop/posvar:12").expect("spec");
    assert_eq!((s.task_id, s.seed), (0, 12));
    assert_eq!(SimSpec::parse("tabletop/posvar/4").expect("spec").to_string(), "tabletop/posvar/4:0");
    for (bad, says) in [
        ("tabletop/nope/1", "unknown task family"),
        ("tabletop/pick_place/10", "out of range"),
        ("tabletop/pick_place/2:x", "seed `x`"),
        ("", "unknown task family"),
    ] {
        let e = SimSpec::parse(bad).expect_err(bad);
        assert!(matches!(e, SimError::InvalidSpec { .. }), "{e}");
        let text = e.to_string();
        assert!(text.contains(says) && text.contains("FAMILY[/TASK][:SEED]"), "{bad}: {text}");
    }
}

#[test]
fn tools_register_with_exact_schemas_and_tags() {
    let rig = Rig::new("tabletop/pick_place/2:1");
    let r = &rig.registry;
    for name in ROBOT_TOOLS.iter().chain(&SIM_TOOLS).chain(&["sim.get_task", "sim.get_object_pose"]) {
        assert_eq!(r.provider(name), Some(&Provider::Connector("sim".into())), "{name}");
        let d = r.get(name).expect("registered").descriptor();
        assert_eq!(d.input_schema["additionalProperties"], json!(false), "{name}");
        let motion = name.starts_with("robot.go_")
            || ["robot.move_to_joints", "robot.execute_trajectory", "robot.open_gripper", "robot.close_gripper"]
                .contains(name);
        let sim_step = motion || *name == "sim.step" || *name == "sim.apply_policy_action";
        assert_eq!(d.has_tag("sim_step"), sim_step, "{name}");
        assert_eq!(d.has_tag("planning"), *name == "robot.solve_ik", "{name}");
        assert!(!d.has_tag("perception"), "{name}");
    }
    assert_eq!(r.get("robot.go_home").map(|t| t.descriptor().has_tag("sim_step")), Some(true));
    assert!(r.get("sim.get_object_pose").expect("oracle").descriptor().is_privileged());
    assert!(!r.get("sim.get_task").expect("task").descriptor().is_privileged());
    let locate = r.get("perception.locate_object").expect("perception");
    assert_eq!(r.provider("perception.locate_object"), Some(&Provider::Builtin));
    assert!(locate.descriptor().has_tag("perception"));
    let defaults = |name: &str| r.get(name).expect("tool").descriptor().input_schema["properties"].clone();
    let g = defaults("robot.go_to_pose");
    for (k, v) in [
        ("tolerance", json!(0.0)),
        ("max_steps", json!(0)),
        ("tcp_offset", json!(null)),
        ("arm_id", json!(0)),
        ("z_approach", json!(0.0)),
        ("nonblocking", json!(false)),
    ] {
        assert_eq!(g[k]["default"], v, "go_to_pose.{k}");
    }
    assert_eq!(defaults("robot.open_gripper")["settle_steps"]["default"], json!(40));
    assert_eq!(defaults("robot.close_gripper")["settle_steps"]["default"], json!(60));
    assert_eq!(defaults("sim.step")["gripper_fraction"]["default"], json!(-1.0));
    assert_eq!(defaults("sim.save_video")["fps"]["default"], json!(20));
    assert_eq!(defaults("perception.locate_object")["camera"]["default"], json!("agentview"));
}

#[test]
fn argument_and_lookup_errors() {
    let rig = Rig::new("tabletop/pick_place");
    let e = rig.call("robot.go_home", json!({"speed": 2})).expect_err("unknown param");
    assert!(matches!(e, ToolError::Argument { .. }) && e.to_string().contains("unknown parameter 'speed'"), "{e}");
    let e = rig.call("robot.get_ee_pose", json!({"arm_idx": 0})).expect_err("typo");
    assert!(e.to_string().contains("did you mean 'arm_id'"), "{e}");
    let e = rig.call("robot.go_to_pose", json!({})).expect_err("missing pose");
    assert!(e.to_string().contains("missing required parameter 'pose'"), "{e}");
    let e = rig.call("robot.go_to_pose", json!({"pose": {"position": [1, 2]}})).expect_err("bad pose");
    assert!(matches!(e, ToolError::Argument { .. }), "{e}");
    let e = rig.call("robot.get_ee_pose", json!({"arm_id": 1})).expect_err("one arm");
    assert!(e.to_string().contains("arm_id 1 does not exist"), "{e}");
    let e = rig.call("robot.get_camera_pose", json!({"camera_name": "overhead"})).expect_err("camera");
    assert_eq!(kind(&e), Some(FailureKind::Tool), "{e}");
    assert!(e.to_string().contains("agentview"), "{e}");
    let e = rig.call("sim.get_object_pose", json!({"object": "mustard"})).expect_err("object");
    assert_eq!(kind(&e), Some(FailureKind::Tool), "{e}");
    let e = rig.call("robot.move_to_joints", json!({"joint_config": []})).expect_err("empty");
    assert!(matches!(e, ToolError::Argument { .. }), "{e}");
    let e = rig.call("sim.apply_policy_action", json!({"action": [0.0, 1.0]})).expect_err("short action");
    assert!(matches!(e, ToolError::Argument { .. }), "{e}");
    let e = rig.call("sim.step", json!({"gripper_fraction": 1.5})).expect_err("fraction");
    assert!(matches!(e, ToolError::Argument { .. }), "{e}");
}

#[test]
fn unreachable_poses_are_planning_failures() {
    let rig = Rig::new("tabletop/pick_place");
    let far = pose([2.5, 0.0, 0.3], [0.0, 1.0, 0.0, 0.0]);
    let before = rig.ok("robot.get_ee_pose", json!({}));
    for tool in ["robot.go_to_pose", "robot.solve_ik", "robot.go_to_pose_cartesian"] {
        let e = rig.call(tool, json!({"pose": far})).expect_err(tool);
        assert_eq!(kind(&e), Some(FailureKind::Planning), "{tool}: {e}");
        assert_eq!(e.type_name(), "PlanningFailed");
        assert!(e.to_string().contains("unreachable"), "{e}");
    }
    let after = rig.ok("robot.get_ee_pose", json!({}));
    assert!((num(&before, "pose.position.x") - num(&after, "pose.position.x")).abs() < 1e-3);
}

#[test]
fn observation_has_the_spec_shapes() {
    let rig = Rig::new("tabletop/pick_place/1:3");
    let obs = rig.ok("robot.get_observation", json!({}));
    let cams = at(&obs, "cameras").as_list().expect("list");
    let names: Vec<&str> = cams.iter().map(|c| at(c, "name").as_str().expect("name")).collect();
    assert_eq!(names, ["agentview", "robot0_eye_in_hand"]);
    for c in cams {
        let shape = |k: &str| (at(c, k).as_array().expect(k).shape().to_vec(), at(c, k).as_array().expect(k).dtype());
        assert_eq!(shape("rgb"), (vec![224, 224, 3], gap_core::DType::U8));
        assert_eq!(shape("depth"), (vec![224, 224], gap_core::DType::F32));
        assert_eq!(shape("segmentation"), (vec![224, 224], gap_core::DType::I32));
        assert_eq!(shape("intrinsics"), (vec![3, 3], gap_core::DType::F64));
        assert!(num(c, "pose.rotation.w").is_finite() && num(c, "pose.position.z") > 0.0);
    }
    let arm = at(&obs, "arms.0");
    assert_eq!(positions(at(arm, "joint_state.positions")).len(), 7);
    assert_eq!(at(arm, "joint_state.names.0").as_str(), Some("panda_joint1"));
    assert!(num(arm, "gripper_fraction") > 0.95);
    assert_eq!(positions(at(arm, "gripper_qpos")).len(), 2);
    let ee = rig.ok("robot.get_ee_pose", json!({}));
    assert_eq!(at(arm, "ee_pose"), at(&ee, "pose"));
    assert_eq!(rig.ok("robot.get_gripper_pose", json!({})), ee);
    let cam = rig.ok("robot.get_camera_pose", json!({"camera_name": "agentview"}));
    assert_eq!(at(&cam, "pose"), at(&cams[0], "pose"));
}

#[test]
fn solve_ik_round_trips_through_a_joint_move() {
    let rig = Rig::new("tabletop/pick_place");
    let ee = rig.ok("robot.get_ee_pose", json!({}));
    let rot = at(&ee, "pose.rotation").to_json();
    let target = pose([0.45, 0.1, 0.35], [0.0; 4]);
    let mut target_json = target.clone();
    target_json["rotation"] = rot;
    let offset = json!({"x": 0.0, "y": 0.0, "z": 0.0});
    let ik = rig.ok("robot.solve_ik", json!({"pose": target_json, "tcp_offset": offset}));
    assert_eq!(at(&ik, "success"), &Value::Bool(true));
    let q = positions(at(&ik, "joint_config.positions"));
    assert_eq!(q.len(), 7);
    rig.ok(
        "robot.move_to_joints",
        json!({"joint_config": {"positions": q, "names": at(&ik, "joint_config.names").to_json()}}),
    );
    let reached = rig.ok("robot.get_ee_pose", json!({}));
    for (axis, want) in [("x", 0.45), ("y", 0.1), ("z", 0.35)] {
        let got = num(&reached, &format!("pose.position.{axis}"));
        assert!((got - want).abs() < 0.01, "{axis}: {got} vs {want}");
    }
    // Names are matched by name, not order: reversed names with reversed positions are the same.
    let mut names: Vec<serde_json::Value> =
        at(&ik, "joint_config.names").as_list().expect("names").iter().map(Value::to_json).collect();
    let mut rev = q.clone();
    names.reverse();
    rev.reverse();
    rig.ok("robot.move_to_joints", json!({"joint_config": {"positions": rev, "names": names}}));
    let again = rig.ok("robot.get_ee_pose", json!({}));
    assert!((num(&again, "pose.position.y") - 0.1).abs() < 0.01);
}

#[test]
fn gripper_opens_and_closes() {
    let rig = Rig::new("tabletop/pick_place");
    let closed = rig.ok("robot.close_gripper", json!({}));
    assert!(num(&closed, "position") < 0.05, "{closed:?}");
    assert!(num(&rig.ok("robot.get_gripper", json!({})), "position") < 0.05);
    let open = rig.ok("robot.open_gripper", json!({"settle_steps": 60}));
    assert!(num(&open, "position") > 0.95, "{open:?}");
}

#[test]
fn motion_tools_move_the_arm() {
    let rig = Rig::new("tabletop/pick_place");
    let home = rig.ok("robot.get_observation", json!({}));
    let q0 = positions(at(&home, "arms.0.joint_state.positions"));
    let mut q1 = q0.clone();
    q1[0] += 0.3;
    let mut q2 = q0.clone();
    q2[0] -= 0.3;
    rig.ok("robot.execute_trajectory", json!({"trajectory": {"waypoints": [{"positions": q1}, {"positions": q2}]}}));
    let q = positions(at(&rig.ok("robot.get_observation", json!({})), "arms.0.joint_state.positions"));
    assert!((q[0] - q2[0]).abs() < 0.02, "{q:?}");
    rig.ok("robot.go_home", json!({}));
    let ee = rig.ok("robot.get_ee_pose", json!({}));
    let mut lower = at(&ee, "pose").to_json();
    let z = num(&ee, "pose.position.z");
    lower["position"]["z"] = json!(z - 0.1);
    rig.ok("robot.go_to_pose_cartesian", json!({"pose": lower}));
    let z1 = num(&rig.ok("robot.get_ee_pose", json!({})), "pose.position.z");
    assert!((z1 - (z - 0.1)).abs() < 0.01, "{z1}");
    let mut up = lower.clone();
    up["position"]["z"] = json!(z);
    rig.ok("robot.go_to_pose", json!({"pose": up, "tcp_offset": [0.0, 0.0, 0.0], "z_approach": 0.05}));
    let z2 = num(&rig.ok("robot.get_ee_pose", json!({})), "pose.position.z");
    assert!((z2 - z).abs() < 0.01, "{z2}");
    let mut side = up.clone();
    side["position"]["y"] = json!(num(&ee, "pose.position.y") + 0.05);
    rig.ok("robot.go_to_pose", json!({"pose": side, "tcp_offset": [0.0, 0.0, 0.0], "nonblocking": true}));
    for _ in 0..30 {
        rig.ok("sim.step", json!({}));
    }
    let y = num(&rig.ok("robot.get_ee_pose", json!({})), "pose.position.y");
    assert!((y - (num(&ee, "pose.position.y") + 0.05)).abs() < 0.01, "{y}");
    let z_before = num(&rig.ok("robot.get_ee_pose", json!({})), "pose.position.z");
    for _ in 0..10 {
        rig.ok("sim.apply_policy_action", json!({"action": [0.0, 0.0, 0.3, 0.0, 0.0, 0.0, -1.0]}));
    }
    let z_after = num(&rig.ok("robot.get_ee_pose", json!({})), "pose.position.z");
    assert!(z_after > z_before + 0.08, "{z_before} -> {z_after}");
    let stepped = rig.ok("sim.step", json!({"gripper_fraction": 0.0}));
    assert_eq!(at(&stepped, "terminated"), &Value::Bool(false));
    assert_eq!(at(&stepped, "truncated"), &Value::Bool(false));
    assert_eq!(num(&stepped, "reward"), 0.0);
    assert!(at(&stepped, "observation.cameras").as_list().is_some());
}

/// A cancelled token stops a motion before its first control step: the arm does not move.
#[test]
fn cancelled_motion_stops_the_arm() {
    let rig = Rig::new("tabletop/pick_place");
    let q0 = positions(at(&rig.ok("robot.get_observation", json!({})), "arms.0.joint_state.positions"));
    let mut q1 = q0.clone();
    q1[0] += 1.0;
    let token = CancellationToken::new();
    token.cancel();
    let ctx = ToolContext::new("test", rig.registry.clone(), token);
    // Call the tool directly: the registry would refuse a cancelled call before dispatch.
    let tool = rig.registry.get("robot.move_to_joints").expect("tool").clone();
    let checked = tool.descriptor().check_args(args(json!({"joint_config": q1}))).expect("args");
    let e = rig.rt.block_on(tool.call(ctx, checked)).expect_err("cancelled");
    assert_eq!(e, ToolError::Cancelled);
    let q = positions(at(&rig.ok("robot.get_observation", json!({})), "arms.0.joint_state.positions"));
    assert!((q[0] - q0[0]).abs() < 1e-3, "{} -> {}", q0[0], q[0]);
    // The connector keeps working after the interrupt.
    rig.ok("robot.move_to_joints", json!({"joint_config": q1}));
}

#[test]
fn reset_through_the_tool_is_deterministic() {
    let rig = Rig::new("tabletop/pick_place/4:2");
    let rgb = |v: &Value| at(v, "observation.cameras.0.rgb").as_array().expect("rgb").bytes().to_vec();
    let a = rig.ok("sim.reset", json!({"seed": 5}));
    rig.ok("robot.go_home", json!({}));
    rig.ok("robot.close_gripper", json!({}));
    let b = rig.ok("sim.reset", json!({"seed": 5}));
    assert!(rgb(&a) == rgb(&b), "same seed, different images");
    let c = rig.ok("sim.reset", json!({"seed": 6}));
    assert!(rgb(&a) != rgb(&c), "another seed gave the same image");
    // Seed 0 reloads the connector's own episode.
    let d = rig.ok("sim.reset", json!({}));
    let e = rig.ok("sim.reset", json!({"seed": 2}));
    assert!(rgb(&d) == rgb(&e));
    assert_eq!(rig.connector.task().seed, 2);
    assert_eq!(rig.connector.target_name(), "butter");
}

#[test]
fn task_success_and_world_source() {
    let rig = Rig::new("tabletop/pick_place/2:0");
    let s = rig.ok("sim.check_success", json!({}));
    assert_eq!(at(&s, "task_completed"), &Value::Bool(false));
    assert_eq!(num(&s, "reward"), 0.0);
    let task = rig.ok("sim.get_task", json!({}));
    assert_eq!(at(&task, "target").as_str(), Some("ketchup"));
    assert_eq!(at(&task, "container").as_str(), Some("basket"));
    assert_eq!(at(&task, "instruction").as_str(), Some(rig.connector.task_instruction().as_str()));
    assert_eq!(rig.connector.target_name(), "ketchup");
    let truth = rig.ok("sim.get_object_pose", json!({"object": "ketchup"}));
    assert!((num(&truth, "half_extents.z") - 0.06).abs() < 1e-9);

    let source = rig.connector.world_source();
    let world = rig.rt.block_on(source.snapshot()).expect("snapshot");
    let basket = world.body("basket").expect("basket");
    let cavity = basket.cavity.expect("cavity");
    assert!(cavity.max[2] > cavity.min[2] && cavity.min[0] < basket.position[0] && basket.position[0] < cavity.max[0]);
    let target = world.body("ketchup").expect("target");
    assert!((target.position[0] - num(&truth, "pose.position.x")).abs() < 1e-9);
    assert!(!world.is_in(target, basket, true, 0.02, 0.02) && !world.is_grasped(target));
    assert!(world.contacts.iter().any(|(a, b)| (a == "ketchup" && b == "table") || (b == "ketchup" && a == "table")));
    assert!(world.bodies.iter().all(|b| !b.name.starts_with("panda_")));
    assert_eq!(world.robot.joint_pos.len(), 7);
    assert!(world.bodies_displaced(0.05).is_empty());
    assert_eq!(world.initial_positions.len(), world.bodies.len());
    let again = rig.rt.block_on(source.snapshot()).expect("snapshot");
    assert_eq!(again.history.len(), 1);
    rig.ok("sim.reset", json!({"seed": 4}));
    assert!(rig.rt.block_on(source.snapshot()).expect("snapshot").history.is_empty());
}

#[test]
fn video_is_recorded_and_saved() {
    let rig = Rig::new("tabletop/pick_place");
    rig.ok("sim.enable_video", json!({}));
    for _ in 0..5 {
        rig.ok("sim.step", json!({}));
    }
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("run.mp4");
    let out = rig.ok("sim.save_video", json!({"output_path": path.display().to_string(), "clear": true}));
    assert_eq!(at(&out, "success"), &Value::Bool(true), "{out:?}");
    assert_eq!(num(&out, "num_frames"), 5.0);
    let written = at(&out, "file_path").as_str().expect("path").to_string();
    assert!(std::path::Path::new(&written).is_file(), "{written}");
    rig.ok("sim.enable_video", json!({"enabled": false}));
    let empty = rig.ok("sim.save_video", json!({"output_path": path.display().to_string()}));
    assert_eq!(num(&empty, "num_frames"), 0.0);
}
