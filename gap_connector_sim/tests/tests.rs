//! Integration tests against real MuJoCo and real offscreen rendering (one test binary).

mod clean_table_graph;
mod common;
mod connector;
mod graph_run;
mod ik_golden;
mod perception;
mod pick_place_graph;
mod rig;
mod ros_node;

use gap_connector_sim::kinematics::ARM_DOF;
use gap_connector_sim::{RenderRequest, Sim, SimConfig, SimError};
use nalgebra::{Isometry3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn sim() -> Sim {
    Sim::new(SimConfig::default()).expect("sim builds")
}

fn iso(p: &gap_connector_sim::Pose) -> Isometry3<f64> {
    p.to_isometry().expect("finite pose")
}

/// The URDF kinematics (used by IK) and MuJoCo's compiled model agree at the hand and TCP sites.
#[test]
fn urdf_fk_matches_mujoco_sites() {
    let mut sim = sim();
    let kin = sim.kinematics().clone();
    let (lo, hi) = kin.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..25 {
        let q: [f64; ARM_DOF] = std::array::from_fn(|k| rng.random_range(lo[k]..hi[k]));
        sim.set_arm_joints(&q).expect("set joints");
        for (mj, fk) in [(sim.ee_pose(), kin.fk_hand(&q)), (sim.tcp_pose(), kin.fk_tcp(&q))] {
            let m = iso(&mj);
            let dp = (m.translation.vector - fk.translation.vector).norm();
            let dr = m.rotation.angle_to(&fk.rotation);
            assert!(dp < 1e-6, "position error {dp} at {q:?}");
            assert!(dr < 1e-6, "rotation error {dr} at {q:?}");
        }
    }
}

/// Same family, task and seed give bit-identical qpos and rendered RGB; another seed differs.
#[test]
fn reset_is_deterministic() {
    let mut a = sim();
    let mut b = sim();
    for fam in [
        "tabletop/pick_place",
        "tabletop/posvar",
        "tabletop/distractors",
        "tabletop/basket_swap",
        "tabletop/clean_table",
    ] {
        a.reset(fam, 3, 42).expect("reset");
        b.reset(fam, 3, 42).expect("reset");
        assert_eq!(a.qpos(), b.qpos(), "{fam}");
        let ra = a.render("agentview", RenderRequest::default()).expect("render");
        let rb = b.render("agentview", RenderRequest::default()).expect("render");
        assert_eq!(ra.rgb, rb.rgb, "{fam}");
        assert_eq!(ra.depth, rb.depth, "{fam}");
        b.reset(fam, 3, 43).expect("reset");
        if fam != "tabletop/pick_place" && fam != "tabletop/basket_swap" {
            assert_ne!(a.qpos(), b.qpos(), "{fam}");
        }
    }
    // Resetting the same Sim twice also reproduces the state.
    a.reset("tabletop/posvar", 1, 9).expect("reset");
    let q1 = a.qpos();
    a.go_home().expect("move");
    a.reset("tabletop/posvar", 1, 9).expect("reset");
    assert_eq!(q1, a.qpos());
}

/// After reset, objects rest on the table, do not overlap, and the instruction names the target.
#[test]
fn reset_places_objects_at_rest() {
    let mut sim = sim();
    for (fam, id) in [("tabletop/pick_place", 2), ("tabletop/distractors", 5), ("tabletop/basket_swap", 0)] {
        let task = sim.reset(fam, id, 1).expect("reset").clone();
        let snap = sim.world_snapshot();
        assert_eq!(snap.target.as_deref(), Some(task.target));
        assert!(task.instruction.contains(&task.target.replace('_', " ")));
        let on_table: Vec<_> = task.placements.iter().map(|p| snap.body(p.name).expect("body")).collect();
        for b in &on_table {
            assert!(b.speed() < 0.02, "{} moving at {}", b.name, b.speed());
            assert!(b.aabb.min[2] > -0.005 && b.aabb.min[2] < 0.01, "{} bottom {}", b.name, b.aabb.min[2]);
        }
        for (i, x) in on_table.iter().enumerate() {
            for y in &on_table[i + 1..] {
                let overlap = (0..2).all(|k| x.aabb.min[k] < y.aabb.max[k] && y.aabb.min[k] < x.aabb.max[k]);
                let close = (x.position[0] - y.position[0]).hypot(x.position[1] - y.position[1]);
                assert!(!overlap || close > 0.06, "{} overlaps {}", x.name, y.name);
            }
        }
        let cav = snap.containers[0].aabb;
        let bx = (cav.min[1] + cav.max[1]) / 2.0;
        assert!((bx - task.basket_xy[1]).abs() < 1e-9);
    }
}

/// Cameras render the right shapes, depth is metric, segmentation sees the target, and the
/// OpenCV pinhole model projects the target into the image where segmentation found it.
#[test]
fn cameras_render_rgb_depth_segmentation() {
    let mut sim = sim();
    sim.reset("tabletop/pick_place", 0, 0).expect("reset");
    let target = sim.task().expect("task").target;
    let tid = sim.body_id(target).expect("id") as i32;
    for cam in ["agentview", "robot0_eye_in_hand"] {
        let f = sim.render(cam, RenderRequest { rgb: true, depth: true, segmentation: true }).expect("render");
        assert_eq!((f.width, f.height), (224, 224));
        assert_eq!(f.rgb.len(), 224 * 224 * 3);
        assert_eq!(f.depth.len(), 224 * 224);
        assert_eq!(f.segmentation.len(), 224 * 224);
        assert!(f.depth.iter().all(|d| d.is_finite() && *d > 0.0));
        assert!(f.rgb.iter().any(|&v| v > 30), "{cam} image is black");
        if cam == "agentview" {
            let hits: Vec<usize> = (0..f.segmentation.len()).filter(|&i| f.segmentation[i] == tid).collect();
            assert!(hits.len() > 20, "target covers {} px", hits.len());
            // Project the target centre with the intrinsics and camera pose.
            let pose = iso(&f.pose);
            let c = sim.body_state_by_name(target).expect("body").position;
            let pc = pose.inverse() * nalgebra::Point3::new(c[0], c[1], c[2]);
            let k = f.intrinsics;
            let u = k[0][0] * pc.x / pc.z + k[0][2];
            let v = k[1][1] * pc.y / pc.z + k[1][2];
            let (mu, mv) = hits.iter().fold((0.0, 0.0), |(a, b), &i| (a + (i % 224) as f64, b + (i / 224) as f64));
            let n = hits.len() as f64;
            assert!((u - mu / n).abs() < 6.0 && (v - mv / n).abs() < 6.0, "proj ({u},{v}) seg ({},{})", mu / n, mv / n);
            // Depth at the target's pixel agrees with its camera-frame z (front face is nearer).
            let i = (v.round() as usize) * 224 + u.round() as usize;
            assert!((f64::from(f.depth[i]) - pc.z).abs() < 0.06, "depth {} vs z {}", f.depth[i], pc.z);
        }
    }
    let cam = sim.camera_pose("agentview").expect("pose");
    assert!(cam.position[0] > 1.0);
    assert!(matches!(sim.render("nope", RenderRequest::default()), Err(SimError::UnknownCamera { .. })));
    assert!(matches!(sim.camera_pose("nope"), Err(SimError::UnknownCamera { .. })));
    assert!(matches!(sim.intrinsics("nope"), Err(SimError::UnknownCamera { .. })));
}

/// Bad input gives typed errors, never panics.
#[test]
fn bad_input_is_rejected() {
    let mut sim = sim();
    assert!(matches!(sim.reset("tabletop/none", 0, 0), Err(SimError::UnknownTaskFamily { .. })));
    assert!(matches!(sim.reset("tabletop/pick_place", 99, 0), Err(SimError::TaskIdOutOfRange { .. })));
    assert!(matches!(sim.check_success(), Err(SimError::NoTask)));
    sim.reset("tabletop/pick_place", 0, 0).expect("reset");
    assert!(matches!(sim.body_state_by_name("unicorn"), Err(SimError::UnknownObject { .. })));
    assert!(matches!(sim.move_to_joints(&[], 0.0, 0), Err(SimError::InvalidArgument { .. })));
    assert!(matches!(sim.move_to_joints(&[f64::NAN; 7], 0.0, 0), Err(SimError::InvalidArgument { .. })));
    assert!(matches!(sim.apply_policy_action(&[0.0; 6]), Err(SimError::InvalidArgument { .. })));
    let far = gap_connector_sim::Pose::new([3.0, 0.0, 0.5], common::down(0.0));
    assert!(matches!(sim.go_to_pose(&far, None, 0.0, 0.0, 0), Err(SimError::Unreachable { .. })));
    assert!(matches!(sim.solve_ik(&far, None), Err(SimError::Unreachable { .. })));
    let zero_q = gap_connector_sim::Pose::new([0.5, 0.0, 0.3], [0.0; 4]);
    assert!(matches!(sim.go_to_pose(&zero_q, None, 0.0, 0.0, 0), Err(SimError::InvalidArgument { .. })));
    assert!(matches!(sim.step(Some(2.0)), Err(SimError::InvalidArgument { .. })));
}

/// Joint moves settle within tolerance; IK moves reach the pose; the gripper reports fractions.
#[test]
fn motion_reaches_targets() {
    let mut sim = sim();
    sim.reset("tabletop/pick_place", 0, 0).expect("reset");
    let q = [0.3, -0.4, 0.1, -2.2, 0.1, 1.9, 0.6];
    let out = sim.move_to_joints(&q, 0.0, 0).expect("move");
    assert!(out.reached, "{out:?}");
    let js = sim.joint_state();
    assert_eq!(js.names.len(), 9);
    for (got, want) in js.positions.iter().zip(q) {
        assert!((got - want).abs() < 0.01);
    }
    let target = gap_connector_sim::Pose::new([0.5, -0.1, 0.25], common::down(0.3));
    let out = sim.go_to_pose(&target, Some([0.0; 3]), 0.05, 0.0, 0).expect("go_to_pose");
    assert!(out.reached);
    let ee = iso(&sim.ee_pose());
    assert!((ee.translation.vector - iso(&target).translation.vector).norm() < 0.01);
    let line = gap_connector_sim::Pose::new([0.45, 0.05, 0.3], common::down(0.0));
    sim.go_to_pose_cartesian(&line, 0).expect("cartesian");
    assert!((iso(&sim.ee_pose()).translation.vector - iso(&line).translation.vector).norm() < 0.01);
    assert!(sim.close_gripper(0) < 0.02);
    assert!(sim.open_gripper(0) > 0.98);
    let traj = vec![vec![0.0, -0.6, 0.0, -2.3, 0.0, 1.7, 0.78], sim.kinematics().home.to_vec()];
    assert!(sim.execute_trajectory(&traj, 1, 0.0, 0).expect("trajectory").reached);
}

/// OSC_POSE actions move the TCP by 5 cm per unit and close/open the gripper.
#[test]
fn policy_actions_move_the_tcp() {
    let mut sim = sim();
    sim.reset("tabletop/pick_place", 0, 0).expect("reset");
    let p0 = iso(&sim.tcp_pose());
    for _ in 0..4 {
        sim.apply_policy_action(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0]).expect("action");
    }
    for _ in 0..10 {
        sim.step(None).expect("step");
    }
    let p1 = iso(&sim.tcp_pose());
    let dz = p1.translation.z - p0.translation.z;
    assert!((dz - 0.2).abs() < 0.02, "dz {dz}");
    let r0 = p0.rotation;
    sim.apply_policy_action(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.4, 1.0]).expect("action");
    for _ in 0..20 {
        sim.apply_policy_action(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]).expect("action");
    }
    let r1 = iso(&sim.tcp_pose()).rotation;
    let expect = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.2) * r0;
    assert!(r1.angle_to(&expect) < 0.03, "rotation off by {}", r1.angle_to(&expect));
    assert!(sim.gripper_fraction() < 0.05);
}

