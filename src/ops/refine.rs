//! The candidates a corpus can serve: the markers every take holds, each physical marker once,
//! and only markers present in enough of the corpus frames. Every marker left out gets a
//! [`CorpusNote`] naming it, why, and the file concerned; the command line prints them, the
//! `--json` output and the app's Data panel list them.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::layout::HandLayout;
use crate::method::align::Aligned;
use crate::method::coverage::{self, Coincident, MarkerCoverage};
use crate::take::Take;

/// How a corpus picks its candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorpusOptions {
    /// Least coverage (fraction of the frames with a wrist frame) a candidate needs; 0 keeps
    /// every marker.
    pub min_coverage: f64,
    /// Takes of the other hand than the corpus's are mirrored onto it in the wrist frame
    /// ([`crate::method::align::Aligned::mirrored`]) instead of refused.
    pub mirror: bool,
    /// Takes whose hand sizes differ by more than [`super::corpus::MAX_HAND_RATIO`] are each
    /// scaled to the corpus's mean hand instead of refused (`--scale-hand`).
    pub scale_hand: bool,
    /// The unit of the corpus files' numbers (`--units`); `None`: decided from the data.
    pub units: Option<crate::take::Units>,
}

impl Default for CorpusOptions {
    fn default() -> Self {
        CorpusOptions { min_coverage: coverage::MIN_COVERAGE, mirror: false, scale_hand: false, units: None }
    }
}

/// Why a candidate marker was left out (or a take is scored on fewer markers).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CorpusNote {
    /// A corpus take lacks candidates of the layout: the corpus uses the markers all share.
    Lacks { path: PathBuf, markers: Vec<String> },
    /// A candidate is another one under a second name.
    Coincident { kept: String, dropped: String, max_mm: f32 },
    /// A candidate is present in too few of the corpus frames.
    LowCoverage { marker: String, fraction: f64, threshold: f64, per_file: Vec<(PathBuf, f64)> },
    /// A test take lacks candidates of the corpus: it is scored on the markers it has.
    TestLacks { path: PathBuf, markers: Vec<String>, scored_on: usize },
}

impl std::fmt::Display for CorpusNote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CorpusNote::Lacks { path, markers } => write!(
                f,
                "{} lacks {}: left out of the candidates of every take",
                file_name(path),
                markers.join(", ")
            ),
            CorpusNote::Coincident { kept, dropped, max_mm } => write!(
                f,
                "{dropped} coincides with {kept} in every frame (at most {max_mm:.3} mm apart): one marker, kept as {kept}"
            ),
            CorpusNote::LowCoverage { marker, fraction, threshold, per_file } => {
                let files: Vec<String> =
                    per_file.iter().map(|(p, c)| format!("{} {:.1}%", file_name(p), 100.0 * c)).collect();
                write!(
                    f,
                    "{marker} left out: coverage {:.1}% is below {:.0}% ({})",
                    100.0 * fraction,
                    100.0 * threshold,
                    files.join(", ")
                )
            }
            CorpusNote::TestLacks { path, markers, scored_on } => write!(
                f,
                "{} lacks {}: scored on the {scored_on} candidates it has",
                file_name(path),
                markers.join(", ")
            ),
        }
    }
}

fn file_name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| p.display().to_string())
}

/// The layout with the candidates every take of `takes` (with their paths) holds, less the
/// markers coincident with an alignment marker or an earlier candidate; what was left out, as
/// notes.
pub fn shared_markers(layout: &HandLayout, takes: &[(&Take, PathBuf)]) -> (HandLayout, Vec<CorpusNote>) {
    let mut notes = Vec::new();
    let mut l = layout.clone();
    for (t, path) in takes {
        let lacks: Vec<String> =
            layout.candidates.iter().filter(|c| t.marker_index(c).is_none()).cloned().collect();
        if !lacks.is_empty() {
            l.candidates.retain(|c| !lacks.contains(c));
            notes.push(CorpusNote::Lacks { path: path.clone(), markers: lacks });
        }
    }
    let raw: Vec<&Take> = takes.iter().map(|(t, _)| *t).collect();
    // alignment markers first, so a candidate on an alignment marker is the one dropped
    let names: Vec<String> = l.align.iter().chain(&l.candidates).cloned().collect();
    for Coincident { kept, dropped, max_mm } in coverage::coincident(&raw, &names) {
        if l.align.contains(&dropped) {
            // two alignment markers on one point: the wrist frame refuses them itself
            continue;
        }
        l.candidates.retain(|c| *c != dropped);
        notes.push(CorpusNote::Coincident { kept, dropped, max_mm });
    }
    (l, notes)
}

/// The candidates of `aligned` (one take per path) whose corpus coverage is below
/// `min_coverage`, as notes, with the coverage of every candidate.
pub fn low_coverage(
    aligned: &[Aligned],
    paths: &[PathBuf],
    min_coverage: f64,
) -> (Vec<MarkerCoverage>, Vec<CorpusNote>) {
    let all = coverage::coverage(aligned);
    let per_take: Vec<Vec<MarkerCoverage>> =
        aligned.iter().map(|a| coverage::coverage(std::slice::from_ref(a))).collect();
    let notes = all
        .iter()
        .enumerate()
        .filter(|(_, c)| c.fraction < min_coverage)
        .map(|(j, c)| CorpusNote::LowCoverage {
            marker: c.name.clone(),
            fraction: c.fraction,
            threshold: min_coverage,
            per_file: paths.iter().cloned().zip(per_take.iter().map(|t| t[j].fraction)).collect(),
        })
        .collect();
    (all, notes)
}

/// The layout restricted to the candidates `test` holds, with a note naming the test's file
/// when it lacks some; `None` for the layout when it holds none of them.
pub fn for_test(layout: &HandLayout, test: &Take, path: &Path) -> (Option<HandLayout>, Option<CorpusNote>) {
    let lacks: Vec<String> =
        layout.candidates.iter().filter(|c| test.marker_index(c).is_none()).cloned().collect();
    if lacks.is_empty() {
        return (Some(layout.clone()), None);
    }
    let mut l = layout.clone();
    l.candidates.retain(|c| !lacks.contains(c));
    let note =
        CorpusNote::TestLacks { path: path.to_path_buf(), markers: lacks, scored_on: l.candidates.len() };
    ((!l.candidates.is_empty()).then_some(l), Some(note))
}
