//! k-means for the pose database: greedy k-means++ seeding from a fixed seed, then Hamerly's exact
//! acceleration of Lloyd's algorithm, parallel with rayon and deterministic on any thread count.
//!
//! # Metric
//!
//! Points are rows of `d` f32 (for poses: the `3M` wrist-frame coordinates of all M candidate
//! markers). Lloyd's algorithm minimises the within-cluster sum of **squared** Euclidean
//! distances on these rows (the inertia). The paper's pose distance is the *sum of Euclidean
//! distances of the markers* (ED); the two agree on which poses are similar (both vanish only
//! for equal poses and are within a factor `sqrt(M)` of each other:
//! `||v||₂ ≤ Σ_j ||v_j|| ≤ sqrt(M)·||v||₂`), and the squared form is the one for which the
//! cluster mean is the optimal centre, so it is standard k-means. The pose database then takes
//! the captured frame nearest each centre, and every search uses the paper's ED.
//!
//! # Determinism
//!
//! Per-point work (assignment, bounds) is independent of the thread schedule; every floating
//! sum is either sequential (centre sums) or made of fixed-size chunks added in chunk order
//! (inertia, seeding weights). The same input and seed give the same result bit for bit.
//!
//! # Hamerly
//!
//! Each point keeps an upper bound on the distance to its centre and a lower bound on the
//! distance to any other centre; a point is only rescanned when the bounds cannot prove its
//! assignment. The result equals Lloyd's up to floating-point ties.

use rayon::prelude::*;

use crate::work::{Cancelled, Work};

/// Rows per parallel chunk (fixed, so sums do not depend on the thread count).
const CHUNK: usize = 1024;

/// Options of [`kmeans`].
#[derive(Debug, Clone, Copy)]
pub struct KMeansOptions {
    pub k: usize,
    pub seed: u64,
    /// Iteration cap (scikit-learn's default is 300).
    pub max_iter: usize,
    /// Stop when the summed squared centre shift is at most `tol` × the mean per-dimension
    /// variance of the data (scikit-learn's definition); 0 runs to a fixed point.
    pub tol: f64,
    /// Candidates per centre in greedy k-means++ seeding; `None` = `2 + ln k` (scikit-learn's).
    pub local_trials: Option<usize>,
}

impl KMeansOptions {
    pub fn new(k: usize, seed: u64) -> KMeansOptions {
        KMeansOptions { k, seed, max_iter: 300, tol: 1e-4, local_trials: None }
    }
}

/// Errors of [`kmeans`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KMeansError {
    #[error("k = 0 clusters asked for")]
    ZeroK,
    #[error("{k} clusters asked for but only {n} points")]
    TooFewPoints { k: usize, n: usize },
    #[error("{k} clusters asked for but the points have only {distinct} distinct values")]
    TooFewDistinct { k: usize, distinct: usize },
    #[error("data has {len} values, not a multiple of the dimension {d}")]
    Shape { len: usize, d: usize },
    #[error("non-finite value in row {row}")]
    NonFinite { row: usize },
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

/// The clustering.
#[derive(Debug, Clone)]
pub struct KMeansResult {
    pub k: usize,
    pub d: usize,
    /// `k × d` centres.
    pub centres: Vec<f32>,
    /// Cluster of each point.
    pub labels: Vec<u32>,
    /// Sum of squared distances of the points to their centres.
    pub inertia: f64,
    pub iterations: usize,
    /// Whether it stopped by the tolerance or a fixed point (not the iteration cap).
    pub converged: bool,
}

impl KMeansResult {
    pub fn centre(&self, j: usize) -> &[f32] {
        &self.centres[j * self.d..(j + 1) * self.d]
    }
}

/// SplitMix64: a small, fixed, portable generator (the seed alone decides the result).
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Padded row length: a multiple of 8 so distance loops vectorise.
fn padded(d: usize) -> usize {
    d.div_ceil(8) * 8
}

/// Squared distance of two padded rows (8 lanes, fixed order).
#[inline]
pub(crate) fn dist2(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            let t = x[l] - y[l];
            acc[l] += t * t;
        }
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

