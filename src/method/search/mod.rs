//! Marker-set search (paper §2.1, Fig. 1): for every subset of m of the M candidate markers,
//! reconstruct each frame of a held-out test take by its nearest database pose under the
//! subset's ED (sum of the subset markers' Euclidean distances), and score the subset by the
//! error of that pose; rank the subsets, then re-rank the best by marker spread.
//!
//! # Criteria
//!
//! - [`Criterion::AllMarkers`] (default, the paper's Table 1): the error of a frame is the mean
//!   Euclidean distance per marker over **all** M markers between the test frame and the chosen
//!   pose: how well the subset recovers the whole hand.
//! - [`Criterion::SubsetOnly`] (the Fig. 1 pseudo-code): the error is accumulated over the
//!   subset's markers only (reported per marker, i.e. divided by m). It measures how well the
//!   chosen markers themselves are matched, so it favours markers that barely move (knuckles,
//!   markers rigid with the wrist frame) which say little about the fingers.
//!
//! Frames are scored only where every candidate marker is present (needed for the all-marker
//! error; the skipped count is reported). Scores are the mean and standard deviation over
//! frames, in mm.
//!
//! # Second criterion: spread
//!
//! The top N subsets by error are re-ranked by marker spread: the mean pairwise distance of the
//! subset's markers, averaged over the database poses (larger is better: markers far apart are
//! easier to label and less often confused).
//!
//! # The hot path
//!
//! For each test frame the distances `D[j][pose]` from every candidate marker to every pose
//! are computed once (M × p, in cache), together with the all-marker error `E[pose]`. Subsets
//! are walked depth-first in lexicographic order so the prefix sums over poses are built once
//! per prefix; each leaf is one fused add + argmin over the poses (8 lanes, vectorised, with an
//! AVX2 version picked at run time), the leaves of one parent four at a time on its sums, with
//! one compare and blend per 16 poses (the first minimum found again in its block of 16, from
//! the same sums) and their lanes reduced in one tournament. The last two levels of the walk
//! (the leaves' parents, which never prune, and the leaves) run in one loop, without the
//! walk's bookkeeping per node. Every node of the walk is itself a subset, of its own
//! size: one walk ranks several sizes at once ([`search_many`]), each node scored as a subset of
//! its depth.
//!
//! # Pruning poses that cannot win
//!
//! Per frame, the reference pose r is the nearest by all markers. A node of the walk with
//! prefix sums `S` and the markers `s..M` left drops pose i from its subtree when
//! `S_i − S_r + (the k smallest of D_t(i) − D_t(r), t ≥ s)` exceeds a small margin for every
//! ranked size `d + k` below it: then i's sum is above r's on every completion, so i is never
//! the (first) nearest pose there. The sums of the k smallest differences are prepared once
//! per frame for every suffix `s` (M × k × p); the check runs eight poses at a time, and the
//! kept poses go into a compacted copy of the rows `s..M` (their order kept, so the first
//! minimum among equal sums is the same pose), padded to a multiple of 8 poses when short.
//! Only nodes whose subtree costs several times the check prune (`Pruning`); the kept poses'
//! sums are the same f32 operations in the same order, so every score is the plain walk's bit
//! for bit ([`rank_subsets_with`] runs either). The margin (4·10⁻⁵ × depth × the frame's
//! largest distance) is far above the f32 rounding of the sums.
//!
//! Whether it pays depends on the data as much as on the shape ([`Prune::Measured`], the
//! search's default): the first tiles of a pass time frames pruned and plain, alternating, and
//! the pass keeps the faster. On a real ManipNet take at m = 3 the bounds cost more than the
//! poses they drop save (a pruned frame took 107–128 µs, a plain one 79–82 µs); at m = 6,
//! p = 1000 pruning is 5× faster.
//!
//! # Memory
//!
//! The walk is cut into blocks: runs of consecutive subtrees (roots of one depth, in
//! lexicographic order) holding at most about [`BLOCK_NODES`] ranked subsets. A block is scored
//! over every test frame, split into fixed tiles of frames processed in parallel with rayon;
//! each tile sums its error and error² per subset in f64 in frame order and the tiles are
//! combined in tile order, so the result does not depend on the thread count or the blocks.
//! The finished block's subsets are offered to a top-K per size (K = what is reported: the
//! kept ranking and the spread pool), ties broken by lexicographic order. Memory is the tiles'
//! sums of one block and the K best, never the number of subsets C(M, m) nor frames × poses.
//!
//! # Devices
//!
//! A block can be scored by a [`BlockScorer`] instead of the CPU walk
//! ([`SearchOptions::scorer`]; the GPU, `gpu::Gpu`, feature `gpu`): given the block's subsets as
//! runs of lexicographic positions ([`SetRun`]), it returns their sums in the block's slot
//! order and in the walk's order of summation, and the same top-K and tie rule rank them.
//!
//! # Bound
//!
//! The work is subsets × frames × poses, each subset·frame counted as [`FRAME_POSES`] poses
//! more ([`WorkEstimate`]); a search refuses, before any work, more than [`SearchOptions::max_work`] (default [`DEFAULT_MAX_WORK`], a few minutes on
//! two cores), quoting the estimate.

