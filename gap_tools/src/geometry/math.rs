//! The small amount of linear algebra the geometry tools need: 3-vectors, 3×3 rotations as
//! column axes, scalar-first quaternions and the eigen-decomposition of a symmetric 3×3 matrix.
//! Plain arrays, so the crate needs no linear-algebra dependency.

/// A point or direction, metres.
pub type V3 = [f64; 3];

/// A rotation as its three column axes: `axes[i]` is local axis `i` in the parent frame.
pub type Axes = [V3; 3];

/// `a + b`.
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a - b`.
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a * s`.
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// The dot product.
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The cross product `a × b`.
pub fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// The Euclidean length.
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// `a / |a|`, or `None` for a (near) zero vector.
pub fn normalize(a: V3) -> Option<V3> {
    let n = norm(a);
    (n > 1e-12).then(|| scale(a, 1.0 / n))
}

/// Eigenvalues (descending) and unit eigenvectors of a symmetric 3×3 matrix (cyclic Jacobi).
pub fn symmetric_eigen(m: [[f64; 3]; 3]) -> ([f64; 3], Axes) {
    let mut a = m;
    // v holds the eigenvectors as columns: v[row][col].
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let scale_sq = (0..3).map(|i| a[i][i].powi(2)).sum::<f64>() + off;
        if off <= 1e-30 * scale_sq.max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // a <- Jᵀ a J with the rotation J in the (p, q) plane: columns, then rows.
            for row in &mut a {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (row_p, row_q) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * row_p[k] - s * row_q[k]);
            a[q] = std::array::from_fn(|k| s * row_p[k] + c * row_q[k]);
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    let values = order.map(|i| a[i][i]);
    let vectors = order.map(|i| [v[0][i], v[1][i], v[2][i]]);
    (values, vectors)
}

/// The scalar-first unit quaternion of a proper rotation given by its column axes (`w >= 0`).
pub fn quaternion_from_axes(r: Axes) -> [f64; 4] {
    // m[row][col] with the axes as columns.
    let m = |row: usize, col: usize| r[col][row];
    let trace = m(0, 0) + m(1, 1) + m(2, 2);
    let q = if trace > 0.0 {
        let s = (trace + 1.0).sqrt() * 2.0;
        [0.25 * s, (m(2, 1) - m(1, 2)) / s, (m(0, 2) - m(2, 0)) / s, (m(1, 0) - m(0, 1)) / s]
    } else if m(0, 0) > m(1, 1) && m(0, 0) > m(2, 2) {
        let s = (1.0 + m(0, 0) - m(1, 1) - m(2, 2)).sqrt() * 2.0;
        [(m(2, 1) - m(1, 2)) / s, 0.25 * s, (m(0, 1) + m(1, 0)) / s, (m(0, 2) + m(2, 0)) / s]
    } else if m(1, 1) > m(2, 2) {
        let s = (1.0 + m(1, 1) - m(0, 0) - m(2, 2)).sqrt() * 2.0;
        [(m(0, 2) - m(2, 0)) / s, (m(0, 1) + m(1, 0)) / s, 0.25 * s, (m(1, 2) + m(2, 1)) / s]
    } else {
        let s = (1.0 + m(2, 2) - m(0, 0) - m(1, 1)).sqrt() * 2.0;
        [(m(1, 0) - m(0, 1)) / s, (m(0, 2) + m(2, 0)) / s, (m(1, 2) + m(2, 1)) / s, 0.25 * s]
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
    q.map(|x| sign * x / n)
}

/// The column axes of a scalar-first quaternion (normalised first); `None` for a zero quaternion.
pub fn axes_from_quaternion(q: [f64; 4]) -> Option<Axes> {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if n.is_nan() || n <= 1e-12 {
        return None;
    }
    let [w, x, y, z] = q.map(|c| c / n);
    Some([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)],
        [2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)],
        [2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)],
    ])
}

/// `R * v` for a rotation given by its column axes.
pub fn rotate(r: &Axes, v: V3) -> V3 {
    add(add(scale(r[0], v[0]), scale(r[1], v[1])), scale(r[2], v[2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: V3, b: V3, tol: f64) -> bool {
        norm(sub(a, b)) < tol
    }

    #[test]
    fn eigen_of_a_rotated_diagonal_matrix() {
        let r = axes_from_quaternion([0.9, 0.2, -0.3, 0.25]).unwrap();
        let d = [5.0, 2.0, 0.5];
        // M = R diag(d) Rᵀ
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                *cell = (0..3).map(|k| r[k][i] * d[k] * r[k][j]).sum();
            }
        }
        let (values, vectors) = symmetric_eigen(m);
        for k in 0..3 {
            assert!((values[k] - d[k]).abs() < 1e-9, "{values:?}");
            let aligned = dot(vectors[k], r[k]).abs();
            assert!((aligned - 1.0).abs() < 1e-9, "axis {k}: {vectors:?} vs {r:?}");
        }
    }

    #[test]
    fn eigen_of_a_diagonal_and_a_degenerate_matrix() {
        let (values, _) = symmetric_eigen([[1.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 2.0]]);
        assert_eq!(values, [3.0, 2.0, 1.0]);
        let (values, vectors) = symmetric_eigen([[0.0; 3]; 3]);
        assert_eq!(values, [0.0; 3]);
        assert!(vectors.iter().all(|v| (norm(*v) - 1.0).abs() < 1e-12));
    }

    #[test]
    fn quaternion_round_trips() {
        for q in [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.5, 0.5, -0.5, 0.5]] {
            let axes = axes_from_quaternion(q).unwrap();
            let back = quaternion_from_axes(axes);
            let same = (0..4).map(|i| back[i] * q[i]).sum::<f64>().abs();
            assert!((same - 1.0).abs() < 1e-12, "{q:?} -> {back:?}");
        }
        // Rz(90°): x -> y.
        let q = [std::f64::consts::FRAC_1_SQRT_2, 0.0, 0.0, std::f64::consts::FRAC_1_SQRT_2];
        let axes = axes_from_quaternion(q).unwrap();
        assert!(close(rotate(&axes, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], 1e-12));
        assert!(axes_from_quaternion([0.0; 4]).is_none());
    }
}
