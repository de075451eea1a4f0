//! A six-joint arm with every supported joint kind (revolute, prismatic, continuous, fixed, and
//! a finger branch off the chain): loading and its errors, arm order, FK of any link, the
//! Jacobian against finite differences, IK, and the fixed-size chain against the dynamic one.
#![allow(clippy::unwrap_used)]

use std::collections::HashMap;

use gap_kinematics::{Chain, FixedChain, IkOptions, JointKind, KinematicsError, rotation_error};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const ARM: &str = r#"<robot name="testarm">
  <link name="base"/> <link name="l1"/> <link name="l2"/> <link name="l3"/> <link name="l4"/>
  <link name="l5"/> <link name="l6"/> <link name="tool"/> <link name="finger"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="10" velocity="2.0"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.1" rpy="0.1 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.7" upper="1.7" effort="10" velocity="2.0"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 2"/>
    <limit lower="0.0" upper="0.4" effort="10" velocity="0.5"/></joint>
  <joint name="j4" type="continuous"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.05 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="l5"/>
    <origin xyz="0 0 0.1" rpy="0 0.2 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="3.0"/></joint>
  <joint name="j6" type="revolute"><parent link="l5"/><child link="l6"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="3.0"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l6"/><child link="tool"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/></joint>
  <joint name="finger_joint" type="prismatic"><parent link="l6"/><child link="finger"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="10" velocity="0.2"/></joint>
</robot>"#;

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

fn arm() -> Chain {
    Chain::from_urdf_str(ARM, "base", "tool").unwrap()
}

const HOME: [f64; 6] = [0.0, 0.4, 0.1, 0.0, 0.8, 0.0];

fn random_q(chain: &Chain, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let (lo, hi) = chain.limits();
    (0..chain.dof())
        .map(|k| {
            let (a, b) = (lo[k].max(-3.0), hi[k].min(3.0));
            let mid = 0.5 * (a + b);
            rng.random_range(mid - 0.4 * (b - a)..mid + 0.4 * (b - a))
        })
        .collect()
}

