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

/// Argmin of `a + b` without storing the sum (the leaf of the subset walk).
#[inline(always)]
fn argmin_sum(a: &[f32], b: &[f32]) -> (u32, f32) {
    let mut best = [f32::INFINITY; 8];
    let mut bi = [0u32; 8];
    let mut idx: [u32; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
    for (ca, cb) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            let v = ca[l] + cb[l];
            let lt = v < best[l];
            best[l] = if lt { v } else { best[l] };
            bi[l] = if lt { idx[l] } else { bi[l] };
            idx[l] += 8;
        }
    }
    reduce_lanes(best, bi)
}

/// `out = a + b` and its argmin (an inner node of the walk that is ranked itself); the same
/// sums and first minimum as [`argmin_sum`].
#[inline(always)]
fn add_argmin(out: &mut [f32], a: &[f32], b: &[f32]) -> (u32, f32) {
    let mut best = [f32::INFINITY; 8];
    let mut bi = [0u32; 8];
    let mut idx: [u32; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
    for ((o, ca), cb) in out.chunks_exact_mut(8).zip(a.chunks_exact(8)).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            let v = ca[l] + cb[l];
            o[l] = v;
            let lt = v < best[l];
            best[l] = if lt { v } else { best[l] };
            bi[l] = if lt { idx[l] } else { bi[l] };
            idx[l] += 8;
        }
    }
    reduce_lanes(best, bi)
}

#[inline(always)]
fn add_into(out: &mut [f32], a: &[f32], b: &[f32]) {
    for ((o, x), y) in out.chunks_exact_mut(8).zip(a.chunks_exact(8)).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            o[l] = x[l] + y[l];
        }
    }
}

/// Number of m-subsets of M (the binomial), saturating at `u128::MAX`.
pub fn n_subsets(big_m: usize, m: usize) -> u128 {
    if m > big_m {
        return 0;
    }
    let m = m.min(big_m - m);
    let mut c: u128 = 1;
    for i in 0..m {
        // C(M, i + 1) = C(M, i) (M − i) / (i + 1), exact at every step
        match c.checked_mul((big_m - i) as u128) {
            Some(x) => c = x / (i + 1) as u128,
            None => return u128::MAX,
        }
    }
    c
}

/// Checks a subset size against `big_m` candidates: 1 ≤ m ≤ M and fewer than 2⁶⁴ subsets;
/// returns their number. The work bound is [`WorkEstimate::check`].
pub fn check_m(big_m: usize, m: usize) -> Result<u128, SearchError> {
    if m == 0 {
        return Err(SearchError::ZeroM);
    }
    if m > big_m {
        return Err(SearchError::TooManyMarkers { m, candidates: big_m });
    }
    let subsets = n_subsets(big_m, m);
    if subsets > u64::MAX as u128 {
        return Err(SearchError::TooManySubsets { m, candidates: big_m });
    }
    Ok(subsets)
}

/// Every m-subset of `0..big_m` in lexicographic order (the walk's order), materialised: for
/// the reference loop [`score_subsets_naive`] and tests, never the search.
pub fn subsets(big_m: usize, m: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    if m == 0 || m > big_m {
        return out;
    }
    let mut c: Vec<usize> = (0..m).collect();
    loop {
        out.push(c.clone());
        if !next_combination(&mut c, big_m) {
            return out;
        }
    }
}

/// Steps `c` to the next `c.len()`-subset of `0..big_m` in lexicographic order; `false` (and
/// `c` unchanged) after the last.
fn next_combination(c: &mut [usize], big_m: usize) -> bool {
    let m = c.len();
    let Some(i) = (0..m).rev().find(|&i| c[i] < big_m - m + i) else { return false };
    c[i] += 1;
    for k in i + 1..m {
        c[k] = c[k - 1] + 1;
    }
    true
}

/// The m-subset of `0..big_m` at lexicographic position `rank` (from 0); `rank` must be below
/// C(big_m, m).
fn unrank(big_m: usize, m: usize, mut rank: u128) -> Vec<usize> {
    let mut c = Vec::with_capacity(m);
    let mut x = 0;
    for i in 0..m {
        // the subsets whose next marker is x, then x + 1, ...: skip whole runs
        loop {
            let run = n_subsets(big_m - x - 1, m - i - 1);
            if rank < run {
                break;
            }
            rank -= run;
            x += 1;
        }
        c.push(x);
        x += 1;
    }
    c
}

/// One walk over the subset tree: the ranked depths `eval` (sizes) up to `hi`, cut into blocks
/// of subtrees rooted at depth `l`.
#[derive(Debug, Clone)]
struct Pass {
    big_m: usize,
    hi: usize,
    l: usize,
    /// `eval[d]`: subsets of size d are ranked (len hi + 1).
    eval: Vec<bool>,
    /// `next_eval[d]`: the smallest ranked size ≥ d (len hi + 1).
    next_eval: Vec<usize>,
    /// `1 / d` per depth, as the subset-only error divides.
    inv: Vec<f64>,
    /// Most ranked subsets per block ([`BLOCK_NODES`]; smaller in tests).
    block: usize,
    /// Which nodes drop poses that cannot win below them.
    pruning: Pruning,
}

impl Pass {
    fn new(big_m: usize, depths: &[usize], l: usize, block: usize) -> Pass {
        let hi = *depths.last().expect("at least one size");
        let mut eval = vec![false; hi + 1];
        depths.iter().for_each(|&d| eval[d] = true);
        let mut next_eval = vec![hi; hi + 1];
        for d in (0..hi).rev() {
            next_eval[d] = if eval[d] { d } else { next_eval[d + 1] };
        }
        let inv = (0..=hi).map(|d| 1.0 / d.max(1) as f64).collect();
        let pruning = Pruning::new(big_m, hi, &eval);
        Pass { big_m, hi, l, eval, next_eval, inv, block, pruning }
    }

    /// Ranked subsets in the subtree of a depth-`l` root whose last marker is `last` (the root
    /// itself included when ranked).
    fn subtree_nodes(&self, last: Option<usize>) -> u128 {
        let rest = last.map_or(self.big_m, |c| self.big_m - 1 - c);
        (self.l.max(1)..=self.hi)
            .filter(|&d| self.eval[d])
            .fold(0u128, |a, d| a.saturating_add(n_subsets(rest, d - self.l)))
    }
}

/// The passes that rank the sorted, distinct sizes `depths`: the shallowest root depth whose
/// first (largest) subtree fits a block; sizes above the roots go to a pass of their own.
fn plan(big_m: usize, depths: &[usize], block: usize) -> Vec<Pass> {
    let hi = *depths.last().expect("at least one size");
    let mut l = hi - 1;
    for cand in 0..hi {
        let p = Pass::new(big_m, depths, cand, block);
        if p.subtree_nodes(cand.checked_sub(1)) <= block as u128 {
            l = cand;
            break;
        }
    }
    let split = depths.partition_point(|&d| d < l);
    let mut out = if split > 0 { plan(big_m, &depths[..split], block) } else { Vec::new() };
    out.push(Pass::new(big_m, &depths[split..], l, block));
    out
}

/// Consecutive depth-`l` roots (lexicographic) and where each ranked size's sums start.
#[derive(Debug, Clone)]
struct Block {
    /// `l` markers per root, flat.
    roots: Vec<usize>,
    n_roots: usize,
    /// Start of each depth's slots in the block's sums (len hi + 1).
    offset: Vec<usize>,
    /// Ranked subsets of each depth (len hi + 1).
    count: Vec<usize>,
    nodes: usize,
}

/// The roots of a pass in lexicographic order, cut into blocks.
struct Blocks<'a> {
    pass: &'a Pass,
    /// The next root, `None` when done.
    next: Option<Vec<usize>>,
}

impl<'a> Blocks<'a> {
    fn new(pass: &'a Pass) -> Blocks<'a> {
        let first = (pass.l <= pass.big_m).then(|| (0..pass.l).collect());
        Blocks { pass, next: first }
    }

    fn advance(&mut self) {
        let Some(c) = self.next.as_mut() else { return };
        if !next_combination(c, self.pass.big_m) {
            self.next = None;
        }
    }
}

impl Iterator for Blocks<'_> {
    type Item = Block;

    fn next(&mut self) -> Option<Block> {
        let pass = self.pass;
        let mut count = vec![0usize; pass.hi + 1];
        let mut roots = Vec::new();
        let (mut n_roots, mut nodes) = (0, 0usize);
        while let Some(root) = &self.next {
            let last = root.last().copied();
            let here = pass.subtree_nodes(last) as usize;
            if here > 0 && n_roots > 0 && nodes + here > pass.block {
                break;
            }
            if here > 0 {
                let rest = last.map_or(pass.big_m, |c| pass.big_m - 1 - c);
                for d in pass.l.max(1)..=pass.hi {
                    if pass.eval[d] {
                        count[d] += n_subsets(rest, d - pass.l) as usize;
                    }
                }
                roots.extend_from_slice(root);
                n_roots += 1;
                nodes += here;
            }
            self.advance();
            if pass.l == 0 {
                self.next = None;
            }
        }
        if n_roots == 0 {
            return None;
        }
        let mut offset = vec![0usize; pass.hi + 1];
        let mut at = 0;
        for d in 0..=pass.hi {
            offset[d] = at;
            at += count[d];
        }
        Some(Block { roots, n_roots, offset, count, nodes })
    }
}

/// The largest completion size k a node's check looks at: a node with a ranked size more than
/// this below it does not prune (its bound would be loose and its table large).
const PRUNE_K: usize = 7;
/// A node prunes when its subtree visits at least this many times the nodes the check and
/// the copy of its candidate rows cost (per surviving pose, both).
const PRUNE_PAYOFF: u128 = 4;
/// Relative margin of the pruning test over the largest distance of the frame times the
/// depth: far above f32 rounding of the sums (about 1e-6), far below any distance that matters.
const PRUNE_MARGIN: f32 = 4e-5;

/// Frames a tile times pruned and as many plain, alternating, before it keeps the faster
/// ([`Prune::Measured`]).
const PROBE_FRAMES: usize = 3;
/// A pass's decision on pruning, shared by its blocks' tiles.
const UNDECIDED: u8 = 0;
const PRUNE_ON: u8 = 1;
const PRUNE_OFF: u8 = 2;

/// [`Prune::Measured`]'s decision after `probed` frames, pruned and plain alternating, whose
/// fastest took `fastest` = [pruned, plain] ns: `Some(prune)`, or `None` to time more.
/// Pruning, the safe side (plain can cost 10× at large m, pruning 1.3× at m = 3), is taken as
/// soon as a pair shows it clearly faster; plain only on the fastest of [`PROBE_FRAMES`] each,
/// so that a frame preempted midway does not turn pruning off.
fn probe_decision(fastest: [u64; 2], probed: usize) -> Option<bool> {
    let [on, off] = fastest;
    let pair = probed.is_multiple_of(2);
    if pair && on.saturating_mul(3) < off.saturating_mul(2) {
        return Some(true);
    }
    (probed >= 2 * PROBE_FRAMES).then_some(on <= off)
}

/// Whether the CPU walk drops poses that cannot win ([`rank_subsets_with`]). The ranking is
/// the same bit for bit in each case; only the time differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prune {
    /// Every pose scored at every node.
    Off,
    /// Pruning where the walk's shape says it may pay, kept on only where it is faster: the
    /// first tiles of a pass time up to three frames each way, and the pass keeps
    /// the faster (the search's default: at m = 3 on real hands pruning saves less than its
    /// bounds cost, at m = 6 it is several times faster).
    Measured,
    /// Pruning wherever the walk's shape says it may pay (the tests' check of the pruning).
    Always,
}

/// Which completions a node of the walk checks its poses against: `ks[nd][s]` for a node of
/// depth `nd` whose markers after it are `s..M`, the sizes `d' − nd` of the ranked depths `d'`
/// below it (empty: the node does not prune).
#[derive(Debug, Clone)]
struct Pruning {
    ks: Vec<Vec<Vec<usize>>>,
    /// The largest k of any node (0: no node prunes, no bounds are prepared).
    kmax: usize,
}

