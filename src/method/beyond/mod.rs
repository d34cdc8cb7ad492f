//! Beyond the paper: reconstruction that blends poses, stays coherent in time and survives
//! missing markers, with the paper's nearest pose + cone filter kept as the named baseline.
//!
//! # Methods ([`Method`])
//!
//! | name | per frame | over time |
//! |---|---|---|
//! | `nn` | nearest pose by the observed markers' ED | none (the paper before filtering) |
//! | `nn-cone` | nearest pose | the paper's cone filter, 15 samples at 120 Hz (exactly [`crate::method::reconstruct`]'s) |
//! | `blend` | inverse-distance blend of the k nearest | Savitzky–Golay |
//! | `lwr` | locally weighted ridge regression over the k nearest ([`blend::lwr`]) | Savitzky–Golay |
//! | `coherent` | the k nearest whole poses | Viterbi path through them ([`coherent::viterbi`]), then Savitzky–Golay |
//!
//! The neighbours come from a [`Source`]: the p-pose database or every complete frame of the
//! aligned corpus ([`blend::Reference`]). The default ([`Options::default`]) is `lwr` over the
//! p-pose database with k = 64, a ridge of 0.01 that grows with the query's distance outside
//! its neighbours ([`Options::ridge_adapt`] = 3), a 9-sample (at 120 Hz) Savitzky–Golay, and
//! the captured set markers kept ([`keep_observed`]); see the README's "Beyond the paper"
//! section for the measurements behind that choice.
//!
//! # Captured markers are kept
//!
//! The paper replaces the whole hand, the captured markers included, by a database pose. The
//! new methods output each set marker as captured wherever it was seen, and carry the offset
//! between capture and reconstruction smoothly across its gaps ([`keep_observed`]), so the
//! result never contradicts the capture and never jumps where a marker drops out.
//!
//! # Missing markers
//!
//! Each frame is matched on the set markers it has. Short gaps of a set marker (at most
//! [`Options::gap_fill_max`] frames, with the marker seen on both sides) are first bridged by
//! linear interpolation in the wrist frame (not for `nn`/`nn-cone`, which stay the paper's).
//! A frame with no usable marker or no wrist frame gets its pose from its neighbours in time
//! (the paper's methods carry the earlier pose; the others interpolate the wrist-frame pose
//! linearly); such frames are flagged in [`Local::flags`] and counted.

pub mod blend;
pub mod coherent;
pub mod compare;
pub mod handsize;
pub mod occlusion;

use glam::{Affine3A, Vec3};
use rayon::prelude::*;
use serde::Serialize;

use self::blend::{LwrScratch, Reference};
use super::align::{Aligned, align_take};
use super::reconstruct::{cone_filter, cone_width_for_rate};
use crate::take::{Take, TakeError};
use crate::work::{Cancelled, Work};

/// The kind of reconstruction (see the module table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    Nn,
    NnCone,
    Blend,
    Lwr,
    Coherent,
}

impl Method {
    pub const ALL: [Method; 5] = [Method::Nn, Method::NnCone, Method::Blend, Method::Lwr, Method::Coherent];

    pub fn id(self) -> &'static str {
        match self {
            Method::Nn => "nn",
            Method::NnCone => "nn-cone",
            Method::Blend => "blend",
            Method::Lwr => "lwr",
            Method::Coherent => "coherent",
        }
    }

    pub fn parse(s: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.id() == s)
    }

    /// The paper's methods (whole database poses, carried over empty frames).
    pub fn is_paper(self) -> bool {
        matches!(self, Method::Nn | Method::NnCone)
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

/// Where neighbours come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The p poses of the database.
    Db,
    /// Every complete frame of the aligned corpus.
    Corpus,
}

/// Options of [`reconstruct_local`] and [`reconstruct`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Options {
    pub method: Method,
    pub source: Source,
    /// Neighbours per frame (`blend`, `lwr`, `coherent`).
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
    /// Savitzky–Golay window at 120 Hz (odd, scaled to the take's rate; 1 = no smoothing).
    pub smooth_width: usize,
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

impl Default for Options {
    fn default() -> Self {
        Options::preset(Method::Lwr)
    }
}

