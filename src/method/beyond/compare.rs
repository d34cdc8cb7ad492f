//! The comparison behind `handover compare`: for database sizes p, marker counts m, drop
//! fractions and methods, the mean error (cm in the text output, mm here) and jitter of each
//! reconstruction of a held-out test take, with the paper's Full lower bound per p and the
//! ground truth's own jitter.
//!
//! # Protocol
//!
//! - The marker set for each (p, m) is chosen without the test take: every corpus take is cut
//!   into a training part and its last `holdout` fraction; a p-pose database of the training
//!   parts ranks every m-subset ([`search`]) on the held-out parts; the best set is used.
//!   (`holdout = 0` chooses on the test take itself, as the paper does.)
//! - Each p-pose database is then built on the whole corpus; the Full bound is the nearest pose
//!   by all M markers on the complete test frames.
//! - The input is the test take reduced to the alignment markers and the set; a fraction of its
//!   set samples is dropped ([`occlusion`], runs of 10–60 frames, seeded).
//! - Error: over test frames with every candidate and a wrist frame, the mean per-marker
//!   Euclidean distance in the wrist frame (equal to the world distance). Jitter: mean
//!   `|x[t+1] − 2x[t] + x[t−1]|` per marker over the same frames, in the wrist frame
//!   (mm/frame²), so the arm's own motion does not count.

use std::time::Instant;

use glam::Vec3;
use serde::Serialize;

use super::occlusion::{self, DropPattern, OcclusionError};
use crate::layout::HandLayout;
use crate::method::Method;
use crate::method::align::{AlignError, Aligned, align_take};
use crate::method::handsize;
use crate::method::nearest::{PoseTable, Reference};
use crate::method::posedb::{BuildOptions, PoseDb, PoseDbError};
use crate::method::reconstruct::{Options, ReconstructError, Source, reconstruct_local};
use crate::method::search::{
    Criterion, SearchError, SearchOptions, check_m, complete_frames, evaluate_set, search,
};
use crate::take::{Take, TakeError};
use crate::work::{Cancelled, Work};

/// A method to compare, under a label.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodSpec {
    /// `nn`, `nn-cone`, `blend`, `lwr`, `coherent`, optionally `@db` / `@corpus` (source),
    /// `+scale` (hand-size normalisation) and `+keep` / `+nokeep` (captured set markers output
    /// as captured or not; the new methods keep them, the paper's do not), e.g.
    /// `lwr@db+scale+nokeep`; `default` is the default.
    pub label: String,
    pub opts: Options,
}

impl MethodSpec {
    /// Parses a label (see [`MethodSpec::label`]).
    pub fn parse(label: &str) -> Result<MethodSpec, CompareError> {
        let bad = || CompareError::BadMethod { name: label.to_string() };
        let mut rest = label;
        let (mut scale, mut keep) = (false, None);
        // each suffix at most once, and not both keep and nokeep
        loop {
            let repeated = if let Some(r) = rest.strip_suffix("+scale") {
                rest = r;
                std::mem::replace(&mut scale, true)
            } else if let Some((r, k)) = rest
                .strip_suffix("+nokeep")
                .map(|r| (r, false))
                .or_else(|| rest.strip_suffix("+keep").map(|r| (r, true)))
            {
                rest = r;
                keep.replace(k).is_some()
            } else {
                break;
            };
            if repeated {
                return Err(bad());
            }
        }
        let (name, source) = match rest.split_once('@') {
            Some((n, "db")) => (n, Some(Source::Db)),
            Some((n, "corpus")) => (n, Some(Source::Corpus)),
            Some(_) => return Err(bad()),
            None => (rest, None),
        };
        let mut opts = if name == "default" {
            Options::default()
        } else {
            Options::preset(Method::parse(name).ok_or_else(bad)?)
        };
        if let Some(s) = source {
            if opts.method.is_paper() && s == Source::Corpus {
                return Err(bad());
            }
            opts.source = s;
        }
        if scale {
            opts.scale_hand = true;
        }
        if let Some(k) = keep {
            opts.keep_observed = k;
        }
        Ok(MethodSpec { label: label.to_string(), opts })
    }
}