impl Pruning {
    fn off(big_m: usize, hi: usize) -> Pruning {
        Pruning { ks: vec![vec![Vec::new(); big_m + 1]; hi + 1], kmax: 0 }
    }

    fn new(big_m: usize, hi: usize, eval: &[bool]) -> Pruning {
        let mut p = Pruning::off(big_m, hi);
        for nd in 1..hi {
            for s in 1..=big_m {
                let r = big_m - s;
                let ks: Vec<usize> =
                    (nd + 1..=hi).filter(|&d| eval[d] && d - nd <= r).map(|d| d - nd).collect();
                if ks.is_empty() || ks.iter().any(|&k| k > PRUNE_K) {
                    continue;
                }
                // nodes the subtree visits per pose against the check and the rows' copy
                let below = (1..=hi - nd).fold(0u128, |a, k| a.saturating_add(n_subsets(r, k)));
                if below >= PRUNE_PAYOFF * (r + ks.len() + 2) as u128 {
                    p.kmax = p.kmax.max(*ks.iter().max().expect("not empty"));
                    p.ks[nd][s] = ks;
                }
            }
        }
        p
    }
}

/// The poses a subtree still scores: a compacted copy of the distance rows of markers
/// `first..M` for the poses `idx` (ascending, so the first minimum stays the first), padded
/// with +∞ to a multiple of 8 when under [`ROWS_MIN_POSES`] poses, else of 16.
struct Tab {
    n: usize,
    np: usize,
    first: usize,
    /// Position of the reference pose (never dropped).
    jpos: usize,
    idx: Vec<u32>,
    /// The all-marker error of each pose (its mean distance, mm), when that is the criterion.
    err: Vec<f64>,
    rows: Vec<f32>,
}

impl Tab {
    #[inline(always)]
    fn row(&self, t: usize) -> &[f32] {
        let at = (t - self.first) * self.np;
        &self.rows[at..at + self.np]
    }
}

/// Per-thread scratch of the subset walk for one frame.
struct Walk {
    /// `tabs[0]`: every pose (its rows are `D[j][pose]`, M × pp); `tabs[d]`: the poses a
    /// depth-d node kept for its subtree.
    tabs: Vec<Tab>,
    /// The table each depth's node sums in (`tab_at[d] ≤ d`).
    tab_at: Vec<usize>,
    /// All-marker error per pose (mean over M), pp.
    e: Vec<f32>,
    /// Prefix sums, levels 0..hi-1, each pp (level 0 is zeros), in the table of their depth.
    levels: Vec<f32>,
    /// `bounds[(s · kmax + k − 1) · pp + pose]`: the sum of the k smallest of
    /// `D[t][pose] − D[t][ref]` over the markers `t ≥ s`, for the frame's reference pose.
    bounds: Vec<f32>,
    /// The frame's margin of the pruning test (mm).
    margin: f32,
    /// Positions a node keeps (scratch).
    keep: Vec<u32>,
    /// The current subset.
    c: Vec<usize>,
    /// Next slot per depth.
    slot: Vec<usize>,
    /// Poses dropped for a subtree, summed over the nodes (the tests' evidence of pruning).
    dropped: u64,
    /// Whether this frame's nodes prune ([`Prune::Measured`]: the first tiles of a pass time
    /// frames both ways and the pass keeps the faster; the scores are the same either way).
    on: bool,
}

impl Walk {
    fn new(big_m: usize, pp: usize, hi: usize, kmax: usize) -> Walk {
        let tab = |d: usize| Tab {
            n: if d == 0 { pp } else { 0 },
            np: pp,
            first: 0,
            jpos: 0,
            idx: if d == 0 { (0..pp as u32).collect() } else { vec![0; pp] },
            err: vec![0.0; pp],
            rows: vec![0.0; big_m * pp],
        };
        // only the depths that prune hold a table of their own
        let n_tabs = if kmax > 0 { hi.max(1) } else { 1 };
        Walk {
            tabs: (0..n_tabs).map(tab).collect(),
            tab_at: vec![0; hi.max(1)],
            e: vec![0.0; pp],
            levels: vec![0.0; hi.max(1) * pp],
            bounds: vec![0.0; if kmax > 0 { big_m * kmax * pp } else { 0 }],
            margin: 0.0,
            keep: vec![0; pp],
            c: vec![0; hi],
            slot: vec![0; hi + 1],
            dropped: 0,
            on: kmax > 0,
        }
    }

    /// The frame's reference pose (the nearest by all markers), the bounds against it and the
    /// margin; `tabs[0].n` = p real poses.
    #[inline(always)]
    fn prepare_bounds(&mut self, p: usize, pp: usize, big_m: usize, kmax: usize, hi: usize) {
        let (js, _) = reduce_first_min(&self.e[..p]);
        self.tabs[0].jpos = js;
        self.tabs[0].n = p;
        let d = &self.tabs[0].rows;
        let mut dmax = 0.0f32;
        for j in 0..big_m {
            dmax = d[j * pp..j * pp + p].iter().fold(dmax, |a, &x| a.max(x));
        }
        self.margin = PRUNE_MARGIN * hi as f32 * dmax;
        // the k smallest kept in registers: one instance per k (over a run-time k they live
        // in memory, and the bounds cost as much as the walk at m = 3)
        match kmax {
            1 => self.bounds_k::<1>(pp, big_m, js),
            2 => self.bounds_k::<2>(pp, big_m, js),
            3 => self.bounds_k::<3>(pp, big_m, js),
            4 => self.bounds_k::<4>(pp, big_m, js),
            5 => self.bounds_k::<5>(pp, big_m, js),
            6 => self.bounds_k::<6>(pp, big_m, js),
            _ => self.bounds_k::<PRUNE_K>(pp, big_m, js),
        }
    }

    /// The bounds of [`Walk::prepare_bounds`] for `K` = the largest k, against pose `js`.
    #[inline(always)]
    fn bounds_k<const K: usize>(&mut self, pp: usize, big_m: usize, js: usize) {
        let d = &self.tabs[0].rows;
        for ch in (0..pp).step_by(8) {
            let mut best = [[f32::INFINITY; 8]; K];
            for t in (0..big_m).rev() {
                let row = &d[t * pp..(t + 1) * pp];
                let r = row[js];
                let mut x: [f32; 8] = std::array::from_fn(|l| row[ch + l] - r);
                // insertion into the sorted k smallest, lane-wise (no NaN: plain compares)
                for b in best.iter_mut() {
                    for l in 0..8 {
                        let (lo, hi) = if b[l] < x[l] { (b[l], x[l]) } else { (x[l], b[l]) };
                        b[l] = lo;
                        x[l] = hi;
                    }
                }
                let mut acc = [0.0f32; 8];
                for (k, b) in best.iter().enumerate() {
                    let at = (t * K + k) * pp + ch;
                    for l in 0..8 {
                        acc[l] += b[l];
                    }
                    self.bounds[at..at + 8].copy_from_slice(&acc);
                }
            }
        }
    }

    /// After a depth-`nd` node summed `levels[nd]` in its parent's table: drops the poses that
    /// lose to the reference pose on every completion of the ranked sizes below (markers
    /// `s..M`), into a table of its own when that leaves few enough.
    #[inline(always)]
    fn prune<const AVX2: bool>(&mut self, nd: usize, s: usize, p: &Pruning, pp: usize, big_m: usize) {
        let from = self.tab_at[nd - 1];
        self.tab_at[nd] = from;
        let ks = &p.ks[nd][s];
        if ks.is_empty() || !self.on {
            return;
        }
        let kmax = p.kmax;
        let (lo, up) = self.tabs.split_at_mut(nd);
        let t = &lo[from];
        let sums = &mut self.levels[nd * pp..(nd + 1) * pp];
        let sj = sums[t.jpos];
        // the bound rows of the node's completion sizes
        let mut at = [0usize; PRUNE_K];
        ks.iter().zip(&mut at).for_each(|(&k, a)| *a = (s * kmax + k - 1) * pp);
        let at = &at[..ks.len()];
        let check =
            Check { sums, sj, idx: &t.idx, n: t.n, bounds: &self.bounds, at, pp, margin: self.margin };
        let kept = keep_poses::<AVX2>(&check, &mut self.keep);
        // the reference pose stays (its bound against itself is 0)
        debug_assert!(kept > 0);
        self.dropped += (t.n - kept) as u64;
        // a copy that saves little costs more than it gains
        if kept * 8 > t.n * 7 {
            return;
        }
        let to = &mut up[0];
        // short rows run the 8-lane leaves; longer ones take blocks of 16
        let np = if kept < ROWS_MIN_POSES { kept.div_ceil(8) * 8 } else { kept.div_ceil(16) * 16 };
        to.n = kept;
        to.np = np;
        to.first = s;
        to.jpos = self.keep[..kept].partition_point(|&q| (q as usize) < t.jpos);
        // SAFETY (the gathers): `keep_poses` wrote ascending positions.
        unsafe {
            gather(&t.idx, &self.keep, kept, &mut to.idx);
            gather(&t.err, &self.keep, kept, &mut to.err);
        }
        gather_in_place(sums, &self.keep, kept);
        sums[kept..np].iter_mut().for_each(|x| *x = f32::INFINITY);
        for j in s..big_m {
            let dst = &mut to.rows[(j - s) * np..(j - s + 1) * np];
            // SAFETY: as above.
            unsafe { gather(t.row(j), &self.keep, kept, dst) };
            dst[kept..].iter_mut().for_each(|x| *x = f32::INFINITY);
        }
        self.tab_at[nd] = nd;
    }
}

/// One node's check of its poses ([`keep_poses`]): pose `idx[q]` (position `q < n`) loses
/// when `sums[q] − sj + bounds[a + idx[q]] > margin` for every bound row `a` of `at` (each
/// `pp` long).
struct Check<'a> {
    sums: &'a [f32],
    sj: f32,
    idx: &'a [u32],
    n: usize,
    bounds: &'a [f32],
    at: &'a [usize],
    pp: usize,
    margin: f32,
}

/// The positions of [`Check`]'s poses that can still win, into `keep` (ascending), and their
/// count. Branch-free: whether a pose is kept is a coin toss the branch predictor loses.
#[inline(always)]
fn keep_poses<const AVX2: bool>(c: &Check<'_>, keep: &mut [u32]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: AVX2 = true only inside `walk_block_avx2`, reached after feature detection.
        return unsafe { avx2::keep_poses(c, keep) };
    }
    let Check { sums, sj, idx, n, bounds, at, margin, .. } = *c;
    let mut kept = 0;
    for q in 0..n {
        let base = sums[q] - sj;
        let pose = idx[q] as usize;
        let mut loses = true;
        for &a in at {
            loses &= base + bounds[a + pose] > margin;
        }
        keep[kept] = q as u32;
        kept += usize::from(!loses);
    }
    kept
}

/// `dst[k] = src[keep[k]]` for `k < kept`.
///
/// # Safety
/// `keep[..kept]` ascends (so its last position bounds every read, which is checked). Plain loads: with AVX2 gathers
/// the big case took 5 % longer (gathers are slow on CPUs with the gather-data-sampling
/// fix), while for the checks' bounds, eight per gather beside a compare, they pay.
#[inline(always)]
unsafe fn gather<T: Copy>(src: &[T], keep: &[u32], kept: usize, dst: &mut [T]) {
    let keep = &keep[..kept];
    debug_assert!(keep.is_sorted());
    assert!(keep.last().is_none_or(|&q| (q as usize) < src.len()) && dst.len() >= kept);
    for (k, &q) in keep.iter().enumerate() {
        // SAFETY: k < kept ≤ dst.len(), and q ≤ the last position (`keep` ascends, the
        // caller's promise) < src.len() (asserted).
        unsafe { *dst.get_unchecked_mut(k) = *src.get_unchecked(q as usize) };
    }
}

