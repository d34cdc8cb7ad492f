//! The walk kernel: the depth-first walk of one block over a tile of frames, its prefix sums, leaves and their dispatch to the AVX2 versions.

use super::*;

/// Argmin of `a + b` without storing the sum (the leaf of the subset walk).
#[inline(always)]
pub(super) fn argmin_sum(a: &[f32], b: &[f32]) -> (u32, f32) {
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
pub(super) fn add_argmin(out: &mut [f32], a: &[f32], b: &[f32]) -> (u32, f32) {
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
pub(super) fn add_into(out: &mut [f32], a: &[f32], b: &[f32]) {
    for ((o, x), y) in out.chunks_exact_mut(8).zip(a.chunks_exact(8)).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            o[l] = x[l] + y[l];
        }
    }
}

/// The poses a subtree still scores: a compacted copy of the distance rows of markers
/// `first..M` for the poses `idx` (ascending, so the first minimum stays the first), padded
/// with +∞ to a multiple of 8 when under [`ROWS_MIN_POSES`] poses, else of 16.
pub(super) struct Tab {
    pub(super) n: usize,
    pub(super) np: usize,
    pub(super) first: usize,
    /// Position of the reference pose (never dropped).
    pub(super) jpos: usize,
    pub(super) idx: Vec<u32>,
    /// The all-marker error of each pose (its mean distance, mm), when that is the criterion.
    pub(super) err: Vec<f64>,
    pub(super) rows: Vec<f32>,
}

impl Tab {
    #[inline(always)]
    pub(super) fn row(&self, t: usize) -> &[f32] {
        let at = (t - self.first) * self.np;
        &self.rows[at..at + self.np]
    }
}

/// Per-thread scratch of the subset walk for one frame.
pub(super) struct Walk {
    /// `tabs[0]`: every pose (its rows are `D[j][pose]`, M × pp); `tabs[d]`: the poses a
    /// depth-d node kept for its subtree.
    pub(super) tabs: Vec<Tab>,
    /// The table each depth's node sums in (`tab_at[d] ≤ d`).
    pub(super) tab_at: Vec<usize>,
    /// All-marker error per pose (mean over M), pp.
    pub(super) e: Vec<f32>,
    /// Prefix sums, levels 0..hi-1, each pp (level 0 is zeros), in the table of their depth.
    pub(super) levels: Vec<f32>,
    /// `bounds[(s · kmax + k − 1) · pp + pose]`: the sum of the k smallest of
    /// `D[t][pose] − D[t][ref]` over the markers `t ≥ s`, for the frame's reference pose.
    pub(super) bounds: Vec<f32>,
    /// The frame's margin of the pruning test (mm).
    pub(super) margin: f32,
    /// Positions a node keeps (scratch).
    pub(super) keep: Vec<u32>,
    /// The current subset.
    pub(super) c: Vec<usize>,
    /// Next slot per depth.
    pub(super) slot: Vec<usize>,
    /// Poses dropped for a subtree, summed over the nodes (the tests' evidence of pruning).
    pub(super) dropped: u64,
    /// Whether this frame's nodes prune ([`Prune::Measured`]: the first tiles of a pass time
    /// frames both ways and the pass keeps the faster; the scores are the same either way).
    pub(super) on: bool,
}

impl Walk {
    pub(super) fn new(big_m: usize, pp: usize, hi: usize, kmax: usize) -> Walk {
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
    pub(super) fn prepare_bounds(&mut self, p: usize, pp: usize, big_m: usize, kmax: usize, hi: usize) {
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
    pub(super) fn bounds_k<const K: usize>(&mut self, pp: usize, big_m: usize, js: usize) {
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
    pub(super) fn prune<const AVX2: bool>(
        &mut self,
        nd: usize,
        s: usize,
        p: &Pruning,
        pp: usize,
        big_m: usize,
    ) {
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

/// Index and value of the first minimum (scalar; `v` not empty).
#[inline(always)]
pub(super) fn reduce_first_min(v: &[f32]) -> (usize, f32) {
    v.iter().enumerate().fold((0, f32::INFINITY), |m, (i, &x)| if x < m.1 { (i, x) } else { m })
}

/// Where one frame's scores go: slot → error and error².
pub(super) struct Sink<'a> {
    pub(super) criterion: Criterion,
    /// Per slot: the sum of errors and of their squares.
    pub(super) sums: &'a mut [[f64; 2]],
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
pub(super) fn walk_block<const AVX2: bool>(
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
/// The leaf: AVX2 intrinsics when compiled into the AVX2 walk, else the portable loop.
#[inline(always)]
pub(super) fn leaf<const AVX2: bool>(a: &[f32], b: &[f32]) -> (u32, f32) {
    leaves::<AVX2, 1>(a, b, b.len())[0]
}

/// Rows shorter than this are leaves of a pruned subtree: [`avx2::argmin_sum`] there.
pub(super) const ROWS_MIN_POSES: usize = 64;

/// `R` leaves of one parent: the first minimum of `a + row` for `R` rows, the r-th
/// `rows[r · stride..][..a.len()]`, as [`leaf`] gives each.
#[inline(always)]
pub(super) fn leaves<const AVX2: bool, const R: usize>(
    a: &[f32],
    rows: &[f32],
    stride: usize,
) -> [(u32, f32); R] {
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
pub(super) fn node_add<const AVX2: bool>(out: &mut [f32], a: &[f32], b: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: AVX2 = true only inside `walk_block_avx2`, reached after feature detection.
        return unsafe { avx2::add_into(out, a, b) };
    }
    add_into(out, a, b)
}

/// [`add_argmin`] of an inner node that is ranked itself, dispatched as [`node_add`].
#[inline(always)]
pub(super) fn node_add_argmin<const AVX2: bool>(out: &mut [f32], a: &[f32], b: &[f32]) -> (u32, f32) {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: as in `node_add`.
        return unsafe { avx2::add_argmin(out, a, b) };
    }
    add_argmin(out, a, b)
}

pub(super) fn walk_block_dispatch(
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
