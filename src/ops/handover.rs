//! The one shot, `handover handover`: reconstruct the full hand of a low-resolution take with a
//! pose database, fit it to a character's fingers and export glTF ([`run_one`]); the CLI's
//! subcommand and every take of `handover batch` run it.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::OpsError;
use super::character::{ExportJob, FitReport, fit_and_export, fit_layout};
use super::corpus::load_take_in;
use super::reconstruct::{MethodChoice, load_edits, reconstruct_edited};
use crate::layout::Side;
use crate::method::posedb::PoseDb;
use crate::take::Units;
use crate::work::Work;

/// Everything one shot needs: the database and set, the input, the method, the edits and the
/// character's export job.
#[derive(Debug, Clone, PartialEq)]
pub struct HandoverOptions {
    /// Pose database (written by `handover build-db`).
    pub db: PathBuf,
    /// Low-resolution take (any supported capture format).
    pub input: PathBuf,
    /// The markers of the reduced set (as in the database).
    pub set: Vec<String>,
    pub choice: MethodChoice,
    /// Unit of the input's numbers (default: decided from the data).
    pub units: Option<Units>,
    /// Edits sidecar applied to the reconstruction.
    pub edits: Option<PathBuf>,
    /// The hand to fit (default: the database's; see [`fit_layout`]).
    pub hand: Option<Side>,
    /// The character, the output and the export's switches; its [`ExportJob::read`] is set
    /// by [`run_one`] to the database, the input and the edits.
    pub job: ExportJob,
}

/// The stage a progress fraction of [`run_one`] belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Reconstruct,
    Fit,
}

/// The reconstruction part of the report.
#[derive(Debug, Clone, Serialize)]
pub struct ReconstructSummary {
    pub method: String,
    pub db: PathBuf,
    pub input: PathBuf,
    pub set: Vec<String>,
    pub frames: usize,
    pub filter_width: usize,
    pub frames_partial_set: usize,
    pub frames_pose_carried: usize,
    /// Edits applied from the sidecar (0 without).
    pub edits: usize,
    /// Mean reconstruction error (mm) where the input holds every database marker, else `null`.
    pub error_mm_mean: Option<f64>,
}

/// What one shot did: the reconstruction and the fit and export.
#[derive(Debug, Serialize)]
pub struct HandoverReport {
    pub reconstruct: ReconstructSummary,
    #[serde(flatten)]
    pub fit: FitReport,
    /// Notes on the edits sidecar (poses a version 1 sidecar names by index, taken from the
    /// database): the CLI's `note:` lines on standard error, not part of its JSON.
    #[serde(skip)]
    pub notes: Vec<String>,
}

/// Refuses an output that is one of the inputs before any work, loads the database, the input
/// and the edits (checked before the reconstruction, so a bad sidecar costs nothing),
/// reconstructs, fits the database's layout ([`fit_layout`]) and exports. `progress` hears
/// each stage's fraction done; `cancel` stops the work at its next check.
pub fn run_one(
    opts: &HandoverOptions,
    cancel: &AtomicBool,
    progress: &(dyn Fn(Stage, f32) + Sync),
) -> Result<HandoverReport, OpsError> {
    let mut job = opts.job.clone();
    job.read = vec![opts.db.clone(), opts.input.clone()];
    job.read.extend(opts.edits.clone());
    // before the reconstruction: a refused output costs nothing
    job.check_outputs()?;
    let db = PoseDb::load(&opts.db)?;
    let input = load_take_in(&opts.input, opts.units)?;
    let loaded = opts.edits.as_deref().map(|p| load_edits(p, &db, &input)).transpose()?;
    let (edits, notes) = match loaded {
        Some(l) => (Some(l.edits), l.notes),
        None => (None, Vec::new()),
    };
    let rec_progress = |f: f32| progress(Stage::Reconstruct, f);
    let rec = reconstruct_edited(
        &db,
        &input,
        &opts.set,
        &opts.choice,
        edits.as_ref(),
        Work::new(cancel, &rec_progress),
    )?;
    let layout = fit_layout(&db, opts.hand)?;
    let fit_progress = |f: f32| progress(Stage::Fit, f);
    let (fit, _) =
        fit_and_export(&rec.take, std::slice::from_ref(&layout), &job, Work::new(cancel, &fit_progress))?;
    Ok(HandoverReport {
        reconstruct: ReconstructSummary {
            method: opts.choice.method.id().to_string(),
            db: opts.db.clone(),
            input: opts.input.clone(),
            set: opts.set.clone(),
            frames: rec.take.n_frames(),
            filter_width: rec.local.smooth_width,
            frames_partial_set: rec.local.frames_partial,
            frames_pose_carried: rec.local.frames_filled,
            edits: edits.as_ref().map_or(0, |e| e.edits.len()),
            error_mm_mean: rec.error.as_ref().map(|e| e.mean_mm),
        },
        fit,
        notes,
    })
}
