//! The orchestration layer: every job the command line and the app both do, as plain
//! functions over plain option structs that return report types. The faces (`cli`, `app`)
//! parse arguments or read widgets, call these, and print or draw what comes back; they never
//! call each other, and neither repeats a step written here.
//!
//! | job | function |
//! |---|---|
//! | load a take, a test take's frames | [`corpus::load_take`], [`corpus::load_test_take`] |
//! | find the hand layout | [`corpus::resolve_layout`], [`corpus::choose_layouts`] |
//! | load and check a corpus (layout, alignment, hand size) | [`corpus::load_corpus`], [`corpus::Corpus::from_takes`] |
//! | the candidates a corpus can serve (shared, coincident, coverage) | [`refine`] |
//! | build a pose database | [`database::build_db`] |
//! | rank marker sets, on the CPU or the GPU | [`search::search`], [`search::engine`] ([`search::Device`]) |
//! | reconstruct with a method | [`reconstruct::reconstruct`] ([`reconstruct::MethodChoice`]) |
//! | a database per hand, both hands of a take in one run | [`corpus::load_corpora_with`], [`database::hand_db_path`], [`reconstruct::reconstruct_hands`] ([`reconstruct::check_hands`]), [`character::fit_layouts`] |
//! | fit marker files, one per hand or one holding both | [`corpus::choose_hand_layouts`], [`character::fit_and_export_each`] |
//! | edits of the result: load a sidecar, apply | [`reconstruct::load_edits`], [`reconstruct::apply_edits`], [`reconstruct::reconstruct_edited`] |
//! | fit a character, export glTF, validate | [`character::fit_and_export`], [`character::validate_gltf`] |
//! | refuse an output that is an input (every command that writes, first) | [`crate::io::refuse_outputs`], [`character::ExportJob::check_outputs`] |
//! | the one shot: reconstruct, fit, export | [`handover::run_one`] ([`handover::HandoverOptions`]) |
//! | a manifest of takes: check, shard, run, resume | [`batch::Manifest::load`], [`batch::run`] ([`batch::Shard`], [`batch::take_digest`]) |

pub mod batch;
pub mod character;
pub mod corpus;
pub mod database;
pub mod handover;
pub mod reconstruct;
pub mod refine;
pub mod search;

use std::path::{Path, PathBuf};

use crate::io::{IoError, OutputRefused};
use crate::layout::LayoutError;
use crate::method::align::AlignError;
use crate::method::posedb::PoseDbError;
use crate::method::reconstruct::ReconstructError;
use crate::method::search::SearchError;
use crate::rig::RigError;
use crate::take::TakeError;
use crate::work::Cancelled;