/// The methods compared when none are named.
pub const DEFAULT_METHODS: [&str; 7] =
    ["nn", "nn-cone", "coherent", "blend@db", "blend", "lwr@corpus", "lwr"];

/// Options of [`compare`].
#[derive(Debug, Clone)]
pub struct CompareOptions {
    pub ps: Vec<usize>,
    pub ms: Vec<usize>,
    pub drops: Vec<f64>,
    pub pattern: DropPattern,
    pub methods: Vec<MethodSpec>,
    /// k-means and dropping seed.
    pub seed: u64,
    /// Fraction of each corpus take held out to choose the marker sets (0: choose on the test).
    pub holdout: f64,
}

/// Errors of the comparison.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompareError {
    #[error(transparent)]
    Db(#[from] PoseDbError),
    #[error(transparent)]
    Search(#[from] SearchError),
    #[error(transparent)]
    Reconstruct(#[from] ReconstructError),
    #[error(transparent)]
    Occlusion(#[from] OcclusionError),
    #[error(transparent)]
    Align(#[from] AlignError),
    #[error(transparent)]
    Take(#[from] TakeError),
    #[error(
        "unknown method {name:?}; methods are {}, default, with @db/@corpus, +scale, +keep/+nokeep",
        Method::list()
    )]
    BadMethod { name: String },
    #[error("nothing to compare: give at least one p, one m, one drop fraction and one method")]
    EmptyGrid,
    #[error("holdout must be in 0..1, got {holdout}")]
    BadHoldout { holdout: f64 },
    #[error("the test take has no frame with every candidate marker and a wrist frame")]
    NoTruthFrames,
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

/// One reconstruction: a method at (p, m, drop).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub p: usize,
    pub m: usize,
    /// Requested drop fraction.
    pub drop: f64,
    /// Fraction of the set's present samples actually dropped.
    pub dropped: f64,
    pub method: String,
    pub set: Vec<String>,
    /// Test frames scored.
    pub frames: usize,
    pub mean_mm: f64,
    pub std_mm: f64,
    /// Mean error over the candidates outside the set only (the markers the method must
    /// invent; the set's own are output as captured by the methods that keep them).
    pub mean_unobserved_mm: f64,
    /// mm/frame².
    pub jitter: f64,
    pub frames_partial: usize,
    pub frames_filled: usize,
    pub samples_bridged: usize,
    pub scale: f32,
    /// Reconstruction time (wrist frame, no world mapping) and its speed.
    pub seconds: f64,
    pub frames_per_s: f64,
}

/// The Full bound of one database.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FullRow {
    pub p: usize,
    pub mean_mm: f64,
    pub std_mm: f64,
}

/// A chosen marker set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetChoice {
    pub p: usize,
    pub m: usize,
    pub set: Vec<String>,
    /// Its error where it was chosen (held-out corpus frames, or the test).
    pub chosen_on_mean_mm: f64,
}

/// The whole comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    pub markers: Vec<String>,
    pub align: [String; 3],
    pub corpus_frames: usize,
    pub test_frames: usize,
    /// Test frames with every candidate and a wrist frame (the ones scored).
    pub test_frames_scored: usize,
    /// Where the sets were chosen: `heldout_corpus` or `test`.
    pub sets_chosen_on: String,
    pub holdout: f64,
    /// Ground truth's own jitter (mm/frame²).
    pub truth_jitter: f64,
    /// Hand sizes (mm, [`handsize`]) of corpus and test from their alignment markers.
    pub corpus_hand_mm: Option<f32>,
    pub test_hand_mm: Option<f32>,
    pub full: Vec<FullRow>,
    pub sets: Vec<SetChoice>,
    pub rows: Vec<Row>,
    /// What the corpus left out and what the test lacks, each naming its file (set by the
    /// caller that chose the layout).
    pub notes: Vec<String>,
}