/// [`gather`] of `v` into its own front (`keep` ascending: each value is read before it is
/// overwritten).
#[inline(always)]
fn gather_in_place(v: &mut [f32], keep: &[u32], kept: usize) {
    for k in 0..kept {
        v[k] = v[keep[k] as usize];
    }
}

/// Index and value of the first minimum (scalar; `v` not empty).
#[inline(always)]
fn reduce_first_min(v: &[f32]) -> (usize, f32) {
    v.iter().enumerate().fold((0, f32::INFINITY), |m, (i, &x)| if x < m.1 { (i, x) } else { m })
}

/// Where one frame's scores go: slot → error and error².
struct Sink<'a> {
    criterion: Criterion,
    /// Per slot: the sum of errors and of their squares.
    sums: &'a mut [[f64; 2]],
}

/// Scores one frame `q` for every ranked subset of `block` into `sink` (slots in walk order).
///
/// A node that prunes ([`Pruning`]) keeps for its subtree only the poses that can still be
/// the nearest: pose i is dropped when, against the frame's reference pose r (the nearest by
/// all markers), `S_i − S_r + (sum of the k smallest of D_t(i) − D_t(r) over the markers
/// left)` exceeds the margin for every ranked completion size k: then i's sum is above r's on
/// every completion, so i is never the first minimum. The kept poses' sums are the same f32
/// operations in the same order, so every argmin, tie and score is the plain walk's.
#[inline(always)]
fn walk_block<const AVX2: bool>(
    w: &mut Walk,
    t: &PoseTable,
    pass: &Pass,
    block: &Block,
    sink: &mut Sink<'_>,
    q: &[[f32; 3]],
) {
    let (pp, big_m, l, hi) = (t.pp, t.m, pass.l, pass.hi);
    let kmax = if w.on { pass.pruning.kmax } else { 0 };
    {
        let d = &mut w.tabs[0].rows;
        for (j, &qj) in q.iter().enumerate().take(big_m) {
            t.set_dist(j, qj, &mut d[j * pp..(j + 1) * pp]);
        }
    }
    if sink.criterion == Criterion::AllMarkers || kmax > 0 {
        w.e.iter_mut().for_each(|x| *x = 0.0);
        for j in 0..big_m {
            for (e, d) in w.e.iter_mut().zip(&w.tabs[0].rows[j * pp..(j + 1) * pp]) {
                *e += d;
            }
        }
        let inv = 1.0 / big_m as f32;
        w.e.iter_mut().for_each(|x| *x *= inv);
        w.tabs[0].err.iter_mut().zip(&w.e).for_each(|(a, &e)| *a = e as f64);
    }
    if kmax > 0 {
        w.prepare_bounds(t.p, pp, big_m, kmax, hi);
    }
    w.levels[..pp].iter_mut().for_each(|x| *x = 0.0);
    w.tab_at[0] = 0;
    w.slot.copy_from_slice(&block.offset);
    macro_rules! record {
        ($depth:expr, $tab:expr, $i:expr, $v:expr) => {{
            let err = match sink.criterion {
                Criterion::AllMarkers => $tab.err[$i as usize],
                Criterion::SubsetOnly => $v as f64 * pass.inv[$depth],
            };
            let s = w.slot[$depth];
            let a = &mut sink.sums[s];
            a[0] += err;
            a[1] += err * err;
            w.slot[$depth] = s + 1;
        }};
    }
    // the leaves `from..to` of one parent (sums `prev` in `tab`): a tab's rows are
    // consecutive, so up to four leaves at a time share the parent's sums
    macro_rules! leaf_run {
        ($depth:expr, $tab:expr, $prev:expr, $np:expr, $from:expr, $to:expr) => {{
            let (tab, prev, np, to) = ($tab, $prev, $np, $to);
            let mut jj = $from;
            while jj < to {
                let rows = &tab.rows[(jj - tab.first) * np..];
                let r = (to - jj).min(4);
                match r {
                    4 => leaves::<AVX2, 4>(prev, rows, np)
                        .into_iter()
                        .for_each(|(i, v)| record!($depth, tab, i, v)),
                    3 => leaves::<AVX2, 3>(prev, rows, np)
                        .into_iter()
                        .for_each(|(i, v)| record!($depth, tab, i, v)),
                    2 => leaves::<AVX2, 2>(prev, rows, np)
                        .into_iter()
                        .for_each(|(i, v)| record!($depth, tab, i, v)),
                    _ => {
                        let (i, v) = leaf::<AVX2>(prev, tab.row(jj));
                        record!($depth, tab, i, v);
                    }
                }
                jj += r;
            }
        }};
    }
    // whether the nodes above the leaves never prune (always, by `Pruning::new`'s payoff;
    // checked, as the bottom loop skips their check)
    let bottom = hi >= 2 && (!w.on || pass.pruning.ks[hi - 1].iter().all(Vec::is_empty));
    for r in 0..block.n_roots {
        let root = &block.roots[r * l..(r + 1) * l];
        // level sums rebuilt only from the first position that differs from the last root
        let from = if r == 0 {
            0
        } else {
            let prev = &block.roots[(r - 1) * l..r * l];
            prev.iter().zip(root).position(|(a, b)| a != b).unwrap_or(l)
        };
        for k in from..l {
            let tab = &w.tabs[w.tab_at[k]];
            let np = tab.np;
            let (lo, up) = w.levels.split_at_mut((k + 1) * pp);
            let (out, a, b) = (&mut up[..np], &lo[k * pp..k * pp + np], tab.row(root[k]));
            if k + 1 == l && pass.eval[l] {
                let (i, v) = node_add_argmin::<AVX2>(out, a, b);
                record!(l, tab, i, v);
            } else {
                node_add::<AVX2>(out, a, b);
            }
            let nd = k + 1;
            if nd < hi {
                w.prune::<AVX2>(nd, root[k] + 1, &pass.pruning, pp, big_m);
            }
        }
        w.c[..l].copy_from_slice(root);
        // iterative depth-first walk below the root: a child is visited only when a ranked
        // size is still reachable with the markers after it
        let (mut d, mut j) = (l, root.last().map_or(0, |&x| x + 1));
        loop {
            let nd = d + 1;
            let end = big_m.saturating_sub(pass.next_eval[nd] - nd);
            if j >= end {
                if d == l {
                    break;
                }
                d -= 1;
                j = w.c[d] + 1;
                continue;
            }
            let tab = &w.tabs[w.tab_at[d]];
            let np = tab.np;
            let prev = &w.levels[d * pp..d * pp + np];
            if nd == hi {
                leaf_run!(nd, tab, prev, np, j, end);
                j = end;
                continue;
            }
            if nd + 1 == hi && bottom {
                // the last two levels in one loop (their nodes never prune): each child j
                // of this node, then its leaves j+1..M
                w.tab_at[nd] = w.tab_at[d];
                for jc in j..end {
                    let (lo, up) = w.levels.split_at_mut(nd * pp);
                    let (out, a, b) = (&mut up[..np], &lo[d * pp..d * pp + np], tab.row(jc));
                    if jc + 1 >= big_m {
                        // no leaf below: a ranked node of the walk's last marker
                        let (i, v) = leaf::<AVX2>(a, b);
                        record!(nd, tab, i, v);
                        continue;
                    }
                    if pass.eval[nd] {
                        let (i, v) = node_add_argmin::<AVX2>(out, a, b);
                        record!(nd, tab, i, v);
                    } else {
                        node_add::<AVX2>(out, a, b);
                    }
                    let prev = &w.levels[nd * pp..nd * pp + np];
                    leaf_run!(hi, tab, prev, np, jc + 1, big_m);
                }
                j = end;
                continue;
            }
            let child_end = big_m.saturating_sub(pass.next_eval[nd + 1] - nd - 1);
            if j + 1 >= child_end {
                // no child can reach a ranked size: the node is a leaf of the walk
                let (i, v) = leaf::<AVX2>(prev, tab.row(j));
                record!(nd, tab, i, v);
                j += 1;
                continue;
            }
            let (lo, up) = w.levels.split_at_mut(nd * pp);
            let (out, a, b) = (&mut up[..np], &lo[d * pp..d * pp + np], tab.row(j));
            if pass.eval[nd] {
                let (i, v) = node_add_argmin::<AVX2>(out, a, b);
                record!(nd, tab, i, v);
            } else {
                node_add::<AVX2>(out, a, b);
            }
            w.prune::<AVX2>(nd, j + 1, &pass.pruning, pp, big_m);
            w.c[d] = j;
            d = nd;
            j += 1;
        }
    }
}
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use std::arch::x86_64::*;

    /// [`argmin_sum`] with two independent 8-lane chains of values and indices: for short
    /// rows (a pruned subtree's few poses), where [`argmin_sum_rows`]'s last look at the
    /// winning block costs more than the blends it saves.
    #[target_feature(enable = "avx2")]
    pub(super) fn argmin_sum(a: &[f32], b: &[f32]) -> (u32, f32) {
        sum_argmin::<false>(&mut [], a, b)
    }

    /// The first minimum of `a + b` (two 8-lane chains), storing the sums in `out` when
    /// `STORE` (an inner node that is ranked itself).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn sum_argmin<const STORE: bool>(out: &mut [f32], a: &[f32], b: &[f32]) -> (u32, f32) {
        let n = a.len().min(b.len());
        debug_assert!(n.is_multiple_of(8));
        assert!(!STORE || out.len() >= n);
        let mut best0 = _mm256_set1_ps(f32::INFINITY);
        let mut best1 = best0;
        let mut bi0 = _mm256_setzero_si256();
        let mut bi1 = bi0;
        let mut idx0 = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let mut idx1 = _mm256_setr_epi32(8, 9, 10, 11, 12, 13, 14, 15);
        let step = _mm256_set1_epi32(16);
        let mut k = 0;
        while k + 16 <= n {
            // SAFETY: k + 16 <= n, both inputs hold at least n values and, when storing, `out`
            // too (asserted above).
            unsafe {
                let v0 =
                    _mm256_add_ps(_mm256_loadu_ps(a.as_ptr().add(k)), _mm256_loadu_ps(b.as_ptr().add(k)));
                let v1 = _mm256_add_ps(
                    _mm256_loadu_ps(a.as_ptr().add(k + 8)),
                    _mm256_loadu_ps(b.as_ptr().add(k + 8)),
                );
                if STORE {
                    _mm256_storeu_ps(out.as_mut_ptr().add(k), v0);
                    _mm256_storeu_ps(out.as_mut_ptr().add(k + 8), v1);
                }
                let lt0 = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v0, best0));
                let lt1 = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v1, best1));
                best0 = _mm256_min_ps(v0, best0);
                best1 = _mm256_min_ps(v1, best1);
                bi0 = _mm256_blendv_epi8(bi0, idx0, lt0);
                bi1 = _mm256_blendv_epi8(bi1, idx1, lt1);
            }
            idx0 = _mm256_add_epi32(idx0, step);
            idx1 = _mm256_add_epi32(idx1, step);
            k += 16;
        }
        if k + 8 <= n {
            // SAFETY: k + 8 <= n, as above.
            unsafe {
                let v0 =
                    _mm256_add_ps(_mm256_loadu_ps(a.as_ptr().add(k)), _mm256_loadu_ps(b.as_ptr().add(k)));
                if STORE {
                    _mm256_storeu_ps(out.as_mut_ptr().add(k), v0);
                }
                let lt0 = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v0, best0));
                best0 = _mm256_min_ps(v0, best0);
                bi0 = _mm256_blendv_epi8(bi0, idx0, lt0);
            }
        }
        reduce(best0, bi0, best1, bi1)
    }

    /// [`super::argmin_sum`] of `a` (`n` values, a multiple of 16) against each of `R` rows,
    /// the r-th `rows[r · stride..][..n]`, the loads of `a` shared: the leaves of one parent,
    /// most of the walk at small m.
    ///
    /// Each lane keeps the smallest sum of its pair of values in every block of 16 and the
    /// first block where that was smallest: a compare and a blend per 16 values, not per 8.
    /// The winning block (smallest sum, then the smallest block, as [`reduce`] picks) holds
    /// the first minimum, which a last look at its 16 sums finds: the sums are computed the
    /// same way twice, so the minimum is found bit for bit.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn argmin_sum_rows<const R: usize>(a: &[f32], rows: &[f32], stride: usize) -> [(u32, f32); R] {
        let n = a.len();
        assert!(n.is_multiple_of(16) && n <= stride && rows.len() >= (R - 1) * stride + n);
        let mut best = [_mm256_set1_ps(f32::INFINITY); R];
        let mut bi = [_mm256_setzero_si256(); R];
        let mut blk = _mm256_setzero_si256();
        let one = _mm256_set1_epi32(1);
        let (pa, pr) = (a.as_ptr(), rows.as_ptr());
        let mut k = 0;
        while k + 16 <= n {
            // SAFETY: k + 16 <= n; `a` holds n values and row r n from r · stride (asserted).
            unsafe {
                let p0 = _mm256_loadu_ps(pa.add(k));
                let p1 = _mm256_loadu_ps(pa.add(k + 8));
                for r in 0..R {
                    let v0 = _mm256_add_ps(p0, _mm256_loadu_ps(pr.add(r * stride + k)));
                    let v1 = _mm256_add_ps(p1, _mm256_loadu_ps(pr.add(r * stride + k + 8)));
                    // ties within the block: either is the block's value, the same bits
                    let v = _mm256_min_ps(v0, v1);
                    let lt = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v, best[r]));
                    best[r] = _mm256_min_ps(v, best[r]);
                    bi[r] = _mm256_blendv_epi8(bi[r], blk, lt);
                }
            }
            blk = _mm256_add_epi32(blk, one);
            k += 16;
        }
        let mut out = reduce_rows(best, bi);
        for (r, o) in out.iter_mut().enumerate() {
            let (b, v) = *o;
            let at = b as usize * 16;
            // SAFETY: block b starts at a multiple of 16 below n (n ≥ 16: the loop ran).
            let mask = unsafe {
                let m = _mm256_set1_ps(v);
                let s0 = _mm256_add_ps(_mm256_loadu_ps(pa.add(at)), _mm256_loadu_ps(pr.add(r * stride + at)));
                let s1 = _mm256_add_ps(
                    _mm256_loadu_ps(pa.add(at + 8)),
                    _mm256_loadu_ps(pr.add(r * stride + at + 8)),
                );
                let e0 = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(s0, m)) as u32;
                let e1 = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(s1, m)) as u32;
                e0 | (e1 << 8)
            };
            debug_assert!(mask != 0, "the block's minimum is one of its sums");
            *o = ((at as u32) + mask.trailing_zeros().min(15), v);
        }
        out
    }

    /// [`argmin_sum_rows`] for short rows (a pruned subtree's few poses): per-lane index
    /// chains as [`argmin_sum`], one per row, the loads of `a` shared, the rows' reductions
    /// independent.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn argmin_sum_rows_short<const R: usize>(
        a: &[f32],
        rows: &[f32],
        stride: usize,
    ) -> [(u32, f32); R] {
        let n = a.len();
        assert!(n.is_multiple_of(8) && n <= stride && rows.len() >= (R - 1) * stride + n);
        let mut best = [_mm256_set1_ps(f32::INFINITY); R];
        let mut bi = [_mm256_setzero_si256(); R];
        let mut idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let step = _mm256_set1_epi32(8);
        let (pa, pr) = (a.as_ptr(), rows.as_ptr());
        let mut k = 0;
        while k + 8 <= n {
            // SAFETY: k + 8 <= n; `a` holds n values and row r n from r · stride (asserted).
            unsafe {
                let p = _mm256_loadu_ps(pa.add(k));
                for r in 0..R {
                    let v = _mm256_add_ps(p, _mm256_loadu_ps(pr.add(r * stride + k)));
                    let lt = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(v, best[r]));
                    best[r] = _mm256_min_ps(v, best[r]);
                    bi[r] = _mm256_blendv_epi8(bi[r], idx, lt);
                }
            }
            idx = _mm256_add_epi32(idx, step);
            k += 8;
        }
        reduce_rows(best, bi)
    }

    /// [`reduce`] of each of `R` chains, up to four at a time in one tournament of their
    /// lanes (the same first minimum of each, in fewer steps).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce_rows<const R: usize>(best: [__m256; R], bi: [__m256i; R]) -> [(u32, f32); R] {
        if R == 1 {
            return std::array::from_fn(|r| reduce(best[r], bi[r], best[r], bi[r]));
        }
        let g = |r: usize| if r < R { (best[r], bi[r]) } else { (best[0], bi[0]) };
        let mut out = [(0u32, 0f32); R];
        for c in (0..R).step_by(4) {
            let four = reduce4([g(c), g(c + 1), g(c + 2), g(c + 3)]);
            for (r, o) in out.iter_mut().enumerate().skip(c).take(4) {
                *o = four[r - c];
            }
        }
        out
    }

    /// The first minimum of each of four chains: the lanes of two chains halved into one
    /// register, then within each half, as [`reduce`] does for one.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce4(c: [(__m256, __m256i); 4]) -> [(u32, f32); 4] {
        let ps = _mm256_castsi256_ps;
        let si = _mm256_castps_si256;
        // [0.lo, 1.lo] against [0.hi, 1.hi]; [2.lo, 3.lo] against [2.hi, 3.hi]
        let half = |(a, ia): (__m256, __m256i), (b, ib): (__m256, __m256i)| {
            pick(
                _mm256_permute2f128_ps::<0x20>(a, b),
                _mm256_permute2f128_si256::<0x20>(ia, ib),
                _mm256_permute2f128_ps::<0x31>(a, b),
                _mm256_permute2f128_si256::<0x31>(ia, ib),
            )
        };
        let (v01, i01) = half(c[0], c[1]);
        let (v23, i23) = half(c[2], c[3]);
        // per 128-bit half: [01.0, 01.1, 23.0, 23.1] against [01.2, 01.3, 23.2, 23.3]
        let (w, iw) = pick(
            _mm256_shuffle_ps::<0b01_00_01_00>(v01, v23),
            si(_mm256_shuffle_ps::<0b01_00_01_00>(ps(i01), ps(i23))),
            _mm256_shuffle_ps::<0b11_10_11_10>(v01, v23),
            si(_mm256_shuffle_ps::<0b11_10_11_10>(ps(i01), ps(i23))),
        );
        // [w0, w2] against [w1, w3]: lanes 0, 1, 4, 5 hold chains 0, 2, 1, 3
        let (z, iz) = pick(
            _mm256_shuffle_ps::<0b10_00_10_00>(w, w),
            si(_mm256_shuffle_ps::<0b10_00_10_00>(ps(iw), ps(iw))),
            _mm256_shuffle_ps::<0b11_01_11_01>(w, w),
            si(_mm256_shuffle_ps::<0b11_01_11_01>(ps(iw), ps(iw))),
        );
        let (mut v, mut i) = ([0f32; 8], [0u32; 8]);
        // SAFETY: two stores of 8 lanes into arrays of 8.
        unsafe {
            _mm256_storeu_ps(v.as_mut_ptr(), z);
            _mm256_storeu_si256(i.as_mut_ptr().cast(), iz);
        }
        [(i[0], v[0]), (i[4], v[4]), (i[1], v[1]), (i[5], v[5])]
    }

    /// Left-packing permutations: `PACK[m]` lists the set bits of `m`, then zeros.
    static PACK: [[u32; 8]; 256] = {
        let mut t = [[0u32; 8]; 256];
        let mut m = 0;
        while m < 256 {
            let (mut b, mut k) = (0, 0);
            while b < 8 {
                if m & (1 << b) != 0 {
                    t[m][k] = b as u32;
                    k += 1;
                }
                b += 1;
            }
            m += 1;
        }
        t
    };

    /// [`super::keep_poses`], eight poses at a time: the bounds gathered by pose, the kept
    /// positions packed with a permutation; the same f32 operations, so the same poses.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn keep_poses(c: &Check<'_>, keep: &mut [u32]) -> usize {
        let Check { sums, sj, idx, n, bounds, at, pp, margin } = *c;
        let n8 = n.div_ceil(8) * 8;
        assert!(sums.len() >= n8 && idx.len() >= n8 && keep.len() >= n8 && pp > 0);
        assert!(at.iter().all(|&a| a + pp <= bounds.len()));
        let (vsj, vm) = (_mm256_set1_ps(sj), _mm256_set1_ps(margin));
        let top = _mm256_set1_epi32(pp as i32 - 1);
        let mut kept = 0;
        let mut q = 0;
        while q < n {
            // SAFETY: q + 8 ≤ n8 ≤ the lengths of sums, idx and keep (asserted), kept ≤ q; the
            // gathered indices are clamped below pp and each bound row holds pp values.
            unsafe {
                let base = _mm256_sub_ps(_mm256_loadu_ps(sums.as_ptr().add(q)), vsj);
                let iv = _mm256_min_epu32(_mm256_loadu_si256(idx.as_ptr().add(q).cast()), top);
                let mut loses = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
                for &a in at {
                    let b = _mm256_i32gather_ps::<4>(bounds.as_ptr().add(a), iv);
                    loses = _mm256_and_ps(loses, _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_add_ps(base, b), vm));
                }
                let mut m = !(_mm256_movemask_ps(loses) as u32) & 0xff;
                if n - q < 8 {
                    m &= (1 << (n - q)) - 1;
                }
                let lanes = _mm256_add_epi32(
                    _mm256_set1_epi32(q as i32),
                    _mm256_loadu_si256(PACK[m as usize].as_ptr().cast()),
                );
                _mm256_storeu_si256(keep.as_mut_ptr().add(kept).cast(), lanes);
                kept += m.count_ones() as usize;
            }
            q += 8;
        }
        kept
    }

    /// Tie-aware reduction of two chains in registers: smaller value wins, equal values take
    /// the smaller index (the first minimum, as the scalar loop).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce(best0: __m256, bi0: __m256i, best1: __m256, bi1: __m256i) -> (u32, f32) {
        let (mut best, mut bi) = pick(best0, bi0, best1, bi1);
        let o = _mm256_permute2f128_ps::<1>(best, best);
        let oi = _mm256_permute2f128_si256::<1>(bi, bi);
        (best, bi) = pick(best, bi, o, oi);
        let o = _mm256_permute_ps::<0b0100_1110>(best);
        let oi = _mm256_castps_si256(_mm256_permute_ps::<0b0100_1110>(_mm256_castsi256_ps(bi)));
        (best, bi) = pick(best, bi, o, oi);
        let o = _mm256_permute_ps::<0b1011_0001>(best);
        let oi = _mm256_castps_si256(_mm256_permute_ps::<0b1011_0001>(_mm256_castsi256_ps(bi)));
        (best, bi) = pick(best, bi, o, oi);
        (_mm256_cvtsi256_si32(bi) as u32, _mm256_cvtss_f32(best))
    }

    /// Lane-wise: `(b, i)` where `b < a` or (`b == a` and `ib < ia`), else `(a, ia)`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn pick(a: __m256, ia: __m256i, b: __m256, ib: __m256i) -> (__m256, __m256i) {
        let lt = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(b, a));
        let eq = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_EQ_OQ>(b, a));
        let i = _mm256_blendv_epi8(ia, ib, lt);
        let i = _mm256_blendv_epi8(i, _mm256_min_epu32(ia, ib), eq);
        (_mm256_min_ps(a, b), i)
    }

    /// [`super::add_into`] with AVX2 intrinsics: the same sums (one f32 add each). The
    /// portable loop is not vectorised where it is inlined into the walk (its output and
    /// inputs are parts of one buffer there), and at m = 3 the inner nodes' adds took a
    /// quarter of the search.
    #[target_feature(enable = "avx2")]
    pub(super) fn add_into(out: &mut [f32], a: &[f32], b: &[f32]) {
        let n = out.len().min(a.len()).min(b.len());
        let mut k = 0;
        while k + 8 <= n {
            // SAFETY: k + 8 <= n and the three slices hold at least n values.
            unsafe {
                let v = _mm256_add_ps(_mm256_loadu_ps(a.as_ptr().add(k)), _mm256_loadu_ps(b.as_ptr().add(k)));
                _mm256_storeu_ps(out.as_mut_ptr().add(k), v);
            }
            k += 8;
        }
    }

    /// [`super::add_argmin`] with AVX2 intrinsics: the same sums and the same first minimum.
    #[target_feature(enable = "avx2")]
    pub(super) fn add_argmin(out: &mut [f32], a: &[f32], b: &[f32]) -> (u32, f32) {
        sum_argmin::<true>(out, a, b)
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn walk_block_avx2(
        w: &mut Walk,
        t: &PoseTable,
        pass: &Pass,
        block: &Block,
        sink: &mut Sink<'_>,
        q: &[[f32; 3]],
    ) {
        walk_block::<true>(w, t, pass, block, sink, q)
    }
}

