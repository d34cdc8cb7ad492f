//! Blended poses: the full hand from the k nearest reference poses instead of the single
//! nearest, so the result reaches poses between the database entries.
//!
//! - [`blend`]: the k neighbours averaged with inverse-distance weights `1 / (ED + ε)`.
//! - [`lwr`]: locally weighted linear regression (Wheatland et al. 2013): over the k
//!   neighbours, a linear map from the observed subset markers (`3m` numbers) to the whole pose
//!   (`3M`) is fitted by weighted least squares with tricube weights and ridge regularisation,
//!   centred on the weighted means, and evaluated at the observed markers.
//!
//! Neighbours are found by the paper's ED (sum of the observed markers' Euclidean distances) in
//! a [`Reference`]: either the p-pose database or every complete frame of the aligned corpus.

use crate::method::methods::{Estimate, Filter, FrameQuery, Method, MethodInfo, Scratch};
use crate::method::nearest::Reference;
use crate::method::reconstruct::{BASE_OPTIONS, Options, Source};

/// `blend`: the k nearest poses averaged with inverse-distance weights.
pub static BLEND: MethodInfo = MethodInfo {
    method: Method::Blend,
    id: "blend",
    summary: "an inverse-distance blend of the k nearest poses per frame, then Savitzky–Golay; keeps the captured markers",
    paper: false,
    estimate: Estimate::PerFrame(|q, _, out| blend(q.reference, q.neighbours, out)),
    filter: Filter::SavitzkyGolay,
    preset: Options { method: Method::Blend, ..BASE_OPTIONS },
};

/// `lwr`, the product's default: locally weighted ridge regression over the k nearest poses.
pub static LWR: MethodInfo = MethodInfo {
    method: Method::Lwr,
    id: "lwr",
    summary: "the default: locally weighted ridge regression over the k nearest database poses per frame, then Savitzky–Golay; keeps the captured markers",
    paper: false,
    estimate: Estimate::PerFrame(lwr_frame),
    filter: Filter::SavitzkyGolay,
    preset: Options { method: Method::Lwr, source: Source::Db, ..BASE_OPTIONS },
};

fn lwr_frame(q: &FrameQuery<'_>, scratch: &mut Scratch, out: &mut [[f32; 3]]) {
    let ridge = Ridge { base: q.opts.ridge, adapt: q.opts.ridge_adapt };
    lwr(q.reference, q.set, q.points, q.neighbours, ridge, scratch, out)
}

/// Inverse-distance blend of the neighbours `nb` (pose, ED) into `out` (M positions).
#[allow(clippy::needless_range_loop)] // x, y, z index arithmetic
pub fn blend(reference: &Reference, nb: &[(usize, f32)], out: &mut [[f32; 3]]) {
    out.iter_mut().for_each(|p| *p = [0.0; 3]);
    if nb.is_empty() {
        return;
    }
    if nb[0].1 <= 1e-6 {
        out.copy_from_slice(reference.pose(nb[0].0));
        return;
    }
    let mut ws = 0.0f32;
    for &(i, d) in nb {
        let w = 1.0 / (d + 1e-3);
        ws += w;
        for (o, p) in out.iter_mut().zip(reference.pose(i)) {
            for a in 0..3 {
                o[a] += w * p[a];
            }
        }
    }
    out.iter_mut().for_each(|o| o.iter_mut().for_each(|v| *v /= ws));
}

/// Tricube weights of the neighbours, with the bandwidth just past the farthest so that every
/// neighbour counts.
pub fn tricube_weights(nb: &[(usize, f32)]) -> Vec<f32> {
    let h = nb.last().map(|x| x.1).unwrap_or(0.0) * 1.25 + 1e-6;
    nb.iter()
        .map(|&(_, d)| {
            let u = (d / h).min(1.0);
            let t = 1.0 - u * u * u;
            t * t * t
        })
        .collect()
}

/// The ridge of [`lwr`]: `base` relative to the neighbours' mean input variance, growing as
/// `base × (1 + adapt × d²/s²)` with the query's squared distance `d²` from the neighbours'
/// weighted mean over their weighted mean squared spread `s²` (`adapt` = 0: fixed; with
/// `base` = 0 there is nothing to grow and `adapt` has no effect).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ridge {
    pub base: f32,
    pub adapt: f32,
}

impl Ridge {
    /// A ridge that does not grow.
    pub fn fixed(base: f32) -> Ridge {
        Ridge { base, adapt: 0.0 }
    }
}

