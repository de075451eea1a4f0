//! Oriented bounding boxes of point sets: principal axes (PCA) in 3-D, or upright (one axis
//! along world z, PCA in XY refined by a minimum-footprint search), plus a robust outlier filter.

use std::f64::consts::{FRAC_PI_2, PI};

use super::math::{Axes, V3, add, cross, dot, normalize, quaternion_from_axes, scale, sub, symmetric_eigen};

/// A box in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obb {
    /// Centre, metres.
    pub center: V3,
    /// Half extents along the box's local x, y, z, metres.
    pub half_extents: V3,
    /// The box's local x, y, z axes in the world frame (a proper rotation).
    pub axes: Axes,
}

impl Obb {
    /// Orientation as a scalar-first quaternion (`w >= 0`).
    pub fn quaternion_wxyz(&self) -> [f64; 4] {
        quaternion_from_axes(self.axes)
    }

    /// World z of the highest and the lowest corner.
    pub fn z_range(&self) -> (f64, f64) {
        let reach: f64 = (0..3).map(|i| self.half_extents[i] * self.axes[i][2].abs()).sum();
        (self.center[2] - reach, self.center[2] + reach)
    }
}

fn mean(points: &[V3]) -> V3 {
    let sum = points.iter().fold([0.0; 3], |acc, p| add(acc, *p));
    scale(sum, 1.0 / points.len() as f64)
}

fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Drops points far from the cluster: a point is kept when its distance to the per-axis median
/// is at most the median distance plus four robust standard deviations (1.4826 · MAD) plus
/// `slack_m` (depth noise, flying pixels at mask edges, a stray pixel of the background).
pub fn remove_outliers(points: &[V3], slack_m: f64) -> Vec<V3> {
    if points.len() < 4 {
        return points.to_vec();
    }
    let centre: V3 = std::array::from_fn(|a| median(&mut points.iter().map(|p| p[a]).collect::<Vec<_>>()));
    let dist = |p: &V3| super::math::norm(sub(*p, centre));
    let mut d: Vec<f64> = points.iter().map(dist).collect();
    let md = median(&mut d);
    let mad = median(&mut d.iter().map(|x| (x - md).abs()).collect::<Vec<_>>());
    let limit = md + 4.0 * 1.4826 * mad + slack_m;
    points.iter().filter(|p| dist(p) <= limit).copied().collect()
}

/// Min and max of the points projected on `axis`.
fn span(points: &[V3], axis: V3) -> (f64, f64) {
    points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
        let t = dot(*p, axis);
        (lo.min(t), hi.max(t))
    })
}

/// The box spanned by `points` along the given orthonormal axes.
fn box_along(points: &[V3], axes: Axes) -> Obb {
    let spans = axes.map(|a| span(points, a));
    let mut center = [0.0; 3];
    for (axis, (lo, hi)) in axes.iter().zip(spans) {
        center = add(center, scale(*axis, (lo + hi) / 2.0));
    }
    Obb { center, half_extents: spans.map(|(lo, hi)| (hi - lo) / 2.0), axes }
}

/// Flips axis pairs (keeping the rotation proper) so that z points up and x points along +x
/// of the world as far as possible: the same box always gets the same orientation.
fn canonical_signs(mut axes: Axes) -> Axes {
    if axes[2][2] < 0.0 {
        axes[2] = scale(axes[2], -1.0);
        axes[1] = scale(axes[1], -1.0);
    }
    let x_key = if axes[0][0].abs() > 1e-9 { axes[0][0] } else { axes[0][1] };
    if x_key < 0.0 {
        axes[0] = scale(axes[0], -1.0);
        axes[1] = scale(axes[1], -1.0);
    }
    axes
}