/// The leaf: AVX2 intrinsics when compiled into the AVX2 walk, else the portable loop.
#[inline(always)]
fn leaf<const AVX2: bool>(a: &[f32], b: &[f32]) -> (u32, f32) {
    leaves::<AVX2, 1>(a, b, b.len())[0]
}

/// Rows shorter than this are leaves of a pruned subtree: [`avx2::argmin_sum`] there.
const ROWS_MIN_POSES: usize = 64;

/// `R` leaves of one parent: the first minimum of `a + row` for `R` rows, the r-th
/// `rows[r · stride..][..a.len()]`, as [`leaf`] gives each.
#[inline(always)]
fn leaves<const AVX2: bool, const R: usize>(a: &[f32], rows: &[f32], stride: usize) -> [(u32, f32); R] {
    #[cfg(target_arch = "x86_64")]
    if AVX2 && a.len() < ROWS_MIN_POSES {
        if R == 1 {
            // SAFETY: AVX2 = true only inside `walk_block_avx2`, reached after feature detection.
            return std::array::from_fn(|_| unsafe { avx2::argmin_sum(a, &rows[..a.len()]) });
        }
        // SAFETY: as above.
        return unsafe { avx2::argmin_sum_rows_short::<R>(a, rows, stride) };
    }
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: AVX2 = true only inside `walk_block_avx2`, reached after feature detection.
        return unsafe { avx2::argmin_sum_rows::<R>(a, rows, stride) };
    }
    std::array::from_fn(|r| argmin_sum(a, &rows[r * stride..r * stride + a.len()]))
}