/// Fixed-order parallel sum of `f(i)` over `0..n`.
fn det_sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| (c * CHUNK..((c + 1) * CHUNK).min(n)).map(&f).sum::<f64>())
        .collect();
    parts.iter().sum()
}

/// The point whose cumulative weight first exceeds `u · total`, walking the same fixed chunks
/// as [`det_sum`] (so the choice does not depend on the thread count); only points of positive
/// weight are chosen.
fn sample_by_weight(w: &[f32], total: f64, u: f64) -> usize {
    let n = w.len();
    let target = u * total;
    let mut acc = 0.0f64;
    for ch in 0..n.div_ceil(CHUNK) {
        let r = ch * CHUNK..((ch + 1) * CHUNK).min(n);
        let s: f64 = r.clone().map(|i| w[i] as f64).sum();
        if acc + s <= target {
            acc += s;
            continue;
        }
        for i in r {
            acc += w[i] as f64;
            if acc > target && w[i] > 0.0 {
                return i;
            }
        }
    }
    // rounding at the very end of the walk: the last point with weight
    (0..n).rev().find(|&i| w[i] > 0.0).unwrap_or(0)
}

/// Clusters `data` (`n × d`, row-major) into `opts.k` clusters.
pub fn kmeans(
    data: &[f32],
    d: usize,
    opts: &KMeansOptions,
    work: Work<'_>,
) -> Result<KMeansResult, KMeansError> {
    let k = opts.k;
    if k == 0 {
        return Err(KMeansError::ZeroK);
    }
    if d == 0 || !data.len().is_multiple_of(d) {
        return Err(KMeansError::Shape { len: data.len(), d });
    }
    let n = data.len() / d;
    if k > n {
        return Err(KMeansError::TooFewPoints { k, n });
    }
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(KMeansError::NonFinite { row: i / d });
    }
    let dp = padded(d);
    let mut x = vec![0.0f32; n * dp];
    for i in 0..n {
        x[i * dp..i * dp + d].copy_from_slice(&data[i * d..(i + 1) * d]);
    }
    let row = |i: usize| &x[i * dp..(i + 1) * dp];

    // ---- k-means++ seeding
    let mut rng = SplitMix64(opts.seed);
    let mut c = vec![0.0f32; k * dp];
    let first = (rng.next_u64() % n as u64) as usize;
    c[..dp].copy_from_slice(row(first));
    let mut near2: Vec<f32> = (0..n).into_par_iter().map(|i| dist2(row(i), &c[..dp])).collect();
    // greedy k-means++ (as scikit-learn): draw `trials` candidates by D² weight, keep the one
    // that lowers the potential most
    let trials = opts.local_trials.unwrap_or(2 + (k as f64).ln() as usize).max(1);
    let mut cand_d2: Vec<Vec<f32>> = vec![vec![0.0; n]; trials];
    for j in 1..k {
        if j % 16 == 0 {
            work.check()?;
            work.report(0.3 * j as f32 / k as f32);
        }
        let total = det_sum(n, |i| near2[i] as f64);
        if total.is_nan() || total <= 0.0 {
            return Err(KMeansError::TooFewDistinct { k, distinct: j });
        }
        let mut best: Option<(f64, usize, usize)> = None; // (potential, trial, point)
        for (t, d2) in cand_d2.iter_mut().enumerate() {
            let pick = sample_by_weight(&near2, total, rng.next_f64());
            let xr = row(pick);
            d2.par_iter_mut().enumerate().for_each(|(i, v)| *v = dist2(row(i), xr).min(near2[i]));
            let pot = det_sum(n, |i| d2[i] as f64);
            if best.is_none_or(|b| pot < b.0) {
                best = Some((pot, t, pick));
            }
        }
        let (_, t, pick) = best.expect("at least one trial");
        c[j * dp..(j + 1) * dp].copy_from_slice(row(pick));
        std::mem::swap(&mut near2, &mut cand_d2[t]);
    }

    // ---- tolerance as scikit-learn defines it
    let mut var_sum = 0.0f64;
    for a in 0..d {
        let mean = (0..n).map(|i| x[i * dp + a] as f64).sum::<f64>() / n as f64;
        var_sum += (0..n).map(|i| (x[i * dp + a] as f64 - mean).powi(2)).sum::<f64>() / n as f64;
    }
    let tol_abs = opts.tol * var_sum / d as f64;

    // ---- Hamerly
    let mut labels = vec![0u32; n];
    let mut upper = vec![0.0f32; n];
    let mut lower = vec![0.0f32; n];
    // closest and second closest centre of row i
    let scan = |i: usize, c: &[f32]| -> (u32, f32, f32) {
        let xi = row(i);
        let (mut b1, mut d1, mut d2) = (0u32, f32::INFINITY, f32::INFINITY);
        for j in 0..k {
            let t = dist2(xi, &c[j * dp..(j + 1) * dp]);
            if t < d1 {
                d2 = d1;
                d1 = t;
                b1 = j as u32;
            } else if t < d2 {
                d2 = t;
            }
        }
        (b1, d1.sqrt(), d2.sqrt())
    };
    labels.par_iter_mut().zip(upper.par_iter_mut()).zip(lower.par_iter_mut()).enumerate().for_each(
        |(i, ((a, u), l))| {
            let (b, d1, d2) = scan(i, &c);
            *a = b;
            *u = d1;
            *l = d2;
        },
    );
    let mut half_sep = vec![0.0f32; k];
    let mut shift = vec![0.0f32; k];
    let mut iterations = 0;
    let mut converged = false;
    let mut sums = vec![0.0f64; k * d];
    let mut counts = vec![0usize; k];
    while iterations < opts.max_iter {
        work.check()?;
        iterations += 1;
        // M step: sequential f64 sums (cheap and deterministic)
        sums.iter_mut().for_each(|s| *s = 0.0);
        counts.iter_mut().for_each(|s| *s = 0);
        for i in 0..n {
            let a = labels[i] as usize;
            counts[a] += 1;
            let xi = &x[i * dp..i * dp + d];
            for (s, v) in sums[a * d..(a + 1) * d].iter_mut().zip(xi) {
                *s += *v as f64;
            }
        }
        let mut newc = c.clone();
        let mut taken: Vec<usize> = Vec::new();
        for j in 0..k {
            if counts[j] > 0 {
                for a in 0..d {
                    newc[j * dp + a] = (sums[j * d + a] / counts[j] as f64) as f32;
                }
            } else {
                // empty cluster: move it onto the point farthest from its centre
                let far = (0..n)
                    .filter(|i| !taken.contains(i))
                    .max_by(|&p, &q| upper[p].total_cmp(&upper[q]).then(q.cmp(&p)))
                    .unwrap_or(0);
                taken.push(far);
                newc[j * dp..(j + 1) * dp].copy_from_slice(row(far));
            }
        }
        shift.par_iter_mut().enumerate().for_each(|(j, s)| {
            *s = dist2(&c[j * dp..(j + 1) * dp], &newc[j * dp..(j + 1) * dp]).sqrt();
        });
        c = newc;
        let shift2: f64 = shift.iter().map(|s| (*s as f64).powi(2)).sum();
        // bound updates
        let (r1, p1) =
            shift.iter().enumerate().fold((0, 0.0f32), |b, (j, &s)| if s > b.1 { (j, s) } else { b });
        let p2 = shift.iter().enumerate().filter(|&(j, _)| j != r1).map(|(_, &s)| s).fold(0.0f32, f32::max);
        upper.par_iter_mut().zip(lower.par_iter_mut()).zip(labels.par_iter()).for_each(|((u, l), &a)| {
            *u += shift[a as usize];
            *l -= if a as usize == r1 { p2 } else { p1 };
        });
        // a small shift stops after one more E step, so labels always match the centres
        let small_shift = shift2 <= tol_abs && taken.is_empty();
        // half the distance from each centre to its closest other centre
        half_sep.par_iter_mut().enumerate().for_each(|(j, h)| {
            let cj = &c[j * dp..(j + 1) * dp];
            let mut best = f32::INFINITY;
            for q in 0..k {
                if q != j {
                    best = best.min(dist2(cj, &c[q * dp..(q + 1) * dp]));
                }
            }
            *h = 0.5 * best.sqrt();
        });
        // E step
        let changed: usize = labels
            .par_chunks_mut(CHUNK)
            .zip(upper.par_chunks_mut(CHUNK))
            .zip(lower.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(ch, ((la, up), lo))| {
                let mut changed = 0;
                for o in 0..la.len() {
                    let i = ch * CHUNK + o;
                    let bound = half_sep[la[o] as usize].max(lo[o]);
                    if up[o] <= bound {
                        continue;
                    }
                    up[o] = dist2(row(i), &c[la[o] as usize * dp..(la[o] as usize + 1) * dp]).sqrt();
                    if up[o] <= bound {
                        continue;
                    }
                    let (b, d1, d2) = scan(i, &c);
                    if b != la[o] {
                        changed += 1;
                    }
                    la[o] = b;
                    up[o] = d1;
                    lo[o] = d2;
                }
                changed
            })
            .sum();
        work.report(0.3 + 0.7 * (iterations as f32 / opts.max_iter as f32).max(0.0));
        if changed == 0 || small_shift {
            converged = true;
            break;
        }
    }
    let inertia =
        det_sum(n, |i| dist2(row(i), &c[labels[i] as usize * dp..(labels[i] as usize + 1) * dp]) as f64);
    let mut centres = vec![0.0f32; k * d];
    for j in 0..k {
        centres[j * d..(j + 1) * d].copy_from_slice(&c[j * dp..j * dp + d]);
    }
    work.report(1.0);
    Ok(KMeansResult { k, d, centres, labels, inertia, iterations, converged })
}

