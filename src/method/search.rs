//! Marker-set search (paper §2.1, Fig. 1): for every subset of m of the M candidate markers,
//! reconstruct each frame of a held-out test take by its nearest database pose under the
//! subset's ED (sum of the subset markers' Euclidean distances), and score the subset by the
//! error of that pose; rank all subsets, then re-rank the best by marker spread.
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
//! AVX2 version picked at run time). Work is split into fixed tiles of frames, processed in
//! parallel with rayon; each tile sums its error and error² per subset in f64 in frame order
//! and the tiles are combined in tile order, so the result does not depend on the thread count.
//! Memory is bounded by the tile size, never frames × poses × markers.
//!
//! # Bound
//!
//! A search ranks at most [`MAX_SUBSETS`] subsets ([`check_m`]): the count grows as the
//! binomial `C(M, m)` (184 756 for 10 of 20 candidates, 10¹⁷ for 30 of 60), and each subset
//! holds a score and two sums per tile of a wave.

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

/// Most m-subsets one search ranks: every m of up to 24 candidates, and 6 of 39 (a guitar
/// take's markers, 3.26 million subsets, measured at 1.73 GB). Each holds two f64 sums in each
/// of the wave's tiles and a score with its names, about 2.7 GB at the bound, until the search
/// keeps only what it reports (issue 14).
pub const MAX_SUBSETS: usize = 5_000_000;

/// How a subset's error on a frame is measured (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    #[default]
    AllMarkers,
    SubsetOnly,
}

/// Errors of the search.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SearchError {
    #[error("m = {m} markers asked for, but the database has {candidates} candidate markers")]
    TooManyMarkers { m: usize, candidates: usize },
    #[error("m must be at least 1")]
    ZeroM,
    #[error(
        "m = {m} of {candidates} candidate markers gives {subsets} subsets, more than the {max} a search ranks: give fewer candidates or another m"
    )]
    TooManySubsets { m: usize, candidates: usize, subsets: usize, max: usize },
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
}

/// Options of [`search`].
#[derive(Debug, Clone, Copy)]
pub struct SearchOptions {
    pub m: usize,
    pub criterion: Criterion,
    /// How many of the best subsets by error are re-ranked by spread.
    pub spread_top: usize,
}

impl SearchOptions {
    pub fn new(m: usize) -> SearchOptions {
        SearchOptions { m, criterion: Criterion::AllMarkers, spread_top: 50 }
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

/// The outcome of [`search`].
#[derive(Debug, Clone, Serialize)]
pub struct SearchResult {
    pub m: usize,
    pub criterion: Criterion,
    /// Every subset, best (lowest mean error) first; ties in subset order.
    pub ranking: Vec<SubsetScore>,
    /// The first `spread_top` of `ranking`, re-ranked by spread, largest first.
    pub by_spread: Vec<SubsetScore>,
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

#[inline(always)]
fn add_into(out: &mut [f32], a: &[f32], b: &[f32]) {
    for ((o, x), y) in out.chunks_exact_mut(8).zip(a.chunks_exact(8)).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            o[l] = x[l] + y[l];
        }
    }
}

/// Number of m-subsets of M, saturating at `usize::MAX`.
pub fn n_subsets(big_m: usize, m: usize) -> usize {
    if m > big_m {
        return 0;
    }
    let mut c: u128 = 1;
    for i in 0..m {
        // C(M, i + 1) = C(M, i) (M − i) / (i + 1), exact at every step
        match c.checked_mul((big_m - i) as u128) {
            Some(x) => c = x / (i + 1) as u128,
            None => return usize::MAX,
        }
    }
    usize::try_from(c).unwrap_or(usize::MAX)
}

/// Checks a subset size against `big_m` candidates: 1 ≤ m ≤ M and at most [`MAX_SUBSETS`]
/// subsets; returns their number.
pub fn check_m(big_m: usize, m: usize) -> Result<usize, SearchError> {
    if m == 0 {
        return Err(SearchError::ZeroM);
    }
    if m > big_m {
        return Err(SearchError::TooManyMarkers { m, candidates: big_m });
    }
    let subsets = n_subsets(big_m, m);
    if subsets > MAX_SUBSETS {
        return Err(SearchError::TooManySubsets { m, candidates: big_m, subsets, max: MAX_SUBSETS });
    }
    Ok(subsets)
}

/// Every m-subset of `0..big_m` in lexicographic order (the walk's order).
pub fn subsets(big_m: usize, m: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::with_capacity(n_subsets(big_m, m));
    if m == 0 || m > big_m {
        return out;
    }
    let mut c: Vec<usize> = (0..m).collect();
    loop {
        out.push(c.clone());
        let mut i = m;
        while i > 0 && c[i - 1] == big_m - m + i - 1 {
            i -= 1;
        }
        if i == 0 {
            return out;
        }
        c[i - 1] += 1;
        for k in i..m {
            c[k] = c[k - 1] + 1;
        }
    }
}

/// Per-thread scratch of the subset walk for one frame.
struct Walk {
    /// `D[j][pose]`, M × pp.
    d: Vec<f32>,
    /// All-marker error per pose (mean over M), pp.
    e: Vec<f32>,
    /// Prefix sums, levels 0..m-1, each pp (level 0 is zeros).
    levels: Vec<f32>,
}

/// Scores of one frame go here: subset counter → error.
struct Frame<'a> {
    t: &'a PoseTable,
    m: usize,
    criterion: Criterion,
    sums: &'a mut [f64],
    sumsq: &'a mut [f64],
}

