//! Hand-size normalisation: one database for several people. A hand's size is measured on
//! markers that are rigid with the wrist frame and present in a low-resolution capture too:
//! the alignment markers (`primary` and `plane` to the `origin`), plus any extra rigid markers
//! named (knuckles or back-of-hand markers of the captured set). The size is the median over
//! frames of the mean distance of those markers to the wrist origin; the database poses are
//! scaled about the wrist origin by `capture size / corpus size`.

use glam::Vec3;

use crate::take::{Take, TakeError};

/// The hand size (mm) of `take`: median over frames of the mean distance from `align[0]` of
/// `align[1]`, `align[2]` and `extra` (frames where any is missing are ignored). `None` when no
/// frame has them all.
pub fn hand_size_mm<S: AsRef<str>>(
    take: &Take,
    align: &[S; 3],
    extra: &[S],
) -> Result<Option<f32>, TakeError> {
    let o = take.marker_index(align[0].as_ref());
    let o = match o {
        Some(o) => o,
        None => return take.marker_indices(&[align[0].as_ref()]).map(|_| None),
    };
    let mut names: Vec<&str> = vec![align[1].as_ref(), align[2].as_ref()];
    names.extend(extra.iter().map(|s| s.as_ref()));
    let idx = take.marker_indices(&names)?;
    let mut sizes: Vec<f32> = (0..take.n_frames())
        .filter_map(|f| {
            let origin: Vec3 = take.get(f, o)?;
            let mut s = 0.0;
            for &i in &idx {
                s += take.get(f, i)?.distance(origin);
            }
            Some(s / idx.len() as f32)
        })
        .collect();
    if sizes.is_empty() {
        return Ok(None);
    }
    sizes.sort_by(f32::total_cmp);
    Ok(Some(sizes[sizes.len() / 2]))
}

/// The mean hand size (mm) over the corpus takes that have one (`None` when none has).
pub fn corpus_hand_mm<'a, S: AsRef<str>>(
    takes: impl IntoIterator<Item = &'a Take>,
    align: &[S; 3],
) -> Result<Option<f32>, TakeError> {
    let mut v = Vec::new();
    for t in takes {
        v.extend(hand_size_mm(t, align, &[])?);
    }
    Ok(mean_size(&v))
}

/// The mean of hand sizes (mm), `None` for none.
pub fn mean_size(sizes: &[f32]) -> Option<f32> {
    (!sizes.is_empty()).then(|| sizes.iter().sum::<f32>() / sizes.len() as f32)
}

/// The scale that maps the corpus hand onto the capture's: `capture / corpus` (1 when either is
/// unknown or not positive).
pub fn scale_factor(corpus_mm: Option<f32>, capture_mm: Option<f32>) -> f32 {
    match (corpus_mm, capture_mm) {
        (Some(c), Some(t)) if c > 0.0 && t > 0.0 && c.is_finite() && t.is_finite() => t / c,
        _ => 1.0,
    }
}

/// A copy of `take` with the hand scaled by `s` about the wrist frame's origin (every marker but
/// the alignment origin moves); used to make test hands of another size.
pub fn scale_hand<S: AsRef<str>>(take: &Take, origin: S, s: f32) -> Result<Take, TakeError> {
    let o = take.marker_indices(&[origin.as_ref()])?[0];
    let frames = (0..take.n_frames())
        .map(|f| {
            let c = take.get(f, o);
            (0..take.n_markers())
                .map(|j| {
                    let p = take.get(f, j)?;
                    Some(match c {
                        Some(c) => c + (p - c) * s,
                        None => p,
                    })
                })
                .collect()
        })
        .collect();
    let mut out = Take::from_mm(take.markers.clone(), take.rate_hz, frames)?;
    out.source = take.source.clone();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::synth;

    #[test]
    fn size_follows_a_scaled_hand() {
        let t = synth::hand_take(200, 1, &synth::SynthOptions::default());
        let a = ["A0", "A1", "A2"];
        let s0 = hand_size_mm(&t, &a, &[]).unwrap().unwrap();
        // A1 at 70 mm, A2 at |(20, 55)| = 58.5 mm from the origin
        assert!((s0 - (70.0 + 58.523) / 2.0).abs() < 0.05, "{s0}");
        let big = scale_hand(&t, "A0", 1.15).unwrap();
        let s1 = hand_size_mm(&big, &a, &["F2J0"]).unwrap().unwrap();
        let s0k = hand_size_mm(&t, &a, &["F2J0"]).unwrap().unwrap();
        assert!((s1 / s0k - 1.15).abs() < 1e-3);
        assert!((scale_factor(Some(s0k), Some(s1)) - 1.15).abs() < 1e-3);
        assert_eq!(scale_factor(None, Some(3.0)), 1.0);
        assert!(hand_size_mm(&t, &["A0", "A1", "zz"], &[]).is_err());
        let mut gone = t.clone();
        for f in 0..200 {
            gone.set_missing(f, 1);
        }
        assert_eq!(hand_size_mm(&gone, &a, &[]).unwrap(), None);
    }
}
