//! Deterministic marker dropping, to test reconstruction under occlusion: a seeded mask of
//! missing samples over chosen markers of a take, either independent samples
//! ([`DropPattern::Random`]) or runs of consecutive frames ([`DropPattern::Runs`], 10..=60
//! frames by default, as a marker hidden behind the hand or an object is).
//!
//! The fraction is of the chosen markers' samples that were present: exactly
//! `round(fraction × present)` samples are dropped for `Random`; for `Runs` whole runs are
//! dropped until the target is reached, so the last run may pass it by less than one run.
//! Runs never touch or overlap an earlier run of the same marker, so every run of missing
//! samples the dropper makes has a length in the requested range (a run may still meet
//! samples that were missing in the source).

use serde::Serialize;

use crate::method::kmeans::SplitMix64;
use crate::take::{Take, TakeError};

/// How samples go missing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum DropPattern {
    /// Independent samples.
    Random,
    /// Runs of `min..=max` consecutive frames of one marker.
    Runs { min: usize, max: usize },
}

impl DropPattern {
    /// Runs of 10 to 60 frames (about 0.1 to 0.5 s at 120 Hz).
    pub const OCCLUSION: DropPattern = DropPattern::Runs { min: 10, max: 60 };
}

/// Errors of dropping.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OcclusionError {
    #[error(transparent)]
    Take(#[from] TakeError),
    #[error("drop fraction must be in 0..1, got {fraction}")]
    BadFraction { fraction: f64 },
    #[error("run lengths must satisfy 1 <= min <= max, got {min}..={max}")]
    BadRuns { min: usize, max: usize },
}

/// What was dropped.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dropped {
    /// Samples of the chosen markers present before dropping.
    pub present_before: usize,
    /// Samples dropped.
    pub dropped: usize,
    /// `dropped / present_before`.
    pub fraction: f64,
    /// Runs made (`Random`: 0).
    pub runs: usize,
}

/// Drops samples of `markers` in `take` (in place) with the pattern, deterministic in `seed`.
pub fn drop_markers<S: AsRef<str>>(
    take: &mut Take,
    markers: &[S],
    fraction: f64,
    pattern: DropPattern,
    seed: u64,
) -> Result<Dropped, OcclusionError> {
    if !(0.0..1.0).contains(&fraction) {
        return Err(OcclusionError::BadFraction { fraction });
    }
    if let DropPattern::Runs { min, max } = pattern
        && (min == 0 || min > max)
    {
        return Err(OcclusionError::BadRuns { min, max });
    }
    let cols = take.marker_indices(markers)?;
    let n = take.n_frames();
    let present_before: usize = cols.iter().map(|&c| (0..n).filter(|&f| take.is_present(f, c)).count()).sum();
    let target = (fraction * present_before as f64).round() as usize;
    let mut rng = SplitMix64(seed ^ 0x0CC1_D0DE);
    let mut below = |k: usize| (rng.next_u64() % k.max(1) as u64) as usize;
    let mut dropped = 0usize;
    let mut runs = 0usize;
    if target > 0 && !cols.is_empty() {
        match pattern {
            DropPattern::Random => {
                // a seeded shuffle of the present samples, the first `target` go
                let view: &Take = take;
                let mut cells: Vec<(usize, usize)> = cols
                    .iter()
                    .flat_map(|&c| (0..n).filter(move |&f| view.is_present(f, c)).map(move |f| (f, c)))
                    .collect();
                for i in 0..target {
                    let j = i + below(cells.len() - i);
                    cells.swap(i, j);
                    take.set_missing(cells[i].0, cells[i].1);
                }
                dropped = target;
            }
            DropPattern::Runs { min, max } => {
                // `taken[c][f]`: frame f of column c is in a run (or next to one)
                let mut taken = vec![vec![false; n]; cols.len()];
                let mut misses = 0usize;
                while dropped < target && misses < 10_000 {
                    let len = min + below(max - min + 1);
                    if len > n {
                        break;
                    }
                    let k = below(cols.len());
                    let start = below(n - len + 1);
                    let lo = start.saturating_sub(1);
                    let hi = (start + len + 1).min(n);
                    if taken[k][lo..hi].iter().any(|&t| t) {
                        misses += 1;
                        continue;
                    }
                    misses = 0;
                    taken[k][start..start + len].iter_mut().for_each(|t| *t = true);
                    for f in start..start + len {
                        if take.is_present(f, cols[k]) {
                            take.set_missing(f, cols[k]);
                            dropped += 1;
                        }
                    }
                    runs += 1;
                }
            }
        }
    }
    Ok(Dropped {
        present_before,
        dropped,
        fraction: if present_before == 0 { 0.0 } else { dropped as f64 / present_before as f64 },
        runs,
    })
}

