//! Reconstruction (paper §3): the full hand from a low-resolution take. Each frame's chosen
//! markers (a subset of the database's candidates) are expressed in the wrist frame, the
//! nearest database pose by the subset's ED replaces the frame entirely, every synthesized
//! marker trajectory is smoothed with a cone (triangular) filter in the wrist frame, and the
//! result is mapped back into the capture's world with each frame's `world_from_wrist`.
//!
//! Output: a [`Take`] with the three alignment markers (copied from the input) and all M
//! candidate markers, named as in the database, in world mm: ready for C3D/TRC or a rig fit.
//!
//! # Frames that cannot be matched
//!
//! - Some set markers missing: the nearest pose is found with the markers that are present
//!   (counted in `frames_partial_set`).
//! - No set marker present, or no wrist frame: the pose is carried from the nearest earlier
//!   matched frame (else the nearest later one), counted in `frames_pose_carried`.
//! - No wrist frame (an alignment marker missing or degenerate): the wrist transform is carried
//!   from the nearest earlier frame that has one (else the nearest later one); these frames are
//!   listed in `frames_wrist_carried`. The alignment markers stay missing in the output there.
//!
//! A take with no matchable frame at all is an error, never an empty or zero result.
//!
//! # Methods
//!
//! [`Method::NearestCone`] is the paper's. The enum is open for methods that blend the k
//! nearest poses ([`crate::method::search::PoseTable::nearest_k`]) or choose poses coherently in
//! time; [`nearest_poses`] and [`cone_filter`] are the reusable steps.

use glam::{Affine3A, Vec3};
use rayon::prelude::*;
use serde::Serialize;

use super::align::{Aligned, align_take};
use super::posedb::PoseDb;
use super::search::PoseTable;
use crate::take::{RawTake, Take, TakeError, Units, UpAxis};
use crate::work::{Cancelled, Work};

/// The paper's kernel: 15 samples at 120 Hz.
pub const PAPER_WIDTH: usize = 15;
pub const PAPER_RATE_HZ: f64 = 120.0;

/// How frames become poses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Method {
    /// Nearest pose by the subset's ED, then a cone filter of `width` samples (odd); `None`
    /// scales the paper's 15 samples at 120 Hz to the take's rate ([`cone_width_for_rate`]).
    NearestCone { width: Option<usize> },
}

impl Default for Method {
    fn default() -> Self {
        Method::NearestCone { width: None }
    }
}

/// Options of [`reconstruct`].
#[derive(Debug, Clone, Copy, Default)]
pub struct ReconstructOptions {
    pub method: Method,
}

/// Errors of reconstruction.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReconstructError {
    #[error("the marker set is empty")]
    EmptySet,
    #[error("unknown marker {name:?} in the set; the database's markers are: {}", valid.join(", "))]
    UnknownMarker { name: String, valid: Vec<String> },
    #[error("marker {name:?} appears twice in the set")]
    RepeatedMarker { name: String },
    #[error("the input take lacks markers the database needs: {}", missing.join(", "))]
    MissingInInput { missing: Vec<String> },
    #[error("no frame of the input can be matched (no wrist frame with a set marker present)")]
    NoUsableFrame,
    #[error("filter width must be odd and at least 1, got {width}")]
    BadWidth { width: usize },
    #[error("cancelled")]
    Cancelled,
    #[error("{0}")]
    Other(String),
}

impl From<Cancelled> for ReconstructError {
    fn from(_: Cancelled) -> Self {
        ReconstructError::Cancelled
    }
}

/// Error against ground truth (input frames holding every candidate marker).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorReport {
    /// Frames compared (every candidate present and a wrist frame).
    pub frames: usize,
    /// Mean over compared frames of the mean per-marker Euclidean distance (mm).
    pub mean_mm: f64,
    pub std_mm: f64,
    /// Per frame (`None` where not compared).
    pub per_frame_mm: Vec<Option<f32>>,
    /// Per candidate marker: mean distance over compared frames (mm), database order.
    pub per_marker_mm: Vec<(String, f64)>,
}