/// Runs the comparison (see the module docs). `corpus` and `test` hold the layout's markers.
pub fn compare(
    layout: &HandLayout,
    corpus: &[Take],
    test: &Take,
    opts: &CompareOptions,
    work: Work<'_>,
) -> Result<Comparison, CompareError> {
    if opts.ps.is_empty() || opts.ms.is_empty() || opts.drops.is_empty() || opts.methods.is_empty() {
        return Err(CompareError::EmptyGrid);
    }
    if !(0.0..1.0).contains(&opts.holdout) {
        return Err(CompareError::BadHoldout { holdout: opts.holdout });
    }
    // bad method options and marker counts fail before any database is built
    for spec in &opts.methods {
        spec.opts.validate()?;
    }
    let align = &layout.align;
    let cands = &layout.candidates;
    for &m in &opts.ms {
        check_m(cands.len(), m)?;
    }
    let corpus_al: Vec<Aligned> =
        corpus.iter().map(|t| align_take(t, align, cands)).collect::<Result<_, _>>()?;
    let truth = align_take(test, align, cands)?;
    let truth_ok: Vec<bool> = (0..truth.n_frames()).map(|f| truth.is_complete(f)).collect();
    let scored = truth_ok.iter().filter(|&&o| o).count();
    if scored == 0 {
        return Err(CompareError::NoTruthFrames);
    }
    let big_m = cands.len();
    let truth_rows: Vec<[f32; 3]> = (0..truth.n_frames()).flat_map(|f| truth.frame(f).0.to_vec()).collect();
    let truth_jitter = jitter(&truth_rows, big_m, |t| truth_ok[t]).unwrap_or(0.0);
    // held-out split for choosing sets
    let (train_al, val_al) = if opts.holdout > 0.0 {
        let mut tr = Vec::new();
        let mut va = Vec::new();
        for t in corpus {
            let n = t.n_frames();
            let cut = ((n as f64) * (1.0 - opts.holdout)).round() as usize;
            if cut == 0 || cut >= n {
                tr.push(align_take(t, align, cands)?);
                continue;
            }
            tr.push(align_take(&t.select_frames(0..cut)?, align, cands)?);
            va.push(align_take(&t.select_frames(cut..n)?, align, cands)?);
        }
        (tr, va)
    } else {
        (Vec::new(), Vec::new())
    };
    // and so do database sizes beyond the frames they cluster (the whole corpus, and the
    // training parts the sets are chosen with)
    // (the frames `PoseDb::build` clusters: complete, and imputed ones with gaps)
    let complete = |al: &[Aligned]| crate::method::gaps::corpus_rows(al).n();
    let frames =
        if opts.holdout > 0.0 { complete(&corpus_al).min(complete(&train_al)) } else { complete(&corpus_al) };
    for &p in &opts.ps {
        if p == 0 {
            return Err(PoseDbError::ZeroP.into());
        }
        if p > frames {
            return Err(PoseDbError::TooFewFrames { p, frames }.into());
        }
    }
    let val = concat_aligned(&val_al);
    let corpus_ref = Reference::from_corpus(&corpus_al);
    let corpus_hand_mm = handsize::corpus_hand_mm(corpus, align)?;
    let steps = opts.ps.len() * (2 + opts.ms.len() * (1 + opts.drops.len() * opts.methods.len()));
    let mut step = 0usize;
    let tick = |step: &mut usize| {
        *step += 1;
        work.report(*step as f32 / steps as f32);
    };
    let mut full = Vec::new();
    let mut sets = Vec::new();
    let mut rows = Vec::new();
    let mut corpus_frames = 0;
    let mut test_hand_mm = None;
    for &p in &opts.ps {
        work.check()?;
        let db = PoseDb::build(
            layout,
            &corpus_al,
            vec![],
            &BuildOptions { seed: opts.seed, ..BuildOptions::new(p) },
            Work::new(work.cancel, &|_| {}),
        )?;
        corpus_frames = db.header.corpus_frames;
        let (rows_t, _) = complete_frames(&truth);
        let all: Vec<usize> = (0..big_m).collect();
        let (fm, fs) = evaluate_set(&PoseTable::new(&db), &rows_t, &all, Criterion::AllMarkers);
        full.push(FullRow { p, mean_mm: fm, std_mm: fs });
        tick(&mut step);
        let choose_db = if val.is_some() {
            PoseDb::build(
                layout,
                &train_al,
                vec![],
                &BuildOptions { seed: opts.seed, ..BuildOptions::new(p) },
                Work::new(work.cancel, &|_| {}),
            )?
        } else {
            db.clone()
        };
        tick(&mut step);
        let db_ref = Reference::from_db(&db);
        for &m in &opts.ms {
            work.check()?;
            let on = val.as_ref().unwrap_or(&truth);
            let r = search(
                &choose_db,
                on,
                &SearchOptions { spread_top: 1, keep: 1, ..SearchOptions::new(m) },
                Work::new(work.cancel, &|_| {}),
            )?;
            let best = &r.ranking[0];
            sets.push(SetChoice { p, m, set: best.names.clone(), chosen_on_mean_mm: best.mean_mm });
            tick(&mut step);
            let mut keep: Vec<String> = align.to_vec();
            keep.extend(best.names.iter().cloned());
            for &d in &opts.drops {
                let mut input = test.select_markers(&keep)?;
                let dropped = occlusion::drop_markers(&mut input, &best.names, d, opts.pattern, opts.seed)?;
                test_hand_mm = handsize::hand_size_mm(&input, align, &[])?;
                let al = align_take(&input, align, &best.names)?;
                for spec in &opts.methods {
                    work.check()?;
                    let base = match spec.opts.source {
                        Source::Db => &db_ref,
                        Source::Corpus => &corpus_ref,
                    };
                    let scale = if spec.opts.scale_hand {
                        handsize::scale_factor(corpus_hand_mm, test_hand_mm)
                    } else {
                        1.0
                    };
                    let reference = base.scaled_by(scale);
                    let t0 = Instant::now();
                    let loc = reconstruct_local(
                        &reference,
                        &al,
                        &best.markers,
                        &spec.opts,
                        Work::new(work.cancel, &|_| {}),
                    )?;
                    let secs = t0.elapsed().as_secs_f64();
                    let in_set: Vec<bool> = (0..big_m).map(|j| best.markers.contains(&j)).collect();
                    let (mut s, mut s2, mut c, mut su) = (0.0f64, 0.0f64, 0usize, 0.0f64);
                    for f in (0..truth.n_frames()).filter(|&f| truth_ok[f]) {
                        let d: Vec<f32> = loc
                            .frame(f)
                            .iter()
                            .zip(truth.frame(f).0)
                            .map(|(a, b)| glam::Vec3::from_array(*a).distance(glam::Vec3::from_array(*b)))
                            .collect();
                        let e = d.iter().sum::<f32>() / big_m as f32;
                        s += e as f64;
                        s2 += (e as f64).powi(2);
                        su +=
                            d.iter().zip(&in_set).filter(|(_, s)| !**s).map(|(v, _)| *v as f64).sum::<f64>();
                        c += 1;
                    }
                    let mean = s / c as f64;
                    let unobserved = big_m - best.markers.len();
                    rows.push(Row {
                        p,
                        m,
                        drop: d,
                        dropped: dropped.fraction,
                        method: spec.label.clone(),
                        set: best.names.clone(),
                        frames: c,
                        mean_mm: mean,
                        std_mm: (s2 / c as f64 - mean * mean).max(0.0).sqrt(),
                        mean_unobserved_mm: if unobserved == 0 { 0.0 } else { su / (c * unobserved) as f64 },
                        jitter: jitter(&loc.local_mm, big_m, |t| truth_ok[t]).unwrap_or(0.0),
                        frames_partial: loc.frames_partial,
                        frames_filled: loc.frames_filled,
                        samples_bridged: loc.samples_bridged,
                        scale,
                        seconds: secs,
                        frames_per_s: test.n_frames() as f64 / secs.max(1e-9),
                    });
                    tick(&mut step);
                }
            }
        }
    }
    Ok(Comparison {
        markers: cands.clone(),
        align: align.clone(),
        corpus_frames,
        test_frames: test.n_frames(),
        test_frames_scored: scored,
        sets_chosen_on: if val.is_some() { "heldout_corpus".into() } else { "test".into() },
        holdout: opts.holdout,
        truth_jitter,
        corpus_hand_mm,
        test_hand_mm,
        full,
        sets,
        rows,
        notes: Vec::new(),
    })
}