/// Errors of the orchestration layer: a domain error, with the file it concerns where the
/// domain error does not name it.
#[derive(Debug, thiserror::Error)]
pub enum OpsError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error(transparent)]
    OutputRefused(#[from] OutputRefused),
    #[error("hand layout of {}: {cause}", crate::names::path(path))]
    Layout { cause: LayoutError, path: PathBuf },
    /// Corpus takes whose hands differ by more than [`corpus::MAX_HAND_RATIO`]: their units
    /// most likely disagree. `takes`: the smallest and the largest hand, each with its size
    /// (mm, [`crate::method::handsize`]) and how its unit was decided.
    #[error(
        "the corpus takes' units disagree: hand sizes {} differ by more than {max_ratio}x; give --units, or --scale-hand to scale each take's hand to the corpus's mean",
        takes.iter().map(|(p, mm, how)| format!("{mm:.0} mm in {} ({how})", crate::names::path(p))).collect::<Vec<_>>().join(" and ")
    )]
    HandSizes { takes: Vec<(PathBuf, f32, String)>, max_ratio: f32 },
    #[error("aligning {}: {cause}", crate::names::path(path))]
    Align { cause: AlignError, path: PathBuf },
    #[error("{cause} in {}", crate::names::path(path))]
    Take { cause: TakeError, path: PathBuf },
    #[error(transparent)]
    PoseDb(PoseDbError),
    #[error(transparent)]
    Search(SearchError),
    #[error("{cause} in {}", crate::names::path(path))]
    SearchIn { cause: SearchError, path: PathBuf },
    #[error(transparent)]
    Reconstruct(ReconstructError),
    #[error("{cause} in {}", crate::names::path(path))]
    ReconstructIn { cause: ReconstructError, path: PathBuf },
    #[error(transparent)]
    Edits(#[from] crate::method::edits::EditError),
    // not transparent: that would pass on the `source` of `RigError::Read`/`Naming`, which
    // their message already holds
    #[error("{0}")]
    Rig(RigError),
    #[error("alignment markers: exactly three are needed (origin, primary, plane), got {got}")]
    AlignCount { got: usize },
    #[error("no corpus take given")]
    NoCorpus,
    #[error("frames {start}..{end} asked for, but {} has {frames} frames", crate::names::path(path))]
    FrameRange { start: usize, end: usize, frames: usize, path: PathBuf },
    #[error(
        "hand-size normalisation applies to the new methods ({}), not the paper's {method}",
        new_methods()
    )]
    ScaleHandPaper { method: &'static str },
    #[error("{method} has no temporal filter, so a filter width does not apply")]
    NoFilter { method: &'static str },
    #[error(
        "the take is of the {take} hand, but {by} the {held} hand: use a {take}-hand database or corpus (`build-db --hand {}`, with `--mirror` to mirror takes of the {held} hand onto it): {}",
        if *take == crate::layout::Side::Left { "L" } else { "R" },
        path.display()
    )]
    OtherHand { take: crate::layout::Side, held: crate::layout::Side, by: corpus::HeldBy, path: PathBuf },
    #[error("the database holds the {held:?} hand ({preset} layout), not the {asked:?} hand")]
    WrongHand { held: crate::layout::Side, asked: crate::layout::Side, preset: String },
    #[error(
        "the corpus takes are of different hands, and a pose database holds one (--mirror mirrors the other hand's takes onto the asked one): {}",
        hands.iter().map(|(s, p)| format!("{s} hand: {}", crate::names::path(p))).collect::<Vec<_>>().join("; ")
    )]
    MixedHands { hands: Vec<(crate::layout::Side, PathBuf)> },
    /// Two pose databases, or two marker files' layouts, of one hand in a run of both hands.
    #[error(
        "two {what} of the {side} hand: {} and {}; give one per hand",
        crate::names::path(first),
        crate::names::path(second)
    )]
    SameHand { side: crate::layout::Side, what: &'static str, first: PathBuf, second: PathBuf },
    /// A database of a hand the take has no markers of, in a run of both hands.
    #[error(
        "the database {} holds the {side} hand, but the take has no {side} hand (its hands: {found}): {}",
        crate::names::path(db),
        crate::names::path(path)
    )]
    HandNotInTake { side: crate::layout::Side, db: PathBuf, found: String, path: PathBuf },
    /// A set naming markers of the other hand than its database's (`other_db`: the database of
    /// that hand in the run, where there is one).
    #[error(
        "the set for the {side} hand names {} of the {other} hand{}: give each --set after the --db of its hand: {}",
        markers.join(", "),
        other_db.as_ref().map(|p| format!(" ({})", crate::names::path(p))).unwrap_or_default(),
        crate::names::path(db)
    )]
    SetOtherHand {
        markers: Vec<String>,
        side: crate::layout::Side,
        other: crate::layout::Side,
        other_db: Option<PathBuf>,
        db: PathBuf,
    },
    /// Marker files of one run whose hands differ by more than [`corpus::MAX_HAND_RATIO`]: their
    /// units most likely disagree. `hands`: the smallest and the largest, each with its side, its
    /// size (mm) and how its unit was decided.
    #[error(
        "the takes' units disagree: {} differ by more than {max_ratio}x; give --units with the unit of both, or fix the file's unit",
        hands.iter().map(|(s, mm, how, p)| format!("the {s} hand is {mm:.0} mm in {} ({how})", crate::names::path(p))).collect::<Vec<_>>().join(" and ")
    )]
    UnitsDisagree { hands: Vec<(crate::layout::Side, f32, String, PathBuf)>, max_ratio: f32 },
    #[error("the GPU was asked for, but this build has no GPU support (cargo feature `gpu`)")]
    NoGpuSupport,
    #[cfg(feature = "gpu")]
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
    // transparent: `Cancelled` says "cancelled" itself, and as a source it would say it twice
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

