//! The geometry tools on real rendered scenes: the embedded simulator renders RGB, depth and
//! segmentation; a test takes one object's segmentation mask, runs the tools through a tool
//! registry exactly as a graph would, and compares the result with the simulator's ground truth
//! (read only here, never by the tools).
#![allow(clippy::unwrap_used, reason = "test fixtures fail loudly by design")]

use std::f64::consts::PI;
use std::sync::Arc;

use gap_connector_sim::{CameraFrame, RenderRequest, Sim, SimConfig};
use gap_core::types::{Quaternion, Se3Pose, Vec3};
use gap_core::{CancellationToken, NdArray, ToolContext, ToolError, ToolRegistry, Value, ValueMap};

fn registry() -> Arc<ToolRegistry> {
    let mut r = ToolRegistry::new();
    (gap_tools::in_process("geometry").unwrap().register)(&mut r).unwrap();
    Arc::new(r)
}

fn call(reg: &Arc<ToolRegistry>, tool: &str, args: Vec<(&str, Value)>) -> Result<Value, ToolError> {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let ctx = ToolContext::new("test", reg.clone(), CancellationToken::new());
    let args: ValueMap = args.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    rt.block_on(reg.call(ctx, tool, args))
}

/// The CameraFrame value a graph gets from `robot.get_observation`.
fn camera_value(f: &CameraFrame) -> Value {
    let (h, w) = (f.height, f.width);
    let k: Vec<f64> = f.intrinsics.iter().flatten().copied().collect();
    let [x, y, z] = f.pose.position;
    let [qw, qx, qy, qz] = f.pose.rotation_wxyz;
    let pose = Se3Pose { position: Vec3 { x, y, z }, rotation: Quaternion { w: qw, x: qx, y: qy, z: qz } };
    Value::map([
        ("name", Value::from(f.name.as_str())),
        ("rgb", NdArray::from_u8(vec![h, w, 3], f.rgb.clone()).unwrap().into()),
        ("depth", NdArray::from_f32(vec![h, w], &f.depth).unwrap().into()),
        ("segmentation", NdArray::from_i32(vec![h, w], &f.segmentation).unwrap().into()),
        ("intrinsics", NdArray::from_f64(vec![3, 3], &k).unwrap().into()),
        ("pose", pose.to_value()),
    ])
}

fn num(v: &Value, path: &str) -> f64 {
    path.split('.')
        .fold(v, |v, key| match (key.parse::<usize>(), v) {
            (Ok(i), Value::List(items)) => &items[i],
            _ => v.get(key).unwrap_or_else(|| panic!("no '{key}' in {v:?}")),
        })
        .as_f64()
        .unwrap_or_else(|| panic!("{path} is not a number"))
}

