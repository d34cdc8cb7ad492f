//! The captured set markers in the pipeline: short gaps bridged before matching
//! ([`observations`]), and the observations written over the reconstruction afterwards
//! ([`keep_observed`]).
//!
//! The paper replaces the whole hand, the captured markers included, by a database pose. The
//! new methods output each set marker as captured wherever it was seen, and carry the offset
//! between capture and reconstruction smoothly across its gaps, so the result never
//! contradicts the capture and never jumps where a marker drops out.

use glam::Vec3;

use super::align::Aligned;

/// Set-marker observations in the wrist frame, frame-major `n × m`, with gaps of at most `max`
/// frames bridged linearly; returns the observations and the number of bridged samples.
pub fn observations(al: &Aligned, max: usize) -> (Vec<Option<[f32; 3]>>, usize) {
    let (n, m) = (al.n_frames(), al.n_markers());
    let mut obs: Vec<Option<[f32; 3]>> = (0..n)
        .flat_map(|f| (0..m).map(move |j| (f, j)))
        .map(|(f, j)| al.local(f, j).map(|v| v.to_array()))
        .collect();
    let mut bridged = 0;
    if max == 0 {
        return (obs, 0);
    }
    for j in 0..m {
        let mut last: Option<usize> = None;
        for f in 0..n {
            if obs[f * m + j].is_none() {
                continue;
            }
            if let Some(a) = last {
                let gap = f - a - 1;
                if gap > 0 && gap <= max && (a + 1..f).all(|g| al.has_frame(g)) {
                    let (pa, pb) = (obs[a * m + j].unwrap(), obs[f * m + j].unwrap());
                    for g in a + 1..f {
                        let s = (g - a) as f32 / (f - a) as f32;
                        obs[g * m + j] = Some([0, 1, 2].map(|c| pa[c] + s * (pb[c] - pa[c])));
                        bridged += 1;
                    }
                }
            }
            last = Some(f);
        }
    }
    (obs, bridged)
}

/// Frames (at 120 Hz) over which the offset of a kept marker fades out into a long gap.
pub const KEEP_FADE_120: usize = 13;

