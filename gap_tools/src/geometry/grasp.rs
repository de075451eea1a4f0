//! Top-down parallel-jaw grasps from an oriented bounding box.
//!
//! The gripper frame follows the Franka hand: z is the approach direction (pointing down for a
//! top-down grasp), the fingers close along y, and x = y × z follows the object's long side.
//! A candidate's pose is the **fingertip centre** (TCP) at the grasp depth, in the world frame;
//! its pregrasp pose is the same rotation `approach_m` higher.

use std::f64::consts::PI;

use super::math::{V3, add, cross, dot, normalize, quaternion_from_axes, scale};
use super::obb::Obb;

/// Knobs of [`top_down_grasps`]; `Default` is a Franka-class gripper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspParams {
    /// The widest the gripper opens, metres.
    pub max_width_m: f64,
    /// Free space added on each side of the object to the opening, metres.
    pub clearance_m: f64,
    /// How far below the object's top the fingertips close, metres.
    pub grasp_depth_m: f64,
    /// Height of the pregrasp pose above the grasp pose, metres.
    pub approach_m: f64,
    /// The fingertips never go below this world z (table top plus margin), metres.
    pub min_z_m: Option<f64>,
    /// The preferred yaw of the gripper's x axis about world z, radians (e.g. the hand's now).
    pub reference_yaw_rad: f64,
    /// Grasp positions along the object's long side (1: the centre only).
    pub num_offsets: usize,
}

impl Default for GraspParams {
    fn default() -> Self {
        GraspParams {
            max_width_m: 0.08,
            clearance_m: 0.01,
            grasp_depth_m: 0.025,
            approach_m: 0.10,
            min_z_m: None,
            reference_yaw_rad: 0.0,
            num_offsets: 3,
        }
    }
}

/// One grasp candidate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grasp {
    /// Fingertip centre, world frame, metres.
    pub position: V3,
    /// Gripper orientation, scalar first.
    pub quaternion_wxyz: [f64; 4],
    /// Pregrasp fingertip centre (`approach_m` above `position`).
    pub pregrasp_position: V3,
    /// Yaw of the gripper's x axis about world z, radians, in (-π, π].
    pub yaw_rad: f64,
    /// Opening to command before closing: object width plus clearance, at most `max_width_m`.
    pub width_m: f64,
    /// The object's extent between the fingers, metres.
    pub object_width_m: f64,
    /// Offset of the grasp from the box centre along the long side, metres.
    pub offset_m: f64,
    /// In [0, 1], higher is better: centred, across the short side, close to the reference yaw,
    /// with room to spare in the gripper.
    pub score: f64,
}

/// Half the box's extent along the world direction `d` (a unit vector).
fn half_width_along(obb: &Obb, d: V3) -> f64 {
    (0..3).map(|i| obb.half_extents[i] * dot(obb.axes[i], d).abs()).sum()
}

/// Wraps an angle into (-π, π].
fn wrap_pi(a: f64) -> f64 {
    let a = (a + PI).rem_euclid(2.0 * PI) - PI;
    if a <= -PI { a + 2.0 * PI } else { a }
}