#[inline(always)]
fn walk_frame<const AVX2: bool>(w: &mut Walk, f: &mut Frame<'_>, q: &[[f32; 3]]) {
    let (t, pp, big_m) = (f.t, f.t.pp, f.t.m);
    for (j, &qj) in q.iter().enumerate().take(big_m) {
        let row = &mut w.d[j * pp..(j + 1) * pp];
        row.iter_mut().for_each(|x| *x = 0.0);
        t.add_dist(j, qj, row);
    }
    if f.criterion == Criterion::AllMarkers {
        w.e.iter_mut().for_each(|x| *x = 0.0);
        for j in 0..big_m {
            for (e, d) in w.e.iter_mut().zip(&w.d[j * pp..(j + 1) * pp]) {
                *e += d;
            }
        }
        let inv = 1.0 / big_m as f32;
        w.e.iter_mut().for_each(|x| *x *= inv);
    }
    w.levels[..pp].iter_mut().for_each(|x| *x = 0.0);
    // iterative depth-first walk: prefixes (m − 1 markers) in lexicographic order, level sums
    // rebuilt only from the first changed position, then the leaf loop over the last marker
    let m = f.m;
    let k_pre = m - 1;
    let mut c: Vec<usize> = (0..k_pre).collect();
    let mut valid_from = 0;
    let mut counter = 0usize;
    let inv_m = 1.0 / m as f64;
    loop {
        for k in valid_from..k_pre {
            let (lo, hi) = w.levels.split_at_mut((k + 1) * pp);
            add_into(&mut hi[..pp], &lo[k * pp..], &w.d[c[k] * pp..(c[k] + 1) * pp]);
        }
        let prev = &w.levels[k_pre * pp..(k_pre + 1) * pp];
        let start = if k_pre == 0 { 0 } else { c[k_pre - 1] + 1 };
        for j in start..big_m {
            let (i, v) = leaf::<AVX2>(prev, &w.d[j * pp..(j + 1) * pp]);
            let err = match f.criterion {
                Criterion::AllMarkers => w.e[i as usize] as f64,
                Criterion::SubsetOnly => v as f64 * inv_m,
            };
            f.sums[counter] += err;
            f.sumsq[counter] += err * err;
            counter += 1;
        }
        // next prefix
        let Some(i) = (0..k_pre).rev().find(|&i| c[i] < big_m - m + i) else { break };
        c[i] += 1;
        for k in i + 1..k_pre {
            c[k] = c[k - 1] + 1;
        }
        valid_from = i;
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use std::arch::x86_64::*;

    /// [`argmin_sum`] with AVX2 intrinsics, two independent 8-lane accumulators.
    /// Same result as the portable version (first index on ties).
    #[target_feature(enable = "avx2")]
    pub(super) fn argmin_sum(a: &[f32], b: &[f32]) -> (u32, f32) {
        let n = a.len().min(b.len());
        debug_assert!(n.is_multiple_of(16));
        let mut best0 = _mm256_set1_ps(f32::INFINITY);
        let mut best1 = best0;
        let mut bi0 = _mm256_setzero_si256();
        let mut bi1 = bi0;
        let mut idx0 = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let mut idx1 = _mm256_setr_epi32(8, 9, 10, 11, 12, 13, 14, 15);
        let step = _mm256_set1_epi32(16);
        let mut k = 0;
        while k + 16 <= n {
            // SAFETY: k + 16 <= n and both slices hold at least n values.
            unsafe {
                let v0 =
                    _mm256_add_ps(_mm256_loadu_ps(a.as_ptr().add(k)), _mm256_loadu_ps(b.as_ptr().add(k)));
                let v1 = _mm256_add_ps(
                    _mm256_loadu_ps(a.as_ptr().add(k + 8)),
                    _mm256_loadu_ps(b.as_ptr().add(k + 8)),
                );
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
        // tie-aware reduction in registers: smaller value wins, equal values take the
        // smaller index (the first minimum, as the scalar loop)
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

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn walk_frame_avx2(w: &mut Walk, f: &mut Frame<'_>, q: &[[f32; 3]]) {
        walk_frame::<true>(w, f, q)
    }
}

/// The leaf: AVX2 intrinsics when compiled into the AVX2 walk, else the portable loop.
#[inline(always)]
fn leaf<const AVX2: bool>(a: &[f32], b: &[f32]) -> (u32, f32) {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: AVX2 = true only inside `walk_frame_avx2`, reached after feature detection.
        return unsafe { avx2::argmin_sum(a, b) };
    }
    argmin_sum(a, b)
}

fn walk_frame_dispatch(w: &mut Walk, f: &mut Frame<'_>, q: &[[f32; 3]]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function was compiled for.
        return unsafe { avx2::walk_frame_avx2(w, f, q) };
    }
    walk_frame::<false>(w, f, q)
}

/// Sum and sum of squares of the per-frame error of every m-subset (lexicographic order) over
/// `frames` (frame-major `n × M` wrist-frame positions, all present). The engine of [`search`].
pub fn score_subsets(
    table: &PoseTable,
    frames: &[[f32; 3]],
    m: usize,
    criterion: Criterion,
    work: Work<'_>,
) -> Result<(Vec<f64>, Vec<f64>), Cancelled> {
    let big_m = table.m;
    let n = frames.len() / big_m;
    let ns = n_subsets(big_m, m);
    let mut sums = vec![0.0f64; ns];
    let mut sumsq = vec![0.0f64; ns];
    if m == 0 || m > big_m {
        return Ok((sums, sumsq));
    }
    let n_tiles = n.div_ceil(TILE_FRAMES);
    let pp = table.pp;
    for wave in (0..n_tiles).step_by(WAVE_TILES) {
        work.check()?;
        type Sums = Result<(Vec<f64>, Vec<f64>), Cancelled>;
        let tiles: Vec<Sums> = (wave..(wave + WAVE_TILES).min(n_tiles))
            .into_par_iter()
            .map(|tile| {
                let mut w =
                    Walk { d: vec![0.0; big_m * pp], e: vec![0.0; pp], levels: vec![0.0; m.max(1) * pp] };
                let (mut s, mut s2) = (vec![0.0f64; ns], vec![0.0f64; ns]);
                for fi in tile * TILE_FRAMES..((tile + 1) * TILE_FRAMES).min(n) {
                    work.check()?;
                    let mut fr = Frame { t: table, m, criterion, sums: &mut s, sumsq: &mut s2 };
                    walk_frame_dispatch(&mut w, &mut fr, &frames[fi * big_m..(fi + 1) * big_m]);
                }
                Ok((s, s2))
            })
            .collect();
        for r in tiles {
            let (s, s2) = r?;
            sums.iter_mut().zip(&s).for_each(|(a, b)| *a += b);
            sumsq.iter_mut().zip(&s2).for_each(|(a, b)| *a += b);
        }
        work.report(((wave + WAVE_TILES).min(n_tiles)) as f32 / n_tiles as f32);
    }
    Ok((sums, sumsq))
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

/// Ranks every m-subset of the database's candidates on the aligned test take (see the module
/// docs). `test` must have the database's candidates in the database's order
/// ([`align_like_db`]).
pub fn search(
    db: &PoseDb,
    test: &Aligned,
    opts: &SearchOptions,
    work: Work<'_>,
) -> Result<SearchResult, SearchError> {
    let big_m = db.n_markers();
    if db.p() == 0 {
        return Err(SearchError::EmptyDb);
    }
    check_m(big_m, opts.m)?;
    if test.markers != db.markers() {
        let missing = db.markers().iter().filter(|n| !test.markers.contains(n)).cloned().collect();
        return Err(SearchError::LayoutMismatch { missing });
    }
    let (rows, skipped) = complete_frames(test);
    let n = rows.len() / big_m;
    if n == 0 {
        return Err(SearchError::NoCompleteFrames { skipped });
    }
    let table = PoseTable::new(db);
    let (sums, sumsq) = score_subsets(&table, &rows, opts.m, opts.criterion, work)?;
    let pd = pairwise_mean_distances(db);
    let mut ranking: Vec<SubsetScore> = subsets(big_m, opts.m)
        .into_iter()
        .zip(sums.iter().zip(&sumsq))
        .map(|(set, (&s, &s2))| {
            let mean = s / n as f64;
            let var = (s2 / n as f64 - mean * mean).max(0.0);
            SubsetScore {
                names: set.iter().map(|&j| db.markers()[j].clone()).collect(),
                spread_mm: spread_of(&pd, big_m, &set),
                markers: set,
                mean_mm: mean,
                std_mm: var.sqrt(),
            }
        })
        .collect();
    // stable sort: ties keep the lexicographic order
    ranking.sort_by(|a, b| a.mean_mm.total_cmp(&b.mean_mm));
    let mut by_spread: Vec<SubsetScore> = ranking.iter().take(opts.spread_top).cloned().collect();
    by_spread.sort_by(|a, b| b.spread_mm.total_cmp(&a.spread_mm));
    Ok(SearchResult {
        m: opts.m,
        criterion: opts.criterion,
        ranking,
        by_spread,
        frames_used: n,
        frames_skipped: skipped,
    })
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
/// for tests and for the benchmark's speed-up figure. Returns `(sums, sums of squares)` like
/// [`score_subsets`].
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

    #[test]
    fn subsets_are_lexicographic_and_counted() {
        let s = subsets(5, 3);
        assert_eq!(s.len(), 10);
        assert_eq!(n_subsets(5, 3), 10);
        assert_eq!(n_subsets(20, 6), 38760);
        assert_eq!(n_subsets(60, 30), 118_264_581_564_861_424);
        assert_eq!(n_subsets(200, 100), usize::MAX, "saturates instead of overflowing");
        assert_eq!(check_m(20, 10), Ok(184_756));
        assert_eq!(check_m(20, 0), Err(SearchError::ZeroM));
        assert_eq!(check_m(20, 21), Err(SearchError::TooManyMarkers { m: 21, candidates: 20 }));
        let e = check_m(60, 30).unwrap_err();
        assert!(matches!(e, SearchError::TooManySubsets { subsets: 118_264_581_564_861_424, .. }), "{e:?}");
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
        for m in [1, 3, 20] {
            for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
                let (s, s2) = score_subsets(&t, &rows, m, c, Work::none()).unwrap();
                let (ns, ns2) = score_subsets_naive(db.poses_mm(), &rows, 20, m, c);
                assert_eq!(s.len(), ns.len());
                for i in 0..s.len() {
                    assert!((s[i] - ns[i]).abs() <= 1e-6 * ns[i].abs().max(1.0), "m={m} {c:?} subset {i}");
                    assert!((s2[i] - ns2[i]).abs() <= 1e-6 * ns2[i].abs().max(1.0));
                }
            }
        }
    }

    #[test]
    fn deterministic_on_any_thread_count_and_cancellable() {
        let (_, db) = small_db(50, 400, 2);
        let (_, rows) = test_rows(&db, 200, 5);
        let t = PoseTable::new(&db);
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let a = one.install(|| score_subsets(&t, &rows, 4, Criterion::AllMarkers, Work::none()).unwrap());
        let b = three.install(|| score_subsets(&t, &rows, 4, Criterion::AllMarkers, Work::none()).unwrap());
        assert_eq!(a, b);
        let cancel = std::sync::atomic::AtomicBool::new(true);
        let w = Work::new(&cancel, &|_| {});
        assert_eq!(score_subsets(&t, &rows, 4, Criterion::AllMarkers, w), Err(Cancelled));
    }

    #[test]
    fn ranking_is_sorted_full_set_is_the_floor_and_spread_reranks() {
        let (_, db) = small_db(60, 600, 3);
        let (al, rows) = test_rows(&db, 150, 4);
        let r2 = search(&db, &al, &SearchOptions { spread_top: 10, ..SearchOptions::new(2) }, Work::none())
            .unwrap();
        assert_eq!(r2.ranking.len(), n_subsets(20, 2));
        assert!(r2.ranking.windows(2).all(|w| w[0].mean_mm <= w[1].mean_mm));
        assert_eq!(r2.by_spread.len(), 10);
        assert!(r2.by_spread.windows(2).all(|w| w[0].spread_mm >= w[1].spread_mm));
        // the spread list holds the same subsets as the top 10 by error
        let mut a: Vec<_> = r2.by_spread.iter().map(|s| s.markers.clone()).collect();
        let mut b: Vec<_> = r2.ranking[..10].iter().map(|s| s.markers.clone()).collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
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
    fn leaf_argmin_takes_the_first_minimum_in_every_lane_layout() {
        let mut r = crate::method::kmeans::SplitMix64(5);
        for case in 0..200 {
            let n = 16 * (1 + case % 7);
            // few distinct values: many ties across lanes and accumulators
            let a: Vec<f32> = (0..n).map(|_| (r.next_u64() % 4) as f32).collect();
            let b: Vec<f32> = (0..n).map(|_| (r.next_u64() % 3) as f32).collect();
            let want = (0..n)
                .map(|i| (i as u32, a[i] + b[i]))
                .fold((0u32, f32::INFINITY), |m, x| if x.1 < m.1 { x } else { m });
            assert_eq!(argmin_sum(&a, &b), want, "portable, case {case}");
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 is available.
                assert_eq!(unsafe { avx2::argmin_sum(&a, &b) }, want, "avx2, case {case}");
            }
        }
    }
}
