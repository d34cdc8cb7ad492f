//! The walks of a search: the passes over the subset tree and the blocks of subtrees each is cut into.

use super::*;

/// One walk over the subset tree: the ranked depths `eval` (sizes) up to `hi`, cut into blocks
/// of subtrees rooted at depth `l`.
#[derive(Debug, Clone)]
pub(super) struct Pass {
    pub(super) big_m: usize,
    pub(super) hi: usize,
    pub(super) l: usize,
    /// `eval[d]`: subsets of size d are ranked (len hi + 1).
    pub(super) eval: Vec<bool>,
    /// `next_eval[d]`: the smallest ranked size ≥ d (len hi + 1).
    pub(super) next_eval: Vec<usize>,
    /// `1 / d` per depth, as the subset-only error divides.
    pub(super) inv: Vec<f64>,
    /// Most ranked subsets per block ([`BLOCK_NODES`]; smaller in tests).
    pub(super) block: usize,
    /// Which nodes drop poses that cannot win below them.
    pub(super) pruning: Pruning,
}

impl Pass {
    pub(super) fn new(big_m: usize, depths: &[usize], l: usize, block: usize) -> Pass {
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
    pub(super) fn subtree_nodes(&self, last: Option<usize>) -> u128 {
        let rest = last.map_or(self.big_m, |c| self.big_m - 1 - c);
        (self.l.max(1)..=self.hi)
            .filter(|&d| self.eval[d])
            .fold(0u128, |a, d| a.saturating_add(n_subsets(rest, d - self.l)))
    }
}

/// The passes that rank the sorted, distinct sizes `depths`: the shallowest root depth whose
/// first (largest) subtree fits a block; sizes above the roots go to a pass of their own.
pub(super) fn plan(big_m: usize, depths: &[usize], block: usize) -> Vec<Pass> {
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
pub(super) struct Block {
    /// `l` markers per root, flat.
    pub(super) roots: Vec<usize>,
    pub(super) n_roots: usize,
    /// Start of each depth's slots in the block's sums (len hi + 1).
    pub(super) offset: Vec<usize>,
    /// Ranked subsets of each depth (len hi + 1).
    pub(super) count: Vec<usize>,
    pub(super) nodes: usize,
}

/// The roots of a pass in lexicographic order, cut into blocks.
pub(super) struct Blocks<'a> {
    pub(super) pass: &'a Pass,
    /// The next root, `None` when done.
    pub(super) next: Option<Vec<usize>>,
}

impl<'a> Blocks<'a> {
    pub(super) fn new(pass: &'a Pass) -> Blocks<'a> {
        let first = (pass.l <= pass.big_m).then(|| (0..pass.l).collect());
        Blocks { pass, next: first }
    }

    pub(super) fn advance(&mut self) {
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