use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicU8, Ordering::Relaxed};

use rayon::prelude::*;
use serde::Serialize;

use super::align::{Aligned, align_take};
use super::nearest::{PoseTable, reduce_lanes};
use super::posedb::PoseDb;
use crate::take::Take;
use crate::work::{Cancelled, Work};

#[cfg(target_arch = "x86_64")]
mod avx2;
mod combinatorics;
mod naive;
mod plan;
mod prune;
mod rank;
mod spread;
#[cfg(test)]
mod tests;
mod walk;

use combinatorics::*;
pub use combinatorics::{check_m, n_subsets, subsets};
pub use naive::score_subsets_naive;
use plan::*;
pub use prune::Prune;
use prune::*;
#[cfg(test)]
pub(crate) use rank::rank_blocks;
pub use rank::{Ranked, rank_subsets, rank_subsets_on, rank_subsets_with};
pub use spread::{pairwise_mean_distances, spread_of};
use walk::*;

/// Frames per tile (the unit of parallel work).
pub const TILE_FRAMES: usize = 32;
/// Tiles whose partial sums are held at once (fixed: the combination order never depends on
/// the thread count).
const WAVE_TILES: usize = 16;
/// Ranked subsets one block of the walk holds sums for (a subtree holding more is a block of
/// its own): each tile of a wave holds two f64 per subset, 16 MB at this size.
pub const BLOCK_NODES: usize = 1 << 16;

/// Default [`SearchOptions::max_work`]: 2·10¹² subset·frame·pose, about 2.5 minutes at the
/// 13 G/s measured on two cores (M = 20, m = 6, p = 1000).
pub const DEFAULT_MAX_WORK: u128 = 2_000_000_000_000;
/// Throughput assumed for the time in a refusal (subset·frame·pose per second, two cores).
pub const WORK_PER_S: f64 = 13e9;
/// What one subset costs on one frame beside its poses (the error of the chosen pose, the
/// sums, the walk's step), in poses: measured 29–35 ns a subset·frame against 0.56 ns a pose
/// (M = 39, m = 5 and 6, p = 10–160, two loaded cores). At a small p it is most of the work:
/// counted as poses alone, M = 39, m = 7 at p = 10 was estimated at 0.7 s and took 47 s.
pub const FRAME_POSES: u128 = 50;

/// How a subset's error on a frame is measured (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    #[default]
    AllMarkers,
    SubsetOnly,
}

/// A count in scientific notation (`3.26e6`), for work estimates.
pub fn sci(x: u128) -> String {
    if x < 100_000 { x.to_string() } else { format!("{:.3e}", x as f64) }
}

/// Errors of the search.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SearchError {
    #[error("m = {m} markers asked for, but the database has {candidates} candidate markers")]
    TooManyMarkers { m: usize, candidates: usize },
    #[error("m must be at least 1")]
    ZeroM,
    #[error("m = {m} of {candidates} candidate markers gives more than 2^64 subsets")]
    TooManySubsets { m: usize, candidates: usize },
    #[error(
        "the search would take {} subsets × {frames} test frames × ({poses} poses + {FRAME_POSES}) = {} subset·frame·pose (about {:.0} s on two cores), over the limit of {}: raise it with --max-work, or give fewer candidates, a smaller m, fewer test frames or a smaller p",
        sci(*subsets), sci(*work), *work as f64 / WORK_PER_S, sci(*max)
    )]
    TooMuchWork { subsets: u128, frames: usize, poses: usize, work: u128, max: u128 },
    #[error("the test take lacks the database's markers: {}", missing.join(", "))]
    LayoutMismatch { missing: Vec<String> },
    #[error("the test take has no frame with every candidate marker present ({skipped} skipped)")]
    NoCompleteFrames { skipped: usize },
    #[error("the pose database is empty")]
    EmptyDb,
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
    #[error("alignment: {0}")]
    Align(String),
    #[error("scoring the subsets on {device}: {cause}")]
    Device { device: String, cause: String },
}