/// The outcome of [`reconstruct`].
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// Alignment markers (copied) + every candidate marker, world mm.
    pub take: Take,
    /// Chosen pose per frame before carrying (`None` where carried).
    pub pose_of_frame: Vec<Option<usize>>,
    /// The filter width used (samples).
    pub filter_width: usize,
    pub frames_partial_set: usize,
    pub frames_pose_carried: usize,
    pub frames_wrist_carried: Vec<usize>,
    /// Set-marker samples output as captured (0 for the paper's method, which substitutes
    /// whole database poses; see `beyond::keep_observed`).
    pub samples_kept: usize,
    /// Scale applied to the database hand (hand-size normalisation; 1 for the paper's method).
    pub hand_scale: f32,
    /// Present when the input holds every candidate marker.
    pub error: Option<ErrorReport>,
}

/// The paper's 15 samples at 120 Hz scaled to `rate_hz`, rounded to the nearest odd number
/// (at least 1).
pub fn cone_width_for_rate(rate_hz: f64) -> usize {
    let w = (PAPER_WIDTH as f64 * rate_hz / PAPER_RATE_HZ).round().max(1.0) as usize;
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

/// Nearest pose per frame by the ED of `set` (database candidate indices); `al` holds the set's
/// markers in `set` order. Uses the present markers where some are missing; `None` where no
/// wrist frame or no set marker. Returns the poses and the count of partial frames.
pub fn nearest_poses(
    table: &PoseTable,
    al: &Aligned,
    set: &[usize],
    work: Work<'_>,
) -> Result<(Vec<Option<usize>>, usize), Cancelled> {
    const CH: usize = 2048;
    let n = al.n_frames();
    type Part = Result<(Vec<Option<usize>>, usize), Cancelled>;
    let parts: Vec<Part> = (0..n.div_ceil(CH))
        .into_par_iter()
        .map(|c| {
            work.check()?;
            let mut scratch = Vec::new();
            let (mut idx, mut pts) = (Vec::new(), Vec::new());
            let mut out = Vec::with_capacity(CH);
            let mut partial = 0;
            for f in c * CH..((c + 1) * CH).min(n) {
                let (rows, present) = al.frame(f);
                idx.clear();
                pts.clear();
                for (k, &j) in set.iter().enumerate() {
                    if present[k] {
                        idx.push(j);
                        pts.push(rows[k]);
                    }
                }
                if idx.is_empty() {
                    out.push(None);
                    continue;
                }
                if idx.len() < set.len() {
                    partial += 1;
                }
                out.push(Some(table.nearest(&idx, &pts, &mut scratch).0));
            }
            Ok((out, partial))
        })
        .collect();
    let mut all = Vec::with_capacity(n);
    let mut partial = 0;
    for p in parts {
        let (o, k) = p?;
        all.extend(o);
        partial += k;
    }
    Ok((all, partial))
}

/// Fills `None` with the nearest earlier value, else the nearest later one.
fn carry<T: Copy>(v: &[Option<T>]) -> Option<Vec<T>> {
    let first = v.iter().flatten().next().copied()?;
    let mut last = first;
    Some(
        v.iter()
            .map(|x| {
                if let Some(x) = x {
                    last = *x;
                }
                last
            })
            .collect(),
    )
}

/// Reconstructs every candidate marker of `db` from the markers `set` of `input`.
pub fn reconstruct<S: AsRef<str>>(
    db: &PoseDb,
    input: &Take,
    set: &[S],
    opts: &ReconstructOptions,
    work: Work<'_>,
) -> Result<Reconstruction, ReconstructError> {
    if set.is_empty() {
        return Err(ReconstructError::EmptySet);
    }
    let names: Vec<String> = set.iter().map(|s| s.as_ref().to_string()).collect();
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(ReconstructError::RepeatedMarker { name: n.clone() });
        }
    }
    let set_idx = db.marker_indices(&names).map_err(|e| match e {
        TakeError::UnknownMarker { name, valid } => ReconstructError::UnknownMarker { name, valid },
        other => ReconstructError::Other(other.to_string()),
    })?;
    let align = &db.header.layout.align;
    let missing: Vec<String> =
        align.iter().chain(&names).filter(|n| input.marker_index(n).is_none()).cloned().collect();
    if !missing.is_empty() {
        return Err(ReconstructError::MissingInInput { missing });
    }
    let width = match opts.method {
        Method::NearestCone { width: Some(w) } => {
            if w.is_multiple_of(2) {
                return Err(ReconstructError::BadWidth { width: w });
            }
            w
        }
        Method::NearestCone { width: None } => cone_width_for_rate(input.rate_hz),
    };
    let al = align_take(input, align, &names).map_err(|e| ReconstructError::Other(e.to_string()))?;
    let table = PoseTable::new(db);
    work.report(0.05);
    let (chosen, partial) = nearest_poses(&table, &al, &set_idx, work)?;
    let usable: Vec<Option<usize>> =
        chosen.iter().enumerate().map(|(f, c)| if al.has_frame(f) { *c } else { None }).collect();
    let poses = carry(&usable).ok_or(ReconstructError::NoUsableFrame)?;
    let pose_carried = usable.iter().filter(|c| c.is_none()).count();
    let wrist = carry(&al.world_from_wrist).ok_or(ReconstructError::NoUsableFrame)?;
    let wrist_carried: Vec<usize> = (0..al.n_frames()).filter(|&f| !al.has_frame(f)).collect();
    work.check()?;
    work.report(0.5);

    // smooth each candidate's trajectory in the wrist frame
    let n = input.n_frames();
    let m = db.n_markers();
    let smooth: Vec<Vec<[f32; 3]>> = (0..m)
        .into_par_iter()
        .map(|j| {
            let axes: Vec<Vec<f32>> = (0..3)
                .map(|a| cone_filter(&poses.iter().map(|&i| db.pose(i)[j][a]).collect::<Vec<_>>(), width))
                .collect();
            (0..n).map(|f| [axes[0][f], axes[1][f], axes[2][f]]).collect()
        })
        .collect();
    work.check()?;

    // output markers: alignment (copied) then candidates not already named
    let mut out_names: Vec<String> = align.to_vec();
    let cand_cols: Vec<usize> = (0..m).filter(|&j| !align.contains(&db.markers()[j])).collect();
    out_names.extend(cand_cols.iter().map(|&j| db.markers()[j].clone()));
    let align_in: Vec<usize> = align.iter().map(|a| input.marker_index(a).unwrap_or(0)).collect();
    let width_out = out_names.len();
    let mut pos = vec![[0.0f32; 3]; n * width_out];
    let mut present = vec![false; n * width_out];
    pos.par_chunks_mut(width_out).zip(present.par_chunks_mut(width_out)).enumerate().for_each(
        |(f, (p, ok))| {
            let w: Affine3A = wrist[f];
            for (k, &i) in align_in.iter().enumerate() {
                if let Some(v) = input.get(f, i) {
                    p[k] = v.to_array();
                    ok[k] = true;
                }
            }
            for (k, &j) in cand_cols.iter().enumerate() {
                p[3 + k] = w.transform_point3(Vec3::from_array(smooth[j][f])).to_array();
                ok[3 + k] = true;
            }
        },
    );
    let take = Take::from_raw(RawTake {
        format: "reconstructed",
        markers: out_names,
        rate_hz: input.rate_hz,
        first_frame: input.first_frame,
        units: Units::Mm,
        up: UpAxis::Y,
        pos,
        present,
        source: input.source.clone(),
    })
    .map_err(|e| ReconstructError::Other(e.to_string()))?;

    let error = error_report(db, input, &take);
    work.report(1.0);
    Ok(Reconstruction {
        take,
        pose_of_frame: usable,
        filter_width: width,
        frames_partial_set: partial,
        frames_pose_carried: pose_carried,
        frames_wrist_carried: wrist_carried,
        samples_kept: 0,
        hand_scale: 1.0,
        error,
    })
}

