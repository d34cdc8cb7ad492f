//! Ranking: the top-K per size, the blocks scored on the CPU or a `BlockScorer`, and their order.

use super::*;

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
pub(super) struct ByError(Ranked);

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
pub(super) struct TopK {
    pub(super) k: usize,
    pub(super) heap: BinaryHeap<ByError>,
}

impl TopK {
    /// Whether a subset scoring `mean` at `index` enters.
    pub(super) fn wants(&self, mean: f64, index: u64) -> bool {
        if self.heap.len() < self.k {
            return true;
        }
        self.heap.peek().is_some_and(|w| {
            mean.total_cmp(&w.0.mean_mm).then(index.cmp(&w.0.index)) == std::cmp::Ordering::Less
        })
    }

    pub(super) fn offer(&mut self, r: Ranked) {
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
pub(super) struct BlockSums {
    pub(super) sums: Vec<f64>,
    pub(super) sumsq: Vec<f64>,
    pub(super) dropped: u64,
}

/// Scores every test frame of `frames` for the ranked subsets of `block` on the CPU (waves of
/// [`WAVE_TILES`] tiles in parallel), pruning as the pass's `decided` says or deciding it;
/// `on_frames` gets the frames finished after each wave.
#[allow(clippy::too_many_arguments)]
pub(super) fn score_block_cpu(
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
