//! Reconstruction: the full hand from a few markers, one pipeline for every method (the
//! paper's `nn-cone` is one [`Method`] of it, not a separate path):
//!
//! 1. [`prepare`]: validate the set against the reference and the input, align the input's set
//!    markers to its wrist frame;
//! 2. bridge short gaps of a set marker ([`observations`]; not for the paper's methods);
//! 3. per frame, the k nearest reference poses by the observed markers' ED and the method's
//!    estimate ([`Estimate`]): the nearest pose whole, a per-frame blend or regression, or a
//!    path chosen over the whole take;
//! 4. frames with nothing to match get their pose from their neighbours in time (the paper
//!    carries the earlier pose, the others interpolate);
//! 5. the method's temporal filter over every marker trajectory ([`Filter`], [`crate::method::filter`]);
//! 6. the captured set markers kept as captured ([`keep_observed`]; the new methods);
//! 7. the wrist frame back to the world ([`reconstruct`]), with the error against the input
//!    where it holds every marker ([`error_report`]).
//!
//! Output: a [`Take`] with the three alignment markers (copied from the input) and every
//! reference marker, named as in the reference, in world mm: ready for C3D/TRC or a rig fit.
//!
//! # Frames that cannot be matched
//!
//! - Some set markers missing: the nearest poses are found with the markers that are present
//!   ([`FrameFlag::Partial`], counted in [`Local::frames_partial`]).
//! - No set marker present, or no wrist frame: the pose comes from neighbouring frames
//!   ([`FrameFlag::Filled`] / [`FrameFlag::NoWrist`], counted in [`Local::frames_filled`]).
//! - No wrist frame: the wrist transform is carried from the nearest earlier frame that has one
//!   (else the nearest later one); listed in [`Reconstruction::frames_wrist_carried`]. The
//!   alignment markers stay missing in the output there.
//!
//! A take with no matchable frame at all is an error, never an empty or zero result.
//!
//! # Bounds on the work
//!
//! The numbers that size the work are bounded, and [`Options::validate`] /
//! [`Options::window`] refuse larger ones with an error naming the value: at most [`MAX_K`]
//! neighbours per frame, filter windows of at most [`MAX_WINDOW`] samples (at 120 Hz and at
//! the take's rate, itself at most [`crate::take::MAX_RATE_HZ`]), Savitzky–Golay degrees of at
//! most [`MAX_DEGREE`].

use glam::{Affine3A, Vec3};
use rayon::prelude::*;
use serde::Serialize;

use super::align::{AlignError, Aligned, align_take};
use super::filter::fill_gaps;
use super::filter::{cone_filter, savitzky_golay, scaled_width};
use super::handsize;
use super::keep::{KEEP_FADE_120, keep_observed, observations};
use super::methods::{Estimate, Filter, FrameQuery, Method, Scratch};
use super::nearest::Reference;
use super::posedb::PoseDb;
use crate::take::{Take, TakeError};
use crate::work::{Cancelled, Work};

/// Where neighbours come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The p poses of the database.
    Db,
    /// Every complete frame of the aligned corpus.
    Corpus,
}

/// Most neighbours per frame ([`Options::k`]). The presets use 16 (`coherent`) and 64 (`blend`,
/// `lwr`); far beyond them the neighbours stop being a neighbourhood, while the work keeps
/// growing (`coherent`'s path costs `k²` per frame and holds `k` candidates per frame).
pub const MAX_K: usize = 256;

/// Longest filter window in samples, at 120 Hz ([`Options::smooth_width`]) and at the take's
/// rate ([`Options::window_samples`], [`Options::window`]): 16 s at 120 Hz, and above the
/// defaults at the highest rate a take may have (751 for Savitzky–Golay and 1251 for the cone
/// at 10 kHz). Savitzky–Golay refits its polynomial at every sample within a window of the
/// take's ends, so its cost grows with the square of the window.
pub const MAX_WINDOW: usize = 2001;

/// Highest Savitzky–Golay degree ([`Options::smooth_degree`]; the presets use 2): the normal
/// equations hold powers of the window's offsets up to twice the degree, and their cost grows
/// with its square.
pub const MAX_DEGREE: usize = 6;

/// Options of the pipeline; [`Options::preset`] gives each method's tuned values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Options {
    pub method: Method,
    pub source: Source,
    /// Neighbours per frame (`blend`, `lwr`, `coherent`; the paper's methods use one).
    pub k: usize,
    /// Ridge of `lwr`, relative to the neighbours' mean input variance.
    pub ridge: f32,
    /// Growth of the ridge with the query's distance outside its neighbours (`lwr`): the ridge
    /// is `ridge × (1 + ridge_adapt × d²/s²)`, `d` the distance from the neighbours' weighted
    /// mean, `s²` their weighted mean squared spread (0 = fixed ridge).
    pub ridge_adapt: f32,
    /// `coherent`: cost per mm of mean marker motion between consecutive frames, in units of
    /// the per-marker ED.
    pub transition: f32,
    /// The filter window at 120 Hz (odd, scaled to the take's rate; 1 = no smoothing): the
    /// cone's width for `nn-cone`, Savitzky–Golay's for the new methods.
    pub smooth_width: usize,
    /// The filter window in samples of the take, used as is (odd); overrides `smooth_width`.
    pub window_samples: Option<usize>,
    pub smooth_degree: usize,
    /// Longest gap (frames) of a set marker bridged by interpolation before matching (0 = off).
    pub gap_fill_max: usize,
    /// Scale the reference hand to the capture's ([`handsize`]).
    pub scale_hand: bool,
    /// Keep the captured set markers: where a set marker is observed, the output is the
    /// observation; across its gaps the offset between observation and reconstruction is
    /// carried over smoothly ([`keep_observed`]). Off for the paper's methods.
    pub keep_observed: bool,
}