/// `out = a + b` of an inner node: AVX2 intrinsics inside the AVX2 walk, else the portable loop.
#[inline(always)]
fn node_add<const AVX2: bool>(out: &mut [f32], a: &[f32], b: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: AVX2 = true only inside `walk_block_avx2`, reached after feature detection.
        return unsafe { avx2::add_into(out, a, b) };
    }
    add_into(out, a, b)
}

/// [`add_argmin`] of an inner node that is ranked itself, dispatched as [`node_add`].
#[inline(always)]
fn node_add_argmin<const AVX2: bool>(out: &mut [f32], a: &[f32], b: &[f32]) -> (u32, f32) {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: as in `node_add`.
        return unsafe { avx2::add_argmin(out, a, b) };
    }
    add_argmin(out, a, b)
}

fn walk_block_dispatch(
    w: &mut Walk,
    t: &PoseTable,
    pass: &Pass,
    block: &Block,
    sink: &mut Sink<'_>,
    q: &[[f32; 3]],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function was compiled for.
        return unsafe { avx2::walk_block_avx2(w, t, pass, block, sink, q) };
    }
    walk_block::<false>(w, t, pass, block, sink, q)
}

/// One ranked subset of [`rank_subsets`].
#[derive(Debug, Clone, PartialEq)]
pub struct Ranked {
    /// Candidate indices, ascending.
    pub markers: Vec<usize>,
    /// Position of the subset in the lexicographic order of its size (breaks ties).
    pub index: u64,
    pub mean_mm: f64,
    pub std_mm: f64,
}

/// Heap order: worst first (highest mean, then latest in lexicographic order).
struct ByError(Ranked);

impl PartialEq for ByError {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == std::cmp::Ordering::Equal
    }
}
impl Eq for ByError {}
impl PartialOrd for ByError {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for ByError {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.mean_mm.total_cmp(&o.0.mean_mm).then(self.0.index.cmp(&o.0.index))
    }
}

/// The `k` best subsets of one size seen so far.
struct TopK {
    k: usize,
    heap: BinaryHeap<ByError>,
}

impl TopK {
    /// Whether a subset scoring `mean` at `index` enters.
    fn wants(&self, mean: f64, index: u64) -> bool {
        if self.heap.len() < self.k {
            return true;
        }
        self.heap.peek().is_some_and(|w| {
            mean.total_cmp(&w.0.mean_mm).then(index.cmp(&w.0.index)) == std::cmp::Ordering::Less
        })
    }

    fn offer(&mut self, r: Ranked) {
        if self.heap.len() == self.k {
            self.heap.pop();
        }
        self.heap.push(ByError(r));
    }
}

/// The best `k` subsets (by mean error, ties in lexicographic order) of each size in `ms`
/// (each 1 ≤ m ≤ M), ranked in one walk over `frames` (frame-major `n × M` wrist-frame
/// positions, all present); one list per entry of `ms`, best first. The engine of [`search`]
/// and [`search_many`]; memory is bounded by the block size and `k` (module docs).
pub fn rank_subsets(
    table: &PoseTable,
    frames: &[[f32; 3]],
    ms: &[usize],
    criterion: Criterion,
    k: usize,
    work: Work<'_>,
) -> Result<Vec<Vec<Ranked>>, SearchError> {
    rank_subsets_on(table, frames, ms, criterion, k, None, work)
}

/// [`rank_subsets`] with the blocks scored by `scorer` (`None`: the CPU walk, with the pruning).
pub fn rank_subsets_on(
    table: &PoseTable,
    frames: &[[f32; 3]],
    ms: &[usize],
    criterion: Criterion,
    k: usize,
    scorer: Option<&dyn BlockScorer>,
    work: Work<'_>,
) -> Result<Vec<Vec<Ranked>>, SearchError> {
    Ok(rank_blocks(table, frames, ms, criterion, k, BLOCK_NODES, Prune::Measured, scorer, work)?.0)
}

/// [`rank_subsets`] with the pruning of poses that cannot win as `prune` says (the search
/// measures where it pays; off or always, the same ranking bit for bit, for the tests' and
/// benchmarks' comparisons), and how many poses the pruning dropped for a subtree (summed
/// over the nodes and frames).
pub fn rank_subsets_with(
    table: &PoseTable,
    frames: &[[f32; 3]],
    ms: &[usize],
    criterion: Criterion,
    k: usize,
    prune: Prune,
    work: Work<'_>,
) -> Result<(Vec<Vec<Ranked>>, u64), SearchError> {
    rank_blocks(table, frames, ms, criterion, k, BLOCK_NODES, prune, None, work)
}

/// The sums of one block: error and error² per ranked subset of the block, slots in walk
/// order (each depth's subsets consecutive, lexicographic), summed per tile of
/// [`TILE_FRAMES`] frames in frame order and the tiles in tile order; and the poses the
/// pruning dropped. The unit a scorer of another device replaces.
struct BlockSums {
    sums: Vec<f64>,
    sumsq: Vec<f64>,
    dropped: u64,
}

/// Scores every test frame of `frames` for the ranked subsets of `block` on the CPU (waves of
/// [`WAVE_TILES`] tiles in parallel), pruning as the pass's `decided` says or deciding it;
/// `on_frames` gets the frames finished after each wave.
#[allow(clippy::too_many_arguments)]
fn score_block_cpu(
    table: &PoseTable,
    frames: &[[f32; 3]],
    pass: &Pass,
    block: &Block,
    criterion: Criterion,
    decided: &AtomicU8,
    work: Work<'_>,
    on_frames: &mut dyn FnMut(usize),
) -> Result<BlockSums, Cancelled> {
    let (big_m, pp) = (table.m, table.pp);
    let n = frames.len() / big_m;
    let n_tiles = n.div_ceil(TILE_FRAMES);
    let mut out = BlockSums { sums: vec![0.0; block.nodes], sumsq: vec![0.0; block.nodes], dropped: 0 };
    for wave in (0..n_tiles).step_by(WAVE_TILES) {
        work.check()?;
        type Sums = Result<(Vec<[f64; 2]>, u64), Cancelled>;
        let tiles: Vec<Sums> = (wave..(wave + WAVE_TILES).min(n_tiles))
            .into_par_iter()
            .map(|tile| {
                let mut w = Walk::new(big_m, pp, pass.hi, pass.pruning.kmax);
                // Prune::Measured: pruned and plain frames alternate until the faster is known,
                // in the first tiles; the later ones take their decision
                let mut probing = pass.pruning.kmax > 0;
                match decided.load(Relaxed) {
                    UNDECIDED => {}
                    d => (w.on, probing) = (w.on && d == PRUNE_ON, false),
                }
                // the fastest probed frame pruned and plain (ns)
                let mut fastest = [u64::MAX; 2];
                let mut s = vec![[0.0f64; 2]; block.nodes];
                for (probed, fi) in (tile * TILE_FRAMES..((tile + 1) * TILE_FRAMES).min(n)).enumerate() {
                    work.check()?;
                    let mut sink = Sink { criterion, sums: &mut s };
                    let q = &frames[fi * big_m..(fi + 1) * big_m];
                    if probing {
                        w.on = probed.is_multiple_of(2);
                    }
                    let t0 = probing.then(std::time::Instant::now);
                    walk_block_dispatch(&mut w, table, pass, block, &mut sink, q);
                    if let Some(t0) = t0 {
                        let ns = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
                        let f = &mut fastest[usize::from(!w.on)];
                        *f = (*f).min(ns);
                        if let Some(on) = probe_decision(fastest, probed + 1) {
                            (w.on, probing) = (on, false);
                            let to = if on { PRUNE_ON } else { PRUNE_OFF };
                            let _ = decided.compare_exchange(UNDECIDED, to, Relaxed, Relaxed);
                        }
                    }
                }
                Ok((s, w.dropped))
            })
            .collect();
        for r in tiles {
            let (s, dropped) = r?;
            out.sums.iter_mut().zip(&s).for_each(|(a, b)| *a += b[0]);
            out.sumsq.iter_mut().zip(&s).for_each(|(a, b)| *a += b[1]);
            out.dropped += dropped;
        }
        on_frames(((wave + WAVE_TILES) * TILE_FRAMES).min(n) - wave * TILE_FRAMES);
    }
    Ok(out)
}

