//! Temporal coherence: choosing poses over a window instead of frame by frame, and smoothing
//! that keeps features.
//!
//! - [`viterbi`]: the path through each frame's candidates that minimises the sum of the
//!   candidates' own costs plus `transition ×` the distance between consecutive choices: a
//!   dynamic programme over the whole take, `O(n k²)`.
//! - [`savitzky_golay`]: a local polynomial (least squares over a centred window) evaluated at
//!   its centre; unlike the cone filter it keeps peaks and turns of the trajectory whose width
//!   is near the window's (a quadratic is exact for parabolas). At the ends the window is cut
//!   and the polynomial fitted on what remains.
//! - [`fill_gaps`]: frames with no estimate are filled by linear interpolation between the
//!   nearest estimated frames (held at the ends).

use super::blend::solve_spd;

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

/// Weights over offsets `lo..=hi` (relative to the estimated sample, `lo <= 0 <= hi`) of the
/// least-squares polynomial of `degree` evaluated at offset 0.
pub fn poly_weights(lo: isize, hi: isize, degree: usize) -> Vec<f32> {
    let len = (hi - lo + 1) as usize;
    let d = degree.min(len - 1) + 1;
    let mut ata = vec![0.0f64; d * d];
    for o in lo..=hi {
        let x = o as f64;
        for a in 0..d {
            for b in 0..d {
                ata[a * d + b] += x.powi((a + b) as i32);
            }
        }
    }
    let mut e0 = vec![0.0f64; d];
    e0[0] = 1.0;
    if !solve_spd(&mut ata, &mut e0, d) {
        // cannot happen for distinct offsets and d <= len; fall back to the sample itself
        return (lo..=hi).map(|o| if o == 0 { 1.0 } else { 0.0 }).collect();
    }
    (lo..=hi).map(|o| (0..d).map(|a| e0[a] * (o as f64).powi(a as i32)).sum::<f64>() as f32).collect()
}

/// Savitzky–Golay smoothing of one trajectory with an odd `width` and polynomial `degree`.
pub fn savitzky_golay(x: &[f32], width: usize, degree: usize) -> Vec<f32> {
    let n = x.len();
    let h = (width.max(1) / 2) as isize;
    if h == 0 || n < 2 {
        return x.to_vec();
    }
    let centre = poly_weights(-h, h, degree);
    (0..n as isize)
        .map(|t| {
            let lo = (-h).max(-t);
            let hi = h.min(n as isize - 1 - t);
            let w = if lo == -h && hi == h { centre.clone() } else { poly_weights(lo, hi, degree) };
            (lo..=hi).zip(&w).map(|(o, w)| w * x[(t + o) as usize]).sum()
        })
        .collect()
}

/// Fills `None` frames by linear interpolation between the nearest `Some` frames (held at the
/// ends); `None` when every frame is `None`.
#[allow(clippy::needless_range_loop)] // frame index used for the interpolation weights
pub fn fill_gaps(v: &[Option<Vec<[f32; 3]>>]) -> Option<Vec<Vec<[f32; 3]>>> {
    let known: Vec<usize> = (0..v.len()).filter(|&t| v[t].is_some()).collect();
    let (&first, &last) = (known.first()?, known.last()?);
    let mut out: Vec<Vec<[f32; 3]>> = Vec::with_capacity(v.len());
    let mut next_k = 0usize;
    for t in 0..v.len() {
        if let Some(p) = &v[t] {
            out.push(p.clone());
            next_k += 1;
            continue;
        }
        if t < first {
            out.push(v[first].clone().unwrap());
        } else if t > last {
            out.push(v[last].clone().unwrap());
        } else {
            let (a, b) = (known[next_k - 1], known[next_k]);
            let s = (t - a) as f32 / (b - a) as f32;
            let (pa, pb) = (v[a].as_ref().unwrap(), v[b].as_ref().unwrap());
            out.push(pa.iter().zip(pb).map(|(x, y)| [0, 1, 2].map(|c| x[c] + s * (y[c] - x[c]))).collect());
        }
    }
    Some(out)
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

    #[test]
    fn savitzky_golay_keeps_parabolas_and_removes_noise() {
        let par: Vec<f32> = (0..40).map(|t| 0.05 * (t as f32 - 20.0).powi(2) + 3.0).collect();
        let s = savitzky_golay(&par, 9, 2);
        assert!(s.iter().zip(&par).all(|(a, b)| (a - b).abs() < 1e-3), "{s:?}");
        // the cone filter of the same width flattens the bottom of the parabola
        let c = crate::method::reconstruct::cone_filter(&par, 9);
        assert!((c[20] - par[20]).abs() > 0.1);
        // alternating noise is damped
        let noisy: Vec<f32> = (0..40).map(|t| if t % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let s = savitzky_golay(&noisy, 9, 2);
        assert!(s[5..35].iter().all(|v| v.abs() < 0.3), "{s:?}");
        assert_eq!(savitzky_golay(&noisy, 1, 2), noisy);
        // weights of a centred window sum to 1 and are symmetric
        let w = poly_weights(-3, 3, 2);
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert!((w[0] - w[6]).abs() < 1e-6);
    }

    #[test]
    fn gaps_are_interpolated_and_held() {
        let v = vec![None, Some(vec![[0.0, 0.0, 0.0]]), None, None, Some(vec![[3.0, 6.0, 0.0]]), None];
        let f = fill_gaps(&v).unwrap();
        assert_eq!(f[0], vec![[0.0; 3]]);
        assert_eq!(f[2], vec![[1.0, 2.0, 0.0]]);
        assert_eq!(f[3], vec![[2.0, 4.0, 0.0]]);
        assert_eq!(f[5], vec![[3.0, 6.0, 0.0]]);
        assert!(fill_gaps(&[None, None]).is_none());
    }
}