/// The values every preset starts from (the new methods' tuning; see docs/method.md).
pub(crate) const BASE_OPTIONS: Options = Options {
    method: Method::Lwr,
    source: Source::Corpus,
    k: 64,
    ridge: 0.01,
    ridge_adapt: 3.0,
    transition: 1.0,
    smooth_width: 9,
    window_samples: None,
    smooth_degree: 2,
    gap_fill_max: 60,
    scale_hand: false,
    keep_observed: true,
};

impl Default for Options {
    /// The product's default method's options.
    fn default() -> Self {
        Options::preset(Method::DEFAULT)
    }
}

impl Options {
    /// The tuned options of `method` (its registry entry).
    pub fn preset(method: Method) -> Options {
        method.info().preset
    }

    /// Checks the numbers: 1 ≤ k ≤ [`MAX_K`], odd windows of at most [`MAX_WINDOW`] samples, a
    /// degree of at most [`MAX_DEGREE`], finite non-negative ridge, ridge growth and transition
    /// cost.
    pub fn validate(&self) -> Result<(), ReconstructError> {
        if self.k == 0 {
            return Err(ReconstructError::ZeroK);
        }
        if self.k > MAX_K {
            return Err(ReconstructError::TooManyNeighbours { k: self.k, max: MAX_K });
        }
        for width in [Some(self.smooth_width), self.window_samples].into_iter().flatten() {
            if width.is_multiple_of(2) {
                return Err(ReconstructError::BadWidth { width });
            }
        }
        if self.smooth_width > MAX_WINDOW {
            return Err(ReconstructError::WidthTooLong { width_120: self.smooth_width, max: MAX_WINDOW });
        }
        if let Some(width) = self.window_samples.filter(|&w| w > MAX_WINDOW) {
            return Err(ReconstructError::WindowTooLong { width, max: MAX_WINDOW });
        }
        if self.smooth_degree > MAX_DEGREE {
            return Err(ReconstructError::DegreeTooHigh { degree: self.smooth_degree, max: MAX_DEGREE });
        }
        for (name, value) in
            [("ridge", self.ridge), ("ridge growth", self.ridge_adapt), ("transition cost", self.transition)]
        {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ReconstructError::BadParameter { name, value });
            }
        }
        Ok(())
    }

    /// The filter window in samples at `rate_hz`; a window at 120 Hz that grows beyond
    /// [`MAX_WINDOW`] samples at the take's rate is an error.
    pub fn window(&self, rate_hz: f64) -> Result<usize, ReconstructError> {
        let w = match (self.method.info().filter, self.window_samples) {
            (Filter::None, _) => 1,
            (_, Some(w)) => w,
            (_, None) => scaled_width(self.smooth_width, rate_hz),
        };
        if w > MAX_WINDOW {
            return Err(ReconstructError::ScaledWindowTooLong {
                width_120: self.smooth_width,
                rate_hz,
                width: w,
                max: MAX_WINDOW,
            });
        }
        Ok(w)
    }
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
    #[error("the reference holds no pose")]
    EmptyReference,
    #[error(
        "hand-size normalisation needs the corpus hand's size, which this database does not hold (built before it was recorded): build the database again"
    )]
    NoCorpusHandSize,
    #[error("k must be at least 1")]
    ZeroK,
    #[error("filter window must be odd, got {width}")]
    BadWidth { width: usize },
    #[error("k = {k} neighbours per frame is more than the {max} allowed")]
    TooManyNeighbours { k: usize, max: usize },
    #[error("filter window of {width_120} samples at 120 Hz is longer than the {max} the filters allow")]
    WidthTooLong { width_120: usize, max: usize },
    #[error("filter window of {width} samples is longer than the {max} the filters allow")]
    WindowTooLong { width: usize, max: usize },
    #[error(
        "filter window of {width_120} samples at 120 Hz is {width} samples at {rate_hz} Hz, longer than the {max} the filters allow"
    )]
    ScaledWindowTooLong { width_120: usize, rate_hz: f64, width: usize, max: usize },
    #[error("Savitzky–Golay degree {degree} is higher than the {max} allowed")]
    DegreeTooHigh { degree: usize, max: usize },
    #[error("{name} must be a finite number ≥ 0, got {value}")]
    BadParameter { name: &'static str, value: f32 },
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
    #[error(transparent)]
    Align(#[from] AlignError),
    #[error(transparent)]
    Take(#[from] TakeError),
}

/// What happened to a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameFlag {
    /// Every set marker observed.
    Matched,
    /// Matched on part of the set (some markers bridged or missing).
    Partial,
    /// No usable set marker: pose taken from neighbouring frames.
    Filled,
    /// No wrist frame: pose taken from neighbouring frames.
    NoWrist,
}

/// A reconstruction in the wrist frame.
#[derive(Debug, Clone)]
pub struct Local {
    /// Frame-major `n × M` wrist-frame positions of every reference marker (mm).
    pub local_mm: Vec<[f32; 3]>,
    pub n_markers: usize,
    pub flags: Vec<FrameFlag>,
    /// Nearest reference pose per frame (the first neighbour; the path's choice for
    /// `coherent`), `None` where filled from neighbouring frames.
    pub nearest: Vec<Option<usize>>,
    /// Frames matched on part of the set.
    pub frames_partial: usize,
    /// Frames with no usable set marker (or no wrist frame), filled from neighbours.
    pub frames_filled: usize,
    /// Set-marker samples bridged by interpolation.
    pub samples_bridged: usize,
    /// Filter window used (samples).
    pub smooth_width: usize,
    /// Scale applied to the reference hand (1 without hand-size normalisation).
    pub scale: f32,
    /// Set-marker samples output as captured ([`Options::keep_observed`]; 0 for the paper's).
    pub samples_kept: usize,
}

impl Local {
    pub fn frame(&self, f: usize) -> &[[f32; 3]] {
        &self.local_mm[f * self.n_markers..(f + 1) * self.n_markers]
    }
}

/// Error against ground truth (input frames holding every reference marker).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorReport {
    /// Frames compared (every marker present and a wrist frame).
    pub frames: usize,
    /// Mean over compared frames of the mean per-marker Euclidean distance (mm).
    pub mean_mm: f64,
    pub std_mm: f64,
    /// Per frame (`None` where not compared).
    pub per_frame_mm: Vec<Option<f32>>,
    /// Per reference marker: mean distance over compared frames (mm), reference order.
    pub per_marker_mm: Vec<(String, f64)>,
}

