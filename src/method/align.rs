//! Wrist alignment (paper §2.1): every frame is expressed in a wrist frame built from the
//! layout's three alignment markers, which removes arm and wrist motion and isolates the hand.
//!
//! # The wrist frame
//!
//! With alignment markers `[a0, a1, a2]` = `[origin, primary, plane]` (see
//! [`crate::layout::HandLayout::align`]):
//!
//! - origin = `a0`;
//! - `x` = unit vector from `a0` towards `a1` (the primary axis);
//! - `z` = unit normal of the plane through the three markers, `x × (a2 − a0)` normalised;
//! - `y` = `z × x`, so `a2` lies in the `x`–`y` half-plane with `y > 0`.
//!
//! `(x, y, z)` is right-handed and orthonormal. `world_from_wrist` maps a point in this frame to
//! world millimetres (`world = R · local + a0`); the inverse gives `local_mm`.
//!
//! Frames where an alignment marker is missing, or where the three are (nearly) coincident or
//! collinear, have no frame: they are listed in [`Aligned::skipped`] with the reason and are
//! never given a zero or identity transform silently. Candidate markers missing in a frame keep
//! their missing mask (`present`), with 0 stored in `local_mm`.

use glam::{Affine3A, Vec3};
use serde::Serialize;

use crate::take::{Take, TakeError};

pub use crate::geom::{MIN_AXIS_MM, MIN_SINE};

/// Why a frame has no wrist frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SkipReason {
    /// An alignment marker is missing in this frame.
    MissingAlignMarker { name: String },
    /// The alignment markers coincide or lie on one line.
    Degenerate,
}

impl std::fmt::Display for SkipReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SkipReason::MissingAlignMarker { name } => write!(f, "alignment marker {name} missing"),
            SkipReason::Degenerate => write!(f, "alignment markers collinear or coincident"),
        }
    }
}

/// A frame without a wrist frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkippedFrame {
    /// 0-based frame index in the take.
    pub frame: usize,
    pub reason: SkipReason,
}

/// Errors of alignment.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AlignError {
    #[error(transparent)]
    Take(#[from] TakeError),
    #[error("alignment markers must be three different markers, got {}", names.join(", "))]
    RepeatedAlignMarker { names: Vec<String> },
    #[error("no candidate markers given")]
    NoCandidates,
}

/// A take expressed in its wrist frame, frame by frame.
#[derive(Debug, Clone)]
pub struct Aligned {
    /// Alignment markers `[origin, primary, plane]`.
    pub align: [String; 3],
    /// Candidate markers (the columns of `local_mm`), in the order asked for.
    pub markers: Vec<String>,
    pub rate_hz: f64,
    n_frames: usize,
    /// Frame-major `frames × markers` positions in the wrist frame (mm); 0 where not present.
    local_mm: Vec<[f32; 3]>,
    /// `true` where the candidate is present **and** the frame has a wrist frame.
    present: Vec<bool>,
    /// Per frame: wrist frame → world (mm), `None` for a skipped frame.
    pub world_from_wrist: Vec<Option<Affine3A>>,
    /// Frames without a wrist frame, in frame order.
    pub skipped: Vec<SkippedFrame>,
}

pub use crate::geom::wrist_frame;

/// Expresses `candidates` of `take` in the wrist frame of the alignment markers `align`.
pub fn align_take<S: AsRef<str>>(
    take: &Take,
    align: &[S; 3],
    candidates: &[S],
) -> Result<Aligned, AlignError> {
    let align_names: [String; 3] = [0, 1, 2].map(|i| align[i].as_ref().to_string());
    if crate::names::first_repeated(&align_names).is_some() {
        return Err(AlignError::RepeatedAlignMarker { names: align_names.to_vec() });
    }
    if candidates.is_empty() {
        return Err(AlignError::NoCandidates);
    }
    let ai = take.marker_indices(&align_names)?;
    let ci = take.marker_indices(candidates)?;
    let n = take.n_frames();
    let m = ci.len();
    let mut local_mm = vec![[0.0f32; 3]; n * m];
    let mut present = vec![false; n * m];
    let mut world_from_wrist = Vec::with_capacity(n);
    let mut skipped = Vec::new();
    for f in 0..n {
        let pts: Vec<Option<Vec3>> = ai.iter().map(|&i| take.get(f, i)).collect();
        if let Some(k) = pts.iter().position(|p| p.is_none()) {
            skipped.push(SkippedFrame {
                frame: f,
                reason: SkipReason::MissingAlignMarker { name: align_names[k].clone() },
            });
            world_from_wrist.push(None);
            continue;
        }
        let Some(w) = wrist_frame(pts[0].unwrap(), pts[1].unwrap(), pts[2].unwrap()) else {
            skipped.push(SkippedFrame { frame: f, reason: SkipReason::Degenerate });
            world_from_wrist.push(None);
            continue;
        };
        let inv = w.inverse();
        for (j, &c) in ci.iter().enumerate() {
            if let Some(p) = take.get(f, c) {
                local_mm[f * m + j] = inv.transform_point3(p).to_array();
                present[f * m + j] = true;
            }
        }
        world_from_wrist.push(Some(w));
    }
    Ok(Aligned {
        align: align_names,
        markers: ci.iter().map(|&i| take.markers[i].clone()).collect(),
        rate_hz: take.rate_hz,
        n_frames: n,
        local_mm,
        present,
        world_from_wrist,
        skipped,
    })
}