/// Yaw of a wxyz quaternion's x axis.
fn yaw_of(q: [f64; 4]) -> f64 {
    let [w, x, y, z] = q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

fn wrap(a: f64, period: f64) -> f64 {
    let a = a.rem_euclid(period);
    if a > period / 2.0 { a - period } else { a }
}

struct Seen {
    name: &'static str,
    obb: Value,
    truth_center: [f64; 3],
    truth_half: [f64; 3],
    truth_yaw: f64,
}

/// Renders `agentview` for task 0 of pick_place and fits every placed object's box from its mask.
fn fitted_boxes(upright: bool) -> Vec<Seen> {
    let reg = registry();
    let mut sim = Sim::new(SimConfig::default()).unwrap();
    let task = sim.reset("tabletop/pick_place", 0, 0).unwrap().clone();
    let req = RenderRequest { rgb: true, depth: true, segmentation: true };
    let frame = sim.render("agentview", req).unwrap();
    let camera = camera_value(&frame);
    let segmentation = camera.get("segmentation").unwrap().clone();
    let mut out = Vec::new();
    for placement in &task.placements {
        let truth = sim.body_state_by_name(placement.name).unwrap();
        let label = Value::Int(i64::try_from(truth.id).unwrap());
        let cloud = call(
            &reg,
            "geometry.mask_to_points",
            vec![("mask", segmentation.clone()), ("label", label), ("camera", camera.clone())],
        )
        .unwrap();
        let n = num(&cloud, "num_points") as usize;
        let points = cloud.get("points").and_then(Value::as_array).unwrap();
        assert_eq!((points.shape(), points.dtype()), ([n, 3].as_slice(), gap_core::DType::F32));
        assert_eq!(cloud.get("colors").and_then(Value::as_array).map(|c| c.shape().to_vec()), Some(vec![n, 3]));
        let fit = call(&reg, "geometry.points_to_obb", vec![("points", cloud), ("upright", upright.into())]).unwrap();
        out.push(Seen {
            name: placement.name,
            obb: fit.get("obb").unwrap().clone(),
            truth_center: truth.position,
            truth_half: truth.half_extents.unwrap(),
            truth_yaw: yaw_of(truth.quaternion_wxyz),
        });
    }
    assert_eq!(out.len(), 5, "task 0 places five objects");
    out
}

fn report(seen: &[Seen]) -> String {
    seen.iter()
        .map(|s| {
            format!(
                "{}: center ({:.3}, {:.3}, {:.3}) vs ({:.3}, {:.3}, {:.3}); extent ({:.3}, {:.3}, {:.3}) vs {:.3?}",
                s.name,
                num(&s.obb, "center.x"),
                num(&s.obb, "center.y"),
                num(&s.obb, "center.z"),
                s.truth_center[0],
                s.truth_center[1],
                s.truth_center[2],
                num(&s.obb, "extent.x"),
                num(&s.obb, "extent.y"),
                num(&s.obb, "extent.z"),
                s.truth_half
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Sorted horizontal half extents of the true box, long side first.
fn true_xy(s: &Seen) -> [f64; 2] {
    let [a, b, _] = s.truth_half;
    [a.max(b), a.min(b)]
}

#[test]
fn upright_boxes_from_rendered_masks_match_ground_truth() {
    let seen = fitted_boxes(true);
    let why = report(&seen);
    for s in &seen {
        let (dx, dy) = (num(&s.obb, "center.x") - s.truth_center[0], num(&s.obb, "center.y") - s.truth_center[1]);
        assert!(dx.hypot(dy) < 0.015, "{}: centre off by {:.4} m\n{why}", s.name, dx.hypot(dy));
        let [hx, hy] = true_xy(s);
        let (ex, ey) = (num(&s.obb, "extent.x"), num(&s.obb, "extent.y"));
        assert!((ex - hx).abs() < 0.01 && (ey - hy).abs() < 0.01, "{}: extents\n{why}", s.name);
        // The top face is fully visible from the agentview camera.
        let top = num(&s.obb, "center.z") + num(&s.obb, "extent.z");
        let true_top = s.truth_center[2] + s.truth_half[2];
        assert!((top - true_top).abs() < 0.01, "{}: top {top:.3} vs {true_top:.3}\n{why}", s.name);
        // Boxes with clearly different sides: the fitted long axis follows the true one.
        if hx - hy > 0.01 {
            let q = Quaternion::from_value(s.obb.get("orientation").unwrap()).unwrap().to_wxyz();
            let true_long = if s.truth_half[0] >= s.truth_half[1] { s.truth_yaw } else { s.truth_yaw + PI / 2.0 };
            let err = wrap(yaw_of(q) - true_long, PI).abs();
            assert!(err < 0.1, "{}: yaw off by {err:.3} rad\n{why}", s.name);
        }
    }
    println!("{why}");
}

#[test]
fn pca_boxes_from_rendered_masks_are_close_to_ground_truth() {
    // Full 3-D PCA of the visible surface only: the centre and the longest side still match,
    // within looser bounds (the hidden faces are not measured).
    let seen = fitted_boxes(false);
    let why = report(&seen);
    for s in &seen {
        let (dx, dy) = (num(&s.obb, "center.x") - s.truth_center[0], num(&s.obb, "center.y") - s.truth_center[1]);
        assert!(dx.hypot(dy) < 0.03, "{}: centre off by {:.4} m\n{why}", s.name, dx.hypot(dy));
        let longest = s.truth_half.iter().copied().fold(0.0, f64::max);
        assert!((num(&s.obb, "extent.x") - longest).abs() < 0.02, "{}: longest side\n{why}", s.name);
        let q = Quaternion::from_value(s.obb.get("orientation").unwrap()).unwrap();
        assert!((q.to_wxyz().iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-9);
    }
    println!("{why}");
}

#[test]
fn grasp_candidates_on_rendered_boxes_close_across_the_short_side() {
    let reg = registry();
    for s in fitted_boxes(true) {
        let out = call(&reg, "geometry.grasp_candidates", vec![("obb", s.obb.clone())]).unwrap();
        let [hx, hy] = true_xy(&s);
        if 2.0 * hy > 0.08 {
            continue;
        }
        let best = &out.get("candidates").and_then(Value::as_list).unwrap()[0];
        let object_width = num(best, "object_width");
        assert!((object_width - 2.0 * hy).abs() < 0.015, "{}: width {object_width:.3} vs {:.3}", s.name, 2.0 * hy);
        assert!(num(best, "width") >= object_width && num(best, "width") <= 0.08);
        // The grasp point is over the object, below its top, inside its footprint.
        let (px, py, pz) = (num(best, "pose.position.x"), num(best, "pose.position.y"), num(best, "pose.position.z"));
        assert!((px - s.truth_center[0]).hypot(py - s.truth_center[1]) < 0.02 + hx, "{}", s.name);
        let top = s.truth_center[2] + s.truth_half[2];
        assert!(pz < top && pz > s.truth_center[2] - s.truth_half[2], "{}: z {pz:.3}", s.name);
        assert!(num(best, "pregrasp_pose.position.z") > pz);
    }
}

#[test]
fn an_object_out_of_view_has_no_points() {
    let reg = registry();
    let mut sim = Sim::new(SimConfig::default()).unwrap();
    sim.reset("tabletop/pick_place", 0, 0).unwrap();
    // Butter is not part of task 0: it is parked off the table, out of every camera's view.
    let parked = sim.body_state_by_name("butter").unwrap();
    let frame = sim.render("agentview", RenderRequest { rgb: false, depth: true, segmentation: true }).unwrap();
    let camera = camera_value_depth_only(&frame);
    let segmentation = NdArray::from_i32(vec![frame.height, frame.width], &frame.segmentation).unwrap();
    let e = call(
        &reg,
        "geometry.mask_to_points",
        vec![
            ("mask", segmentation.into()),
            ("label", Value::Int(i64::try_from(parked.id).unwrap())),
            ("camera", camera),
        ],
    )
    .unwrap_err();
    assert_eq!(e.type_name(), "PerceptionFailed", "{e}");
}

fn camera_value_depth_only(f: &CameraFrame) -> Value {
    let k: Vec<f64> = f.intrinsics.iter().flatten().copied().collect();
    let [x, y, z] = f.pose.position;
    let [qw, qx, qy, qz] = f.pose.rotation_wxyz;
    let pose = Se3Pose { position: Vec3 { x, y, z }, rotation: Quaternion { w: qw, x: qx, y: qy, z: qz } };
    Value::map([
        ("depth", NdArray::from_f32(vec![f.height, f.width], &f.depth).unwrap().into()),
        ("intrinsics", NdArray::from_f64(vec![3, 3], &k).unwrap().into()),
        ("pose", pose.to_value()),
    ])
}