/// The outcome of [`reconstruct`].
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// Alignment markers (copied from the input) + every reference marker, world mm.
    pub take: Take,
    pub local: Local,
    /// Frames without a wrist frame, whose transform was carried from a neighbour.
    pub frames_wrist_carried: Vec<usize>,
    /// The wrist transform used at each frame (carried where the frame has none): edits
    /// ([`crate::method::edits`]) work in this frame.
    pub world_from_wrist: Vec<Affine3A>,
    /// Present when the input holds every reference marker.
    pub error: Option<ErrorReport>,
}

/// Checks the set against the reference and the input, aligns the input's set markers;
/// returns them and the set's reference indices.
pub fn prepare<S: AsRef<str>>(
    reference: &Reference,
    align: &[String; 3],
    input: &Take,
    set: &[S],
) -> Result<(Aligned, Vec<usize>), ReconstructError> {
    if set.is_empty() {
        return Err(ReconstructError::EmptySet);
    }
    let names: Vec<String> = set.iter().map(|s| s.as_ref().to_string()).collect();
    if let Some(n) = crate::names::first_repeated(&names) {
        return Err(ReconstructError::RepeatedMarker { name: n.clone() });
    }
    let set_idx: Vec<usize> = names
        .iter()
        .map(|n| {
            reference.markers.iter().position(|m| m == n).ok_or_else(|| ReconstructError::UnknownMarker {
                name: n.clone(),
                valid: reference.markers.clone(),
            })
        })
        .collect::<Result<_, _>>()?;
    let missing: Vec<String> =
        align.iter().chain(&names).filter(|n| input.marker_index(n).is_none()).cloned().collect();
    if !missing.is_empty() {
        return Err(ReconstructError::MissingInInput { missing });
    }
    Ok((align_take(input, align, &names)?, set_idx))
}

/// One frame after matching: its pose (`None` until a path or the fill gives one), its
/// neighbours (`(pose, ED)`; per-marker ED for a path method) and its flag.
type Matched = (Option<Vec<[f32; 3]>>, Vec<(usize, f32)>, FrameFlag);

/// Step 3: the neighbours and the method's per-frame estimate of every frame.
fn match_frames(
    reference: &Reference,
    al: &Aligned,
    set: &[usize],
    obs: &[Option<[f32; 3]>],
    opts: &Options,
    work: Work<'_>,
) -> Result<Vec<Matched>, Cancelled> {
    let info = opts.method.info();
    let (n, big_m, m) = (al.n_frames(), reference.n_markers(), set.len());
    let k = if matches!(info.estimate, Estimate::Nearest) { 1 } else { opts.k };
    const CH: usize = 1024;
    let parts: Vec<Result<Vec<Matched>, Cancelled>> = (0..n.div_ceil(CH))
        .into_par_iter()
        .map(|c| {
            work.check()?;
            let (mut dist, mut scratch) = (Vec::new(), Scratch::default());
            let (mut idx, mut pts) = (Vec::with_capacity(m), Vec::with_capacity(m));
            let mut out = Vec::with_capacity(CH);
            for f in c * CH..((c + 1) * CH).min(n) {
                if !al.has_frame(f) {
                    out.push((None, Vec::new(), FrameFlag::NoWrist));
                    continue;
                }
                idx.clear();
                pts.clear();
                let mut seen = 0;
                for (kk, &j) in set.iter().enumerate() {
                    if let Some(p) = obs[f * m + kk] {
                        idx.push(j);
                        pts.push(p);
                        if al.local(f, kk).is_some() {
                            seen += 1;
                        }
                    }
                }
                if idx.is_empty() {
                    out.push((None, Vec::new(), FrameFlag::Filled));
                    continue;
                }
                let flag = if seen == m { FrameFlag::Matched } else { FrameFlag::Partial };
                let nb = reference.nearest_k(&idx, &pts, k, &mut dist);
                let mut pose = vec![[0.0f32; 3]; big_m];
                match info.estimate {
                    Estimate::Nearest => pose.copy_from_slice(reference.pose(nb[0].0)),
                    Estimate::PerFrame(estimate) => {
                        let q = FrameQuery { reference, set: &idx, points: &pts, neighbours: &nb, opts };
                        estimate(&q, &mut scratch, &mut pose)
                    }
                    Estimate::Path(_) => {
                        // per-marker ED; the path is chosen once every frame is matched
                        let per_marker = nb.iter().map(|&(i, d)| (i, d / idx.len() as f32)).collect();
                        out.push((None, per_marker, flag));
                        continue;
                    }
                }
                out.push((Some(pose), vec![nb[0]], flag));
            }
            Ok(out)
        })
        .collect();
    let mut frames = Vec::with_capacity(n);
    for p in parts {
        frames.extend(p?);
    }
    Ok(frames)
}