#[test]
fn chain_loads_and_names_its_errors() {
    let c = arm();
    assert_eq!(c.robot_name, "testarm");
    assert_eq!(c.joint_names(), names(&["j1", "j2", "j3", "j4", "j5", "j6"]));
    assert_eq!((c.base(), c.tip()), ("base", "tool"));
    let (lo, hi) = c.limits();
    assert_eq!((lo[2], hi[2]), (0.0, 0.4));
    assert_eq!((lo[3], hi[3]), (f64::NEG_INFINITY, f64::INFINITY), "continuous joints are unlimited");
    assert_eq!(c.velocity_limits()[3], f64::INFINITY, "no velocity limit given");
    assert_eq!(c.velocity_limits()[0], 2.0);
    let j3 = c.joints.iter().find(|j| j.name == "j3").unwrap();
    assert_eq!((j3.kind, j3.axis), (JointKind::Prismatic, Vector3::z()), "axes are normalised");
    assert!(c.has_link("finger") && c.has_link("base") && !c.has_link("nowhere"));
    let mut q = vec![5.0, 0.0, -1.0, 9.0, 0.0, 0.0];
    assert!(c.clamp(&mut q));
    assert_eq!(q, vec![2.9, 0.0, 0.0, 9.0, 0.0, 0.0]);

    let e = Chain::from_urdf_str_ordered(ARM, "base", "tool", &names(&["j1", "j2"])).unwrap_err();
    assert!(matches!(e, KinematicsError::JointMismatch { .. }), "{e}");
    assert!(e.to_string().contains("are [\"j1\", \"j2\", \"j3\", \"j4\", \"j5\", \"j6\"]"), "{e}");
    let e = Chain::from_urdf_str(ARM, "base", "tool9").unwrap_err();
    assert!(matches!(e, KinematicsError::UnknownLink { .. }), "{e}");
    let e = Chain::from_urdf_str(ARM, "tool", "base").unwrap_err();
    assert!(matches!(e, KinematicsError::NoChain { .. }), "{e}");
    let e = Chain::from_urdf_str(ARM, "finger", "tool").unwrap_err();
    assert!(matches!(e, KinematicsError::NoChain { .. }), "a sibling branch is no chain: {e}");
    assert!(matches!(Chain::from_urdf_str("<robot", "a", "b"), Err(KinematicsError::Parse(_))));
    let floating = ARM.replace(r#"name="j4" type="continuous""#, r#"name="j4" type="floating""#);
    let e = Chain::from_urdf_str(&floating, "base", "tool").unwrap_err();
    assert_eq!(e, KinematicsError::UnsupportedJoint("j4".into()));
    let e = FixedChain::<7>::new(arm()).unwrap_err();
    assert!(matches!(e, KinematicsError::JointCount { found: 6, expected: 7, .. }), "{e}");
}

#[test]
fn arm_order_may_differ_from_chain_order() {
    let c = arm();
    let mut order = c.joint_names();
    order.reverse();
    let r = Chain::from_urdf_str_ordered(ARM, "base", "tool", &order).unwrap();
    assert_eq!(r.joint_names(), order);
    let q = [0.4, -0.3, 0.2, 1.0, 0.5, -0.7];
    let mut rq = q;
    rq.reverse();
    let (a, b) = (c.fk(&q), r.fk(&rq));
    assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
    assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
    assert_eq!(r.limits().0[0], c.limits().0[5]);
    let tool = Isometry3::translation(0.0, 0.0, 0.02);
    let (_, ja) = c.jacobian(&q, &tool);
    let (_, jb) = r.jacobian(&rq, &tool);
    for k in 0..6 {
        assert_eq!(ja.column(k), jb.column(5 - k), "column {k}");
    }
}

#[test]
fn link_pose_matches_fk_and_follows_other_joints() {
    let c = arm();
    let q = [0.2, -0.3, 0.1, 2.1, 0.2, 0.7];
    let none = HashMap::new();
    let tip = c.link_pose(&q, &none, "tool").unwrap();
    assert!((tip.translation.vector - c.fk(&q).translation.vector).norm() < 1e-12);
    let l6 = c.link_pose(&q, &none, "l6").unwrap();
    assert!(((l6.inverse() * tip).translation.vector - Vector3::new(0.0, 0.0, 0.1)).norm() < 1e-12);
    let fingers = HashMap::from([("finger_joint".to_string(), 0.03)]);
    let finger = c.link_pose(&q, &fingers, "finger").unwrap();
    assert!(((l6.inverse() * finger).translation.vector - Vector3::new(0.0, 0.03, 0.05)).norm() < 1e-12);
    assert_eq!(c.link_pose(&q, &none, "base").unwrap(), Isometry3::identity());
    assert!(c.link_pose(&q, &none, "nowhere").is_none());
}

#[test]
fn jacobian_matches_finite_differences() {
    let c = arm();
    let tool =
        Isometry3::from_parts(Translation3::new(0.01, -0.02, 0.05), UnitQuaternion::from_euler_angles(0.3, 0.0, 0.1));
    let q = [0.1, -0.5, 0.2, -2.0, 0.3, 1.1];
    let (p0, jac) = c.jacobian(&q, &tool);
    assert_eq!(p0, c.fk(&q) * tool);
    let h = 1e-7;
    for col in 0..6 {
        let mut q1 = q;
        q1[col] += h;
        let p1 = c.fk(&q1) * tool;
        let dp = (p1.translation.vector - p0.translation.vector) / h;
        let dr = rotation_error(&p1.rotation, &p0.rotation) / h;
        for r in 0..3 {
            assert!((dp[r] - jac[(r, col)]).abs() < 1e-5, "linear ({r}, {col})");
            assert!((dr[r] - jac[(r + 3, col)]).abs() < 1e-5, "angular ({r}, {col})");
        }
    }
    let fixed = FixedChain::<6>::new(c.clone()).unwrap();
    let (p, fj) = fixed.jacobian(&q, &tool);
    assert_eq!(p, p0);
    assert!(fj.iter().zip(jac.iter()).all(|(a, b)| (a - b).abs() < 1e-15));
}

#[test]
fn ik_round_trips_fk_and_reports_unreachable_targets() {
    let c = arm();
    let tool = Isometry3::translation(0.0, 0.0, 0.03);
    let opts = IkOptions::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..15 {
        let q = random_q(&c, &mut rng);
        let target = c.fk(&q) * tool;
        let sol = c.solve_ik(&target, &tool, &HOME, Some(&HOME), &opts).expect("reachable");
        let got = c.fk(&sol.joints) * tool;
        assert!((got.translation.vector - target.translation.vector).norm() <= opts.position_tolerance_m);
        assert!(got.rotation.angle_to(&target.rotation) <= opts.rotation_tolerance_rad);
        assert!((sol.position_error_m - (got.translation.vector - target.translation.vector).norm()).abs() < 1e-12);
        let (lo, hi) = c.limits();
        assert!(sol.joints.iter().enumerate().all(|(k, v)| *v >= lo[k] && *v <= hi[k]));
    }
    // Seeded at the answer, IK stays there without iterating further.
    let q = [0.3, -0.4, 0.1, -2.2, 0.1, 0.9];
    let sol = c.solve_ik(&(c.fk(&q) * tool), &tool, &q, None, &opts).unwrap();
    assert_eq!((sol.joints.as_slice(), sol.iterations), (q.as_slice(), 1));
    // Out of reach: every attempt runs (seed, home, 8 restarts with the continuous joint drawn
    // in ±π), and the residual is the best attempt's.
    let far = Isometry3::translation(3.0, 0.0, 0.5);
    let e = c.solve_ik(&far, &tool, &HOME, Some(&HOME), &opts).unwrap_err();
    assert_eq!(e.attempts, 10, "{e}");
    assert!(e.position_error_m > 1.5 && e.to_string().starts_with("best residual"), "{e}");
    let e = c.solve_ik(&far, &tool, &HOME, None, &IkOptions { restarts: 0, ..opts.clone() }).unwrap_err();
    assert_eq!(e.attempts, 1);
    // Best effort returns its (clamped) attempt anyway.
    let best = c.ik_best_effort(&far, &tool, &HOME, &IkOptions { max_iterations: 5, ..opts });
    assert_eq!(best.iterations, 5);
    assert!(best.position_error_m > 1.5);
}

/// The fixed-size chain is the same computation on stack matrices: the answers agree to
/// rounding (the dynamic products may sum in another order), iteration counts exactly here.
#[test]
fn fixed_size_and_dynamic_chains_agree() {
    let c = arm();
    let fixed = FixedChain::<6>::new(c.clone()).unwrap();
    let tool = Isometry3::translation(0.0, 0.0, 0.03);
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for _ in 0..10 {
        let q: [f64; 6] = random_q(&c, &mut rng).try_into().unwrap();
        let seed: [f64; 6] = random_q(&c, &mut rng).try_into().unwrap();
        assert_eq!(fixed.fk(&q), c.fk(&q));
        let target = c.fk(&q) * tool;
        let a = fixed.solve_ik(&target, &tool, &seed, Some(&HOME), &IkOptions::default()).unwrap();
        let b = c.solve_ik(&target, &tool, &seed, Some(&HOME), &IkOptions::default()).unwrap();
        assert!(a.joints.iter().zip(&b.joints).all(|(x, y)| (x - y).abs() < 1e-9), "{a:?} vs {b:?}");
        assert_eq!(a.iterations, b.iterations);
    }
    assert_eq!(fixed.limits().0.to_vec(), c.limits().0);
    let mut q = [9.0; 6];
    assert!(fixed.clamp(&mut q));
    assert_eq!(q[0], 2.9);
    assert_eq!(fixed.chain().dof(), 6);
}
