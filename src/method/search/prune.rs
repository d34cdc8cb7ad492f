//! Pruning poses that cannot win a subtree (see the module docs): the decision, the bounds and the check.

use super::*;

/// The largest completion size k a node's check looks at: a node with a ranked size more than
/// this below it does not prune (its bound would be loose and its table large).
pub(super) const PRUNE_K: usize = 7;
/// A node prunes when its subtree visits at least this many times the nodes the check and
/// the copy of its candidate rows cost (per surviving pose, both).
pub(super) const PRUNE_PAYOFF: u128 = 4;
/// Relative margin of the pruning test over the largest distance of the frame times the
/// depth: far above f32 rounding of the sums (about 1e-6), far below any distance that matters.
pub(super) const PRUNE_MARGIN: f32 = 4e-5;

/// Frames a tile times pruned and as many plain, alternating, before it keeps the faster
/// ([`Prune::Measured`]).
pub(super) const PROBE_FRAMES: usize = 3;
/// A pass's decision on pruning, shared by its blocks' tiles.
pub(super) const UNDECIDED: u8 = 0;
pub(super) const PRUNE_ON: u8 = 1;
pub(super) const PRUNE_OFF: u8 = 2;

/// [`Prune::Measured`]'s decision after `probed` frames, pruned and plain alternating, whose
/// fastest took `fastest` = [pruned, plain] ns: `Some(prune)`, or `None` to time more.
/// Pruning, the safe side (plain can cost 10× at large m, pruning 1.3× at m = 3), is taken as
/// soon as a pair shows it clearly faster; plain only on the fastest of [`PROBE_FRAMES`] each,
/// so that a frame preempted midway does not turn pruning off.
pub(super) fn probe_decision(fastest: [u64; 2], probed: usize) -> Option<bool> {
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
pub(super) struct Pruning {
    pub(super) ks: Vec<Vec<Vec<usize>>>,
    /// The largest k of any node (0: no node prunes, no bounds are prepared).
    pub(super) kmax: usize,
}

impl Pruning {
    pub(super) fn off(big_m: usize, hi: usize) -> Pruning {
        Pruning { ks: vec![vec![Vec::new(); big_m + 1]; hi + 1], kmax: 0 }
    }

    pub(super) fn new(big_m: usize, hi: usize, eval: &[bool]) -> Pruning {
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

/// One node's check of its poses ([`keep_poses`]): pose `idx[q]` (position `q < n`) loses
/// when `sums[q] − sj + bounds[a + idx[q]] > margin` for every bound row `a` of `at` (each
/// `pp` long).
pub(super) struct Check<'a> {
    pub(super) sums: &'a [f32],
    pub(super) sj: f32,
    pub(super) idx: &'a [u32],
    pub(super) n: usize,
    pub(super) bounds: &'a [f32],
    pub(super) at: &'a [usize],
    pub(super) pp: usize,
    pub(super) margin: f32,
}

/// The positions of [`Check`]'s poses that can still win, into `keep` (ascending), and their
/// count. Branch-free: whether a pose is kept is a coin toss the branch predictor loses.
#[inline(always)]
pub(super) fn keep_poses<const AVX2: bool>(c: &Check<'_>, keep: &mut [u32]) -> usize {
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
pub(super) unsafe fn gather<T: Copy>(src: &[T], keep: &[u32], kept: usize, dst: &mut [T]) {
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
pub(super) fn gather_in_place(v: &mut [f32], keep: &[u32], kept: usize) {
    for k in 0..kept {
        v[k] = v[keep[k] as usize];
    }
}
