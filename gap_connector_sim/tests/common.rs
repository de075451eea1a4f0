//! Shared helpers: a scripted top-down pick-and-place.

use gap_connector_sim::{Pose, Sim, SimError};
use nalgebra::{UnitQuaternion, Vector3};

/// TCP offset that makes a go_to_pose target the fingertip centre.
pub const TCP: [f64; 3] = [0.0, 0.0, -0.1034];

fn yaw_of(q: [f64; 4]) -> f64 {
    let [w, x, y, z] = q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

fn wrap(a: f64) -> f64 {
    let mut a = a;
    while a > std::f64::consts::PI {
        a -= 2.0 * std::f64::consts::PI;
    }
    while a < -std::f64::consts::PI {
        a += 2.0 * std::f64::consts::PI;
    }
    a
}

/// Top-down orientation with the hand x axis at `yaw` (fingers close along hand y).
pub fn down(yaw: f64) -> [f64; 4] {
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let c = q.quaternion();
    [c.w, c.i, c.j, c.k]
}

/// What a scripted trial saw.
#[derive(Debug)]
#[allow(dead_code)] // Read through Debug in test logs.
pub struct Trial {
    pub success: bool,
    pub grip_fraction: f64,
    pub note: String,
}

/// Picks the task's target and drops it in the basket.
pub fn pick_and_place(sim: &mut Sim) -> Result<Trial, SimError> {
    let target = sim.world_snapshot().target.ok_or(SimError::NoTask)?;
    pick_and_place_at(sim, &target, [0.0, 0.0])
}

/// Picks `target` (ground truth) and drops it in the basket, `offset` (world x, y, metres) from
/// the cavity's centre.
pub fn pick_and_place_at(sim: &mut Sim, target: &str, offset: [f64; 2]) -> Result<Trial, SimError> {
    let snap = sim.world_snapshot();
    let target = target.to_string();
    let body = snap.body(&target).ok_or(SimError::NoTask)?.clone();
    let half = body.half_extents.unwrap_or([0.03, 0.03, 0.03]);
    // Yaw of the hand x axis now (at home after reset).
    let ee = sim.ee_pose().to_isometry()?;
    let hx = ee.rotation * Vector3::x();
    let home_yaw = hx.y.atan2(hx.x);
    let is_cyl = (half[0] - half[1]).abs() < 1e-9;
    let yaw = if is_cyl {
        home_yaw
    } else {
        let th = yaw_of(body.quaternion_wxyz);
        let a = wrap(th - home_yaw);
        let b = wrap(th + std::f64::consts::PI - home_yaw);
        home_yaw + if a.abs() < b.abs() { a } else { b }
    };
    let top = body.aabb.max[2];
    let grasp_z = (top - 0.025).max(0.028);
    let [x, y, _] = body.position;
    let rot = down(yaw);
    sim.open_gripper(0);
    let grasp = Pose::new([x, y, grasp_z], rot);
    sim.go_to_pose(&grasp, Some(TCP), 0.12, 0.0, 0)?;
    // Straight down for the last part.
    let hand_at = |p: [f64; 3]| {
        let iso = Pose::new(p, rot).to_isometry().map(|i| i * nalgebra::Translation3::new(TCP[0], TCP[1], TCP[2]));
        iso.map(|i| Pose::from_isometry(&i))
    };
    sim.go_to_pose_cartesian(&hand_at([x, y, grasp_z])?, 0)?;
    let grip = sim.close_gripper(0);
    sim.go_to_pose_cartesian(&hand_at([x, y, grasp_z + 0.2])?, 0)?;
    let cav = sim.basket_cavity();
    let bx = (cav.min[0] + cav.max[0]) / 2.0 + offset[0];
    let by = (cav.min[1] + cav.max[1]) / 2.0 + offset[1];
    let carry_z = cav.max[2] + (grasp_z - body.aabb.min[2]) + 0.05;
    sim.go_to_pose(&Pose::new([bx, by, carry_z], rot), Some(TCP), 0.0, 0.0, 0)?;
    sim.open_gripper(0);
    sim.go_to_pose_cartesian(&hand_at([bx, by, carry_z + 0.1])?, 0)?;
    for _ in 0..10 {
        sim.step(None)?;
    }
    let s = sim.check_success()?;
    let tb = sim.body_state_by_name(&target)?;
    Ok(Trial {
        success: s.task_completed,
        grip_fraction: grip,
        note: format!("{target}: final pos {:?} speed {:.3}", tb.position, tb.speed()),
    })
}