/// Step 4: every frame's pose, from its neighbours in time where it has none.
fn fill_frames(per_frame: Vec<Option<Vec<[f32; 3]>>>, paper: bool) -> Option<Vec<Vec<[f32; 3]>>> {
    if !paper {
        return fill_gaps(&per_frame);
    }
    // the paper's carry: the nearest earlier matched pose, else the nearest later one
    let mut last = per_frame.iter().flatten().next().cloned()?;
    Some(
        per_frame
            .into_iter()
            .map(|p| {
                if let Some(p) = p {
                    last = p;
                }
                last.clone()
            })
            .collect(),
    )
}

/// Step 5: the method's filter over each marker and axis; frame-major `n × big_m` out.
fn filter_frames(
    filled: &[Vec<[f32; 3]>],
    big_m: usize,
    filter: Filter,
    width: usize,
    degree: usize,
) -> Vec<[f32; 3]> {
    let n = filled.len();
    let series: Vec<Vec<f32>> = (0..big_m * 3)
        .into_par_iter()
        .map(|ja| {
            let (j, a) = (ja / 3, ja % 3);
            let x: Vec<f32> = filled.iter().map(|p| p[j][a]).collect();
            match filter {
                Filter::None => x,
                Filter::Cone => cone_filter(&x, width),
                Filter::SavitzkyGolay => savitzky_golay(&x, width, degree),
            }
        })
        .collect();
    let mut local_mm = vec![[0.0f32; 3]; n * big_m];
    for (ja, s) in series.iter().enumerate() {
        for (f, v) in s.iter().enumerate() {
            local_mm[f * big_m + ja / 3][ja % 3] = *v;
        }
    }
    local_mm
}

/// Steps 2–6: every reference marker in the wrist frame from `al`, which holds the set's
/// markers in set order (`set[k]` is the reference index of `al`'s marker `k`).
pub fn reconstruct_local(
    reference: &Reference,
    al: &Aligned,
    set: &[usize],
    opts: &Options,
    work: Work<'_>,
) -> Result<Local, ReconstructError> {
    if reference.is_empty() {
        return Err(ReconstructError::EmptyReference);
    }
    opts.validate()?;
    // before any matching: a window too long at this rate fails at once
    let width = opts.window(al.rate_hz)?;
    let info = opts.method.info();
    let big_m = reference.n_markers();
    let (obs, bridged) = observations(al, if info.paper { 0 } else { opts.gap_fill_max });
    let mut frames = match_frames(reference, al, set, &obs, opts, work)?;
    work.report(0.6);
    let flags: Vec<FrameFlag> = frames.iter().map(|f| f.2).collect();
    let mut nearest: Vec<Option<usize>> = frames.iter().map(|f| f.1.first().map(|x| x.0)).collect();
    if let Estimate::Path(choose) = info.estimate {
        let have: Vec<usize> = (0..frames.len()).filter(|&f| !frames[f].1.is_empty()).collect();
        let candidates: Vec<Vec<(usize, f32)>> = have.iter().map(|&f| frames[f].1.clone()).collect();
        let path = choose(reference, &candidates, opts).ok_or(ReconstructError::NoUsableFrame)?;
        for (t, &f) in have.iter().enumerate() {
            let i = frames[f].1[path[t]].0;
            frames[f].0 = Some(reference.pose(i).to_vec());
            nearest[f] = Some(i);
        }
    }
    work.check()?;
    let per_frame: Vec<Option<Vec<[f32; 3]>>> = frames.into_iter().map(|f| f.0).collect();
    let frames_filled = per_frame.iter().filter(|p| p.is_none()).count();
    let frames_partial = flags.iter().filter(|f| **f == FrameFlag::Partial).count();
    let filled = fill_frames(per_frame, info.paper).ok_or(ReconstructError::NoUsableFrame)?;
    let mut local_mm = filter_frames(&filled, big_m, info.filter, width, opts.smooth_degree);
    let samples_kept = if opts.keep_observed {
        let fade = scaled_width(KEEP_FADE_120, al.rate_hz);
        keep_observed(&mut local_mm, big_m, al, set, opts.gap_fill_max, fade)
    } else {
        0
    };
    work.report(0.9);
    Ok(Local {
        local_mm,
        samples_kept,
        n_markers: big_m,
        flags,
        nearest,
        frames_partial,
        frames_filled,
        samples_bridged: bridged,
        smooth_width: width,
        scale: 1.0,
    })
}