/// Lengths of the runs of missing samples of marker column `c` (in frame order).
pub fn missing_runs(take: &Take, c: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut run = 0;
    for f in 0..take.n_frames() {
        if take.is_present(f, c) {
            if run > 0 {
                out.push(run);
            }
            run = 0;
        } else {
            run += 1;
        }
    }
    if run > 0 {
        out.push(run);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::synth;

    #[test]
    fn runs_hit_the_fraction_with_lengths_in_range_and_are_deterministic() {
        let base = synth::hand_take(3000, 1, &synth::SynthOptions::default());
        let set = ["F0J3", "F2J3", "F4J2"];
        for &frac in &[0.1, 0.3] {
            let mut t = base.clone();
            let d = drop_markers(&mut t, &set, frac, DropPattern::OCCLUSION, 7).unwrap();
            assert_eq!(d.present_before, 9000);
            // at most one run past the target
            assert!(d.fraction >= frac && d.fraction < frac + 60.0 / 9000.0, "{d:?}");
            let mut total = 0;
            for n in &set {
                let c = t.marker_index(n).unwrap();
                for r in missing_runs(&t, c) {
                    assert!((10..=60).contains(&r), "run of {r}");
                    total += r;
                }
            }
            assert_eq!(total, d.dropped);
            assert!(d.runs > 0 && d.runs * 10 <= d.dropped && d.dropped <= d.runs * 60);
            // other markers untouched
            let o = t.marker_index("F1J3").unwrap();
            assert!((0..3000).all(|f| t.is_present(f, o)));
            // same seed, same mask; another seed, another mask
            let mut again = base.clone();
            drop_markers(&mut again, &set, frac, DropPattern::OCCLUSION, 7).unwrap();
            assert_eq!(again, t);
            let mut other = base.clone();
            drop_markers(&mut other, &set, frac, DropPattern::OCCLUSION, 8).unwrap();
            assert_ne!(other, t);
        }
    }

    #[test]
    fn random_drops_exactly_and_mostly_single_samples() {
        let mut t = synth::hand_take(2000, 1, &synth::SynthOptions::default());
        let d = drop_markers(&mut t, &["F0J3", "F1J3"], 0.25, DropPattern::Random, 3).unwrap();
        assert_eq!(d.dropped, 1000);
        let c = t.marker_index("F0J3").unwrap();
        let runs = missing_runs(&t, c);
        let mean = runs.iter().sum::<usize>() as f64 / runs.len() as f64;
        assert!(mean < 2.0, "mean run {mean}");
    }

    #[test]
    fn bad_arguments_are_errors() {
        let mut t = synth::hand_take(100, 1, &synth::SynthOptions::default());
        assert!(matches!(
            drop_markers(&mut t, &["F0J3"], 1.0, DropPattern::Random, 1),
            Err(OcclusionError::BadFraction { .. })
        ));
        assert!(matches!(
            drop_markers(&mut t, &["F0J3"], 0.1, DropPattern::Runs { min: 5, max: 2 }, 1),
            Err(OcclusionError::BadRuns { .. })
        ));
        let e = drop_markers(&mut t, &["nope"], 0.1, DropPattern::Random, 1).unwrap_err();
        assert!(e.to_string().contains("nope"), "{e}");
        let d = drop_markers(&mut t, &["F0J3"], 0.0, DropPattern::OCCLUSION, 1).unwrap();
        assert_eq!(d.dropped, 0);
    }
}
