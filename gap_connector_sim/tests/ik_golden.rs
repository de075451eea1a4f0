//! The simulator's IK answers, bit for bit, against a golden file recorded from the
//! implementation every benchmark and success rate was measured with.
//!
//! Each line of `tests/data/ik_golden.txt` is one case: its name, then either `ok` and the
//! joints, residuals and iteration count (f64 as hex bits), or `err` and the error text. The
//! cases cover reachable targets from the home seed and from random seeds, targets with the TCP
//! as the tool, configurations at the joint limits, unreachable targets (every restart used),
//! the Cartesian path's no-restart options, the policy step's best-effort IK, and other restart
//! seeds; plus FK and the Jacobian at a few configurations.
//!
//! To re-record after an intended change: `GAP_BLESS_IK_GOLDEN=1 cargo nextest run -p
//! gap_connector_sim -E 'test(ik_golden)'`.

use std::fmt::Write as _;

use gap_connector_sim::kinematics::{ARM_DOF, ArmJoints, PANDA_HOME};
use gap_connector_sim::{ArmKinematics, IkOptions, IkSolution, SimError};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ik_golden.txt");

fn bits(v: f64) -> String {
    format!("{:016x}", v.to_bits())
}

fn joints_line(q: &ArmJoints) -> String {
    q.iter().map(|v| bits(*v)).collect::<Vec<_>>().join(" ")
}

fn solution_line(s: &IkSolution) -> String {
    format!(
        "ok {} pe {} re {} it {}",
        joints_line(&s.joints),
        bits(s.position_error_m),
        bits(s.rotation_error_rad),
        s.iterations
    )
}

fn result_line(r: Result<IkSolution, SimError>) -> String {
    match r {
        Ok(s) => solution_line(&s),
        Err(e) => format!("err {e}"),
    }
}

fn iso_line(t: &Isometry3<f64>) -> String {
    let q = t.rotation.quaternion();
    let v = t.translation.vector;
    [v.x, v.y, v.z, q.w, q.i, q.j, q.k].iter().map(|x| bits(*x)).collect::<Vec<_>>().join(" ")
}

/// A configuration drawn inside `fraction` of the limits' span around their middle.
fn random_joints(kin: &ArmKinematics, rng: &mut ChaCha8Rng, fraction: f64) -> ArmJoints {
    let (lo, hi) = kin.limits();
    std::array::from_fn(|k| {
        let mid = 0.5 * (lo[k] + hi[k]);
        let half = 0.5 * (hi[k] - lo[k]) * fraction;
        rng.random_range(mid - half..mid + half)
    })
}