/// Full 3-D PCA box: the axes are the principal directions of the points' covariance, ordered so
/// that `half_extents` is descending (x longest, z shortest), signs made canonical. `None` for no
/// points.
pub fn fit_pca(points: &[V3]) -> Option<Obb> {
    if points.is_empty() {
        return None;
    }
    let m = mean(points);
    let mut cov = [[0.0; 3]; 3];
    for p in points {
        let d = sub(*p, m);
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                *cell += d[i] * d[j];
            }
        }
    }
    let (_, vectors) = symmetric_eigen(cov);
    let x = normalize(vectors[0]).unwrap_or([1.0, 0.0, 0.0]);
    let y = normalize(sub(vectors[1], scale(x, dot(vectors[1], x)))).unwrap_or_else(|| any_perpendicular(x));
    let fitted = box_along(points, [x, y, cross(x, y)]);
    // Order the axes by extent (variance order and extent order can differ for surface points).
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| fitted.half_extents[j].total_cmp(&fitted.half_extents[i]));
    let (ax, ay) = (fitted.axes[order[0]], fitted.axes[order[1]]);
    let axes = canonical_signs([ax, ay, cross(ax, ay)]);
    Some(box_along(points, axes))
}

fn any_perpendicular(x: V3) -> V3 {
    let helper = if x[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    normalize(cross(x, helper)).unwrap_or([0.0, 1.0, 0.0])
}

/// `(min_u, max_u, min_v, max_v)` of the points' XY in the frame rotated by `yaw`.
fn rotated_bounds(points: &[V3], yaw: f64) -> (f64, f64, f64, f64) {
    let (s, c) = yaw.sin_cos();
    points.iter().fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |(u0, u1, v0, v1), p| {
        let u = c * p[0] + s * p[1];
        let v = -s * p[0] + c * p[1];
        (u0.min(u), u1.max(u), v0.min(v), v1.max(v))
    })
}

/// Wraps an angle into (-π/2, π/2] (a box is symmetric under a half turn).
pub fn wrap_half_turn(a: f64) -> f64 {
    let mut a = a.rem_euclid(PI);
    if a > FRAC_PI_2 {
        a -= PI;
    }
    a
}

/// Upright box (for objects resting on a table): local z is world z, local x the long
/// horizontal side (`half_extents[0] >= half_extents[1]`). The yaw starts from the XY principal
/// axis and is refined by the smallest footprint over ±45° (1°, then 0.05° steps); z spans the
/// lowest to the highest point. `None` for no points.
pub fn fit_upright(points: &[V3]) -> Option<Obb> {
    if points.is_empty() {
        return None;
    }
    let m = mean(points);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - m[0], p[1] - m[1]);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    let start = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let area = |yaw: f64| {
        let (u0, u1, v0, v1) = rotated_bounds(points, yaw);
        (u1 - u0) * (v1 - v0)
    };
    let best = |centre: f64, step: f64, n: i32| {
        (-n..=n).map(|k| centre + f64::from(k) * step).min_by(|a, b| area(*a).total_cmp(&area(*b))).unwrap_or(centre)
    };
    let coarse = best(start, PI / 180.0, 45);
    let mut yaw = best(coarse, PI / 3600.0, 20);
    let (u0, u1, v0, v1) = rotated_bounds(points, yaw);
    let (mut ex, mut ey) = ((u1 - u0) / 2.0, (v1 - v0) / 2.0);
    let (cu, cv) = ((u0 + u1) / 2.0, (v0 + v1) / 2.0);
    let (s, c) = yaw.sin_cos();
    let (cx, cy) = (c * cu - s * cv, s * cu + c * cv);
    if ey > ex {
        std::mem::swap(&mut ex, &mut ey);
        yaw += FRAC_PI_2;
    }
    let yaw = wrap_half_turn(yaw);
    let (z0, z1) = span(points, [0.0, 0.0, 1.0]);
    let (s, c) = yaw.sin_cos();
    Some(Obb {
        center: [cx, cy, (z0 + z1) / 2.0],
        half_extents: [ex, ey, (z1 - z0) / 2.0],
        axes: [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]],
    })
}

#[cfg(test)]
mod tests {
    use super::super::math::{axes_from_quaternion, norm, rotate};
    use super::*;

