//! The small linear algebra of the finger fit: similarity alignment of point sets (Umeyama,
//! with Horn's quaternion method for the rotation and a 4×4 Jacobi eigen-solver). The Cholesky
//! solve of Levenberg–Marquardt's normal equations is the shared [`crate::geom::solve_spd`].

use glam::{DMat3, DQuat, DVec3};

/// Similarity `s, R, t` with `dst ≈ s R src + t`.
pub type Similarity = (f64, DQuat, DVec3);

/// Similarity `dst ≈ s R src + t` (Umeyama 1991) for ≥ 3 point pairs; `fixed_scale` forces `s`.
pub fn umeyama(src: &[DVec3], dst: &[DVec3], fixed_scale: Option<f64>) -> Option<Similarity> {
    let n = src.len();
    if n < 3 || dst.len() != n {
        return None;
    }
    let ms = src.iter().sum::<DVec3>() / n as f64;
    let md = dst.iter().sum::<DVec3>() / n as f64;
    let mut cov = DMat3::ZERO;
    let mut var_s = 0.0;
    for (a, b) in src.iter().zip(dst) {
        let (a, b) = (*a - ms, *b - md);
        cov += DMat3::from_cols(b * a.x, b * a.y, b * a.z);
        var_s += a.length_squared();
    }
    if var_s < 1e-12 {
        return None;
    }
    let r = nearest_rotation(cov)?;
    let s = match fixed_scale {
        Some(s) => s,
        None => {
            // trace(R^T cov) / var_s
            let rm = DMat3::from_quat(r);
            let tr = rm.x_axis.dot(cov.x_axis) + rm.y_axis.dot(cov.y_axis) + rm.z_axis.dot(cov.z_axis);
            tr / var_s
        }
    };
    let t = md - s * (r * ms);
    Some((s, r, t))
}

/// The rotation maximising `trace(Rᵀ M)` (Horn's quaternion method: largest eigenvector of
/// the 4×4 symmetric matrix, by Jacobi rotations).
fn nearest_rotation(m: DMat3) -> Option<DQuat> {
    // M = Σ b aᵀ (dst × srcᵀ); Horn uses S = Σ a bᵀ = Mᵀ.
    let s = m.transpose();
    let (sxx, sxy, sxz) = (s.x_axis.x, s.y_axis.x, s.z_axis.x);
    let (syx, syy, syz) = (s.x_axis.y, s.y_axis.y, s.z_axis.y);
    let (szx, szy, szz) = (s.x_axis.z, s.y_axis.z, s.z_axis.z);
    let n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let norm: f64 = n.iter().flatten().map(|v| v.abs()).sum::<f64>() + 1e-300;
    if !norm.is_finite() {
        return None;
    }
    // Jacobi eigen-decomposition of the 4×4 symmetric matrix (robust, tiny).
    let (vals, vecs) = jacobi4(n);
    let mut best = 0;
    for i in 1..4 {
        if vals[i] > vals[best] {
            best = i;
        }
    }
    let q = vecs[best];
    // Eigenvector is (w, x, y, z).
    let q = DQuat::from_xyzw(q[1], q[2], q[3], q[0]);
    if !q.is_finite() || q.length_squared() < 1e-12 {
        return None;
    }
    Some(q.normalize())
}

/// Eigenvalues and eigenvectors (rows) of a symmetric 4×4 matrix, cyclic Jacobi.
fn jacobi4(mut a: [[f64; 4]; 4]) -> ([f64; 4], [[f64; 4]; 4]) {
    let mut v = [[0.0; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|i| (0..4).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off < 1e-24 {
            break;
        }
        for p in 0..4 {
            for q in p + 1..4 {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (rp, rq) = (a[p], a[q]);
                for k in 0..4 {
                    a[p][k] = c * rp[k] - s * rq[k];
                    a[q][k] = s * rp[k] + c * rq[k];
                }
                for row in v.iter_mut() {
                    let (vp, vq) = (row[p], row[q]);
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let vals = [a[0][0], a[1][1], a[2][2], a[3][3]];
    // Column k of v is the eigenvector of vals[k].
    let vecs = [0, 1, 2, 3].map(|k| [v[0][k], v[1][k], v[2][k], v[3][k]]);
    (vals, vecs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn umeyama_recovers_a_similarity() {
        let r = DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0);
        let src: Vec<DVec3> = vec![
            DVec3::new(0., 0., 0.),
            DVec3::new(10., 0., 1.),
            DVec3::new(0., 7., 2.),
            DVec3::new(3., 4., -5.),
        ];
        let dst: Vec<DVec3> = src.iter().map(|p| 0.05 * (r * *p) + DVec3::new(1., 2., 3.)).collect();
        let (s, q, t) = umeyama(&src, &dst, None).unwrap();
        assert!((s - 0.05).abs() < 1e-9, "{s}");
        assert!(q.angle_between(r) < 1e-7);
        assert!((t - DVec3::new(1., 2., 3.)).length() < 1e-9);
        assert!(umeyama(&src[..2], &dst[..2], None).is_none());
    }
}