impl Options {
    /// Checks the numbers: k ≥ 1, an odd smoothing window, finite non-negative ridge, ridge
    /// growth and transition cost.
    pub fn validate(&self) -> Result<(), BeyondError> {
        if self.k == 0 {
            return Err(BeyondError::ZeroK);
        }
        if self.smooth_width.is_multiple_of(2) {
            return Err(BeyondError::BadWidth { width: self.smooth_width });
        }
        for (name, value) in
            [("ridge", self.ridge), ("ridge growth", self.ridge_adapt), ("transition cost", self.transition)]
        {
            if !(value.is_finite() && value >= 0.0) {
                return Err(BeyondError::BadParameter { name, value });
            }
        }
        Ok(())
    }

    /// The tuned options of each method (neighbours from the corpus for the new methods).
    pub fn preset(method: Method) -> Options {
        let base = Options {
            method,
            source: Source::Corpus,
            k: 64,
            ridge: 0.01,
            ridge_adapt: 3.0,
            transition: 1.0,
            smooth_width: 9,
            smooth_degree: 2,
            gap_fill_max: 60,
            scale_hand: false,
            keep_observed: true,
        };
        match method {
            Method::Nn | Method::NnCone => Options {
                source: Source::Db,
                k: 1,
                smooth_width: 1,
                gap_fill_max: 0,
                keep_observed: false,
                ..base
            },
            Method::Blend => base,
            Method::Lwr => Options { source: Source::Db, ..base },
            Method::Coherent => Options { k: 16, ..base },
        }
    }
}

/// Errors of the methods beyond the paper.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BeyondError {
    #[error("the marker set is empty")]
    EmptySet,
    #[error("unknown marker {name:?} in the set; the reference's markers are: {}", valid.join(", "))]
    UnknownMarker { name: String, valid: Vec<String> },
    #[error("marker {name:?} appears twice in the set")]
    RepeatedMarker { name: String },
    #[error("the input take lacks markers the method needs: {}", missing.join(", "))]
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
    #[error("smoothing window must be odd, got {width}")]
    BadWidth { width: usize },
    #[error("{name} must be a finite number ≥ 0, got {value}")]
    BadParameter { name: &'static str, value: f32 },
    #[error("cancelled")]
    Cancelled,
    #[error("{0}")]
    Other(String),
}

impl From<Cancelled> for BeyondError {
    fn from(_: Cancelled) -> Self {
        BeyondError::Cancelled
    }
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
    /// Nearest reference pose per frame (the first neighbour; the Viterbi choice for
    /// `coherent`), `None` where filled from neighbouring frames.
    pub nearest: Vec<Option<usize>>,
    /// Frames matched on part of the set.
    pub frames_partial: usize,
    /// Frames with no usable set marker (or no wrist frame), filled from neighbours.
    pub frames_filled: usize,
    /// Set-marker samples bridged by interpolation.
    pub samples_bridged: usize,
    /// Smoothing window used (samples).
    pub smooth_width: usize,
    /// Scale applied to the reference hand.
    pub scale: f32,
    /// Set-marker samples output as captured ([`Options::keep_observed`]).
    pub samples_kept: usize,
}

impl Local {
    pub fn frame(&self, f: usize) -> &[[f32; 3]] {
        &self.local_mm[f * self.n_markers..(f + 1) * self.n_markers]
    }
}