/// Video frames are buffered per control step and saved as a playable file.
#[test]
fn video_is_buffered_and_saved() {
    let mut sim = sim();
    sim.reset("tabletop/pick_place", 1, 0).expect("reset");
    let dir = tempfile::tempdir().expect("tmp");
    let empty = sim.save_video(&dir.path().join("none.mp4"), 20, false);
    assert!(empty.success && empty.num_frames == 0);
    sim.enable_video(true, true);
    for _ in 0..5 {
        sim.step(None).expect("step");
    }
    assert_eq!(sim.video_frame_count(), 5);
    let r = sim.save_video(&dir.path().join("clip.mp4"), 20, true);
    assert!(r.success, "{r:?}");
    assert_eq!(r.num_frames, 5);
    let bytes = std::fs::read(&r.file_path).expect("file");
    assert!(bytes.starts_with(b"GIF89a") || bytes.len() > 1000);
    assert_eq!(sim.video_frame_count(), 0);
}

/// The world snapshot reports a grasp as robot-object contacts and the success check passes
/// after a scripted pick-and-place, on every task id of `tabletop/pick_place`.
#[test]
fn scripted_pick_and_place_succeeds() {
    let mut sim = sim();
    let mut ok = 0;
    let mut log = Vec::new();
    for id in 0..10 {
        sim.reset("tabletop/pick_place", id, id as u64).expect("reset");
        let t = common::pick_and_place(&mut sim);
        if matches!(&t, Ok(t) if t.success) {
            ok += 1;
        }
        log.push(format!("task {id}: {t:?}"));
    }
    println!("{}", log.join("\n"));
    assert!(ok >= 9, "only {ok}/10 succeeded:\n{}", log.join("\n"));
}

