//! The subsets themselves: their number, the check of a size, their lexicographic order and the rank of one.

use super::*;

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
pub(super) fn next_combination(c: &mut [usize], big_m: usize) -> bool {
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
pub(super) fn unrank(big_m: usize, m: usize, mut rank: u128) -> Vec<usize> {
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