/// Set-marker observations in the wrist frame, frame-major `n × m`, with gaps of at most `max`
/// frames bridged linearly; returns the observations and the number of bridged samples.
fn observations(al: &Aligned, max: usize) -> (Vec<Option<[f32; 3]>>, usize) {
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

/// Reconstructs every reference marker in the wrist frame from `al`, which holds the set's
/// markers in set order (`set[k]` is the reference index of `al`'s marker `k`).
pub fn reconstruct_local(
    reference: &Reference,
    al: &Aligned,
    set: &[usize],
    opts: &Options,
    work: Work<'_>,
) -> Result<Local, BeyondError> {
    if reference.is_empty() {
        return Err(BeyondError::EmptyReference);
    }
    opts.validate()?;
    let n = al.n_frames();
    let big_m = reference.n_markers();
    let m = set.len();
    let paper = opts.method.is_paper();
    let (obs, bridged) = observations(al, if paper { 0 } else { opts.gap_fill_max });
    let k = match opts.method {
        Method::Nn | Method::NnCone => 1,
        _ => opts.k,
    };
    const CH: usize = 1024;
    type FrameOut = (Option<Vec<[f32; 3]>>, Vec<(usize, f32)>, FrameFlag);
    let parts: Vec<Result<Vec<FrameOut>, Cancelled>> = (0..n.div_ceil(CH))
        .into_par_iter()
        .map(|c| {
            work.check()?;
            let (mut scratch, mut lsc) = (Vec::new(), LwrScratch::default());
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
                let nb = reference.nearest_k(&idx, &pts, k, &mut scratch);
                let mut pose = vec![[0.0f32; 3]; big_m];
                match opts.method {
                    Method::Nn | Method::NnCone => pose.copy_from_slice(reference.pose(nb[0].0)),
                    Method::Blend => blend::blend(reference, &nb, &mut pose),
                    Method::Lwr => blend::lwr(
                        reference,
                        &idx,
                        &pts,
                        &nb,
                        blend::Ridge { base: opts.ridge, adapt: opts.ridge_adapt },
                        &mut lsc,
                        &mut pose,
                    ),
                    Method::Coherent => {
                        // unary: per-marker ED, the path is chosen below
                        let nbm: Vec<(usize, f32)> =
                            nb.iter().map(|&(i, d)| (i, d / idx.len() as f32)).collect();
                        out.push((None, nbm, flag));
                        continue;
                    }
                }
                out.push((Some(pose), vec![nb[0]], flag));
            }
            Ok(out)
        })
        .collect();
    let mut frames: Vec<FrameOut> = Vec::with_capacity(n);
    for p in parts {
        frames.extend(p?);
    }
    work.report(0.6);
    let flags: Vec<FrameFlag> = frames.iter().map(|f| f.2).collect();
    let mut nearest: Vec<Option<usize>> = frames.iter().map(|f| f.1.first().map(|x| x.0)).collect();
    if opts.method == Method::Coherent {
        // Viterbi over the frames that have candidates
        let have: Vec<usize> = (0..n).filter(|&f| !frames[f].1.is_empty()).collect();
        debug_assert!(have.iter().all(|&f| frames[f].0.is_none()));
        let unary: Vec<Vec<f32>> = have.iter().map(|&f| frames[f].1.iter().map(|x| x.1).collect()).collect();
        let tr = opts.transition / big_m as f32;
        let pair = |t: usize, i: usize, j: usize| {
            let (a, b) = (frames[have[t - 1]].1[i].0, frames[have[t]].1[j].0);
            if a == b {
                return 0.0;
            }
            let (pa, pb) = (reference.pose(a), reference.pose(b));
            let d: f32 =
                pa.iter().zip(pb).map(|(x, y)| Vec3::from_array(*x).distance(Vec3::from_array(*y))).sum();
            tr * d
        };
        let path = coherent::viterbi(&unary, pair).ok_or(BeyondError::NoUsableFrame)?;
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
    let filled: Vec<Vec<[f32; 3]>> = if paper {
        // the paper's carry: the nearest earlier matched pose, else the nearest later one
        let first = per_frame.iter().flatten().next().cloned().ok_or(BeyondError::NoUsableFrame)?;
        let mut last = first;
        per_frame
            .into_iter()
            .map(|p| {
                if let Some(p) = p {
                    last = p;
                }
                last.clone()
            })
            .collect()
    } else {
        coherent::fill_gaps(&per_frame).ok_or(BeyondError::NoUsableFrame)?
    };
    // smoothing per marker and axis
    let width = match opts.method {
        Method::Nn => 1,
        Method::NnCone => cone_width_for_rate(al.rate_hz),
        _ => scaled_width(opts.smooth_width, al.rate_hz),
    };
    let mut local_mm = vec![[0.0f32; 3]; n * big_m];
    let series: Vec<Vec<f32>> = (0..big_m * 3)
        .into_par_iter()
        .map(|ja| {
            let (j, a) = (ja / 3, ja % 3);
            let x: Vec<f32> = filled.iter().map(|p| p[j][a]).collect();
            match opts.method {
                Method::Nn => x,
                Method::NnCone => cone_filter(&x, width),
                _ => coherent::savitzky_golay(&x, width, opts.smooth_degree),
            }
        })
        .collect();
    for (ja, s) in series.iter().enumerate() {
        for (f, v) in s.iter().enumerate() {
            local_mm[f * big_m + ja / 3][ja % 3] = *v;
        }
    }
    let samples_kept = if opts.keep_observed {
        keep_observed(
            &mut local_mm,
            big_m,
            al,
            set,
            opts.gap_fill_max,
            scaled_width(KEEP_FADE_120, al.rate_hz),
        )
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

/// Frames (at 120 Hz) over which the offset of a kept marker fades out into a long gap.
pub const KEEP_FADE_120: usize = 13;

/// Replaces the reconstruction of each set marker by its observation where it is observed
/// (`set[k]` is the reference index of `al`'s marker `k`; `local_mm` is frame-major `n × big_m`).
/// Across a gap the offset `observation − reconstruction` is interpolated linearly between the
/// gap's edges when the gap is at most `max_gap` frames or shorter than `2 × fade`, and
/// otherwise fades linearly to zero over `fade` frames from each edge, so the output never
/// jumps where a marker drops out. Frames without a wrist frame count as gaps here;
/// [`reconstruct`] writes the captured world position there.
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

/// A 120 Hz window scaled to `rate_hz`, odd, at least 1.
pub fn scaled_width(width_120: usize, rate_hz: f64) -> usize {
    if width_120 <= 1 {
        return 1;
    }
    let w = (width_120 as f64 * rate_hz / 120.0).round().max(1.0) as usize;
    if w.is_multiple_of(2) { w + 1 } else { w }
}

/// The outcome of [`reconstruct`].
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// Alignment markers (copied from the input) + every reference marker, world mm.
    pub take: Take,
    pub local: Local,
    /// Frames without a wrist frame, whose transform was carried from a neighbour.
    pub frames_wrist_carried: Vec<usize>,
}

/// Reconstructs every marker of `reference` from the markers `set` of `input`, with the wrist
/// frame of the alignment markers `align` (the database's), and maps the result to the world.
/// With `opts.scale_hand`, the reference is scaled by `capture size / corpus_size_mm`
/// ([`handsize`]; no scaling when `corpus_size_mm` is `None`).
pub fn reconstruct<S: AsRef<str>>(
    reference: &Reference,
    align: &[String; 3],
    input: &Take,
    set: &[S],
    corpus_size_mm: Option<f32>,
    opts: &Options,
    work: Work<'_>,
) -> Result<Reconstruction, BeyondError> {
    let (al, set_idx) = prepare(reference, align, input, set)?;
    if opts.scale_hand && corpus_size_mm.is_none() {
        return Err(BeyondError::NoCorpusHandSize);
    }
    let scale = if opts.scale_hand {
        let cap = handsize::hand_size_mm(input, align, &[]).map_err(|e| BeyondError::Other(e.to_string()))?;
        handsize::scale_factor(corpus_size_mm, cap)
    } else {
        1.0
    };
    let scaled;
    let r = if scale != 1.0 {
        scaled = reference.scaled(scale);
        &scaled
    } else {
        reference
    };
    let mut local = reconstruct_local(r, &al, &set_idx, opts, work)?;
    local.scale = scale;
    let first = al.world_from_wrist.iter().flatten().next().copied().ok_or(BeyondError::NoUsableFrame)?;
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
    let mut take =
        Take::from_mm(out_names, input.rate_hz, frames).map_err(|e| BeyondError::Other(e.to_string()))?;
    take.first_frame = input.first_frame;
    take.source = input.source.clone();
    take.format = "reconstructed".into();
    work.report(1.0);
    Ok(Reconstruction { take, local, frames_wrist_carried: wrist_carried })
}

/// The product's reconstruction from a pose database file's poses, in the paper's result type
/// (what the command line and the app call): `nn-cone` is exactly
/// [`crate::method::reconstruct::reconstruct`]; the other methods draw neighbours from the
/// database (`opts.source` is ignored: a database file holds no corpus; hand-size
/// normalisation scales from the database's `corpus_hand_mm`). `filter_width` is the
/// smoothing window used, `frames_pose_carried` the frames filled from neighbours, and
/// `pose_of_frame` the nearest database pose of each matched frame.
pub fn reconstruct_with_db<S: AsRef<str>>(
    db: &crate::method::posedb::PoseDb,
    input: &Take,
    set: &[S],
    opts: &Options,
    work: Work<'_>,
) -> Result<crate::method::reconstruct::Reconstruction, BeyondError> {
    use crate::method::reconstruct as paper;
    if opts.method == Method::NnCone {
        let o = paper::ReconstructOptions { method: paper::Method::NearestCone { width: None } };
        return paper::reconstruct(db, input, set, &o, work).map_err(|e| match e {
            paper::ReconstructError::EmptySet => BeyondError::EmptySet,
            paper::ReconstructError::UnknownMarker { name, valid } => {
                BeyondError::UnknownMarker { name, valid }
            }
            paper::ReconstructError::RepeatedMarker { name } => BeyondError::RepeatedMarker { name },
            paper::ReconstructError::MissingInInput { missing } => BeyondError::MissingInInput { missing },
            paper::ReconstructError::NoUsableFrame => BeyondError::NoUsableFrame,
            paper::ReconstructError::Cancelled => BeyondError::Cancelled,
            other => BeyondError::Other(other.to_string()),
        });
    }
    let reference = Reference::from_db(db);
    let r =
        reconstruct(&reference, &db.header.layout.align, input, set, db.header.corpus_hand_mm, opts, work)?;
    let error = paper::error_report(db, input, &r.take);
    Ok(paper::Reconstruction {
        pose_of_frame: r.local.nearest.clone(),
        filter_width: r.local.smooth_width,
        frames_partial_set: r.local.frames_partial,
        frames_pose_carried: r.local.frames_filled,
        frames_wrist_carried: r.frames_wrist_carried,
        samples_kept: r.local.samples_kept,
        hand_scale: r.local.scale,
        error,
        take: r.take,
    })
}

/// Checks the set against the reference and the input, aligns the input's set markers.
pub fn prepare<S: AsRef<str>>(
    reference: &Reference,
    align: &[String; 3],
    input: &Take,
    set: &[S],
) -> Result<(Aligned, Vec<usize>), BeyondError> {
    if set.is_empty() {
        return Err(BeyondError::EmptySet);
    }
    let names: Vec<String> = set.iter().map(|s| s.as_ref().to_string()).collect();
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(BeyondError::RepeatedMarker { name: n.clone() });
        }
    }
    let set_idx: Vec<usize> = names
        .iter()
        .map(|n| {
            reference.markers.iter().position(|m| m == n).ok_or_else(|| BeyondError::UnknownMarker {
                name: n.clone(),
                valid: reference.markers.clone(),
            })
        })
        .collect::<Result<_, _>>()?;
    let missing: Vec<String> =
        align.iter().chain(&names).filter(|n| input.marker_index(n).is_none()).cloned().collect();
    if !missing.is_empty() {
        return Err(BeyondError::MissingInInput { missing });
    }
    let al = align_take(input, align, &names).map_err(|e| BeyondError::Other(e.to_string()))?;
    Ok((al, set_idx))
}