/// For each cluster, the index of the point nearest its centre (a member where the cluster
/// has members; ties go to the lower index).
pub fn nearest_to_centres(data: &[f32], res: &KMeansResult) -> Vec<usize> {
    let d = res.d;
    let n = data.len() / d;
    let dist = |i: usize, j: usize| -> f64 {
        data[i * d..(i + 1) * d].iter().zip(res.centre(j)).map(|(a, b)| ((a - b) as f64).powi(2)).sum()
    };
    let mut best = vec![(f64::INFINITY, usize::MAX); res.k];
    for i in 0..n {
        let j = res.labels[i] as usize;
        let t = dist(i, j);
        if t < best[j].0 {
            best[j] = (t, i);
        }
    }
    (0..res.k)
        .into_par_iter()
        .map(|j| {
            if best[j].1 != usize::MAX {
                return best[j].1;
            }
            (0..n).map(|i| (dist(i, j), i)).fold((f64::INFINITY, 0), |b, t| if t.0 < b.0 { t } else { b }).1
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three well-separated blobs in 5-D.
    fn blobs(n_per: usize, seed: u64) -> Vec<f32> {
        let mut r = SplitMix64(seed);
        let centres = [[0.0f32; 5], [50.0; 5], [-40.0, 30.0, 0.0, 10.0, -60.0]];
        let mut out = Vec::new();
        for c in &centres {
            for _ in 0..n_per {
                for v in c {
                    out.push(v + (r.next_f64() as f32 - 0.5) * 4.0);
                }
            }
        }
        out
    }

    /// Plain Lloyd with the same seeding, as the reference.
    fn lloyd_inertia(data: &[f32], d: usize, centres: &[f32]) -> f64 {
        let n = data.len() / d;
        let k = centres.len() / d;
        (0..n)
            .map(|i| {
                (0..k)
                    .map(|j| {
                        (0..d).map(|a| ((data[i * d + a] - centres[j * d + a]) as f64).powi(2)).sum::<f64>()
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .sum()
    }

    #[test]
    fn finds_separated_blobs() {
        let data = blobs(200, 1);
        let res = kmeans(&data, 5, &KMeansOptions::new(3, 7), Work::none()).unwrap();
        assert!(res.converged);
        // each blob is one cluster
        for b in 0..3 {
            let l = res.labels[b * 200];
            assert!(res.labels[b * 200..(b + 1) * 200].iter().all(|&x| x == l), "blob {b} split");
        }
        // inertia is what the labels and centres say, and each point sits at its nearest centre
        let direct = lloyd_inertia(&data, 5, &res.centres);
        assert!((res.inertia - direct).abs() / direct < 1e-4, "{} vs {direct}", res.inertia);
        // uniform noise of width 4 in 5 dims: E = 5 * 16/12 per point
        let per_point = res.inertia / 600.0;
        assert!((per_point - 5.0 * 16.0 / 12.0).abs() < 1.0, "{per_point}");
    }

    #[test]
    fn same_seed_same_result_on_any_thread_count() {
        let data = blobs(700, 3);
        let opts = KMeansOptions { k: 40, seed: 11, max_iter: 300, tol: 0.0, local_trials: None };
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let a = one.install(|| kmeans(&data, 5, &opts, Work::none()).unwrap());
        let b = three.install(|| kmeans(&data, 5, &opts, Work::none()).unwrap());
        assert_eq!(a.labels, b.labels);
        assert_eq!(a.centres, b.centres);
        assert_eq!(a.inertia.to_bits(), b.inertia.to_bits());
        let c = kmeans(&data, 5, &KMeansOptions { seed: 12, ..opts }, Work::none()).unwrap();
        assert_ne!(a.centres, c.centres, "the seed should matter");
    }

    #[test]
    fn hamerly_reaches_a_lloyd_fixed_point() {
        // at convergence (tol 0) every point is labelled with its nearest centre and every
        // centre is the mean of its points: the two conditions of a Lloyd fixed point
        let data = blobs(300, 5);
        let res = kmeans(
            &data,
            5,
            &KMeansOptions { k: 25, seed: 2, max_iter: 1000, tol: 0.0, local_trials: None },
            Work::none(),
        )
        .unwrap();
        assert!(res.converged);
        let n = data.len() / 5;
        for i in 0..n {
            let dj =
                |j: usize| (0..5).map(|a| (data[i * 5 + a] - res.centres[j * 5 + a]).powi(2)).sum::<f32>();
            let own = dj(res.labels[i] as usize);
            let best = (0..25).map(dj).fold(f32::INFINITY, f32::min);
            assert!(own <= best * (1.0 + 1e-4) + 1e-4, "point {i}: {own} vs {best}");
        }
        for j in 0..25 {
            let members: Vec<usize> = (0..n).filter(|&i| res.labels[i] as usize == j).collect();
            assert!(!members.is_empty());
            for a in 0..5 {
                let mean =
                    members.iter().map(|&i| data[i * 5 + a] as f64).sum::<f64>() / members.len() as f64;
                assert!((mean - res.centres[j * 5 + a] as f64).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let data = vec![1.0f32; 10];
        assert_eq!(
            kmeans(&data, 2, &KMeansOptions::new(0, 1), Work::none()).unwrap_err(),
            KMeansError::ZeroK
        );
        assert_eq!(
            kmeans(&data, 2, &KMeansOptions::new(6, 1), Work::none()).unwrap_err(),
            KMeansError::TooFewPoints { k: 6, n: 5 }
        );
        assert!(matches!(
            kmeans(&data, 2, &KMeansOptions::new(2, 1), Work::none()).unwrap_err(),
            KMeansError::TooFewDistinct { .. }
        ));
        assert!(matches!(
            kmeans(&data, 3, &KMeansOptions::new(1, 1), Work::none()),
            Err(KMeansError::Shape { .. })
        ));
        let mut nan = vec![0.0f32; 10];
        nan[7] = f32::NAN;
        assert_eq!(
            kmeans(&nan, 2, &KMeansOptions::new(1, 1), Work::none()).unwrap_err(),
            KMeansError::NonFinite { row: 3 }
        );
    }

    #[test]
    fn representatives_are_members_nearest_the_centre() {
        let data = blobs(50, 9);
        let res = kmeans(&data, 5, &KMeansOptions::new(3, 4), Work::none()).unwrap();
        let reps = nearest_to_centres(&data, &res);
        for (j, &i) in reps.iter().enumerate() {
            assert_eq!(res.labels[i] as usize, j);
        }
    }
}