/// The whole pipeline: every marker of `reference` from the markers `set` of `input`, with the
/// wrist frame of the alignment markers `align` (the database's), mapped to the world. With
/// `opts.scale_hand`, the reference is scaled by `capture size / corpus_size_mm`
/// ([`handsize`]).
pub fn reconstruct<S: AsRef<str>>(
    reference: &Reference,
    align: &[String; 3],
    input: &Take,
    set: &[S],
    corpus_size_mm: Option<f32>,
    opts: &Options,
    work: Work<'_>,
) -> Result<Reconstruction, ReconstructError> {
    let (al, set_idx) = prepare(reference, align, input, set)?;
    if opts.scale_hand && corpus_size_mm.is_none() {
        return Err(ReconstructError::NoCorpusHandSize);
    }
    let scale = if opts.scale_hand {
        handsize::scale_factor(corpus_size_mm, handsize::hand_size_mm(input, align, &[])?)
    } else {
        1.0
    };
    let r = reference.scaled_by(scale);
    let mut local = reconstruct_local(&r, &al, &set_idx, opts, work)?;
    local.scale = scale;
    let first =
        al.world_from_wrist.iter().flatten().next().copied().ok_or(ReconstructError::NoUsableFrame)?;
    let mut last: Affine3A = first;
    let wrist: Vec<Affine3A> = al
        .world_from_wrist
        .iter()
        .map(|w| {
            if let Some(w) = w {
                last = *w;
            }
            last
        })
        .collect();
    let wrist_carried: Vec<usize> = (0..al.n_frames()).filter(|&f| !al.has_frame(f)).collect();
    let mut out_names: Vec<String> = align.to_vec();
    let cand: Vec<usize> =
        (0..reference.n_markers()).filter(|&j| !align.contains(&reference.markers[j])).collect();
    out_names.extend(cand.iter().map(|&j| reference.markers[j].clone()));
    let align_in: Vec<usize> = align.iter().map(|a| input.marker_index(a).unwrap_or(0)).collect();
    // kept set markers: where the wrist frame is missing the local pose cannot hold the
    // capture, so the captured world position is written directly
    let kept_in: Vec<Option<usize>> = cand
        .iter()
        .map(|&j| {
            (opts.keep_observed && set_idx.contains(&j))
                .then(|| input.marker_index(&reference.markers[j]))
                .flatten()
        })
        .collect();
    let mut kept_no_wrist = 0;
    let frames: Vec<Vec<Option<Vec3>>> = (0..input.n_frames())
        .map(|f| {
            let mut row: Vec<Option<Vec3>> = align_in.iter().map(|&i| input.get(f, i)).collect();
            let lf = local.frame(f);
            for (&j, ki) in cand.iter().zip(&kept_in) {
                let captured = ki.filter(|_| !al.has_frame(f)).and_then(|i| input.get(f, i));
                kept_no_wrist += captured.is_some() as usize;
                row.push(captured.or_else(|| Some(wrist[f].transform_point3(Vec3::from_array(lf[j])))));
            }
            row
        })
        .collect();
    local.samples_kept += kept_no_wrist;
    let mut take = Take::from_mm(out_names, input.rate_hz, frames)?;
    take.first_frame = input.first_frame;
    take.source = input.source.clone();
    take.format = "reconstructed".into();
    let error = error_report(&reference.markers, align, input, &take);
    work.report(1.0);
    Ok(Reconstruction { take, local, frames_wrist_carried: wrist_carried, world_from_wrist: wrist, error })
}

/// [`reconstruct`] from a pose database's poses (what the command line and the app run). A
/// database file holds no corpus, so the neighbours always come from its p poses
/// (`opts.source` is not read); hand-size normalisation scales from its `corpus_hand_mm`. The
/// output take's [`Take::side`] is the database's hand.
pub fn reconstruct_with_db<S: AsRef<str>>(
    db: &PoseDb,
    input: &Take,
    set: &[S],
    opts: &Options,
    work: Work<'_>,
) -> Result<Reconstruction, ReconstructError> {
    let reference = Reference::from_db(db);
    let mut r =
        reconstruct(&reference, &db.header.layout.align, input, set, db.header.corpus_hand_mm, opts, work)?;
    // the database's hand: the marker files the output is written to record it, so a fit of
    // them fits this hand whatever the marker names say
    r.take.side = Some(db.header.layout.side);
    Ok(r)
}