/// [`rank_subsets_on`] with blocks of at most `block_nodes` ranked subsets (where a subtree
/// fits), the CPU walk's pruning on or off (a scorer scores every pose); also the poses the
/// pruning dropped.
#[allow(clippy::too_many_arguments)]
pub(crate) fn rank_blocks(
    table: &PoseTable,
    frames: &[[f32; 3]],
    ms: &[usize],
    criterion: Criterion,
    k: usize,
    block_nodes: usize,
    prune: Prune,
    scorer: Option<&dyn BlockScorer>,
    work: Work<'_>,
) -> Result<(Vec<Vec<Ranked>>, u64), SearchError> {
    let big_m = table.m;
    let n = frames.len() / big_m;
    let mut depths: Vec<usize> = ms.iter().copied().filter(|&m| m >= 1 && m <= big_m).collect();
    depths.sort_unstable();
    depths.dedup();
    let mut tops: Vec<Option<TopK>> = Vec::new();
    if let Some(&hi) = depths.last() {
        tops = (0..=hi).map(|_| None).collect();
        depths.iter().for_each(|&d| tops[d] = Some(TopK { k: k.max(1), heap: BinaryHeap::new() }));
    }
    let mut dropped = 0u64;
    if n > 0 && !depths.is_empty() {
        let total = WorkEstimate::new(big_m, &depths, n, 1).work.max(1) as f64;
        let mut done = 0.0f64;
        for mut pass in plan(big_m, &depths, block_nodes) {
            if prune == Prune::Off {
                pass.pruning = Pruning::off(big_m, pass.hi);
            }
            // lexicographic position of the next subset of each size
            let mut base = vec![0u64; pass.hi + 1];
            // Prune::Measured's decision, made by the first tiles, for the whole pass
            let decided = AtomicU8::new(if prune == Prune::Always { PRUNE_ON } else { UNDECIDED });
            for block in Blocks::new(&pass) {
                let (sums, sumsq) = if let Some(scorer) = scorer {
                    work.check()?;
                    let runs: Vec<SetRun> = (pass.l.max(1)..=pass.hi)
                        .filter(|&d| pass.eval[d] && block.count[d] > 0)
                        .map(|d| SetRun {
                            m: d,
                            first: base[d],
                            count: block.count[d],
                            offset: block.offset[d],
                        })
                        .collect();
                    let (mut sums, mut sumsq) = (vec![0.0f64; block.nodes], vec![0.0f64; block.nodes]);
                    let block_work = (block.nodes * n) as f64;
                    let part = |f: f32| work.report(((done + f as f64 * block_work) / total) as f32);
                    scorer.score_block(
                        table,
                        frames,
                        &runs,
                        criterion,
                        &mut sums,
                        &mut sumsq,
                        Work::new(work.cancel, &part),
                    )?;
                    done += block_work;
                    work.report((done / total) as f32);
                    (sums, sumsq)
                } else {
                    let mut on_frames = |f: usize| {
                        done += (block.nodes * f) as f64;
                        work.report((done / total) as f32);
                    };
                    let scored = score_block_cpu(
                        table,
                        frames,
                        &pass,
                        &block,
                        criterion,
                        &decided,
                        work,
                        &mut on_frames,
                    )?;
                    dropped += scored.dropped;
                    (scored.sums, scored.sumsq)
                };
                // a depth's slots in the block are consecutive subsets in lexicographic order,
                // from position base[d]: the sets are stepped, not walked again
                for d in (pass.l.max(1)..=pass.hi).filter(|&d| pass.eval[d] && block.count[d] > 0) {
                    let mut set = unrank(big_m, d, base[d] as u128);
                    for k in 0..block.count[d] {
                        let (slot, index) = (block.offset[d] + k, base[d] + k as u64);
                        let mean = sums[slot] / n as f64;
                        let top = tops[d].as_mut().expect("a ranked size");
                        if top.wants(mean, index) {
                            let var = (sumsq[slot] / n as f64 - mean * mean).max(0.0);
                            top.offer(Ranked {
                                markers: set.clone(),
                                index,
                                mean_mm: mean,
                                std_mm: var.sqrt(),
                            });
                        }
                        next_combination(&mut set, big_m);
                    }
                }
                for d in 0..=pass.hi {
                    base[d] += block.count[d] as u64;
                }
            }
        }
    }
    let mut lists: Vec<Option<Vec<Ranked>>> = tops
        .into_iter()
        .map(|t| t.map(|t| t.heap.into_sorted_vec().into_iter().map(|b| b.0).collect()))
        .collect();
    let lists = ms
        .iter()
        .map(|&m| match lists.get_mut(m) {
            Some(Some(l)) => l.clone(),
            _ => Vec::new(),
        })
        .collect();
    Ok((lists, dropped))
}

/// `mean_pd[a * M + b]`: mean over the poses of the distance between markers a and b.
pub fn pairwise_mean_distances(db: &PoseDb) -> Vec<f64> {
    let m = db.n_markers();
    let mut out = vec![0.0f64; m * m];
    for i in 0..db.p() {
        let pose = db.pose(i);
        for a in 0..m {
            for b in a + 1..m {
                let d = glam::Vec3::from_array(pose[a]).distance(glam::Vec3::from_array(pose[b])) as f64;
                out[a * m + b] += d;
            }
        }
    }
    for a in 0..m {
        for b in a + 1..m {
            out[a * m + b] /= db.p() as f64;
            out[b * m + a] = out[a * m + b];
        }
    }
    out
}

