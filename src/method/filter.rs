//! The temporal filters run over each reconstructed marker trajectory: the paper's cone
//! (triangular) filter and Savitzky–Golay, with windows given at 120 Hz and scaled to the
//! take's rate ([`scaled_width`]).
//!
//! Savitzky–Golay is a local polynomial (least squares over a centred window) evaluated at its
//! centre; unlike the cone filter it keeps peaks and turns of the trajectory whose width is near
//! the window's (a quadratic is exact for parabolas). At the ends the window is cut and the
//! polynomial fitted on what remains.

use crate::geom::solve_spd;

/// The paper's cone filter: 15 samples at 120 Hz.
pub const PAPER_WIDTH_120: usize = 15;

/// A window of `width_120` samples at 120 Hz scaled to `rate_hz`, rounded to the nearest odd
/// number (at least 1); 1 stays 1. The paper's 15 samples give 9 at 60 Hz and 31 at 240 Hz.
pub fn scaled_width(width_120: usize, rate_hz: f64) -> usize {
    if width_120 <= 1 {
        return 1;
    }
    let w = (width_120 as f64 * rate_hz / 120.0).round().max(1.0) as usize;
    if w.is_multiple_of(2) { w + 1 } else { w }
}

/// Cone (triangular) filter of odd `width` over one series: weights `h + 1 − |i|` for
/// `|i| ≤ h = (width − 1)/2`, renormalised where the window passes the ends.
pub fn cone_filter(x: &[f32], width: usize) -> Vec<f32> {
    let h = (width.max(1) - 1) / 2;
    let n = x.len();
    let mut out = vec![0.0f32; n];
    for (t, o) in out.iter_mut().enumerate() {
        let lo = t.saturating_sub(h);
        let hi = (t + h).min(n.saturating_sub(1));
        let (mut s, mut ws) = (0.0f32, 0.0f32);
        for (u, &v) in x.iter().enumerate().take(hi + 1).skip(lo) {
            let w = (h + 1 - t.abs_diff(u)) as f32;
            s += w * v;
            ws += w;
        }
        *o = s / ws;
    }
    out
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
    fn gaps_are_interpolated_and_held() {
        let v = vec![None, Some(vec![[0.0, 0.0, 0.0]]), None, None, Some(vec![[3.0, 6.0, 0.0]]), None];
        let f = fill_gaps(&v).unwrap();
        assert_eq!(f[0], vec![[0.0; 3]]);
        assert_eq!(f[2], vec![[1.0, 2.0, 0.0]]);
        assert_eq!(f[3], vec![[2.0, 4.0, 0.0]]);
        assert_eq!(f[5], vec![[3.0, 6.0, 0.0]]);
        assert!(fill_gaps(&[None, None]).is_none());
    }

    #[test]
    fn cone_filter_weights_and_edges() {
        // width 5: weights 1 2 3 2 1
        let x = [0.0, 0.0, 0.0, 0.0, 9.0, 0.0, 0.0, 0.0, 0.0];
        let y = cone_filter(&x, 5);
        let want = [2.0 * 0.0, 0.0, 1.0, 2.0, 3.0, 2.0, 1.0, 0.0, 0.0];
        assert!(y.iter().zip(&want).skip(2).take(5).all(|(a, b)| (a - b).abs() < 1e-6), "{y:?}");
        // near the edge the window is cut and renormalised: t = 1 sees weights 2 3 2 1
        let e = cone_filter(&[0.0, 0.0, 0.0, 8.0, 0.0], 5);
        assert!((e[1] - 1.0).abs() < 1e-6, "{e:?}");
        // at the left edge only weights 3 2 1 remain: x[0]=6 gives 6*3/6
        let z = cone_filter(&[6.0, 0.0, 0.0, 0.0], 5);
        assert!((z[0] - 3.0).abs() < 1e-6, "{z:?}");
        // constants and lines are kept (symmetric kernel)
        let line: Vec<f32> = (0..20).map(|i| i as f32).collect();
        let l = cone_filter(&line, 7);
        assert!(l[3..17].iter().zip(&line[3..17]).all(|(a, b)| (a - b).abs() < 1e-4));
        assert_eq!(cone_filter(&x, 1), x.to_vec());
    }

    #[test]
    fn widths_scale_with_rate_to_odd() {
        assert_eq!(scaled_width(15, 120.0), 15);
        assert_eq!(scaled_width(15, 60.0), 9); // 7.5 rounds to 8 → 9
        assert_eq!(scaled_width(15, 100.0), 13);
        assert_eq!(scaled_width(15, 240.0), 31);
        assert_eq!(scaled_width(15, 5.0), 1);
        assert_eq!(scaled_width(9, 60.0), 5);
        assert_eq!(scaled_width(1, 240.0), 1);
    }

    #[test]
    fn savitzky_golay_keeps_parabolas_and_removes_noise() {
        let par: Vec<f32> = (0..40).map(|t| 0.05 * (t as f32 - 20.0).powi(2) + 3.0).collect();
        let s = savitzky_golay(&par, 9, 2);
        assert!(s.iter().zip(&par).all(|(a, b)| (a - b).abs() < 1e-3), "{s:?}");
        // the cone filter of the same width flattens the bottom of the parabola
        let c = cone_filter(&par, 9);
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
}