/// Locally weighted ridge regression over the neighbours `nb`: predicts all M markers from the
/// observed `points` of candidates `set`, into `out`. `ridge` ([`Ridge`]) is relative to the
/// mean variance of the observed coordinates among the neighbours (0.01 to 0.1 works; 0 =
/// plain least squares, still guarded by a tiny floor).
#[allow(clippy::needless_range_loop)] // small dense linear algebra reads clearer with indices
pub fn lwr(
    reference: &Reference,
    set: &[usize],
    points: &[[f32; 3]],
    nb: &[(usize, f32)],
    ridge: Ridge,
    sc: &mut Scratch,
    out: &mut [[f32; 3]],
) {
    let k = nb.len();
    let q = set.len() * 3;
    if k == 0 {
        out.iter_mut().for_each(|p| *p = [0.0; 3]);
        return;
    }
    let w = tricube_weights(nb);
    let ws: f32 = w.iter().sum();
    // inputs of the neighbours, weighted means
    sc.f32s.clear();
    for &(i, _) in nb {
        let pose = reference.pose(i);
        for &j in set {
            sc.f32s.extend_from_slice(&pose[j]);
        }
    }
    let mut xm = vec![0.0f32; q];
    for (r, &wi) in w.iter().enumerate() {
        for c in 0..q {
            xm[c] += wi * sc.f32s[r * q + c];
        }
    }
    xm.iter_mut().for_each(|v| *v /= ws);
    out.iter_mut().for_each(|p| *p = [0.0; 3]);
    for (&(i, _), &wi) in nb.iter().zip(&w) {
        for (o, p) in out.iter_mut().zip(reference.pose(i)) {
            for a in 0..3 {
                o[a] += wi * p[a];
            }
        }
    }
    out.iter_mut().for_each(|o| o.iter_mut().for_each(|v| *v /= ws));
    // centred inputs, weighted Gram matrix
    for r in 0..k {
        for c in 0..q {
            sc.f32s[r * q + c] -= xm[c];
        }
    }
    sc.f64a.clear();
    sc.f64a.resize(q * q, 0.0);
    for (r, &wi) in w.iter().enumerate() {
        let row = &sc.f32s[r * q..(r + 1) * q];
        for a in 0..q {
            let wa = (wi * row[a]) as f64;
            for b in a..q {
                sc.f64a[a * q + b] += wa * row[b] as f64;
            }
        }
    }
    let mut tr = 0.0;
    for a in 0..q {
        for b in 0..a {
            sc.f64a[a * q + b] = sc.f64a[b * q + a];
        }
        tr += sc.f64a[a * q + a];
    }
    sc.f64b.clear();
    for (k3, p) in points.iter().enumerate() {
        for a in 0..3 {
            sc.f64b.push((p[a] - xm[k3 * 3 + a]) as f64);
        }
    }
    // extrapolation: the query's squared distance from the weighted mean over the neighbours'
    // mean squared spread; the ridge grows with it so that a query outside the neighbourhood
    // is pulled towards the neighbours' mean instead of following the local plane far out
    let spread = tr / ws as f64;
    let ext = if spread > 0.0 { sc.f64b.iter().map(|v| v * v).sum::<f64>() / spread } else { 0.0 };
    let ridge = ridge.base as f64 * (1.0 + ridge.adapt as f64 * ext);
    let lambda = (ridge * tr / q as f64).max(1e-9 * tr / q as f64 + 1e-12);
    for a in 0..q {
        sc.f64a[a * q + a] += lambda;
    }
    if !solve_spd(&mut sc.f64a, &mut sc.f64b, q) {
        return; // singular even with the ridge: the weighted mean stays
    }
    // prediction: mean + Σ_r w_r (x_r · z) (y_r − ȳ); Σ w_r (x_r · z) = 0 since x is centred,
    // so the ȳ term drops and the poses can be used as they are
    for (r, (&(i, _), &wi)) in nb.iter().zip(&w).enumerate() {
        let row = &sc.f32s[r * q..(r + 1) * q];
        let dot: f64 = row.iter().zip(&sc.f64b).map(|(a, b)| *a as f64 * b).sum();
        let c = (wi as f64 * dot) as f32;
        if c == 0.0 {
            continue;
        }
        for (o, p) in out.iter_mut().zip(reference.pose(i)) {
            for a in 0..3 {
                o[a] += c * p[a];
            }
        }
    }
}

