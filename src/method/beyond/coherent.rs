//! Temporal coherence: choosing poses over a window instead of frame by frame, and smoothing
//! that keeps features.
//!
//! - [`viterbi`]: the path through each frame's candidates that minimises the sum of the
//!   candidates' own costs plus `transition ×` the distance between consecutive choices: a
//!   dynamic programme over the whole take, `O(n k²)`.
//! - [`COHERENT`]: the `coherent` method, a Viterbi path through each frame's k nearest poses.
//! - [`fill_gaps`](crate::method::filter::fill_gaps): frames with no estimate are filled by linear interpolation between the
//!   nearest estimated frames (held at the ends).

use glam::Vec3;

use crate::method::methods::{Estimate, Filter, Method, MethodInfo};
use crate::method::nearest::Reference;
use crate::method::reconstruct::{BASE_OPTIONS, Options};

/// `coherent`: the path through each frame's k nearest whole poses that balances their ED
/// against the motion between consecutive choices.
pub static COHERENT: MethodInfo = MethodInfo {
    method: Method::Coherent,
    id: "coherent",
    summary: "the k nearest whole poses per frame, the Viterbi path through them over the take, then Savitzky–Golay; keeps the captured markers",
    paper: false,
    estimate: Estimate::Path(path),
    filter: Filter::SavitzkyGolay,
    preset: Options { method: Method::Coherent, k: 16, ..BASE_OPTIONS },
};

/// The path: unary cost the per-marker ED, transition `transition / M ×` the summed marker
/// distance between the two poses.
fn path(reference: &Reference, candidates: &[Vec<(usize, f32)>], opts: &Options) -> Option<Vec<usize>> {
    let unary: Vec<Vec<f32>> = candidates.iter().map(|c| c.iter().map(|x| x.1).collect()).collect();
    let tr = opts.transition / reference.n_markers() as f32;
    let pair = |t: usize, i: usize, j: usize| {
        let (a, b) = (candidates[t - 1][i].0, candidates[t][j].0);
        if a == b {
            return 0.0;
        }
        let (pa, pb) = (reference.pose(a), reference.pose(b));
        let d: f32 =
            pa.iter().zip(pb).map(|(x, y)| Vec3::from_array(*x).distance(Vec3::from_array(*y))).sum();
        tr * d
    };
    viterbi(&unary, pair)
}

/// The minimum-cost path: `unary[t][i]` is the cost of candidate `i` at frame `t`, `pair(t, i,
/// j)` the cost of going from candidate `i` at frame `t − 1` to candidate `j` at frame `t`.
/// Frames may have different candidate counts; a frame with none is an error (`None`).
#[allow(clippy::needless_range_loop)] // frame index used for the pair cost and back pointers
pub fn viterbi(unary: &[Vec<f32>], pair: impl Fn(usize, usize, usize) -> f32) -> Option<Vec<usize>> {
    let n = unary.len();
    if n == 0 {
        return Some(Vec::new());
    }
    if unary.iter().any(|u| u.is_empty()) {
        return None;
    }
    let mut cost: Vec<f32> = unary[0].clone();
    let mut back: Vec<Vec<u32>> = Vec::with_capacity(n);
    back.push(vec![0; unary[0].len()]);
    for t in 1..n {
        let mut next = Vec::with_capacity(unary[t].len());
        let mut b = Vec::with_capacity(unary[t].len());
        for (j, &u) in unary[t].iter().enumerate() {
            let (mut best, mut bi) = (f32::INFINITY, 0u32);
            for (i, &c) in cost.iter().enumerate() {
                let v = c + pair(t, i, j);
                if v < best {
                    best = v;
                    bi = i as u32;
                }
            }
            next.push(best + u);
            b.push(bi);
        }
        cost = next;
        back.push(b);
    }
    let mut path = vec![0usize; n];
    let (mut last, mut best) = (0, f32::INFINITY);
    for (i, &c) in cost.iter().enumerate() {
        if c < best {
            best = c;
            last = i;
        }
    }
    path[n - 1] = last;
    for t in (1..n).rev() {
        path[t - 1] = back[t][path[t]] as usize;
    }
    Some(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viterbi_picks_the_known_best_path() {
        // 3 candidates at values 0, 5, 10; unary favours jumping around, transitions penalise
        let values = [0.0f32, 5.0, 10.0];
        let unary = vec![
            vec![0.0, 1.0, 1.0],
            vec![1.0, 1.0, 0.0], // greedy would jump to 10
            vec![0.0, 1.0, 1.0],
            vec![1.0, 0.0, 1.0],
        ];
        let pair = |_t: usize, i: usize, j: usize| 0.3 * (values[i] - values[j]).abs();
        assert_eq!(viterbi(&unary, pair).unwrap(), vec![0, 0, 0, 0]);
        // without transition costs it is the per-frame argmin
        assert_eq!(viterbi(&unary, |_, _, _| 0.0).unwrap(), vec![0, 2, 0, 1]);
        // a cheap transition lets the path follow a strong unary signal
        let unary2 = vec![vec![0.0, 9.0, 9.0], vec![9.0, 9.0, 0.0], vec![9.0, 9.0, 0.0]];
        assert_eq!(viterbi(&unary2, pair).unwrap(), vec![0, 2, 2]);
        // brute force agrees on a random small problem
        let u: Vec<Vec<f32>> =
            (0..5).map(|t| (0..3).map(|i| ((t * 7 + i * 3) % 5) as f32).collect()).collect();
        let p = |_t: usize, i: usize, j: usize| ((i as f32) - (j as f32)).abs() * 1.5;
        let path = viterbi(&u, p).unwrap();
        let cost = |path: &[usize]| {
            path.iter().enumerate().map(|(t, &i)| u[t][i]).sum::<f32>()
                + (1..path.len()).map(|t| p(t, path[t - 1], path[t])).sum::<f32>()
        };
        let mut best = f32::INFINITY;
        for code in 0..3usize.pow(5) {
            let cand: Vec<usize> = (0..5).map(|t| (code / 3usize.pow(t as u32)) % 3).collect();
            best = best.min(cost(&cand));
        }
        assert!((cost(&path) - best).abs() < 1e-5);
        assert!(viterbi(&[vec![1.0], vec![]], p).is_none());
    }
}
