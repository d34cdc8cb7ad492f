//! The one shot, `handover handover`: reconstruct the full hand(s) of a low-resolution take with
//! a pose database per hand, fit them to a character's fingers and export glTF ([`run_one`]);
//! the CLI's subcommand and every take of `handover batch` run it.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::OpsError;
use super::character::{ExportJob, FitReport, fit_and_export_each, fit_layouts};
use super::corpus::load_take_in;
use super::reconstruct::{HandJob, MethodChoice, load_hands, reconstruct_hands};
use crate::layout::Side;
use crate::method::edits::Edits;
use crate::method::posedb::PoseDb;
use crate::take::Units;
use crate::work::Work;

/// One hand of the one shot: its database, its reduced set and its edits sidecar.
#[derive(Debug, Clone, PartialEq)]
pub struct HandOptions {
    /// Pose database (written by `handover build-db`).
    pub db: PathBuf,
    /// The markers of the reduced set (as in the database).
    pub set: Vec<String>,
    /// Edits sidecar applied to this hand's reconstruction.
    pub edits: Option<PathBuf>,
}

/// Everything one shot needs: a database and set per hand, the input, the method and the
/// character's export job.
#[derive(Debug, Clone, PartialEq)]
pub struct HandoverOptions {
    pub hands: Vec<HandOptions>,
    /// Low-resolution take (any supported capture format).
    pub input: PathBuf,
    pub choice: MethodChoice,
    /// Unit of the input's numbers (default: decided from the data).
    pub units: Option<Units>,
    /// The hand to fit with one database (default: the database's; see
    /// [`super::character::fit_layout`]).
    pub hand: Option<Side>,
    /// The character, the output and the export's switches; its [`ExportJob::read`] is set
    /// by [`run_one`] to the databases, the edits and the input.
    pub job: ExportJob,
}

/// The stage a progress fraction of [`run_one`] belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Reconstruct,
    Fit,
}

/// The reconstruction part of the report, one hand's.
#[derive(Debug, Clone, Serialize)]
pub struct ReconstructSummary {
    pub side: Side,
    pub method: String,
    pub db: PathBuf,
    pub input: PathBuf,
    pub set: Vec<String>,
    pub frames: usize,
    pub filter_width: usize,
    pub frames_partial_set: usize,
    pub frames_pose_carried: usize,
    /// Edits applied from `--edits` (0 without).
    pub edits: usize,
    /// Mean reconstruction error (mm) where the input holds every database marker, else `null`.
    pub error_mm_mean: Option<f64>,
}

/// What one shot did: the reconstruction of each hand and the fit and export.
#[derive(Debug, Serialize)]
pub struct HandoverReport {
    /// The first (or only) hand's reconstruction.
    pub reconstruct: ReconstructSummary,
    /// Every hand's, in the order of `--db`.
    pub reconstructions: Vec<ReconstructSummary>,
    #[serde(flatten)]
    pub fit: FitReport,
    /// Notes on the edits sidecars (poses a version 1 sidecar names by index, taken from the
    /// database): the CLI's `note:` lines on standard error, not part of its JSON.
    #[serde(skip)]
    pub notes: Vec<String>,
}

/// Refuses an output that is one of the inputs before any work, loads the input, the
/// databases and their edits (checked before the reconstruction, so a bad sidecar costs
/// nothing), reconstructs every hand, fits the databases' layouts ([`fit_layouts`]) into one
/// animation and exports. `progress` hears each stage's fraction done; `cancel` stops the work
/// at its next check.
pub fn run_one(
    opts: &HandoverOptions,
    cancel: &AtomicBool,
    progress: &(dyn Fn(Stage, f32) + Sync),
) -> Result<HandoverReport, OpsError> {
    let mut job = opts.job.clone();
    job.read = opts.hands.iter().map(|h| h.db.clone()).collect();
    job.read.extend(opts.hands.iter().filter_map(|h| h.edits.clone()));
    job.read.push(opts.input.clone());
    // before the reconstruction: a refused output costs nothing
    job.check_outputs()?;
    let input = load_take_in(&opts.input, opts.units)?;
    let pairs: Vec<_> = opts.hands.iter().map(|h| (h.db.as_path(), h.edits.as_deref())).collect();
    let mut notes = Vec::new();
    let loaded: Vec<(PoseDb, Option<Edits>)> = load_hands(&pairs, &input)?
        .into_iter()
        .map(|(db, e)| {
            let edits = e.map(|l| {
                notes.extend(l.notes);
                l.edits
            });
            (db, edits)
        })
        .collect();
    let jobs: Vec<HandJob> = loaded
        .iter()
        .zip(&opts.hands)
        .map(|((db, e), h)| HandJob { db, set: &h.set, edits: e.as_ref() })
        .collect();
    let layouts = fit_layouts(&jobs, opts.hand)?;
    let rec_progress = |f: f32| progress(Stage::Reconstruct, f);
    let all = reconstruct_hands(&jobs, &input, &opts.choice, Work::new(cancel, &rec_progress))?;
    let parts: Vec<_> = layouts.iter().map(|l| (&all.take, l)).collect();
    let fit_progress = |f: f32| progress(Stage::Fit, f);
    let (fit, _) = fit_and_export_each(&parts, &job, Work::new(cancel, &fit_progress))?;
    let reconstructions: Vec<ReconstructSummary> = all
        .hands
        .iter()
        .enumerate()
        .map(|(i, h)| {
            let rec = &h.reconstruction;
            ReconstructSummary {
                side: layouts[i].side,
                method: opts.choice.method.id().to_string(),
                db: opts.hands[i].db.clone(),
                input: opts.input.clone(),
                set: opts.hands[i].set.clone(),
                frames: rec.take.n_frames(),
                filter_width: rec.local.smooth_width,
                frames_partial_set: rec.local.frames_partial,
                frames_pose_carried: rec.local.frames_filled,
                edits: jobs[i].edits.map_or(0, |e| e.edits.len()),
                error_mm_mean: rec.error.as_ref().map(|e| e.mean_mm),
            }
        })
        .collect();
    Ok(HandoverReport { reconstruct: reconstructions[0].clone(), reconstructions, fit, notes })
}
