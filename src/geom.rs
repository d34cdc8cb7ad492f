//! Geometry and small linear algebra every floor shares: the wrist frame of three markers, the
//! distance under which two markers are one, and the one Cholesky solve (ground floor, so the
//! data floor's hand discovery and the method floor's alignment and filters use the same).

use glam::{Affine3A, Vec3};

/// Below this length (mm) two alignment markers count as coincident.
pub const MIN_AXIS_MM: f32 = 1e-3;
/// Below this sine of the angle at the origin the three alignment markers count as collinear.
pub const MIN_SINE: f32 = 1e-4;

/// Two markers closer than this (mm) in every frame where both are present are one marker.
pub const COINCIDENT_MM: f32 = 0.5;

/// Builds the wrist frame from the three alignment positions, or `None` when degenerate.
pub fn wrist_frame(a0: Vec3, a1: Vec3, a2: Vec3) -> Option<Affine3A> {
    let e1 = a1 - a0;
    let e2 = a2 - a0;
    let (l1, l2) = (e1.length(), e2.length());
    if l1.is_nan() || l2.is_nan() || l1 <= MIN_AXIS_MM || l2 <= MIN_AXIS_MM {
        return None;
    }
    let x = e1 / l1;
    let n = x.cross(e2 / l2);
    let s = n.length();
    if s.is_nan() || s <= MIN_SINE {
        return None;
    }
    let z = n / s;
    let y = z.cross(x);
    Some(Affine3A::from_mat3_translation(glam::Mat3::from_cols(x, y, z), a0))
}

/// Solves `A x = b` in place for a symmetric positive definite `n × n` row-major `A`
/// (Cholesky; `A` is overwritten, `b` becomes `x`). `false` when not positive definite.
#[allow(clippy::needless_range_loop)] // triangular index arithmetic
pub fn solve_spd(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_and_refuses_indefinite_and_nan() {
        let mut a = [4.0, 2.0, 2.0, 3.0];
        let mut b = [2.0, 1.0];
        assert!(solve_spd(&mut a, &mut b, 2));
        // 4x + 2y = 2, 2x + 3y = 1 → x = 0.5, y = 0
        assert!((b[0] - 0.5).abs() < 1e-12 && b[1].abs() < 1e-12, "{b:?}");
        assert!(!solve_spd(&mut [1.0, 2.0, 2.0, 1.0], &mut [1.0, 1.0], 2));
        assert!(!solve_spd(&mut [f64::NAN, 0.0, 0.0, 1.0], &mut [1.0, 1.0], 2));
    }

    #[test]
    fn the_wrist_frame_is_right_handed_and_refuses_collinear_markers() {
        let w = wrist_frame(Vec3::ZERO, Vec3::X * 10.0, Vec3::new(3.0, 5.0, 0.0)).unwrap();
        let m = glam::Mat3::from(w.matrix3);
        assert!((m.determinant() - 1.0).abs() < 1e-6);
        assert!((w.transform_point3(Vec3::new(0.0, 1.0, 0.0)) - Vec3::Y).length() < 1e-6);
        assert!(wrist_frame(Vec3::ZERO, Vec3::X, Vec3::X * 2.0).is_none());
    }
}