/// Marker spread of a subset: mean over pairs of `mean_pd` (0 for fewer than two markers).
pub fn spread_of(mean_pd: &[f64], big_m: usize, set: &[usize]) -> f64 {
    let mut s = 0.0;
    let mut n = 0;
    for (k, &a) in set.iter().enumerate() {
        for &b in &set[k + 1..] {
            s += mean_pd[a * big_m + b];
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { s / n as f64 }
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

/// The straightforward loop of Fig. 1 (every subset, every frame, every pose), the reference
/// for tests and for the benchmark's speed-up figure. Returns the sum and sum of squares of
/// the per-frame error of every subset, in lexicographic order ([`subsets`]).
pub fn score_subsets_naive(
    poses: &[[f32; 3]],
    frames: &[[f32; 3]],
    big_m: usize,
    m: usize,
    criterion: Criterion,
) -> (Vec<f64>, Vec<f64>) {
    let p = poses.len() / big_m;
    let n = frames.len() / big_m;
    let dist = |a: [f32; 3], b: [f32; 3]| {
        let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    };
    let sets = subsets(big_m, m);
    let mut sums = vec![0.0; sets.len()];
    let mut sumsq = vec![0.0; sets.len()];
    for (si, set) in sets.iter().enumerate() {
        for f in 0..n {
            let q = &frames[f * big_m..(f + 1) * big_m];
            let (mut best, mut bv) = (0, f32::INFINITY);
            for i in 0..p {
                let mut e = 0.0f32;
                for &j in set {
                    e += dist(q[j], poses[i * big_m + j]);
                }
                if e < bv {
                    bv = e;
                    best = i;
                }
            }
            let err = match criterion {
                Criterion::SubsetOnly => bv as f64 / m as f64,
                Criterion::AllMarkers => {
                    let mut e = 0.0f32;
                    for j in 0..big_m {
                        e += dist(q[j], poses[best * big_m + j]);
                    }
                    (e / big_m as f32) as f64
                }
            };
            sums[si] += err;
            sumsq[si] += err * err;
        }
    }
    (sums, sumsq)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::posedb::tests::small_db;
    use crate::method::synth;

    fn test_rows(db: &PoseDb, frames: usize, seed: u64) -> (Aligned, Vec<[f32; 3]>) {
        let take =
            synth::hand_take(frames, seed, &synth::SynthOptions { noise_mm: 1.0, ..Default::default() });
        let al = align_like_db(db, &take).unwrap();
        let (rows, _) = complete_frames(&al);
        (al, rows)
    }

    /// The search before the walk kept only what it reports: every subset's sums held at once
    /// (per tile, in frame order; tiles combined in order), the portable walk of one size.
    fn full_sums(t: &PoseTable, frames: &[[f32; 3]], m: usize, c: Criterion) -> (Vec<f64>, Vec<f64>) {
        let (big_m, pp) = (t.m, t.pp);
        let n = frames.len() / big_m;
        let ns = n_subsets(big_m, m) as usize;
        let (mut sums, mut sumsq) = (vec![0.0f64; ns], vec![0.0f64; ns]);
        for tile in 0..n.div_ceil(TILE_FRAMES) {
            let (mut s, mut s2) = (vec![0.0f64; ns], vec![0.0f64; ns]);
            let mut d = vec![0.0f32; big_m * pp];
            let mut e = vec![0.0f32; pp];
            let mut levels = vec![0.0f32; m * pp];
            for fi in tile * TILE_FRAMES..((tile + 1) * TILE_FRAMES).min(n) {
                let q = &frames[fi * big_m..(fi + 1) * big_m];
                for (j, &qj) in q.iter().enumerate() {
                    let row = &mut d[j * pp..(j + 1) * pp];
                    row.iter_mut().for_each(|x| *x = 0.0);
                    t.add_dist(j, qj, row);
                }
                e.iter_mut().for_each(|x| *x = 0.0);
                for j in 0..big_m {
                    for (e, d) in e.iter_mut().zip(&d[j * pp..(j + 1) * pp]) {
                        *e += d;
                    }
                }
                let inv = 1.0 / big_m as f32;
                e.iter_mut().for_each(|x| *x *= inv);
                levels[..pp].iter_mut().for_each(|x| *x = 0.0);
                let k_pre = m - 1;
                let mut cc: Vec<usize> = (0..k_pre).collect();
                let (mut valid_from, mut counter) = (0, 0usize);
                let inv_m = 1.0 / m as f64;
                loop {
                    for k in valid_from..k_pre {
                        let (lo, hi) = levels.split_at_mut((k + 1) * pp);
                        add_into(&mut hi[..pp], &lo[k * pp..], &d[cc[k] * pp..(cc[k] + 1) * pp]);
                    }
                    let prev = &levels[k_pre * pp..(k_pre + 1) * pp];
                    let start = if k_pre == 0 { 0 } else { cc[k_pre - 1] + 1 };
                    for j in start..big_m {
                        let (i, v) = argmin_sum(prev, &d[j * pp..(j + 1) * pp]);
                        let err = match c {
                            Criterion::AllMarkers => e[i as usize] as f64,
                            Criterion::SubsetOnly => v as f64 * inv_m,
                        };
                        s[counter] += err;
                        s2[counter] += err * err;
                        counter += 1;
                    }
                    let Some(i) = (0..k_pre).rev().find(|&i| cc[i] < big_m - m + i) else { break };
                    cc[i] += 1;
                    for k in i + 1..k_pre {
                        cc[k] = cc[k - 1] + 1;
                    }
                    valid_from = i;
                }
            }
            sums.iter_mut().zip(&s).for_each(|(a, b)| *a += b);
            sumsq.iter_mut().zip(&s2).for_each(|(a, b)| *a += b);
        }
        (sums, sumsq)
    }

    /// The old ranking: every subset scored, stable-sorted by mean, the first `k`.
    fn full_ranking(t: &PoseTable, frames: &[[f32; 3]], m: usize, c: Criterion, k: usize) -> Vec<Ranked> {
        let n = (frames.len() / t.m) as f64;
        let (s, s2) = full_sums(t, frames, m, c);
        let mut all: Vec<Ranked> = subsets(t.m, m)
            .into_iter()
            .enumerate()
            .map(|(i, set)| {
                let mean = s[i] / n;
                let var = (s2[i] / n - mean * mean).max(0.0);
                Ranked { markers: set, index: i as u64, mean_mm: mean, std_mm: var.sqrt() }
            })
            .collect();
        all.sort_by(|a, b| a.mean_mm.total_cmp(&b.mean_mm));
        all.truncate(k);
        all
    }

    /// The best `k` of size `m` with blocks of `block` nodes, pruning wherever it may.
    fn ranked_in_blocks(
        t: &PoseTable,
        frames: &[[f32; 3]],
        m: usize,
        c: Criterion,
        k: usize,
        block: usize,
    ) -> Vec<Ranked> {
        rank_blocks(t, frames, &[m], c, k, block, Prune::Always, None, Work::none()).unwrap().0.remove(0)
    }

    /// Random poses and frames around them (uniform noise), frame-major `n × big_m`.
    fn random_data(big_m: usize, p: usize, n: usize, seed: u64) -> (PoseTable, Vec<[f32; 3]>) {
        let mut r = crate::method::kmeans::SplitMix64(seed);
        let mut u = move || (r.next_u64() % 10_000) as f32 / 100.0;
        let poses: Vec<[f32; 3]> = (0..p * big_m).map(|_| [u(), u(), u()]).collect();
        let frames: Vec<[f32; 3]> = (0..n)
            .flat_map(|f| poses[(f % p) * big_m..(f % p + 1) * big_m].to_vec())
            .map(|x| [x[0] + u() * 0.3, x[1] + u() * 0.3, x[2] - u() * 0.3])
            .collect();
        (PoseTable::from_poses(&poses, big_m), frames)
    }

    #[test]
    fn subsets_are_lexicographic_and_counted() {
        let s = subsets(5, 3);
        assert_eq!(s.len(), 10);
        assert_eq!(n_subsets(5, 3), 10);
        assert_eq!(n_subsets(20, 6), 38760);
        assert_eq!(n_subsets(39, 6), 3_262_623);
        assert_eq!(n_subsets(60, 30), 118_264_581_564_861_424);
        assert_eq!(n_subsets(10_000, 3), 166_616_670_000);
        assert_eq!(n_subsets(400, 200), u128::MAX, "saturates instead of overflowing");
        assert_eq!(check_m(20, 10), Ok(184_756));
        assert_eq!(check_m(20, 0), Err(SearchError::ZeroM));
        assert_eq!(check_m(20, 21), Err(SearchError::TooManyMarkers { m: 21, candidates: 20 }));
        assert_eq!(check_m(100, 50), Err(SearchError::TooManySubsets { m: 50, candidates: 100 }));
        assert_eq!(s[0], vec![0, 1, 2]);
        assert_eq!(s[1], vec![0, 1, 3]);
        assert_eq!(s[9], vec![2, 3, 4]);
        assert!(s.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn fast_walk_matches_the_naive_loop() {
        // p = 37 (not a multiple of 8) exercises the padding
        let (_, db) = small_db(37, 400, 1);
        let (_, rows) = test_rows(&db, 90, 9);
        let t = PoseTable::new(&db);
        let n = (rows.len() / 20) as f64;
        for m in [1, 3, 20] {
            for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
                let all = n_subsets(20, m) as usize;
                let r = rank_subsets(&t, &rows, &[m], c, all, Work::none()).unwrap().remove(0);
                let (ns, ns2) = score_subsets_naive(db.poses_mm(), &rows, 20, m, c);
                assert_eq!(r.len(), ns.len());
                for x in &r {
                    let i = x.index as usize;
                    assert_eq!(x.markers, subsets(20, m)[i]);
                    let mean = ns[i] / n;
                    let std = (ns2[i] / n - mean * mean).max(0.0).sqrt();
                    assert!((x.mean_mm - mean).abs() <= 1e-6 * mean.abs().max(1.0), "m={m} {c:?} subset {i}");
                    assert!((x.std_mm - std).abs() <= 1e-4 * std.abs().max(1.0), "m={m} {c:?} subset {i}");
                }
            }
        }
    }

    #[test]
    fn top_k_equals_the_full_materialised_ranking_bit_for_bit() {
        // random data, several sizes and criteria, whole blocks, tiny blocks (many blocks and
        // passes) and k below and above the number of subsets
        for (seed, p, n) in [(1u64, 13, 70), (2, 40, 33), (3, 5, 100)] {
            let (t, frames) = random_data(9, p, n, seed);
            for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
                for m in [1, 2, 4, 6, 9] {
                    for k in [1, 7, 500] {
                        let want = full_ranking(&t, &frames, m, c, k);
                        for block in [BLOCK_NODES, 40, 3, 1] {
                            let got = ranked_in_blocks(&t, &frames, m, c, k, block);
                            assert_eq!(got.len(), want.len(), "seed {seed} m {m} k {k} block {block}");
                            for (g, w) in got.iter().zip(&want) {
                                assert_eq!(
                                    g.markers, w.markers,
                                    "seed {seed} {c:?} m {m} k {k} block {block}"
                                );
                                assert_eq!(g.index, w.index);
                                assert_eq!(g.mean_mm.to_bits(), w.mean_mm.to_bits());
                                assert_eq!(g.std_mm.to_bits(), w.std_mm.to_bits());
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn pruning_drops_poses_and_ranks_like_the_plain_walk_bit_for_bit() {
        // random poses with frames near them (the nearest pose stands out: much is pruned)
        // and synthetic hands (a realistic spread), several sizes, one and many per walk, both
        // criteria, one block and many
        let (_, db) = small_db(300, 3000, 1);
        let (_, hand) = test_rows(&db, 40, 9);
        let hand_t = PoseTable::new(&db);
        let cases: Vec<(String, PoseTable, Vec<[f32; 3]>)> =
            [(12usize, 200usize, 60usize, 1u64), (14, 37, 50, 2)]
                .into_iter()
                .map(|(big_m, p, n, seed)| {
                    let (t, f) = random_data(big_m, p, n, seed);
                    (format!("random M {big_m} p {p}"), t, f)
                })
                .chain([("synthetic hand p 300".to_string(), hand_t, hand)])
                .collect();
        for (name, t, frames) in &cases {
            // the hand (M = 20) on the sizes the search runs, the random data on every shape
            let hand = name.starts_with("synthetic");
            let sizes = if hand {
                vec![vec![6], vec![2, 3, 4, 5, 6]]
            } else {
                vec![vec![6], vec![4], vec![2, 3, 4, 5, 6], vec![3, 7]]
            };
            for ms in sizes {
                for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
                    for block in if hand { vec![BLOCK_NODES] } else { vec![BLOCK_NODES, 50] } {
                        let run = |prune| {
                            rank_blocks(t, frames, &ms, c, 40, block, prune, None, Work::none()).unwrap()
                        };
                        let ((plain, none), (pruned, dropped)) = (run(Prune::Off), run(Prune::Always));
                        // measured pruning decides only where it runs: one check of its ranking
                        let measured = match (c, block) {
                            (Criterion::AllMarkers, BLOCK_NODES) => run(Prune::Measured).0,
                            _ => plain.clone(),
                        };
                        assert_eq!(none, 0);
                        let at = format!("{name} {ms:?} {c:?} block {block}");
                        assert!(dropped > 0, "{at}: nothing pruned");
                        for (a, b) in plain.iter().zip(&pruned).chain(plain.iter().zip(&measured)) {
                            assert_eq!(a.len(), b.len(), "{at}");
                            for (x, y) in a.iter().zip(b) {
                                assert_eq!((&x.markers, x.index), (&y.markers, y.index), "{at}");
                                assert_eq!(x.mean_mm.to_bits(), y.mean_mm.to_bits(), "{at}");
                                assert_eq!(x.std_mm.to_bits(), y.std_mm.to_bits(), "{at}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn pruning_keeps_the_first_of_tied_poses() {
        // every pose doubled: each nearest pose has a twin of equal sums on every subset, and
        // the plain walk takes the lower index; poses far off are pruned around them
        let (t0, frames) = random_data(10, 40, 30, 11);
        let mut poses = Vec::new();
        for i in 0..40 {
            for _ in 0..2 {
                poses.extend((0..10).map(|j| [t0.axis(j, 0)[i], t0.axis(j, 1)[i], t0.axis(j, 2)[i]]));
            }
        }
        let t = PoseTable::from_poses(&poses, 10);
        for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
            let (plain, _) =
                rank_blocks(&t, &frames, &[2, 5], c, 300, BLOCK_NODES, Prune::Off, None, Work::none())
                    .unwrap();
            let (pruned, dropped) =
                rank_blocks(&t, &frames, &[2, 5], c, 300, BLOCK_NODES, Prune::Always, None, Work::none())
                    .unwrap();
            assert!(dropped > 0);
            assert_eq!(plain, pruned, "{c:?}");
        }
    }

    #[test]
    fn unrank_and_next_combination_follow_the_lexicographic_order() {
        for big_m in 1..8 {
            for m in 1..=big_m {
                let all = subsets(big_m, m);
                assert_eq!(all.len() as u128, n_subsets(big_m, m));
                for (r, want) in all.iter().enumerate() {
                    let mut c = unrank(big_m, m, r as u128);
                    assert_eq!(&c, want, "rank {r} of C({big_m}, {m})");
                    let more = next_combination(&mut c, big_m);
                    assert_eq!(more, r + 1 < all.len());
                    if more {
                        assert_eq!(c, all[r + 1]);
                    }
                }
            }
        }
    }

    #[test]
    fn ties_keep_the_lexicographic_order() {
        // one pose: every subset picks it, every all-marker error is the same
        let (t, frames) = random_data(8, 1, 20, 4);
        for block in [BLOCK_NODES, 5] {
            let r = ranked_in_blocks(&t, &frames, 3, Criterion::AllMarkers, 12, block);
            let want: Vec<Vec<usize>> = subsets(8, 3).into_iter().take(12).collect();
            assert_eq!(r.iter().map(|x| x.markers.clone()).collect::<Vec<_>>(), want);
            assert!(r.iter().all(|x| x.mean_mm == r[0].mean_mm));
        }
    }

    #[test]
    fn blocks_cover_the_walk_and_stay_bounded() {
        // 39 candidates at m = 6 (3.26 million subsets): the blocks hold at most BLOCK_NODES
        // subsets each (the sums a tile holds), and cover every subset once, in order
        for (big_m, ms) in
            [(39usize, vec![6usize]), (39, vec![2, 3, 4, 5, 6]), (25, vec![1, 12]), (10_000, vec![3])]
        {
            let mut per_size = vec![0u128; ms.iter().max().unwrap() + 1];
            let passes = plan(big_m, &ms, BLOCK_NODES);
            for pass in &passes {
                let mut blocks = Blocks::new(pass);
                // the 10 000-candidate walk is far too large to list: its first blocks only
                let limit = if big_m > 100 { 50 } else { usize::MAX };
                for block in blocks.by_ref().take(limit) {
                    assert!(block.nodes <= BLOCK_NODES, "{big_m} {ms:?}: a block of {}", block.nodes);
                    assert_eq!(block.count.iter().sum::<usize>(), block.nodes);
                    for d in 0..=pass.hi {
                        per_size[d] += block.count[d] as u128;
                    }
                }
            }
            if big_m <= 100 {
                for &m in &ms {
                    assert_eq!(per_size[m], n_subsets(big_m, m), "{big_m} {ms:?} size {m}");
                }
            }
        }
        // the walk of 39 candidates at m = 6 with few frames and poses completes and keeps k
        let (t, frames) = random_data(39, 3, 2, 6);
        let r = rank_subsets(&t, &frames, &[6], Criterion::AllMarkers, 10, Work::none()).unwrap().remove(0);
        assert_eq!(r.len(), 10);
        assert!(r.windows(2).all(|w| (w[0].mean_mm, w[0].index) <= (w[1].mean_mm, w[1].index)));
        assert!(r.iter().all(|x| x.markers.len() == 6 && x.markers.windows(2).all(|w| w[0] < w[1])));
    }

    #[test]
    fn many_sizes_in_one_walk_rank_like_one_size_each() {
        let (t, frames) = random_data(10, 24, 50, 8);
        for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
            for block in [BLOCK_NODES, 30, 2] {
                let ms = [5, 1, 3, 10, 3];
                let many =
                    rank_blocks(&t, &frames, &ms, c, 9, block, Prune::Always, None, Work::none()).unwrap().0;
                assert_eq!(many.len(), ms.len());
                for (&m, got) in ms.iter().zip(&many) {
                    assert_eq!(got, &full_ranking(&t, &frames, m, c, 9), "{c:?} m {m} block {block}");
                }
            }
        }
        // through the search: the same results as one search per size
        let (_, db) = small_db(40, 400, 2);
        let (al, _) = test_rows(&db, 70, 3);
        let opts = SearchOptions { spread_top: 5, keep: 20, ..SearchOptions::new(1) };
        let many = search_many(&db, &al, &[2, 3, 4], &opts, Work::none()).unwrap();
        for r in &many {
            let one = search(&db, &al, &SearchOptions { m: r.m, ..opts }, Work::none()).unwrap();
            assert_eq!(r.ranking, one.ranking, "m {}", r.m);
            assert_eq!(r.by_spread, one.by_spread, "m {}", r.m);
            assert_eq!(r.subsets, n_subsets(20, r.m));
        }
        assert_eq!(many[0].work, WorkEstimate::new(20, &[2, 3, 4], 70, db.p()));
    }

    #[test]
    fn deterministic_on_any_thread_count_and_cancellable() {
        let (_, db) = small_db(50, 400, 2);
        let (_, rows) = test_rows(&db, 200, 5);
        let t = PoseTable::new(&db);
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let run = || rank_subsets(&t, &rows, &[2, 4], Criterion::AllMarkers, 100, Work::none()).unwrap();
        assert_eq!(one.install(run), three.install(run));
        let cancel = std::sync::atomic::AtomicBool::new(true);
        let w = Work::new(&cancel, &|_| {});
        assert_eq!(
            rank_subsets(&t, &rows, &[4], Criterion::AllMarkers, 5, w),
            Err(SearchError::Cancelled(Cancelled))
        );
    }

    #[test]
    fn too_much_work_is_refused_with_the_estimate() {
        // 10 000 candidates at m = 3 on 4000 frames and 500 poses: refused by the estimate
        let est = WorkEstimate::new(10_000, &[3], 4000, 500);
        assert_eq!(est.subsets, 166_616_670_000);
        assert_eq!(est.work, 166_616_670_000 * 4000 * 500);
        let e = est.check(DEFAULT_MAX_WORK).unwrap_err();
        let msg = e.to_string();
        for part in [
            "1.666e11 subsets",
            "4000 test frames",
            "500 poses",
            "(500 poses + 50)",
            "3.666e17 subset·frame·pose",
            "--max-work",
            "2.000e12",
        ] {
            assert!(msg.contains(part), "{part:?} not in {msg}");
        }
        assert!(WorkEstimate::new(20, &[6], 1000, 1000).check(DEFAULT_MAX_WORK).is_ok());
        // the search checks before any work: 190 subsets × 150 frames × (60 poses + 50)
        let (_, db) = small_db(60, 600, 3);
        let (al, _) = test_rows(&db, 150, 4);
        let e =
            search(&db, &al, &SearchOptions { max_work: 1_000_000, ..SearchOptions::new(2) }, Work::none())
                .unwrap_err();
        assert_eq!(
            e,
            SearchError::TooMuchWork {
                subsets: 190,
                frames: 150,
                poses: 60,
                work: 3_135_000,
                max: 1_000_000
            }
        );
        // a whole walk counts every size it ranks
        assert_eq!(WorkEstimate::new(20, &[2, 3, 3], 10, 2).subsets, 190 + 1140);
    }

    #[test]
    fn ranking_is_sorted_full_set_is_the_floor_and_spread_reranks() {
        let (_, db) = small_db(60, 600, 3);
        let (al, rows) = test_rows(&db, 150, 4);
        let r2 = search(&db, &al, &SearchOptions { spread_top: 10, ..SearchOptions::new(2) }, Work::none())
            .unwrap();
        assert_eq!(r2.ranking.len() as u128, n_subsets(20, 2));
        assert_eq!(r2.subsets, 190);
        assert!(r2.ranking.windows(2).all(|w| w[0].mean_mm <= w[1].mean_mm));
        assert_eq!(r2.by_spread.len(), 10);
        assert!(r2.by_spread.windows(2).all(|w| w[0].spread_mm >= w[1].spread_mm));
        // the spread list holds the same subsets as the top 10 by error
        let mut a: Vec<_> = r2.by_spread.iter().map(|s| s.markers.clone()).collect();
        let mut b: Vec<_> = r2.ranking[..10].iter().map(|s| s.markers.clone()).collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        // keeping fewer keeps the head of the ranking and the same spread pool
        let few = search(
            &db,
            &al,
            &SearchOptions { spread_top: 10, keep: 3, ..SearchOptions::new(2) },
            Work::none(),
        )
        .unwrap();
        assert_eq!(few.ranking, r2.ranking[..3]);
        assert_eq!(few.by_spread, r2.by_spread);
        // the best scored subset agrees with evaluate_set
        let t = PoseTable::new(&db);
        let (mean, std) = evaluate_set(&t, &rows, &r2.ranking[0].markers, Criterion::AllMarkers);
        assert!((mean - r2.ranking[0].mean_mm).abs() < 1e-4 && (std - r2.ranking[0].std_mm).abs() < 1e-3);
        // using every marker to choose the pose gives the lowest all-marker error
        let all: Vec<usize> = (0..20).collect();
        let (full, _) = evaluate_set(&t, &rows, &all, Criterion::AllMarkers);
        assert!(full <= r2.ranking[0].mean_mm + 1e-9, "{full} vs {}", r2.ranking[0].mean_mm);
        // the worst 2-set is much worse than the best: knuckles say nothing about the fingers
        assert!(r2.ranking.last().unwrap().mean_mm > 1.5 * r2.ranking[0].mean_mm);
    }

    #[test]
    fn subset_only_favours_rigid_markers() {
        // knuckles (joint 0) are rigid in the wrist frame: their own error is near the noise,
        // so Fig. 1's subset-only criterion ranks them first while they predict the hand badly
        let (_, db) = small_db(60, 600, 3);
        let (al, _) = test_rows(&db, 150, 4);
        let opts = SearchOptions { criterion: Criterion::SubsetOnly, ..SearchOptions::new(2) };
        let r = search(&db, &al, &opts, Work::none()).unwrap();
        assert!(r.ranking[0].names.iter().all(|n| n.ends_with("J0")), "{:?}", r.ranking[0].names);
        let all = search(&db, &al, &SearchOptions::new(2), Work::none()).unwrap();
        let knuckles = all.ranking.iter().find(|s| s.markers == r.ranking[0].markers).unwrap();
        assert!(knuckles.mean_mm > all.ranking[0].mean_mm * 1.5);
    }

    #[test]
    fn bad_requests_are_errors() {
        let (take, db) = small_db(10, 100, 1);
        let al = align_like_db(&db, &take).unwrap();
        assert_eq!(
            search(&db, &al, &SearchOptions::new(21), Work::none()).unwrap_err(),
            SearchError::TooManyMarkers { m: 21, candidates: 20 }
        );
        let less = take.select_markers(&["A0", "A1", "A2", "F0J0"]).unwrap();
        let e = align_like_db(&db, &less).unwrap_err();
        assert!(e.to_string().contains("F4J3"), "{e}");
    }

    #[test]
    fn measured_pruning_takes_pruning_early_and_plain_only_on_the_fastest_of_each() {
        // pruned frames first: nothing is decided before a pair
        assert_eq!(probe_decision([100, u64::MAX], 1), None);
        // a pair with pruning clearly faster decides at once
        assert_eq!(probe_decision([100, 200], 2), Some(true));
        // plain faster, or pruning only a little faster: time all the pairs
        assert_eq!(probe_decision([200, 100], 2), None);
        assert_eq!(probe_decision([100, 120], 4), None);
        assert_eq!(probe_decision([200, 100], 2 * PROBE_FRAMES), Some(false));
        assert_eq!(probe_decision([100, 120], 2 * PROBE_FRAMES), Some(true));
        // equal: pruning (its scores are the same; its worst case is the milder)
        assert_eq!(probe_decision([100, 100], 2 * PROBE_FRAMES), Some(true));
    }

    #[test]
    fn leaf_argmin_takes_the_first_minimum_in_every_lane_layout() {
        let mut r = crate::method::kmeans::SplitMix64(5);
        for case in 0..200 {
            // multiples of 8: short rows (a pruned table) pad to 8, the others to 16
            let n = 8 * (1 + case % 14);
            // few distinct values: many ties across lanes and accumulators
            let a: Vec<f32> = (0..n).map(|_| (r.next_u64() % 4) as f32).collect();
            let b: Vec<f32> = (0..n).map(|_| (r.next_u64() % 3) as f32).collect();
            let want = (0..n)
                .map(|i| (i as u32, a[i] + b[i]))
                .fold((0u32, f32::INFINITY), |m, x| if x.1 < m.1 { x } else { m });
            assert_eq!(argmin_sum(&a, &b), want, "portable, case {case}");
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                if n.is_multiple_of(16) {
                    // SAFETY: AVX2 is available.
                    assert_eq!(unsafe { avx2::argmin_sum_rows::<1>(&a, &b, n) }, [want], "avx2, case {case}");
                }
                // SAFETY: AVX2 is available.
                assert_eq!(unsafe { avx2::argmin_sum(&a, &b) }, want, "avx2 short rows, case {case}");
                // four rows at once, each a shifted copy: the same first minimum as each alone
                let rows: Vec<f32> =
                    (0..4).flat_map(|r| (0..n).map(move |i| (i + r) % n)).map(|i| b[i]).collect();
                let each: Vec<(u32, f32)> =
                    (0..4).map(|r| argmin_sum(&a, &rows[r * n..(r + 1) * n])).collect();
                if n.is_multiple_of(16) {
                    // SAFETY: as above.
                    assert_eq!(
                        unsafe { avx2::argmin_sum_rows::<4>(&a, &rows, n) }.to_vec(),
                        each,
                        "case {case}"
                    );
                    // SAFETY: as above.
                    assert_eq!(
                        unsafe { avx2::argmin_sum_rows::<3>(&a, &rows, n) }.to_vec(),
                        each[..3],
                        "case {case}"
                    );
                }
                assert_eq!(leaves::<false, 4>(&a, &rows, n).to_vec(), each, "portable rows, case {case}");
                // SAFETY: as above.
                assert_eq!(
                    unsafe { avx2::argmin_sum_rows_short::<4>(&a, &rows, n) }.to_vec(),
                    each,
                    "case {case}"
                );
                // fewer rows than a tournament of four: the same, row by row
                // SAFETY: as above.
                assert_eq!(unsafe { avx2::argmin_sum_rows_short::<3>(&a, &rows, n) }.to_vec(), each[..3]);
                // SAFETY: as above.
                assert_eq!(unsafe { avx2::argmin_sum_rows_short::<2>(&a, &rows, n) }.to_vec(), each[..2]);
            }
            // the inner nodes' sums and argmin, portable and AVX2: the same bits
            let sum: Vec<u32> = (0..n).map(|i| (a[i] + b[i]).to_bits()).collect();
            let mut out = vec![f32::NAN; n];
            assert_eq!(add_argmin(&mut out, &a, &b), want, "portable add_argmin, case {case}");
            assert_eq!(out.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), sum);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut out = vec![f32::NAN; n];
                // SAFETY: AVX2 is available.
                assert_eq!(
                    unsafe { avx2::add_argmin(&mut out, &a, &b) },
                    want,
                    "avx2 add_argmin, case {case}"
                );
                assert_eq!(out.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), sum, "case {case}");
                let mut out = vec![f32::NAN; n];
                // SAFETY: as above.
                unsafe { avx2::add_into(&mut out, &a, &b) };
                assert_eq!(out.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), sum, "case {case}");
            }
        }
    }

    #[test]
    fn the_vector_check_of_poses_keeps_the_poses_of_the_scalar_one() {
        let mut r = crate::method::kmeans::SplitMix64(8);
        let pp = 64;
        let (mut dropped, mut stayed) = (0, 0);
        for case in 0..300 {
            // every count of poses, some positions mapped to other poses (a compacted table)
            let n = 1 + case % pp;
            // past n, positions no pose holds: the vector check's loads there must stay in bounds
            let idx: Vec<u32> = (0..pp as u32)
                .map(|q| if (q as usize) < n { (q * 7 + case as u32) % pp as u32 } else { u32::MAX })
                .collect();
            let mut f = || (r.next_u64() % 9) as f32 - 4.0;
            let sums: Vec<f32> = (0..pp).map(|_| f()).collect();
            let bounds: Vec<f32> = (0..3 * pp).map(|_| f()).collect();
            let at: Vec<usize> = (0..1 + case % 3).map(|k| k * pp).collect();
            let (sj, margin) = (f(), 0.5 * (case % 3) as f32);
            let mut want = vec![0u32; pp];
            let check = Check { sums: &sums, sj, idx: &idx, n, bounds: &bounds, at: &at, pp, margin };
            let kept = keep_poses::<false>(&check, &mut want);
            (dropped, stayed) = (dropped + n - kept, stayed + kept);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut got = vec![u32::MAX; pp];
                // SAFETY: AVX2 is available.
                let k = unsafe { avx2::keep_poses(&check, &mut got) };
                assert_eq!((k, &got[..k]), (kept, &want[..kept]), "case {case}");
            }
        }
        // the check is a real one: poses go and poses stay
        assert!(dropped > 1000 && stayed > 1000, "{dropped} dropped, {stayed} kept");
    }
}
