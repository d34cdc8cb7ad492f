//! What a corpus holds of each candidate marker: its coverage (the share of wrist-framed frames
//! in which it is present) and the markers that are one physical point under two names
//! (coincident in every frame: ManipNet's zero-length BVH End Sites, a label exported twice).
//!
//! Both are measured here and acted on by the corpus (`ops::corpus`), which leaves markers out
//! of the candidates with a note, so the pose database, the search and the all-marker error
//! see each physical marker once and only markers the corpus actually holds.

use serde::{Deserialize, Serialize};

use super::align::Aligned;
use crate::take::Take;

pub use crate::geom::COINCIDENT_MM;

/// Default least coverage of a candidate marker (fraction of the corpus frames that have a
/// wrist frame). Chosen by measurement on the guitar corpora (docs/method.md, "Corpora with
/// gaps"): below it a marker's frames are mostly imputed and it costs more frames than it
/// brings.
pub const MIN_COVERAGE: f64 = 0.8;

/// One candidate marker's coverage over a corpus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MarkerCoverage {
    pub name: String,
    /// Frames (with a wrist frame) in which the marker is present.
    pub present_frames: usize,
    /// Frames with a wrist frame.
    pub frames: usize,
    /// `present_frames / frames` (0 when there are no frames).
    pub fraction: f64,
}

/// Per candidate of the aligned takes (which share their marker list): how many of the frames
/// with a wrist frame hold it.
pub fn coverage(corpus: &[Aligned]) -> Vec<MarkerCoverage> {
    let Some(first) = corpus.first() else { return Vec::new() };
    let m = first.n_markers();
    let mut present = vec![0usize; m];
    let mut frames = 0usize;
    for al in corpus {
        for f in (0..al.n_frames()).filter(|&f| al.has_frame(f)) {
            frames += 1;
            for (j, &p) in al.frame(f).1.iter().enumerate().take(m) {
                present[j] += p as usize;
            }
        }
    }
    first
        .markers
        .iter()
        .zip(present)
        .map(|(name, present_frames)| MarkerCoverage {
            name: name.clone(),
            present_frames,
            frames,
            fraction: if frames == 0 { 0.0 } else { present_frames as f64 / frames as f64 },
        })
        .collect()
}

/// A marker that is another one under a second name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coincident {
    /// The marker kept (the first of the two in `names` order).
    pub kept: String,
    /// The marker left out.
    pub dropped: String,
    /// Largest distance between the two over the frames where both are present (mm).
    pub max_mm: f32,
}

/// Markers among `names` that stay within [`COINCIDENT_MM`] of an earlier one of `names` in
/// every frame of every take where both are present (and are present together somewhere).
/// Each dropped marker is listed once, against the first marker it coincides with that is
/// itself kept. Takes lacking a name are passed over for that name.
pub fn coincident(takes: &[&Take], names: &[String]) -> Vec<Coincident> {
    let cols: Vec<Vec<Option<usize>>> =
        takes.iter().map(|t| names.iter().map(|n| t.marker_index(n)).collect()).collect();
    let mut out: Vec<Coincident> = Vec::new();
    for b in 0..names.len() {
        for a in 0..b {
            if out.iter().any(|c| c.dropped == names[a]) {
                continue;
            }
            if let Some(max_mm) = max_distance_within(takes, &cols, a, b, COINCIDENT_MM) {
                out.push(Coincident { kept: names[a].clone(), dropped: names[b].clone(), max_mm });
                break;
            }
        }
    }
    out
}

/// The largest distance of markers `a` and `b` over every frame holding both, or `None` when
/// it exceeds `tol_mm` somewhere or they are never present together.
fn max_distance_within(
    takes: &[&Take],
    cols: &[Vec<Option<usize>>],
    a: usize,
    b: usize,
    tol_mm: f32,
) -> Option<f32> {
    let mut max_mm = 0.0f32;
    let mut together = false;
    for (t, c) in takes.iter().zip(cols) {
        let (Some(ia), Some(ib)) = (c[a], c[b]) else { continue };
        for f in 0..t.n_frames() {
            if let (Some(pa), Some(pb)) = (t.get(f, ia), t.get(f, ib)) {
                let d = pa.distance(pb);
                if d.is_nan() || d > tol_mm {
                    return None;
                }
                together = true;
                max_mm = max_mm.max(d);
            }
        }
    }
    together.then_some(max_mm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn take(names: &[&str], frames: Vec<Vec<Option<Vec3>>>) -> Take {
        Take::from_mm(names.iter().map(|s| s.to_string()).collect(), 100.0, frames).unwrap()
    }

    #[test]
    fn coincident_markers_are_found_once_and_a_moving_pair_is_not() {
        let names: Vec<String> = ["a", "a_end", "b", "c", "c2"].map(String::from).to_vec();
        let frames: Vec<Vec<Option<Vec3>>> = (0..20)
            .map(|f| {
                let t = f as f32;
                let a = Vec3::new(t, 0.0, 0.0);
                let c = Vec3::new(0.0, t * 3.0, 1.0);
                // b passes through a once (distance 0 at f = 0) but moves away
                vec![
                    Some(a),
                    Some(a + Vec3::X * 0.2),
                    Some(a * 2.0),
                    Some(c),
                    if f == 3 { None } else { Some(c) },
                ]
            })
            .collect();
        let t = take(&["a", "a_end", "b", "c", "c2"], frames);
        let found = coincident(&[&t], &names);
        assert_eq!(
            found,
            vec![
                Coincident { kept: "a".into(), dropped: "a_end".into(), max_mm: found[0].max_mm },
                Coincident { kept: "c".into(), dropped: "c2".into(), max_mm: 0.0 },
            ]
        );
        assert!((found[0].max_mm - 0.2).abs() < 1e-4);
        // apart by more than the tolerance in one frame of a second take: not one marker
        let mut far = t.clone();
        far.set(7, 1, Vec3::new(7.0 + 0.6, 0.0, 0.0));
        let found = coincident(&[&t, &far], &names);
        assert_eq!(found.iter().map(|c| c.dropped.as_str()).collect::<Vec<_>>(), ["c2"]);
    }

    #[test]
    fn never_together_is_not_coincident() {
        let t = take(&["a", "b"], vec![vec![Some(Vec3::ZERO), None], vec![None, Some(Vec3::ZERO)]]);
        assert!(coincident(&[&t], &["a".into(), "b".into()]).is_empty());
    }
}