fn cases() -> Vec<(String, String)> {
    let kin = ArmKinematics::panda().expect("urdf");
    let identity = Isometry3::identity();
    let tcp = kin.hand_to_tcp;
    let default = IkOptions::default();
    let cartesian = IkOptions { restarts: 0, ..IkOptions::default() };
    let policy = IkOptions { restarts: 0, max_iterations: 40, ..IkOptions::default() };
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut out = Vec::new();
    let mut push = |name: String, line: String| out.push((name, line));

    for i in 0..12 {
        let q = random_joints(&kin, &mut rng, 0.8);
        push(format!("fk_hand {i}"), iso_line(&kin.fk_hand(&q)));
        push(format!("fk_tcp {i}"), iso_line(&kin.fk_tcp(&q)));
        let target = kin.fk_hand(&q);
        push(format!("reachable_home {i}"), result_line(kin.solve_ik(&target, &identity, &PANDA_HOME, &default)));
        let seed = random_joints(&kin, &mut rng, 1.0);
        push(format!("reachable_random_seed {i}"), result_line(kin.solve_ik(&target, &identity, &seed, &default)));
        let target_tcp = kin.fk_tcp(&q);
        push(format!("reachable_tcp {i}"), result_line(kin.solve_ik(&target_tcp, &tcp, &seed, &default)));
    }
    for i in 0..4 {
        let q = random_joints(&kin, &mut rng, 0.8);
        let (_, jac) = kin.jacobian(&q, &tcp);
        push(format!("jacobian {i}"), jac.iter().map(|v| bits(*v)).collect::<Vec<_>>().join(" "));
    }
    // At the limits: every joint pinned to one side, the target its FK.
    let (lo, hi) = kin.limits();
    for (i, pick) in [0b0000000u32, 0b1111111, 0b1010101, 0b0101010, 0b0011100].iter().enumerate() {
        let q: ArmJoints = std::array::from_fn(|k| if pick & (1 << k) != 0 { hi[k] } else { lo[k] });
        let target = kin.fk_hand(&q);
        push(format!("at_limits {i}"), result_line(kin.solve_ik(&target, &identity, &PANDA_HOME, &default)));
        let near: ArmJoints = std::array::from_fn(|k| q[k] * 0.97);
        let target = kin.fk_hand(&near);
        push(format!("near_limits {i}"), result_line(kin.solve_ik(&target, &identity, &q, &default)));
    }
    // Unreachable: every restart runs, and the best residual is reported.
    for (i, (x, y, z)) in [(2.0, 0.0, 0.5), (0.0, 0.0, -1.0), (0.3, 0.9, 0.9), (0.05, 0.0, 0.1)].iter().enumerate() {
        let target = Isometry3::from_parts(Translation3::new(*x, *y, *z), UnitQuaternion::identity());
        push(format!("unreachable {i}"), result_line(kin.solve_ik(&target, &identity, &PANDA_HOME, &default)));
        let seeded = IkOptions { rng_seed: 11 + i as u64, ..IkOptions::default() };
        push(format!("unreachable_seed {i}"), result_line(kin.solve_ik(&target, &identity, &PANDA_HOME, &seeded)));
    }
    // Reachable only from a restart: positions behind and beside the base, hand pointing down.
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    for (i, (x, y, z)) in [(-0.4, 0.1, 0.4), (0.0, -0.5, 0.3), (-0.2, -0.4, 0.6), (0.6, 0.0, 0.05)].iter().enumerate() {
        let target = Isometry3::from_parts(Translation3::new(*x, *y, *z), down);
        push(format!("restart {i}"), result_line(kin.solve_ik(&target, &identity, &PANDA_HOME, &default)));
        for rng_seed in [1u64, 99] {
            let o = IkOptions { rng_seed, restarts: 3, ..IkOptions::default() };
            push(
                format!("restart {i} seed {rng_seed}"),
                result_line(kin.solve_ik(&target, &identity, &PANDA_HOME, &o)),
            );
        }
    }
    // The Cartesian path: waypoints 5 mm apart, no restarts, each seeded from the last.
    let mut seed = PANDA_HOME;
    let start = kin.fk_hand(&seed);
    for i in 1..=20 {
        let p = start.translation.vector + Vector3::new(0.01, -0.012, -0.008) * f64::from(i);
        let wp = Isometry3::from_parts(Translation3::from(p), start.rotation);
        let r = kin.solve_ik(&wp, &identity, &seed, &cartesian);
        if let Ok(s) = &r {
            seed = s.joints;
        }
        push(format!("cartesian {i}"), result_line(r));
    }
    // The policy step: small TCP moves, 40 iterations, best effort when IK fails.
    let mut q = PANDA_HOME;
    for i in 0..30 {
        let t = kin.fk_tcp(&q);
        let a = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let w = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let scale = if i % 5 == 4 { 8.0 } else { 1.0 };
        let target = Isometry3::from_parts(
            Translation3::from(t.translation.vector + a * 0.05 * scale),
            UnitQuaternion::from_scaled_axis(w * 0.5) * t.rotation,
        );
        let solved = kin.solve_ik(&target, &tcp, &q, &policy);
        let best = kin.ik_best_effort(&target, &tcp, &q, &policy);
        push(format!("policy {i} best_effort"), solution_line(&best));
        q = match &solved {
            Ok(s) => s.joints,
            Err(_) => best.joints,
        };
        push(format!("policy {i}"), result_line(solved));
    }
    // Clamping: a seed outside the limits.
    let mut outside = PANDA_HOME;
    outside[3] = 0.5;
    outside[5] = -1.0;
    let mut clamped = outside;
    kin.clamp(&mut clamped);
    push("clamp".into(), joints_line(&clamped));
    let target = kin.fk_hand(&PANDA_HOME);
    push("outside_seed".into(), result_line(kin.solve_ik(&target, &identity, &outside, &default)));
    push("outside_seed best_effort".into(), solution_line(&kin.ik_best_effort(&target, &identity, &outside, &policy)));
    assert_eq!(ARM_DOF, 7);
    out
}

#[test]
fn ik_golden_answers_are_unchanged() {
    let cases = cases();
    let mut text = String::new();
    for (name, line) in &cases {
        let _ = writeln!(text, "{name}: {line}");
    }
    if std::env::var_os("GAP_BLESS_IK_GOLDEN").is_some() {
        std::fs::create_dir_all(std::path::Path::new(GOLDEN).parent().expect("dir")).expect("mkdir");
        std::fs::write(GOLDEN, &text).expect("write golden");
        return;
    }
    let golden = std::fs::read_to_string(GOLDEN).expect("tests/data/ik_golden.txt (record with GAP_BLESS_IK_GOLDEN=1)");
    let want: Vec<&str> = golden.lines().collect();
    let got: Vec<&str> = text.lines().collect();
    assert_eq!(want.len(), got.len(), "number of cases");
    let differ: Vec<String> =
        want.iter().zip(&got).filter(|(w, g)| w != g).map(|(w, g)| format!("want {w}\n got {g}")).collect();
    assert!(differ.is_empty(), "{} of {} cases differ:\n{}", differ.len(), want.len(), differ.join("\n"));
}