    /// Points on the surface of a box (every face), `n` per edge.
    fn box_surface(center: V3, half: V3, axes: &Axes, n: usize) -> Vec<V3> {
        let mut pts = Vec::new();
        let t = |i: usize| 2.0 * i as f64 / (n - 1) as f64 - 1.0;
        for face in 0..3 {
            for side in [-1.0, 1.0] {
                for i in 0..n {
                    for j in 0..n {
                        let mut local = [0.0; 3];
                        local[face] = side * half[face];
                        local[(face + 1) % 3] = t(i) * half[(face + 1) % 3];
                        local[(face + 2) % 3] = t(j) * half[(face + 2) % 3];
                        pts.push(add(center, rotate(axes, local)));
                    }
                }
            }
        }
        pts
    }

    fn assert_close(a: V3, b: V3, tol: f64, what: &str) {
        assert!(norm(sub(a, b)) < tol, "{what}: {a:?} vs {b:?}");
    }

    #[test]
    fn pca_recovers_a_tilted_box() {
        let q = [0.8, 0.3, -0.2, 0.4];
        let axes = axes_from_quaternion(q).unwrap();
        let half = [0.10, 0.05, 0.02];
        let pts = box_surface([0.4, -0.1, 0.3], half, &axes, 25);
        let b = fit_pca(&pts).unwrap();
        assert_close(b.center, [0.4, -0.1, 0.3], 1e-9, "center");
        assert_close(b.half_extents, half, 1e-9, "extents");
        for (k, (fitted, truth)) in b.axes.iter().zip(&axes).enumerate() {
            assert!((dot(*fitted, *truth).abs() - 1.0).abs() < 1e-9, "axis {k}");
        }
        // A proper rotation, z up, canonical.
        assert!((dot(cross(b.axes[0], b.axes[1]), b.axes[2]) - 1.0).abs() < 1e-12);
        assert!(b.axes[2][2] >= 0.0);
        let q = b.quaternion_wxyz();
        assert!(q[0] >= 0.0 && (q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn upright_recovers_yaw_and_height() {
        for yaw in [-1.3_f64, -0.5, 0.0, 0.4, 1.2, 1.5] {
            let (s, c) = yaw.sin_cos();
            let axes = [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]];
            let pts = box_surface([0.5, 0.2, 0.04], [0.06, 0.03, 0.04], &axes, 15);
            let b = fit_upright(&pts).unwrap();
            assert_close(b.center, [0.5, 0.2, 0.04], 1e-6, "center");
            assert_close(b.half_extents, [0.06, 0.03, 0.04], 1e-5, "extents");
            let fitted = b.axes[0][1].atan2(b.axes[0][0]);
            assert!(wrap_half_turn(fitted - yaw).abs() < 1e-3, "yaw {yaw} fitted {fitted}");
            let (z0, z1) = b.z_range();
            assert!(z0.abs() < 1e-9 && (z1 - 0.08).abs() < 1e-9, "{z0} {z1}");
        }
    }

    #[test]
    fn degenerate_sets_do_not_panic() {
        assert!(fit_pca(&[]).is_none() && fit_upright(&[]).is_none());
        let one = fit_pca(&[[1.0, 2.0, 3.0]]).unwrap();
        assert_eq!((one.center, one.half_extents), ([1.0, 2.0, 3.0], [0.0; 3]));
        let line: Vec<V3> = (0..10).map(|i| [f64::from(i) * 0.01, 0.0, 0.0]).collect();
        let b = fit_pca(&line).unwrap();
        assert!((b.half_extents[0] - 0.045).abs() < 1e-12 && b.half_extents[1].abs() < 1e-12);
        assert!((dot(cross(b.axes[0], b.axes[1]), b.axes[2]) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn outliers_are_dropped() {
        let axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut pts = box_surface([0.5, 0.0, 0.05], [0.03, 0.03, 0.05], &axes, 10);
        let n = pts.len();
        pts.push([2.0, 2.0, 2.0]);
        pts.push([0.5, 0.0, 0.6]);
        let kept = remove_outliers(&pts, 0.005);
        assert_eq!(kept.len(), n);
    }
}
