//! The shipped configs load, fit their URDFs, and their kinematics are the sim's / Franka's.

use std::collections::HashMap;

use gap_connector_real::{Chain, Config};

use crate::common::*;

fn chain_of(config: &Config) -> Chain {
    let urdf = std::fs::read_to_string(&config.urdf).expect("urdf");
    Chain::from_urdf_str_ordered(&urdf, &config.base_frame, &config.ee_frame, &config.arm.joints).expect("chain")
}

/// A deterministic configuration inside both arms' limits.
fn config_at(i: usize, lo: &[f64], hi: &[f64]) -> Vec<f64> {
    (0..lo.len())
        .map(|k| {
            let s = (((i * 7 + k * 13) % 17) as f64 + 0.5) / 17.0;
            lo[k] + s * (hi[k] - lo[k])
        })
        .collect()
}

#[test]
fn shipped_configs_load_and_fit_their_urdfs() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    for file in ["sim_panda.yaml", "franka_fr3.yaml"] {
        let config = Config::load(&dir.join(file)).unwrap_or_else(|e| panic!("{e}"));
        let chain = chain_of(&config);
        assert_eq!(chain.dof(), 7, "{file}");
        let home = config.arm.home.clone().expect("home");
        let mut clamped = home.clone();
        assert!(!chain.clamp(&mut clamped), "{file}: home inside the limits");
        assert!(config.gripper.is_some(), "{file}");
        assert_eq!(config.default_tolerance_rad(), 0.01);
    }
}

/// `config/urdf/sim_panda.urdf` is the sim's own URDF: FK of every link agrees exactly.
#[test]
fn sim_panda_urdf_is_the_sims() {
    let config = Config::load(&sim_config_path()).unwrap();
    let ours = chain_of(&config);
    let sim_urdf = std::fs::read_to_string(root().join("gap_connector_sim/assets/panda.urdf")).unwrap();
    let sim = Chain::from_urdf_str_ordered(&sim_urdf, "panda_link0", "panda_hand", &config.arm.joints).unwrap();
    assert_eq!(ours.limits(), sim.limits());
    let (lo, hi) = ours.limits();
    let fingers = HashMap::from([("panda_finger_joint1".to_string(), 0.02), ("panda_finger_joint2".to_string(), 0.02)]);
    for i in 0..30 {
        let q = config_at(i, &lo, &hi);
        for link in ["panda_link4", "panda_hand", "panda_hand_tcp", "panda_leftfinger"] {
            let a = ours.link_pose(&q, &fingers, link).unwrap();
            let b = sim.link_pose(&q, &fingers, link).unwrap();
            assert!((a.translation.vector - b.translation.vector).norm() < 1e-12, "{link} at {q:?}");
            assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
        }
    }
}

/// The hand-written FR3 URDF has the Panda's kinematics (Franka's published parameters are the
/// same for both arms), the FR3's limits, and the known "ready" pose.
#[test]
fn fr3_urdf_has_franka_kinematics() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    let fr3_config = Config::load(&dir.join("franka_fr3.yaml")).unwrap();
    let fr3 = chain_of(&fr3_config);
    let sim_config = Config::load(&sim_config_path()).unwrap();
    let panda = chain_of(&sim_config);
    let (flo, fhi) = fr3.limits();
    let (plo, phi) = panda.limits();
    let lo: Vec<f64> = flo.iter().zip(&plo).map(|(a, b)| a.max(*b)).collect();
    let hi: Vec<f64> = fhi.iter().zip(&phi).map(|(a, b)| a.min(*b)).collect();
    for i in 0..30 {
        let q = config_at(i, &lo, &hi);
        let (a, b) = (fr3.fk(&q), panda.fk(&q));
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
    }
    assert_eq!((flo[5], fhi[5]), (0.5445, 4.5169), "FR3 joint 6 range");
    assert_eq!(fr3.velocity_limits()[4], 5.26);
    // Ready pose: Franka's documented end-effector position (0.307, 0, 0.487) m is the hand
    // TCP; the hand frame sits 0.1034 m above it, pointing straight down.
    let home = fr3_config.arm.home.clone().unwrap();
    let hand = fr3.fk(&home);
    let t = hand.translation.vector;
    assert!((t.x - 0.3069).abs() < 1e-3 && t.y.abs() < 1e-9 && (t.z - 0.5903).abs() < 1e-3, "{t:?}");
    assert!((hand.rotation * nalgebra::Vector3::z()).z < -0.999);
    let tcp = fr3.link_pose(&home, &HashMap::new(), "fr3_hand_tcp").unwrap().translation.vector;
    assert!((tcp.x - 0.3069).abs() < 1e-3 && (tcp.z - 0.4869).abs() < 1e-3, "{tcp:?}");
}