/// Per-frame and per-marker error of `out` against `truth` over the markers `names` where
/// `truth` holds them all (and its alignment markers `align` give a wrist frame); `None` when
/// it lacks one.
pub fn error_report(names: &[String], align: &[String; 3], truth: &Take, out: &Take) -> Option<ErrorReport> {
    let ti = truth.marker_indices(names).ok()?;
    let oi = out.marker_indices(names).ok()?;
    let al = align_take(truth, align, names).ok()?;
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
    use crate::method::beyond::compare::jitter;
    use crate::method::posedb::tests::small_db;
    use crate::method::synth;

    fn mean_error(a: &Take, b: &Take, names: &[String]) -> f32 {
        let (ia, ib) = (a.marker_indices(names).unwrap(), b.marker_indices(names).unwrap());
        let mut s = 0.0;
        for f in 0..a.n_frames() {
            for (&x, &y) in ia.iter().zip(&ib) {
                s += a.get(f, x).unwrap().distance(b.get(f, y).unwrap());
            }
        }
        s / (a.n_frames() * names.len()) as f32
    }

    #[test]
    fn blending_reaches_between_database_poses() {
        let (corpus, db) = small_db(80, 3000, 1);
        let truth = synth::hand_take(600, 21, &synth::SynthOptions::default());
        let set = ["F0J3", "F1J3", "F3J3"];
        let r = Reference::from_db(&db);
        let (align, cands) = synth::names(&corpus);
        let rc = Reference::from_corpus(&[align_take(&corpus, &align, &cands).unwrap()]);
        let run = |m: Method, source: Source| {
            let o = Options { source, ..Options::preset(m) };
            let reference = if source == Source::Db { &r } else { &rc };
            let rec = reconstruct(reference, &align, &truth, &set, None, &o, Work::none()).unwrap();
            mean_error(&rec.take, &truth, db.markers())
        };
        let (nn, cone, lw, co) = (
            run(Method::Nn, Source::Db),
            run(Method::NnCone, Source::Db),
            run(Method::Lwr, Source::Db),
            run(Method::Coherent, Source::Db),
        );
        // a blend of 64 of the corpus's frames (the database's 80 poses are too sparse to blend)
        let bl = run(Method::Blend, Source::Corpus);
        assert!(lw < 0.6 * cone, "lwr {lw} vs nn-cone {cone}");
        assert!(bl < cone, "blend {bl} vs nn-cone {cone}");
        assert!(co < nn * 1.05, "coherent {co} vs nn {nn}");
    }

    #[test]
    fn coherent_path_jitters_less_than_nearest() {
        let (_, db) = small_db(150, 3000, 1);
        let truth = synth::hand_take(500, 5, &synth::SynthOptions { noise_mm: 2.0, ..Default::default() });
        let r = Reference::from_db(&db);
        let (al, set) = prepare(&r, &db.header.layout.align, &truth, &["F0J3", "F2J3"]).unwrap();
        let j = |o: Options| {
            let l = reconstruct_local(&r, &al, &set, &o, Work::none()).unwrap();
            jitter(&l.local_mm, l.n_markers, |_| true).unwrap()
        };
        let nn = j(Options::preset(Method::Nn));
        let co = j(Options { source: Source::Db, smooth_width: 1, ..Options::preset(Method::Coherent) });
        assert!(co < 0.7 * nn, "coherent {co} vs nn {nn}");
    }

    #[test]
    fn missing_markers_are_matched_bridged_filled_and_counted() {
        let (_, db) = small_db(60, 1500, 1);
        let full = synth::hand_take(300, 4, &synth::SynthOptions::default());
        let mut low = full.select_markers(&["A0", "A1", "A2", "F0J3", "F3J3"]).unwrap();
        for f in 100..110 {
            low.set_missing(f, 3); // a 10-frame gap of one set marker: bridged
        }
        for f in 200..300 {
            low.set_missing(f, 4); // a long gap to the end: matched on the other marker
        }
        for f in 150..155 {
            low.set_missing(f, 3);
            low.set_missing(f, 4); // nothing left for 5 frames
        }
        low.set_missing(160, 0); // no wrist frame
        let r = Reference::from_db(&db);
        let o = Options { source: Source::Db, gap_fill_max: 4, ..Options::default() };
        let rec = reconstruct(&r, &db.header.layout.align, &low, &["F0J3", "F3J3"], None, &o, Work::none())
            .unwrap();
        let l = &rec.local;
        assert_eq!(l.flags[50], FrameFlag::Matched);
        assert_eq!(l.flags[105], FrameFlag::Partial); // gap of 10 > 4: not bridged
        assert_eq!(l.flags[250], FrameFlag::Partial);
        assert_eq!(l.flags[152], FrameFlag::Filled);
        assert_eq!(l.flags[160], FrameFlag::NoWrist);
        assert_eq!(l.frames_filled, 6);
        assert_eq!(l.frames_partial, 10 + 100);
        assert_eq!(l.samples_bridged, 0);
        assert_eq!(rec.frames_wrist_carried, vec![160]);
        // bridging the 10-frame gap and the 5-frame hole
        let o2 = Options { gap_fill_max: 10, ..o };
        let rec2 = reconstruct(&r, &db.header.layout.align, &low, &["F0J3", "F3J3"], None, &o2, Work::none())
            .unwrap();
        assert_eq!(rec2.local.samples_bridged, 10 + 2 * 5);
        assert_eq!(rec2.local.frames_filled, 1);
        // every output marker present everywhere, and the filled frames stay close to the truth
        let j = rec.take.marker_index("F2J3").unwrap();
        assert!((0..300).all(|f| rec.take.is_present(f, j)));
        let t = full.marker_index("F2J3").unwrap();
        assert!(rec.take.get(152, j).unwrap().distance(full.get(152, t).unwrap()) < 15.0);
        // nothing usable at all
        let mut dead = low.clone();
        for f in 0..300 {
            dead.set_missing(f, 3);
            dead.set_missing(f, 4);
        }
        let e = reconstruct(&r, &db.header.layout.align, &dead, &["F0J3", "F3J3"], None, &o, Work::none())
            .unwrap_err();
        assert_eq!(e, ReconstructError::NoUsableFrame);
    }

    #[test]
    fn new_methods_output_the_captured_set_markers_and_the_papers_do_not() {
        let (_, db) = small_db(60, 1500, 1);
        let truth = synth::hand_take(300, 4, &synth::SynthOptions { noise_mm: 1.0, ..Default::default() });
        let mut low = truth.select_markers(&["A0", "A1", "A2", "F0J3", "F3J3"]).unwrap();
        for f in 100..130 {
            low.set_missing(f, 3);
        }
        low.set_missing(200, 0); // no wrist frame there: the captured world positions still hold
        let r = Reference::from_db(&db);
        let set = ["F0J3", "F3J3"];
        let gap = |o: &Options| {
            let rec = reconstruct(&r, &db.header.layout.align, &low, &set, None, o, Work::none()).unwrap();
            let (j, i) = (rec.take.marker_index("F0J3").unwrap(), low.marker_index("F0J3").unwrap());
            let d: Vec<f32> = (0..300)
                .map(|f| low.get(f, i).map_or(-1.0, |p| rec.take.get(f, j).unwrap().distance(p)))
                .collect();
            (d, rec.local.samples_kept)
        };
        let (kept, n) = gap(&Options::default());
        assert_eq!(n, 2 * 300 - 30);
        assert!(kept.iter().all(|&d| d < 1e-3), "observed samples are output as captured");
        let (paper, n0) = gap(&Options::preset(Method::NnCone));
        assert_eq!(n0, 0);
        assert!(
            paper.iter().filter(|&&d| d >= 0.0).any(|&d| d > 0.1),
            "the paper substitutes a database pose"
        );
        let (free, _) = gap(&Options { keep_observed: false, ..Options::default() });
        assert!(free.iter().filter(|&&d| d >= 0.0).any(|&d| d > 0.1));
    }

    #[test]
    fn hand_scaling_recovers_a_bigger_hand() {
        let corpus = synth::hand_take(3000, 1, &synth::SynthOptions::default());
        let (align, cands) = synth::names(&corpus);
        let al = align_take(&corpus, &align, &cands).unwrap();
        let r = Reference::from_corpus(std::slice::from_ref(&al));
        let big = crate::method::handsize::scale_hand(
            &synth::hand_take(500, 8, &synth::SynthOptions::default()),
            "A0",
            1.2,
        )
        .unwrap();
        let size = crate::method::handsize::hand_size_mm(&corpus, &align, &[]).unwrap();
        let set = ["F0J3", "F2J3", "F4J3"];
        let err = |scale_hand: bool| {
            let o = Options { scale_hand, source: Source::Corpus, ..Options::default() };
            let rec = reconstruct(&r, &align, &big, &set, size, &o, Work::none()).unwrap();
            (mean_error(&rec.take, &big, &cands), rec.local.scale)
        };
        let ((plain, s0), (scaled, s1)) = (err(false), err(true));
        assert_eq!(s0, 1.0);
        assert!((s1 - 1.2).abs() < 1e-3, "{s1}");
        assert!(scaled < 0.5 * plain, "scaled {scaled} vs plain {plain}");
    }

    #[test]
    fn bad_inputs_are_clear_errors() {
        let (take, db) = small_db(10, 100, 1);
        let r = Reference::from_db(&db);
        let a = db.header.layout.align.clone();
        let o = Options::default();
        let e = reconstruct(&r, &a, &take, &["F0J3", "zz"], None, &o, Work::none()).unwrap_err();
        assert!(e.to_string().contains("zz") && e.to_string().contains("F0J0"), "{e}");
        let empty: [&str; 0] = [];
        assert_eq!(
            reconstruct(&r, &a, &take, &empty, None, &o, Work::none()).unwrap_err(),
            ReconstructError::EmptySet
        );
        let low = take.select_markers(&["A0", "A1", "F0J3"]).unwrap();
        assert_eq!(
            reconstruct(&r, &a, &low, &["F0J3"], None, &o, Work::none()).unwrap_err(),
            ReconstructError::MissingInInput { missing: vec!["A2".into()] }
        );
        let bad = Options { smooth_width: 4, ..o };
        assert_eq!(
            reconstruct(&r, &a, &take, &["F0J3"], None, &bad, Work::none()).unwrap_err(),
            ReconstructError::BadWidth { width: 4 }
        );
        for bad in [
            Options { ridge: -1.0, ..o },
            Options { ridge_adapt: f32::NAN, ..o },
            Options { transition: f32::INFINITY, ..o },
        ] {
            let e = reconstruct(&r, &a, &take, &["F0J3"], None, &bad, Work::none()).unwrap_err();
            assert!(matches!(e, ReconstructError::BadParameter { .. }), "{e}");
            assert!(e.to_string().contains("must be a finite number"), "{e}");
        }
        let zk = Options { k: 0, ..o };
        assert_eq!(
            reconstruct(&r, &a, &take, &["F0J3"], None, &zk, Work::none()).unwrap_err(),
            ReconstructError::ZeroK
        );
    }

    #[test]
    fn numbers_that_size_the_work_are_bounded() {
        let o = Options::default();
        assert!(
            Options { k: MAX_K, smooth_width: MAX_WINDOW, window_samples: Some(MAX_WINDOW), ..o }
                .validate()
                .is_ok()
        );
        let e = Options { k: MAX_K + 1, ..o }.validate().unwrap_err();
        assert_eq!(e, ReconstructError::TooManyNeighbours { k: MAX_K + 1, max: MAX_K });
        let e = Options { smooth_width: 999_999_999_999, ..o }.validate().unwrap_err();
        assert_eq!(e, ReconstructError::WidthTooLong { width_120: 999_999_999_999, max: MAX_WINDOW });
        assert!(e.to_string().contains("999999999999 samples at 120 Hz"), "{e}");
        let e = Options { window_samples: Some(MAX_WINDOW + 2), ..o }.validate().unwrap_err();
        assert_eq!(e, ReconstructError::WindowTooLong { width: MAX_WINDOW + 2, max: MAX_WINDOW });
        let e = Options { smooth_degree: MAX_DEGREE + 1, ..o }.validate().unwrap_err();
        assert!(matches!(e, ReconstructError::DegreeTooHigh { .. }), "{e}");
        // the window at the take's rate: every preset fits at the highest rate a take may have
        for m in Method::ALL {
            let w = Options::preset(m).window(crate::take::MAX_RATE_HZ).unwrap();
            assert!(w <= MAX_WINDOW, "{m:?}: {w}");
        }
        // a window that is fine at 120 Hz but too long at 10 kHz is refused with both numbers
        let wide = Options { smooth_width: 301, ..o };
        assert_eq!(wide.window(120.0), Ok(301));
        let e = wide.window(1e4).unwrap_err();
        assert!(
            matches!(e, ReconstructError::ScaledWindowTooLong { width_120: 301, width: 25083, .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("25083 samples at 10000 Hz"), "{e}");
        // refused before any matching: the reconstruction fails at once
        let (take, db) = small_db(10, 100, 1);
        let mut fast = take.clone();
        fast.rate_hz = 1e4;
        let r = Reference::from_db(&db);
        let e = reconstruct(&r, &db.header.layout.align, &fast, &["F0J3"], None, &wide, Work::none());
        assert!(matches!(e, Err(ReconstructError::ScaledWindowTooLong { .. })), "{e:?}");
    }

    #[test]
    fn reconstructs_a_database_take_exactly_in_world() {
        // the input is the corpus itself: with every pose in the db (p = frames) and no filter
        // the nearest pose is the frame itself, so the output equals the input
        let (take, db) = small_db(120, 120, 2);
        let set = ["F0J3", "F2J3", "F4J2"];
        let opts = Options { window_samples: Some(1), ..Options::preset(Method::NnCone) };
        let r = reconstruct_with_db(&db, &take, &set, &opts, Work::none()).unwrap();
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
        let cone = Options::preset(Method::NnCone);
        let raw = reconstruct_with_db(
            &db,
            &input,
            &set,
            &Options { window_samples: Some(1), ..cone },
            Work::none(),
        )
        .unwrap();
        let smooth = reconstruct_with_db(&db, &input, &set, &cone, Work::none()).unwrap();
        assert_eq!(smooth.local.smooth_width, 15);
        let (er, es) = (raw.error.unwrap(), smooth.error.unwrap());
        // far better than a one-pose database (the mean hand)
        let (_, db1) = small_db(1, 3000, 1);
        let one = reconstruct_with_db(&db1, &input, &set, &cone, Work::none()).unwrap();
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
        let cone = Options::preset(Method::NnCone);
        let r = reconstruct_with_db(&db, &low, &["F0J3", "F3J3"], &cone, Work::none()).unwrap();
        assert_eq!(r.frames_wrist_carried, vec![10]);
        assert_eq!(r.local.frames_partial, 1);
        assert_eq!(r.local.frames_filled, 2);
        assert!(r.local.nearest[10].is_none() && r.local.nearest[30].is_none());
        assert!(r.error.is_none(), "no ground truth in a low-resolution take");
        // every candidate is present in every frame of the output, alignment copied as is
        let j = r.take.marker_index("F4J3").unwrap();
        assert!((0..100).all(|f| r.take.is_present(f, j)));
        assert!(!r.take.is_present(10, 1));
        // ground truth from the full take
        let e = error_report(db.markers(), &db.header.layout.align, &full, &r.take).unwrap();
        assert_eq!(e.frames, 100);
    }

    #[test]
    fn bad_sets_are_clear_errors_for_the_papers_method() {
        let (take, db) = small_db(10, 100, 1);
        let o = Options::preset(Method::NnCone);
        let e = reconstruct_with_db(&db, &take, &["F0J3", "nope"], &o, Work::none()).unwrap_err();
        assert!(e.to_string().contains("nope") && e.to_string().contains("F0J0"), "{e}");
        let low = take.select_markers(&["A0", "A1", "F0J3"]).unwrap();
        let e = reconstruct_with_db(&db, &low, &["F0J3"], &o, Work::none()).unwrap_err();
        assert_eq!(e, ReconstructError::MissingInInput { missing: vec!["A2".into()] });
        let e = reconstruct_with_db(&db, &take, &["F0J3", "F0J3"], &o, Work::none()).unwrap_err();
        assert!(matches!(e, ReconstructError::RepeatedMarker { .. }));
        let w = Options { window_samples: Some(4), ..o };
        assert_eq!(
            reconstruct_with_db(&db, &take, &["F0J3"], &w, Work::none()).unwrap_err(),
            ReconstructError::BadWidth { width: 4 }
        );
        let mut dead = take.clone();
        for f in 0..dead.n_frames() {
            dead.set_missing(f, 0);
        }
        assert_eq!(
            reconstruct_with_db(&db, &dead, &["F0J3"], &o, Work::none()).unwrap_err(),
            ReconstructError::NoUsableFrame
        );
    }
}