impl Aligned {
    pub fn n_frames(&self) -> usize {
        self.n_frames
    }

    /// The take mirrored in its wrist frame: every local position's `z` (the normal of the
    /// alignment plane) negated, which turns a left hand into a right one and back. (A hand and
    /// its mirror image, aligned on the same markers, have the same `x` and `y` axes and
    /// opposite normals, so the mirror image's local positions are the hand's with `z` negated.)
    /// The world transforms take the reflection in, so each world position stays where it was.
    pub fn mirrored(mut self) -> Aligned {
        for p in &mut self.local_mm {
            p[2] = -p[2];
        }
        let flip = Affine3A::from_scale(Vec3::new(1.0, 1.0, -1.0));
        for w in self.world_from_wrist.iter_mut().flatten() {
            *w *= flip;
        }
        self
    }

    pub fn n_markers(&self) -> usize {
        self.markers.len()
    }

    /// Whether frame `f` has a wrist frame.
    pub fn has_frame(&self, f: usize) -> bool {
        self.world_from_wrist[f].is_some()
    }

    /// Candidate `j` at frame `f` in the wrist frame (mm), `None` where missing or skipped.
    #[inline]
    pub fn local(&self, f: usize, j: usize) -> Option<Vec3> {
        let i = f * self.markers.len() + j;
        if self.present[i] { Some(Vec3::from_array(self.local_mm[i])) } else { None }
    }

    /// One frame's rows: wrist-frame positions (0 where missing) and the mask.
    pub fn frame(&self, f: usize) -> (&[[f32; 3]], &[bool]) {
        let m = self.markers.len();
        (&self.local_mm[f * m..(f + 1) * m], &self.present[f * m..(f + 1) * m])
    }

    /// Whether every candidate is present in frame `f` (which implies a wrist frame).
    pub fn is_complete(&self, f: usize) -> bool {
        self.frame(f).1.iter().all(|&p| p)
    }

    /// Indices of the complete frames.
    pub fn complete_frames(&self) -> Vec<usize> {
        (0..self.n_frames).filter(|&f| self.is_complete(f)).collect()
    }

    /// Flattened `3M` rows of the complete frames (frame-major, marker, axis), for clustering.
    pub fn complete_rows(&self) -> (Vec<usize>, Vec<f32>) {
        let frames = self.complete_frames();
        let m = self.markers.len();
        let mut out = Vec::with_capacity(frames.len() * m * 3);
        for &f in &frames {
            for p in &self.local_mm[f * m..(f + 1) * m] {
                out.extend_from_slice(p);
            }
        }
        (frames, out)
    }