/// Mean over markers and frames of `|x[t+1] − 2x[t] + x[t−1]|` (mm/frame²) of frame-major
/// `n × m` trajectories, over the frames `t` where `ok(t−1), ok(t), ok(t+1)`; `None` when there
/// is no such frame.
pub fn jitter(traj: &[[f32; 3]], m: usize, ok: impl Fn(usize) -> bool) -> Option<f64> {
    let n = traj.len() / m.max(1);
    let (mut s, mut c) = (0.0f64, 0usize);
    for t in 1..n.saturating_sub(1) {
        if !(ok(t - 1) && ok(t) && ok(t + 1)) {
            continue;
        }
        for j in 0..m {
            let (a, b, d) = (traj[(t - 1) * m + j], traj[t * m + j], traj[(t + 1) * m + j]);
            let v = Vec3::new(d[0] - 2.0 * b[0] + a[0], d[1] - 2.0 * b[1] + a[1], d[2] - 2.0 * b[2] + a[2]);
            s += v.length() as f64;
        }
        c += 1;
    }
    if c == 0 { None } else { Some(s / (c * m) as f64) }
}

/// Errors of taking a take's markers (for callers that map [`TakeError`]).
impl From<TakeError> for BeyondError {
    fn from(e: TakeError) -> Self {
        BeyondError::Other(e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::posedb::tests::small_db;
    use crate::method::reconstruct::{self as paper, ReconstructOptions};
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
    fn nn_cone_is_exactly_the_papers_reconstruction() {
        let (_, db) = small_db(60, 1500, 1);
        let mut input = synth::hand_take(400, 9, &synth::SynthOptions::default());
        input.set_missing(50, 3 + 3); // a set marker
        input.set_missing(51, 1); // an alignment marker
        let set = ["F0J3", "F2J3", "F4J2"];
        let want =
            paper::reconstruct(&db, &input, &set, &ReconstructOptions::default(), Work::none()).unwrap();
        let r = Reference::from_db(&db);
        let got = reconstruct(
            &r,
            &db.header.layout.align,
            &input,
            &set,
            None,
            &Options::preset(Method::NnCone),
            Work::none(),
        )
        .unwrap();
        assert_eq!(got.take.markers, want.take.markers);
        let (a, b) = (got.take.positions_mm(), want.take.positions_mm());
        let worst = a
            .iter()
            .zip(b)
            .map(|(x, y)| (Vec3::from_array(*x) - Vec3::from_array(*y)).length())
            .fold(0.0, f32::max);
        assert!(worst < 1e-3, "differs by {worst} mm");
        assert_eq!(got.take.present_mask(), want.take.present_mask());
        assert_eq!(got.local.frames_partial, want.frames_partial_set);
        assert_eq!(got.local.frames_filled, want.frames_pose_carried);
        assert_eq!(got.frames_wrist_carried, want.frames_wrist_carried);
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
        assert_eq!(e, BeyondError::NoUsableFrame);
    }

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
        let big = handsize::scale_hand(&synth::hand_take(500, 8, &synth::SynthOptions::default()), "A0", 1.2)
            .unwrap();
        let size = handsize::hand_size_mm(&corpus, &align, &[]).unwrap();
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
            BeyondError::EmptySet
        );
        let low = take.select_markers(&["A0", "A1", "F0J3"]).unwrap();
        assert_eq!(
            reconstruct(&r, &a, &low, &["F0J3"], None, &o, Work::none()).unwrap_err(),
            BeyondError::MissingInInput { missing: vec!["A2".into()] }
        );
        let bad = Options { smooth_width: 4, ..o };
        assert_eq!(
            reconstruct(&r, &a, &take, &["F0J3"], None, &bad, Work::none()).unwrap_err(),
            BeyondError::BadWidth { width: 4 }
        );
        for bad in [
            Options { ridge: -1.0, ..o },
            Options { ridge_adapt: f32::NAN, ..o },
            Options { transition: f32::INFINITY, ..o },
        ] {
            let e = reconstruct(&r, &a, &take, &["F0J3"], None, &bad, Work::none()).unwrap_err();
            assert!(matches!(e, BeyondError::BadParameter { .. }), "{e}");
            assert!(e.to_string().contains("must be a finite number"), "{e}");
        }
        let zk = Options { k: 0, ..o };
        assert_eq!(
            reconstruct(&r, &a, &take, &["F0J3"], None, &zk, Work::none()).unwrap_err(),
            BeyondError::ZeroK
        );
    }

    #[test]
    fn jitter_is_the_mean_second_difference() {
        // x = t² along one axis: second difference 2 everywhere; a constant marker adds 0
        let traj: Vec<[f32; 3]> =
            (0..10).flat_map(|t| [[(t * t) as f32, 0.0, 0.0], [1.0, 2.0, 3.0]]).collect();
        assert!((jitter(&traj, 2, |_| true).unwrap() - 1.0).abs() < 1e-9);
        assert_eq!(jitter(&traj, 2, |_| false), None);
        assert_eq!(scaled_width(15, 120.0), 15);
        assert_eq!(scaled_width(9, 60.0), 5);
        assert_eq!(scaled_width(1, 240.0), 1);
    }
}