fn new_methods() -> String {
    let new: Vec<&str> =
        crate::method::Method::ALL.iter().filter(|m| !m.is_paper()).map(|m| m.id()).collect();
    new.join(", ")
}

impl OpsError {
    /// The job was cancelled through its flag (not a failure to report).
    pub fn is_cancelled(&self) -> bool {
        matches!(self, OpsError::Cancelled(_))
    }

    /// A search error naming the file it is about, where that file is known: the database's
    /// (`db`) for its candidates, the test take's (`test`) for what the take lacks.
    pub fn search_in(e: SearchError, db: Option<&Path>, test: Option<&Path>) -> OpsError {
        use SearchError as E;
        let path = match &e {
            E::TooManyMarkers { .. } | E::TooManySubsets { .. } | E::EmptyDb => db,
            E::LayoutMismatch { .. } | E::NoCompleteFrames { .. } | E::Align(_) => test,
            _ => None,
        };
        match path {
            Some(p) => OpsError::SearchIn { cause: e, path: p.to_path_buf() },
            None => e.into(),
        }
    }

    /// A reconstruction error naming the file it is about, where that file is known: the
    /// database's (`db`) for its markers and hand, the input take's (`input`) for what the take
    /// lacks.
    pub fn reconstruct_in(e: ReconstructError, db: Option<&Path>, input: Option<&Path>) -> OpsError {
        use ReconstructError as E;
        let named = |t: &TakeError| matches!(t, TakeError::Invalid { file: Some(_), .. });
        let path = match &e {
            E::Take(t) | E::Align(AlignError::Take(t)) if named(t) => None,
            E::UnknownMarker { .. } | E::EmptyReference | E::NoCorpusHandSize => db,
            E::MissingInInput { .. } | E::NoUsableFrame | E::Align(_) | E::Take(_) => input,
            _ => None,
        };
        match path {
            Some(p) => OpsError::ReconstructIn { cause: e, path: p.to_path_buf() },
            None => e.into(),
        }
    }
}

// Cancellation is one kind whatever the stage that noticed it: the domain errors' `Cancelled`
// variants become `OpsError::Cancelled`.
impl From<PoseDbError> for OpsError {
    fn from(e: PoseDbError) -> Self {
        match e {
            PoseDbError::Cancelled(c) => OpsError::Cancelled(c),
            e => OpsError::PoseDb(e),
        }
    }
}

impl From<SearchError> for OpsError {
    fn from(e: SearchError) -> Self {
        match e {
            SearchError::Cancelled(c) => OpsError::Cancelled(c),
            e => OpsError::Search(e),
        }
    }
}

impl From<ReconstructError> for OpsError {
    fn from(e: ReconstructError) -> Self {
        match e {
            ReconstructError::Cancelled(c) => OpsError::Cancelled(c),
            e => OpsError::Reconstruct(e),
        }
    }
}

impl From<RigError> for OpsError {
    fn from(e: RigError) -> Self {
        match e {
            RigError::Cancelled(c) => OpsError::Cancelled(c),
            // one kind whichever layer refused the output
            RigError::OutputRefused(e) => OpsError::OutputRefused(e),
            e => OpsError::Rig(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cancellation_from_any_stage_is_recognised_without_reading_the_message() {
        let all: Vec<OpsError> = vec![
            PoseDbError::Cancelled(Cancelled).into(),
            SearchError::Cancelled(Cancelled).into(),
            ReconstructError::Cancelled(Cancelled).into(),
            RigError::Cancelled(Cancelled).into(),
            Cancelled.into(),
        ];
        assert!(all.iter().all(OpsError::is_cancelled));
        let e: OpsError = ReconstructError::EmptySet.into();
        assert!(!e.is_cancelled());
        assert_eq!(e.to_string(), "the marker set is empty");
    }
}