    /// Maps a wrist-frame point of frame `f` back to world mm (`None` for a skipped frame).
    pub fn to_world(&self, f: usize, local: Vec3) -> Option<Vec3> {
        self.world_from_wrist[f].map(|w| w.transform_point3(local))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_mirrored_take_is_its_mirror_image_aligned() {
        let t = crate::method::synth::hand_take(40, 3, &crate::method::synth::SynthOptions::default());
        let (align, cands) = crate::method::synth::names(&t);
        // the mirror image in the world: x negated (any reflection would do)
        let rows = (0..t.n_frames())
            .map(|f| (0..t.n_markers()).map(|i| t.get(f, i).map(|p| p * Vec3::new(-1.0, 1.0, 1.0))).collect())
            .collect();
        let image = Take::from_mm(t.markers.clone(), t.rate_hz, rows).unwrap();
        let mirrored = align_take(&t, &align, &cands).unwrap().mirrored();
        let want = align_take(&image, &align, &cands).unwrap();
        for f in 0..t.n_frames() {
            for (j, name) in cands.iter().enumerate() {
                let (a, b) = (mirrored.local(f, j).unwrap(), want.local(f, j).unwrap());
                assert!(a.abs_diff_eq(b, 1e-3), "frame {f} {name}: {a} vs {b}");
                // and each world position stays where it was
                let w = mirrored.world_from_wrist[f].unwrap().transform_point3(a);
                assert!(w.abs_diff_eq(t.get(f, t.marker_index(name).unwrap()).unwrap(), 1e-2));
            }
        }
    }

    #[test]
    fn frame_is_right_handed_orthonormal_and_as_documented() {
        let a0 = Vec3::new(10.0, 20.0, 30.0);
        let w = wrist_frame(a0, a0 + Vec3::new(0.0, 50.0, 0.0), a0 + Vec3::new(30.0, 10.0, 0.0)).unwrap();
        let r = glam::Mat3::from(w.matrix3);
        assert!((r.determinant() - 1.0).abs() < 1e-5);
        assert!((r.transpose() * r - glam::Mat3::IDENTITY).abs_diff_eq(glam::Mat3::ZERO, 1e-5));
        // x points at the primary marker, the plane marker has y > 0 and z = 0
        let inv = w.inverse();
        let p1 = inv.transform_point3(a0 + Vec3::new(0.0, 50.0, 0.0));
        assert!(p1.abs_diff_eq(Vec3::new(50.0, 0.0, 0.0), 1e-4), "{p1}");
        let p2 = inv.transform_point3(a0 + Vec3::new(30.0, 10.0, 0.0));
        assert!(p2.y > 0.0 && p2.z.abs() < 1e-4, "{p2}");
        assert!(inv.transform_point3(a0).abs_diff_eq(Vec3::ZERO, 1e-5));
    }

    #[test]
    fn degenerate_frames_are_refused() {
        let a = Vec3::ZERO;
        assert!(wrist_frame(a, a, Vec3::X).is_none());
        assert!(wrist_frame(a, Vec3::X, Vec3::X * 2.0).is_none());
        assert!(wrist_frame(a, Vec3::X, Vec3::Y).is_some());
    }

    #[test]
    fn local_positions_are_invariant_to_rigid_motion_and_map_back() {
        // one hand shape, two rigid placements: local coordinates must agree
        let shape =
            [Vec3::ZERO, Vec3::new(80.0, 0.0, 5.0), Vec3::new(10.0, 60.0, -3.0), Vec3::new(40.0, 30.0, 20.0)];
        let poses = [
            (Quat::IDENTITY, Vec3::ZERO),
            (Quat::from_euler(glam::EulerRot::XYZ, 0.7, -1.2, 2.1), Vec3::new(400.0, -30.0, 1200.0)),
        ];
        let frames: Vec<Vec<Option<Vec3>>> =
            poses.iter().map(|(q, t)| shape.iter().map(|p| Some(*q * *p + *t)).collect()).collect();
        let take = Take::from_mm(names(&["o", "p", "q", "c"]), 120.0, frames).unwrap();
        let al = align_take(&take, &["o", "p", "q"].map(String::from), &names(&["c", "p"])).unwrap();
        assert!(al.skipped.is_empty());
        for j in 0..2 {
            let (a, b) = (al.local(0, j).unwrap(), al.local(1, j).unwrap());
            assert!(a.abs_diff_eq(b, 1e-3), "marker {j}: {a} vs {b}");
        }
        let back = al.to_world(1, al.local(1, 0).unwrap()).unwrap();
        assert!(back.abs_diff_eq(take.get(1, 3).unwrap(), 1e-2));
    }

    #[test]
    fn missing_and_degenerate_frames_are_reported_not_zeroed() {
        let good = vec![Some(Vec3::ZERO), Some(Vec3::X * 50.0), Some(Vec3::Y * 50.0), Some(Vec3::ONE)];
        let mut missing_align = good.clone();
        missing_align[1] = None;
        let collinear = vec![Some(Vec3::ZERO), Some(Vec3::X * 50.0), Some(Vec3::X * 90.0), Some(Vec3::ONE)];
        let mut missing_cand = good.clone();
        missing_cand[3] = None;
        let take = Take::from_mm(
            names(&["o", "p", "q", "c"]),
            120.0,
            vec![good, missing_align, collinear, missing_cand],
        )
        .unwrap();
        let al = align_take(&take, &["o", "p", "q"].map(String::from), &names(&["c"])).unwrap();
        assert_eq!(
            al.skipped,
            vec![
                SkippedFrame { frame: 1, reason: SkipReason::MissingAlignMarker { name: "p".into() } },
                SkippedFrame { frame: 2, reason: SkipReason::Degenerate },
            ]
        );
        assert!(al.world_from_wrist[1].is_none() && al.world_from_wrist[2].is_none());
        assert_eq!(al.local(1, 0), None);
        assert_eq!(al.local(3, 0), None);
        assert!(al.world_from_wrist[3].is_some());
        assert_eq!(al.complete_frames(), vec![0]);
    }

    #[test]
    fn bad_names_are_errors() {
        let take = Take::from_mm(names(&["o", "p", "q"]), 120.0, vec![vec![Some(Vec3::ZERO); 3]]).unwrap();
        let e = align_take(&take, &["o", "p", "zz"].map(String::from), &names(&["o"])).unwrap_err();
        assert!(e.to_string().contains("zz"), "{e}");
        assert!(matches!(
            align_take(&take, &["o", "o", "q"].map(String::from), &names(&["p"])),
            Err(AlignError::RepeatedAlignMarker { .. })
        ));
    }
}
