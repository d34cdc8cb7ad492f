//! The reference loop the walk is tested against: every subset scored on its own.

use super::*;

/// The straightforward loop of Fig. 1 (every subset, every frame, every pose), the reference
/// for tests and for the benchmark's speed-up figure. Returns the sum and sum of squares of
/// the per-frame error of every subset, in lexicographic order ([`subsets`]).
pub fn score_subsets_naive(
    poses: &[[f32; 3]],
    frames: &[[f32; 3]],
    big_m: usize,
    m: usize,
    criterion: Criterion,
) -> (Vec<f64>, Vec<f64>) {
    let p = poses.len() / big_m;
    let n = frames.len() / big_m;
    let dist = |a: [f32; 3], b: [f32; 3]| {
        let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    };
    let sets = subsets(big_m, m);
    let mut sums = vec![0.0; sets.len()];
    let mut sumsq = vec![0.0; sets.len()];
    for (si, set) in sets.iter().enumerate() {
        for f in 0..n {
            let q = &frames[f * big_m..(f + 1) * big_m];
            let (mut best, mut bv) = (0, f32::INFINITY);
            for i in 0..p {
                let mut e = 0.0f32;
                for &j in set {
                    e += dist(q[j], poses[i * big_m + j]);
                }
                if e < bv {
                    bv = e;
                    best = i;
                }
            }
            let err = match criterion {
                Criterion::SubsetOnly => bv as f64 / m as f64,
                Criterion::AllMarkers => {
                    let mut e = 0.0f32;
                    for j in 0..big_m {
                        e += dist(q[j], poses[best * big_m + j]);
                    }
                    (e / big_m as f32) as f64
                }
            };
            sums[si] += err;
            sumsq[si] += err * err;
        }
    }
    (sums, sumsq)
}