/// The held-out parts as one aligned take (only the complete frames matter to the search).
fn concat_aligned(parts: &[Aligned]) -> Option<Aligned> {
    let first = parts.first()?;
    let mut frames: Vec<Vec<Option<glam::Vec3>>> = Vec::new();
    for a in parts {
        for f in 0..a.n_frames() {
            frames.push((0..a.n_markers()).map(|j| a.local(f, j)).collect());
        }
    }
    // rebuild as a take in the wrist frame with a fixed identity frame
    let mut names: Vec<String> = vec!["__o".into(), "__x".into(), "__y".into()];
    names.extend(first.markers.iter().cloned());
    let rows: Vec<Vec<Option<glam::Vec3>>> = frames
        .into_iter()
        .map(|r| {
            let mut row =
                vec![Some(glam::Vec3::ZERO), Some(glam::Vec3::X * 100.0), Some(glam::Vec3::Y * 100.0)];
            row.extend(r);
            row
        })
        .collect();
    let take = Take::from_mm(names, first.rate_hz, rows).ok()?;
    align_take(&take, &["__o", "__x", "__y"].map(String::from), &first.markers).ok()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_is_the_mean_second_difference() {
        // x = t² along one axis: second difference 2 everywhere; a constant marker adds 0
        let traj: Vec<[f32; 3]> =
            (0..10).flat_map(|t| [[(t * t) as f32, 0.0, 0.0], [1.0, 2.0, 3.0]]).collect();
        assert!((jitter(&traj, 2, |_| true).unwrap() - 1.0).abs() < 1e-9);
        assert_eq!(jitter(&traj, 2, |_| false), None);
    }

    #[test]
    fn method_labels_parse_and_nonsense_is_refused() {
        let p = |l: &str| MethodSpec::parse(l).map(|m| m.opts);
        let d = p("default").unwrap();
        assert_eq!(d, Options::default());
        assert!(d.keep_observed && d.method == Method::Lwr && d.source == Source::Db);
        let l = p("lwr@corpus+scale+nokeep").unwrap();
        assert!(l.source == Source::Corpus && l.scale_hand && !l.keep_observed);
        let l2 = p("lwr+nokeep+scale").unwrap();
        assert!(l2.source == Source::Db && l2.scale_hand && !l2.keep_observed, "suffixes in any order");
        let c = p("nn-cone").unwrap();
        assert!(!c.keep_observed && c.method == Method::NnCone);
        assert!(p("nn-cone+keep").unwrap().keep_observed, "an ablation of the paper's method");
        for bad in [
            "lwr+keep+keep",
            "lwr+scale+scale",
            "lwr+keep+nokeep",
            "nn-cone@corpus",
            "lwr@gpu",
            "bogus",
            "lwr+",
        ] {
            assert!(
                matches!(MethodSpec::parse(bad), Err(CompareError::BadMethod { .. })),
                "{bad} was accepted"
            );
        }
    }
}