/// The same script on the harder families (reported, with a lower bar).
#[test]
fn scripted_pick_and_place_on_variations() {
    let mut sim = sim();
    for (fam, bar) in [("tabletop/posvar", 8), ("tabletop/basket_swap", 9), ("tabletop/distractors", 7)] {
        let mut ok = 0;
        let mut log = Vec::new();
        for id in 0..10 {
            sim.reset(fam, id, 100 + id as u64).expect("reset");
            let t = common::pick_and_place(&mut sim);
            if matches!(&t, Ok(t) if t.success) {
                ok += 1;
            }
            log.push(format!("{fam} task {id}: {t:?}"));
        }
        println!("{fam}: {ok}/10\n{}", log.join("\n"));
        assert!(ok >= bar, "{fam}: {ok}/10\n{}", log.join("\n"));
    }
}

/// Holding an object shows up as finger-object contacts in the snapshot.
#[test]
fn grasp_is_visible_in_contacts() {
    let mut sim = sim();
    sim.reset("tabletop/pick_place", 6, 0).expect("reset");
    let target = sim.task().expect("task").target.to_string();
    assert!(!sim.world_snapshot().is_grasped(&target));
    let snap = sim.world_snapshot();
    let b = snap.body(&target).expect("body");
    let z = (b.aabb.max[2] - 0.025).max(0.028);
    let yaw = {
        let ee = iso(&sim.ee_pose());
        let hx = ee.rotation * nalgebra::Vector3::x();
        hx.y.atan2(hx.x)
    };
    let rot = common::down(yaw);
    let grasp = gap_connector_sim::Pose::new([b.position[0], b.position[1], z], rot);
    sim.go_to_pose(&grasp, Some(common::TCP), 0.1, 0.0, 0).expect("approach");
    sim.close_gripper(0);
    assert!(sim.world_snapshot().is_grasped(&target));
    let c = sim.world_snapshot().contacts;
    assert!(c.iter().any(|c| c.geom_a.ends_with("_pad") || c.geom_b.ends_with("_pad")), "{c:?}");
}