/// `count` consecutive `m`-subsets of one block in lexicographic order, from position `first`;
/// their sums sit at `offset..offset + count` of the block's sums.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetRun {
    pub m: usize,
    pub first: u64,
    pub count: usize,
    pub offset: usize,
}

impl SetRun {
    /// The run's subsets of `big_m` candidates, `m` ascending marker indices each, flat.
    pub fn sets(&self, big_m: usize) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.count * self.m);
        let mut set = unrank(big_m, self.m, self.first as u128);
        for k in 0..self.count {
            out.extend_from_slice(&set);
            if k + 1 < self.count {
                next_combination(&mut set, big_m);
            }
        }
        out
    }
}

/// What scores a block of the walk in place of the CPU (the GPU, `gpu::Gpu`, feature `gpu`):
/// into the zeroed `sums[s]` and `sumsq[s]` of every slot of `runs`, the error and error² of
/// that subset summed over `frames` (frame-major `n × M`) in the CPU walk's order, so that the
/// same top-K and tie rule rank either's sums alike: per tile of [`TILE_FRAMES`] frames from
/// zero in frame order, the tiles' sums added in tile order.
pub trait BlockScorer: Sync + std::fmt::Debug {
    #[allow(clippy::too_many_arguments)]
    fn score_block(
        &self,
        table: &PoseTable,
        frames: &[[f32; 3]],
        runs: &[SetRun],
        criterion: Criterion,
        sums: &mut [f64],
        sumsq: &mut [f64],
        work: Work<'_>,
    ) -> Result<(), SearchError>;

    /// Where it runs, for reports ("GPU: `<adapter>`").
    fn label(&self) -> String;
}

/// Options of [`search`].
#[derive(Debug, Clone, Copy)]
pub struct SearchOptions {
    pub m: usize,
    pub criterion: Criterion,
    /// How many of the best subsets by error are re-ranked by spread.
    pub spread_top: usize,
    /// How many of the best subsets by error [`SearchResult::ranking`] keeps (at least one).
    pub keep: usize,
    /// Most work (subsets × frames × poses, [`WorkEstimate`]) a search starts.
    pub max_work: u128,
    /// What scores the blocks: `None` the CPU walk, else a [`BlockScorer`] (the GPU); the
    /// ranking is the same.
    pub scorer: Option<&'static dyn BlockScorer>,
}

impl SearchOptions {
    pub fn new(m: usize) -> SearchOptions {
        SearchOptions {
            m,
            criterion: Criterion::AllMarkers,
            spread_top: 50,
            keep: 1000,
            max_work: DEFAULT_MAX_WORK,
            scorer: None,
        }
    }
}

/// One subset's score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SubsetScore {
    /// Candidate indices (database order), ascending.
    pub markers: Vec<usize>,
    pub names: Vec<String>,
    /// Mean over frames of the per-marker error (mm).
    pub mean_mm: f64,
    /// Standard deviation over frames of the per-marker error (mm).
    pub std_mm: f64,
    /// Mean pairwise marker distance over the database poses (mm); 0 for one marker.
    pub spread_mm: f64,
}

/// The size of a search: subsets × frames × poses, the count of nearest-pose distance sums.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct WorkEstimate {
    /// Subsets ranked (summed over the sizes of one walk).
    pub subsets: u128,
    pub frames: usize,
    pub poses: usize,
    /// `subsets × frames × poses`, saturating.
    pub work: u128,
    /// `subsets × frames × (poses + FRAME_POSES)`, saturating: what the limit and the time
    /// count ([`FRAME_POSES`]).
    pub cost: u128,
}