/// Per-frame and per-marker error of `out` against `truth` where `truth` holds every candidate
/// (and its alignment markers give a wrist frame); `None` when it lacks a candidate.
pub fn error_report(db: &PoseDb, truth: &Take, out: &Take) -> Option<ErrorReport> {
    let names = db.markers();
    let ti = truth.marker_indices(names).ok()?;
    let oi = out.marker_indices(names).ok()?;
    let al = align_take(truth, &db.header.layout.align, names).ok()?;
    let m = names.len();
    let mut per_frame = vec![None; truth.n_frames()];
    let mut per_marker = vec![0.0f64; m];
    let (mut s, mut s2, mut k) = (0.0f64, 0.0f64, 0usize);
    for (f, slot) in per_frame.iter_mut().enumerate() {
        if !al.has_frame(f) {
            continue;
        }
        let d: Option<Vec<f32>> =
            (0..m).map(|j| Some(truth.get(f, ti[j])?.distance(out.get(f, oi[j])?))).collect();
        let Some(d) = d else { continue };
        let e = d.iter().sum::<f32>() / m as f32;
        *slot = Some(e);
        per_marker.iter_mut().zip(&d).for_each(|(a, b)| *a += *b as f64);
        s += e as f64;
        s2 += (e as f64).powi(2);
        k += 1;
    }
    if k == 0 {
        return None;
    }
    let mean = s / k as f64;
    Some(ErrorReport {
        frames: k,
        mean_mm: mean,
        std_mm: (s2 / k as f64 - mean * mean).max(0.0).sqrt(),
        per_frame_mm: per_frame,
        per_marker_mm: names.iter().cloned().zip(per_marker.iter().map(|v| v / k as f64)).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::posedb::tests::small_db;
    use crate::method::synth;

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
    fn width_scales_with_rate_to_odd() {
        assert_eq!(cone_width_for_rate(120.0), 15);
        assert_eq!(cone_width_for_rate(60.0), 9); // 7.5 rounds to 8 → 9
        assert_eq!(cone_width_for_rate(100.0), 13);
        assert_eq!(cone_width_for_rate(240.0), 31);
        assert_eq!(cone_width_for_rate(5.0), 1);
    }

    #[test]
    fn reconstructs_a_database_take_exactly_in_world() {
        // the input is the corpus itself: with every pose in the db (p = frames) and no filter
        // the nearest pose is the frame itself, so the output equals the input
        let (take, db) = small_db(120, 120, 2);
        let set = ["F0J3", "F2J3", "F4J2"];
        let opts = ReconstructOptions { method: Method::NearestCone { width: Some(1) } };
        let r = reconstruct(&db, &take, &set, &opts, Work::none()).unwrap();
        assert_eq!(r.take.n_markers(), 23);
        assert_eq!(r.take.markers[..3], ["A0", "A1", "A2"]);
        let e = r.error.unwrap();
        assert_eq!(e.frames, 120);
        assert!(e.mean_mm < 1e-2, "{}", e.mean_mm);
        // output positions are in the world, not the wrist frame
        let j = r.take.marker_index("F1J3").unwrap();
        let t = take.marker_index("F1J3").unwrap();
        assert!(r.take.get(50, j).unwrap().distance(take.get(50, t).unwrap()) < 0.05);
    }

    #[test]
    fn reconstruction_of_a_new_take_is_close_and_smoothing_helps_jitter() {
        let (_, db) = small_db(200, 3000, 1);
        let input = synth::hand_take(600, 77, &synth::SynthOptions::default());
        let set = ["F0J3", "F1J3", "F2J3", "F3J3", "F4J3", "F1J1"];
        let raw = reconstruct(
            &db,
            &input,
            &set,
            &ReconstructOptions { method: Method::NearestCone { width: Some(1) } },
            Work::none(),
        )
        .unwrap();
        let smooth = reconstruct(&db, &input, &set, &ReconstructOptions::default(), Work::none()).unwrap();
        assert_eq!(smooth.filter_width, 15);
        let (er, es) = (raw.error.unwrap(), smooth.error.unwrap());
        // far better than a one-pose database (the mean hand)
        let (_, db1) = small_db(1, 3000, 1);
        let one = reconstruct(&db1, &input, &set, &ReconstructOptions::default(), Work::none()).unwrap();
        let e1 = one.error.unwrap().mean_mm;
        assert!(er.mean_mm < 0.5 * e1, "{} vs one pose {e1}", er.mean_mm);
        assert!(es.mean_mm < er.mean_mm * 1.2);
        // jitter: mean frame-to-frame acceleration of a fingertip
        let acc = |t: &Take| {
            let j = t.marker_index("F2J3").unwrap();
            (1..t.n_frames() - 1)
                .map(|f| {
                    (t.get(f + 1, j).unwrap() - 2.0 * t.get(f, j).unwrap() + t.get(f - 1, j).unwrap())
                        .length()
                })
                .sum::<f32>()
        };
        assert!(acc(&smooth.take) < 0.5 * acc(&raw.take), "{} vs {}", acc(&smooth.take), acc(&raw.take));
    }

    #[test]
    fn low_resolution_input_and_missing_frames_are_handled_and_counted() {
        let (_, db) = small_db(50, 800, 1);
        let full = synth::hand_take(100, 5, &synth::SynthOptions::default());
        let mut low = full.select_markers(&["A0", "A1", "A2", "F0J3", "F3J3"]).unwrap();
        low.set_missing(10, 1); // alignment marker A1
        low.set_missing(20, 3); // one set marker
        low.set_missing(30, 3);
        low.set_missing(30, 4); // both set markers
        let r =
            reconstruct(&db, &low, &["F0J3", "F3J3"], &ReconstructOptions::default(), Work::none()).unwrap();
        assert_eq!(r.frames_wrist_carried, vec![10]);
        assert_eq!(r.frames_partial_set, 1);
        assert_eq!(r.frames_pose_carried, 2);
        assert!(r.pose_of_frame[10].is_none() && r.pose_of_frame[30].is_none());
        assert!(r.error.is_none(), "no ground truth in a low-resolution take");
        // every candidate is present in every frame of the output, alignment copied as is
        let j = r.take.marker_index("F4J3").unwrap();
        assert!((0..100).all(|f| r.take.is_present(f, j)));
        assert!(!r.take.is_present(10, 1));
        // ground truth from the full take
        let e = error_report(&db, &full, &r.take).unwrap();
        assert_eq!(e.frames, 100);
    }

    #[test]
    fn bad_sets_are_clear_errors() {
        let (take, db) = small_db(10, 100, 1);
        let o = ReconstructOptions::default();
        let e = reconstruct(&db, &take, &["F0J3", "nope"], &o, Work::none()).unwrap_err();
        assert!(e.to_string().contains("nope") && e.to_string().contains("F0J0"), "{e}");
        let low = take.select_markers(&["A0", "A1", "F0J3"]).unwrap();
        let e = reconstruct(&db, &low, &["F0J3"], &o, Work::none()).unwrap_err();
        assert_eq!(e, ReconstructError::MissingInInput { missing: vec!["A2".into()] });
        let e = reconstruct(&db, &take, &["F0J3", "F0J3"], &o, Work::none()).unwrap_err();
        assert!(matches!(e, ReconstructError::RepeatedMarker { .. }));
        let w = ReconstructOptions { method: Method::NearestCone { width: Some(4) } };
        assert_eq!(
            reconstruct(&db, &take, &["F0J3"], &w, Work::none()).unwrap_err(),
            ReconstructError::BadWidth { width: 4 }
        );
        let mut dead = take.clone();
        for f in 0..dead.n_frames() {
            dead.set_missing(f, 0);
        }
        assert_eq!(
            reconstruct(&db, &dead, &["F0J3"], &o, Work::none()).unwrap_err(),
            ReconstructError::NoUsableFrame
        );
    }
}