use crate::geom::solve_spd;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::kmeans::SplitMix64;
    use crate::method::nearest::nearest_k_of;
    use glam::Vec3;

    /// Poses of 4 markers where markers 2 and 3 are exact linear functions of markers 0 and 1.
    fn linear_reference(n: usize, seed: u64) -> (Reference, impl Fn([f32; 3], [f32; 3]) -> Vec<[f32; 3]>) {
        let f = |a: [f32; 3], b: [f32; 3]| {
            vec![
                a,
                b,
                [2.0 * a[0] - b[1] + 3.0, 0.5 * a[1] + b[2], -a[2] + 0.25 * b[0] - 7.0],
                [a[0] + b[0] + b[1], 10.0 - a[1], 3.0 * b[2] + 1.0],
            ]
        };
        let mut r = SplitMix64(seed);
        let mut u = move || (r.next_f64() as f32 - 0.5) * 100.0;
        let mut poses = Vec::new();
        for _ in 0..n {
            poses.extend(f([u(), u(), u()], [u(), u(), u()]));
        }
        let names = (0..4).map(|i| format!("m{i}")).collect();
        (Reference::from_poses(names, poses), f)
    }

    #[test]
    fn lwr_reproduces_an_exactly_linear_relation() {
        let (reference, f) = linear_reference(500, 1);
        let set = [0, 1];
        let a = [12.0, -5.0, 30.0];
        let b = [-20.0, 8.0, 3.0];
        let truth = f(a, b);
        let mut scratch = Vec::new();
        let nb = reference.nearest_k(&set, &[a, b], 32, &mut scratch);
        let mut out = vec![[0.0; 3]; 4];
        lwr(&reference, &set, &[a, b], &nb, Ridge::fixed(0.0), &mut Scratch::default(), &mut out);
        for (o, t) in out.iter().zip(&truth) {
            for c in 0..3 {
                assert!((o[c] - t[c]).abs() < 1e-2, "{out:?} vs {truth:?}");
            }
        }
        // the plain blend cannot: the query is not a database pose
        let mut bl = vec![[0.0; 3]; 4];
        blend(&reference, &nb, &mut bl);
        let err = |v: &[[f32; 3]]| {
            v.iter().zip(&truth).map(|(o, t)| (0..3).map(|c| (o[c] - t[c]).abs()).sum::<f32>()).sum::<f32>()
        };
        assert!(err(&bl) > 100.0 * err(&out).max(1e-3), "blend {} lwr {}", err(&bl), err(&out));
        // a strong ridge shrinks towards the weighted mean: worse than no ridge
        let mut rid = vec![[0.0; 3]; 4];
        lwr(&reference, &set, &[a, b], &nb, Ridge::fixed(100.0), &mut Scratch::default(), &mut rid);
        assert!(err(&rid) > err(&out) + 1.0);
    }

    #[test]
    fn adaptive_ridge_leaves_inside_queries_and_pulls_outside_ones_to_the_mean() {
        let (reference, f) = linear_reference(500, 3);
        let set = [0, 1];
        let run = |a: [f32; 3], b: [f32; 3], adapt: f32| {
            let mut scratch = Vec::new();
            let nb = reference.nearest_k(&set, &[a, b], 32, &mut scratch);
            let mut out = vec![[0.0; 3]; 4];
            lwr(
                &reference,
                &set,
                &[a, b],
                &nb,
                Ridge { base: 0.01, adapt },
                &mut Scratch::default(),
                &mut out,
            );
            let mut mean = vec![[0.0; 3]; 4];
            let w = tricube_weights(&nb);
            let ws: f32 = w.iter().sum();
            for (&(i, _), wi) in nb.iter().zip(&w) {
                for (m, p) in mean.iter_mut().zip(reference.pose(i)) {
                    (0..3).for_each(|c| m[c] += wi / ws * p[c]);
                }
            }
            let d = |x: &[[f32; 3]], y: &[[f32; 3]]| {
                x.iter().zip(y).map(|(o, t)| Vec3::from_array(*o).distance(Vec3::from_array(*t))).sum::<f32>()
            };
            (d(&out, &f(a, b)), d(&out, &mean))
        };
        // inside the cloud of poses the adaptive ridge changes little
        let (inside0, _) = run([12.0, -5.0, 30.0], [-20.0, 8.0, 3.0], 0.0);
        let (inside3, _) = run([12.0, -5.0, 30.0], [-20.0, 8.0, 3.0], 3.0);
        assert!(inside3 < inside0 + 0.5, "{inside3} vs {inside0}");
        // far outside it (the poses span ±50) the prediction moves towards the neighbours' mean
        let far = ([400.0, 0.0, 0.0], [0.0, -400.0, 0.0]);
        let (_, to_mean0) = run(far.0, far.1, 0.0);
        let (_, to_mean3) = run(far.0, far.1, 3.0);
        assert!(to_mean3 < 0.5 * to_mean0, "{to_mean3} vs {to_mean0}");
    }

    #[test]
    fn blend_weights_by_distance_and_returns_exact_matches() {
        let names = vec!["a".to_string()];
        let r = Reference::from_poses(names, vec![[0.0; 3], [10.0, 0.0, 0.0], [100.0, 0.0, 0.0]]);
        let mut out = vec![[0.0; 3]];
        let mut s = Vec::new();
        let nb = r.nearest_k(&[0], &[[2.0, 0.0, 0.0]], 2, &mut s);
        assert_eq!(nb.iter().map(|x| x.0).collect::<Vec<_>>(), vec![0, 1]);
        blend(&r, &nb, &mut out);
        // weights 1/2 and 1/8: (0·4 + 10·1)/5 = 2
        assert!((out[0][0] - 2.0).abs() < 1e-2, "{out:?}");
        let nb = r.nearest_k(&[0], &[[10.0, 0.0, 0.0]], 3, &mut s);
        blend(&r, &nb, &mut out);
        assert_eq!(out[0], [10.0, 0.0, 0.0]);
    }

    #[test]
    fn fast_selection_agrees_with_the_insertion_selection() {
        let (reference, _) = linear_reference(700, 3);
        let mut s = Vec::new();
        let q = [[1.0, 2.0, 3.0], [-4.0, 5.0, 6.0]];
        let fast = reference.nearest_k(&[0, 1], &q, 64, &mut s);
        reference.table.distances(&[0, 1], &q, &mut s);
        assert_eq!(fast, nearest_k_of(&s[..700], 64));
    }
}