impl WorkEstimate {
    /// The work of ranking every size in `ms` (each once) of `big_m` candidates.
    pub fn new(big_m: usize, ms: &[usize], frames: usize, poses: usize) -> WorkEstimate {
        let mut sizes = ms.to_vec();
        sizes.sort_unstable();
        sizes.dedup();
        let subsets = sizes.iter().fold(0u128, |a, &m| a.saturating_add(n_subsets(big_m, m)));
        let work = subsets.saturating_mul(frames as u128).saturating_mul(poses as u128);
        let cost = subsets
            .saturating_mul(frames as u128)
            .saturating_mul((poses as u128).saturating_add(FRAME_POSES));
        WorkEstimate { subsets, frames, poses, work, cost }
    }

    /// Refuses a cost of more than `max_work`, with the estimate.
    pub fn check(&self, max_work: u128) -> Result<(), SearchError> {
        if self.cost > max_work {
            return Err(SearchError::TooMuchWork {
                subsets: self.subsets,
                frames: self.frames,
                poses: self.poses,
                work: self.cost,
                max: max_work,
            });
        }
        Ok(())
    }

    /// Seconds of the cost at [`WORK_PER_S`].
    pub fn seconds(&self) -> f64 {
        self.cost as f64 / WORK_PER_S
    }
}

impl std::fmt::Display for WorkEstimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} subsets × {} frames × ({} poses + {FRAME_POSES}) = {} subset·frame·pose (about {:.1} s on two cores)",
            sci(self.subsets),
            self.frames,
            self.poses,
            sci(self.cost),
            self.seconds()
        )
    }
}

/// The outcome of [`search`].
#[derive(Debug, Clone, Serialize)]
pub struct SearchResult {
    pub m: usize,
    pub criterion: Criterion,
    /// The best [`SearchOptions::keep`] subsets, best (lowest mean error) first; ties in
    /// lexicographic subset order.
    pub ranking: Vec<SubsetScore>,
    /// The first `spread_top` subsets by error, re-ranked by spread, largest first.
    pub by_spread: Vec<SubsetScore>,
    /// How many subsets were ranked: C(M, m).
    pub subsets: u128,
    /// The work of the walk this size was ranked in.
    pub work: WorkEstimate,
    pub frames_used: usize,
    /// Test frames without a wrist frame or lacking a candidate marker.
    pub frames_skipped: usize,
}

/// A test take aligned like the database (its alignment markers, its candidates in its
/// order); the take must hold every candidate marker.
pub fn align_like_db(db: &PoseDb, take: &Take) -> Result<Aligned, SearchError> {
    let names = db.markers();
    let missing: Vec<String> = db
        .header
        .layout
        .align
        .iter()
        .chain(names)
        .filter(|n| take.marker_index(n).is_none())
        .cloned()
        .collect();
    if !missing.is_empty() {
        return Err(SearchError::LayoutMismatch { missing });
    }
    align_take(take, &db.header.layout.align, names).map_err(|e| SearchError::Align(e.to_string()))
}

/// Complete test frames as frame-major `n × M` rows, and how many were skipped.
pub fn complete_frames(test: &Aligned) -> (Vec<[f32; 3]>, usize) {
    let mut rows = Vec::new();
    let mut skipped = 0;
    for f in 0..test.n_frames() {
        if test.is_complete(f) {
            rows.extend_from_slice(test.frame(f).0);
        } else {
            skipped += 1;
        }
    }
    (rows, skipped)
}

/// Complete test frames (every candidate present) and the others, counted without copying.
pub fn count_complete(test: &Aligned) -> (usize, usize) {
    let used = (0..test.n_frames()).filter(|&f| test.is_complete(f)).count();
    (used, test.n_frames() - used)
}

/// The work [`search_many`] would do for the sizes `ms` on `test`, checked like the search
/// checks it (sizes, layout, complete frames) but not against the limit; nothing is allocated
/// beyond the count.
pub fn estimate(db: &PoseDb, test: &Aligned, ms: &[usize]) -> Result<WorkEstimate, SearchError> {
    let big_m = db.n_markers();
    if db.p() == 0 {
        return Err(SearchError::EmptyDb);
    }
    for &m in ms {
        check_m(big_m, m)?;
    }
    if test.markers != db.markers() {
        let missing = db.markers().iter().filter(|n| !test.markers.contains(n)).cloned().collect();
        return Err(SearchError::LayoutMismatch { missing });
    }
    let (n, skipped) = count_complete(test);
    if n == 0 {
        return Err(SearchError::NoCompleteFrames { skipped });
    }
    Ok(WorkEstimate::new(big_m, ms, n, db.p()))
}