/// Top-down grasps across the box's short horizontal side, best first. Across the long side
/// too (ranked lower) when it also fits. Fails with the reason when no side fits the gripper.
pub fn top_down_grasps(obb: &Obb, p: &GraspParams) -> Result<Vec<Grasp>, String> {
    let vertical = (0..3).max_by(|&i, &j| obb.axes[i][2].abs().total_cmp(&obb.axes[j][2].abs())).unwrap_or(2);
    let horizontal: Vec<V3> =
        (0..3).filter(|&i| i != vertical).filter_map(|i| normalize([obb.axes[i][0], obb.axes[i][1], 0.0])).collect();
    if horizontal.len() != 2 {
        return Err("the box has no horizontal side to grasp across".into());
    }
    let (bottom, top) = obb.z_range();
    let mut grasp_z = (top - p.grasp_depth_m).max(bottom + (0.01f64).min((top - bottom) / 2.0));
    if let Some(min_z) = p.min_z_m {
        grasp_z = grasp_z.max(min_z);
    }
    let mut across: Vec<(V3, f64)> = horizontal.iter().map(|d| (*d, half_width_along(obb, *d))).collect();
    across.sort_by(|a, b| a.1.total_cmp(&b.1));
    let narrowest = 2.0 * across[0].1;
    if narrowest > p.max_width_m {
        return Err(format!(
            "the object is {narrowest:.3} m across its narrowest side; the gripper opens at most {:.3} m",
            p.max_width_m
        ));
    }
    let down = [0.0, 0.0, -1.0];
    let mut out = Vec::new();
    for (rank, (closing, half_across)) in across.iter().enumerate() {
        let object_width = 2.0 * half_across;
        if object_width > p.max_width_m {
            continue;
        }
        let width = (object_width + 2.0 * p.clearance_m).min(p.max_width_m);
        for flip in [1.0, -1.0] {
            let y = scale(*closing, flip);
            let x = cross(y, down);
            let yaw = x[1].atan2(x[0]);
            let half_long = half_width_along(obb, x);
            let offsets: Vec<f64> = if p.num_offsets > 1 && half_long > 0.03 {
                let n = p.num_offsets;
                (0..n).map(|k| half_long * (k as f64 / (n - 1) as f64 - 0.5)).collect()
            } else {
                vec![0.0]
            };
            let yaw_gap = wrap_pi(yaw - p.reference_yaw_rad).abs();
            for offset in offsets {
                let mut score = 1.0
                    - 0.4 * offset.abs() / half_long.max(1e-9)
                    - 0.2 * yaw_gap / PI
                    - 0.2 * object_width / p.max_width_m;
                if rank > 0 {
                    score *= 0.5;
                }
                let centre = [obb.center[0], obb.center[1], grasp_z];
                let position = add(centre, scale(x, offset));
                out.push(Grasp {
                    position,
                    quaternion_wxyz: quaternion_from_axes([x, y, down]),
                    pregrasp_position: add(position, [0.0, 0.0, p.approach_m]),
                    yaw_rad: wrap_pi(yaw),
                    width_m: width,
                    object_width_m: object_width,
                    offset_m: offset,
                    score: score.clamp(0.0, 1.0),
                });
            }
        }
    }
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::math::{axes_from_quaternion, norm, rotate, sub};
    use super::*;

    fn upright(center: V3, half: V3, yaw: f64) -> Obb {
        let (s, c) = yaw.sin_cos();
        Obb { center, half_extents: half, axes: [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]] }
    }

    #[test]
    fn the_best_grasp_closes_across_the_short_side_at_the_centre() {
        let obb = upright([0.5, 0.1, 0.05], [0.06, 0.025, 0.05], 0.3);
        let grasps = top_down_grasps(&obb, &GraspParams::default()).unwrap();
        let best = grasps[0];
        assert!(norm(sub(best.position, [0.5, 0.1, 0.075])) < 1e-12, "{best:?}");
        assert!((best.yaw_rad - 0.3).abs() < 1e-9, "x follows the long side: {best:?}");
        assert!((best.object_width_m - 0.05).abs() < 1e-12 && (best.width_m - 0.07).abs() < 1e-12);
        assert!((best.pregrasp_position[2] - 0.175).abs() < 1e-12);
        // Fingers (y) close along the box's short axis, z points down.
        let r = axes_from_quaternion(best.quaternion_wxyz).unwrap();
        assert!((dot(r[1], obb.axes[1]).abs() - 1.0).abs() < 1e-9);
        assert!(norm(sub(rotate(&r, [0.0, 0.0, 1.0]), [0.0, 0.0, -1.0])) < 1e-9);
        // Both yaw flips, three offsets each; only the short side fits an 8 cm gripper.
        assert_eq!(grasps.len(), 6);
        assert!(grasps.windows(2).all(|w| w[0].score >= w[1].score));
        assert!(grasps.iter().all(|g| (0.0..=1.0).contains(&g.score)));
    }

    #[test]
    fn the_reference_yaw_picks_the_flip() {
        let obb = upright([0.0, 0.0, 0.02], [0.03, 0.02, 0.02], 0.0);
        let p = GraspParams { reference_yaw_rad: PI, num_offsets: 1, ..Default::default() };
        let grasps = top_down_grasps(&obb, &p).unwrap();
        assert!((grasps[0].yaw_rad.abs() - PI).abs() < 1e-9, "{:?}", grasps[0]);
        // A 6 cm long side also fits the gripper: those grasps come after the short-side ones.
        assert_eq!(grasps.len(), 4);
        assert!((grasps[3].object_width_m - 0.06).abs() < 1e-12);
    }

    #[test]
    fn depth_is_clamped_for_flat_objects_and_by_min_z() {
        let flat = upright([0.0, 0.0, 0.01], [0.05, 0.02, 0.01], 0.0);
        let g = top_down_grasps(&flat, &GraspParams::default()).unwrap()[0];
        assert!((g.position[2] - 0.01).abs() < 1e-12, "half way up a 2 cm object: {g:?}");
        let p = GraspParams { min_z_m: Some(0.015), ..Default::default() };
        assert!((top_down_grasps(&flat, &p).unwrap()[0].position[2] - 0.015).abs() < 1e-12);
    }

    #[test]
    fn too_wide_objects_fail_with_the_reason() {
        let wide = upright([0.0, 0.0, 0.1], [0.2, 0.1, 0.1], 0.0);
        let e = top_down_grasps(&wide, &GraspParams::default()).unwrap_err();
        assert!(e.contains("0.200 m") && e.contains("0.080 m"), "{e}");
    }
}