/// Replaces the reconstruction of each set marker by its observation where it is observed
/// (`set[k]` is the reference index of `al`'s marker `k`; `local_mm` is frame-major `n × big_m`).
/// Across a gap the offset `observation − reconstruction` is interpolated linearly between the
/// gap's edges when the gap is at most `max_gap` frames or shorter than `2 × fade`, and
/// otherwise fades linearly to zero over `fade` frames from each edge, so the output never
/// jumps where a marker drops out. Frames without a wrist frame count as gaps here;
/// [`reconstruct`](crate::method::reconstruct::reconstruct) writes the captured world position there.
/// Returns the number of samples output as observed.
pub fn keep_observed(
    local_mm: &mut [[f32; 3]],
    big_m: usize,
    al: &Aligned,
    set: &[usize],
    max_gap: usize,
    fade: usize,
) -> usize {
    let n = al.n_frames();
    let mut kept = 0;
    for (k, &j) in set.iter().enumerate() {
        let seen: Vec<(usize, Vec3)> = (0..n).filter_map(|f| al.local(f, k).map(|p| (f, p))).collect();
        let offs: Vec<Vec3> =
            seen.iter().map(|&(f, p)| p - Vec3::from_array(local_mm[f * big_m + j])).collect();
        let mut add = vec![Vec3::ZERO; n];
        for (i, &(f, _)) in seen.iter().enumerate() {
            add[f] = offs[i];
        }
        // before the first and after the last observation: fade out
        let fade_w = |d: usize| if fade == 0 { 0.0 } else { (1.0 - d as f32 / (fade + 1) as f32).max(0.0) };
        if let (Some(&(f0, _)), Some(&(f1, _))) = (seen.first(), seen.last()) {
            for (f, a) in add.iter_mut().enumerate().take(f0) {
                *a = offs[0] * fade_w(f0 - f);
            }
            for (f, a) in add.iter_mut().enumerate().skip(f1 + 1) {
                *a = offs[offs.len() - 1] * fade_w(f - f1);
            }
        }
        for (i, w) in seen.windows(2).enumerate() {
            let (a, b) = (w[0].0, w[1].0);
            let gap = b - a - 1;
            if gap == 0 {
                continue;
            }
            let (oa, ob) = (offs[i], offs[i + 1]);
            for (g, slot) in add.iter_mut().enumerate().take(b).skip(a + 1) {
                // fades from both edges would overlap (and add up to more than the offset)
                // in a gap shorter than twice the fade: interpolate those too
                *slot = if gap <= max_gap || gap < 2 * fade {
                    oa.lerp(ob, (g - a) as f32 / (b - a) as f32)
                } else {
                    oa * fade_w(g - a) + ob * fade_w(b - g)
                };
            }
        }
        for (f, a) in add.iter().enumerate() {
            let v = &mut local_mm[f * big_m + j];
            *v = (Vec3::from_array(*v) + *a).to_array();
        }
        kept += seen.len();
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::align::align_take;
    use crate::take::Take;

    #[test]
    fn kept_markers_are_the_observations_and_their_offset_is_carried_across_gaps() {
        // identity wrist frame; one set marker observed at 10 mm on x except in two gaps
        let n = 100;
        let names: Vec<String> = ["o", "x", "y", "s"].map(String::from).to_vec();
        let gaps = |f: usize| (20..25).contains(&f) || (50..80).contains(&f);
        let rows: Vec<Vec<Option<Vec3>>> = (0..n)
            .map(|f| {
                let s = (!gaps(f)).then_some(Vec3::new(10.0 + f as f32 * 0.1, 0.0, 0.0));
                vec![Some(Vec3::ZERO), Some(Vec3::X * 100.0), Some(Vec3::Y * 100.0), s]
            })
            .collect();
        let take = Take::from_mm(names, 120.0, rows).unwrap();
        let al = align_take(&take, &["o", "x", "y"].map(String::from), &["s".to_string()]).unwrap();
        // two reference markers: the set marker (index 1) reconstructed at 0, another at 5
        let mut local = vec![[0.0f32; 3]; n * 2];
        (0..n).for_each(|f| local[f * 2] = [5.0, 5.0, 5.0]);
        let kept = keep_observed(&mut local, 2, &al, &[1], 10, 4);
        assert_eq!(kept, n - 5 - 30);
        for f in 0..n {
            assert_eq!(local[f * 2], [5.0, 5.0, 5.0], "other markers untouched");
            let x = local[f * 2 + 1][0];
            if !gaps(f) {
                assert_eq!(x, 10.0 + f as f32 * 0.1, "observed frame {f} kept");
            }
        }
        // the short gap (5 ≤ 10 frames): the offset is interpolated, so the line continues
        for f in 20..25 {
            assert!((local[f * 2 + 1][0] - (10.0 + f as f32 * 0.1)).abs() < 1e-4, "{f}");
        }
        // the long gap (30 > 10): the offset fades out over 4 frames from each edge
        let at = |f: usize| local[f * 2 + 1][0];
        assert!((at(50) - 14.9 * 0.8).abs() < 1e-4, "{}", at(50));
        assert!(at(51) < at(50) && at(52) < at(51));
        assert_eq!(at(54), 0.0);
        assert_eq!(at(65), 0.0);
        assert!((at(79) - 18.0 * 0.8).abs() < 1e-4, "{}", at(79));
        // gaps shorter than twice the fade are interpolated even with bridging off: two fades
        // would overlap there and overshoot the offset
        let mut local0 = vec![[0.0f32; 3]; n * 2];
        keep_observed(&mut local0, 2, &al, &[1], 0, 4);
        for f in 20..25 {
            assert!((local0[f * 2 + 1][0] - (10.0 + f as f32 * 0.1)).abs() < 1e-4, "{f}");
        }
        assert_eq!(local0[65 * 2 + 1][0], 0.0, "the long gap still fades");
    }
}