/// Ranks every m-subset of the database's candidates on the aligned test take (see the module
/// docs). `test` must have the database's candidates in the database's order
/// ([`align_like_db`]).
pub fn search(
    db: &PoseDb,
    test: &Aligned,
    opts: &SearchOptions,
    work: Work<'_>,
) -> Result<SearchResult, SearchError> {
    let mut r = search_many(db, test, &[opts.m], opts, work)?;
    Ok(r.remove(0))
}

/// [`search`] for every size in `ms` in one walk (the per-frame distance tables and the prefix
/// sums shared), one result per entry of `ms`, each as [`search`] gives it with `m` in place
/// of `opts.m` (which is not used). The work limit applies to the whole walk.
pub fn search_many(
    db: &PoseDb,
    test: &Aligned,
    ms: &[usize],
    opts: &SearchOptions,
    work: Work<'_>,
) -> Result<Vec<SearchResult>, SearchError> {
    let est = estimate(db, test, ms)?;
    est.check(opts.max_work)?;
    let big_m = db.n_markers();
    let (rows, skipped) = complete_frames(test);
    let n = rows.len() / big_m;
    let table = PoseTable::new(db);
    let k = opts.keep.max(opts.spread_top).max(1);
    let lists = rank_subsets_on(&table, &rows, ms, opts.criterion, k, opts.scorer, work)?;
    let pd = pairwise_mean_distances(db);
    Ok(ms
        .iter()
        .zip(lists)
        .map(|(&m, list)| {
            let ranking: Vec<SubsetScore> = list
                .into_iter()
                .map(|r| SubsetScore {
                    names: r.markers.iter().map(|&j| db.markers()[j].clone()).collect(),
                    spread_mm: spread_of(&pd, big_m, &r.markers),
                    markers: r.markers,
                    mean_mm: r.mean_mm,
                    std_mm: r.std_mm,
                })
                .collect();
            let mut by_spread: Vec<SubsetScore> = ranking.iter().take(opts.spread_top).cloned().collect();
            // stable sort: ties keep the order by error
            by_spread.sort_by(|a, b| b.spread_mm.total_cmp(&a.spread_mm));
            let mut ranking = ranking;
            ranking.truncate(opts.keep.max(1));
            SearchResult {
                m,
                criterion: opts.criterion,
                ranking,
                by_spread,
                subsets: n_subsets(big_m, m),
                work: est,
                frames_used: n,
                frames_skipped: skipped,
            }
        })
        .collect())
}

/// Mean and standard deviation (mm) of the per-frame error of one given marker set on the
/// complete frames `rows` (`n × M`), nearest pose by the set's ED.
pub fn evaluate_set(table: &PoseTable, rows: &[[f32; 3]], set: &[usize], criterion: Criterion) -> (f64, f64) {
    let big_m = table.m;
    let n = rows.len() / big_m;
    let all: Vec<usize> = (0..big_m).collect();
    let parts: Vec<(f64, f64)> = (0..n.div_ceil(TILE_FRAMES))
        .into_par_iter()
        .map(|tile| {
            let mut scratch = Vec::new();
            let mut pts = Vec::with_capacity(set.len());
            let (mut s, mut s2) = (0.0, 0.0);
            for f in tile * TILE_FRAMES..((tile + 1) * TILE_FRAMES).min(n) {
                let q = &rows[f * big_m..(f + 1) * big_m];
                pts.clear();
                pts.extend(set.iter().map(|&j| q[j]));
                let (i, v) = table.nearest(set, &pts, &mut scratch);
                let err = match criterion {
                    Criterion::SubsetOnly => v as f64 / set.len() as f64,
                    Criterion::AllMarkers => {
                        // error of pose i only: distances of all markers
                        let mut e = 0.0f32;
                        for &j in &all {
                            let pj = [table.axis(j, 0)[i], table.axis(j, 1)[i], table.axis(j, 2)[i]];
                            let d = [q[j][0] - pj[0], q[j][1] - pj[1], q[j][2] - pj[2]];
                            e += (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                        }
                        (e / big_m as f32) as f64
                    }
                };
                s += err;
                s2 += err * err;
            }
            (s, s2)
        })
        .collect();
    let (s, s2) = parts.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    let mean = s / n as f64;
    (mean, (s2 / n as f64 - mean * mean).max(0.0).sqrt())
}
