//! `handover handover`: the one shot — reconstruct the full hand from a low-resolution take
//! with a pose database, fit it to a character's fingers and export glTF.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::args::{CharacterArgs, HandArg, MethodArgs, UnitsArgs};
use super::character::{fit_with_progress, print_text};
use super::out::outln;
use crate::layout::Side;
use crate::method::posedb::PoseDb;
use crate::ops::character::{FitReport, fit_layout};
use crate::ops::corpus::load_take_in;
use crate::ops::reconstruct::reconstruct_edited;
use crate::work::Work;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pose database (written by `handover build-db`).
    #[arg(long)]
    pub db: PathBuf,
    /// Low-resolution take (any supported capture format).
    #[arg(long)]
    pub input: PathBuf,
    /// The markers of the reduced set, comma separated (as in the database).
    #[arg(long, value_delimiter = ',', required = true)]
    pub set: Vec<String>,
    #[command(flatten)]
    pub method: MethodArgs,
    #[command(flatten)]
    pub units: UnitsArgs,
    /// Edits sidecar (`<take>.edits.json`, written by the app) applied to the reconstruction.
    #[arg(long, value_name = "FILE.json")]
    pub edits: Option<PathBuf>,
    #[command(flatten)]
    pub character: CharacterArgs,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The reconstruction part of the report.
#[derive(Debug, Serialize)]
pub struct ReconstructSummary {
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

#[derive(Debug, Serialize)]
pub struct HandoverReport {
    pub reconstruct: ReconstructSummary,
    #[serde(flatten)]
    pub fit: FitReport,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let choice = args.method.choice()?;
    let kind = choice.method;
    let mut read = vec![args.db.clone(), args.input.clone()];
    read.extend(args.edits.clone());
    let job = args.character.job(read);
    // before the reconstruction: a refused output costs nothing
    job.check_outputs()?;
    let db = PoseDb::load(&args.db)?;
    let input = load_take_in(&args.input, args.units.units)?;
    // before the reconstruction: a bad sidecar costs nothing
    let edits = super::args::load_sidecar(args.edits.as_deref(), &db, &input)?;
    let cancel = AtomicBool::new(false);
    let pb = super::progress::bar("reconstruct", args.json);
    let rep = super::progress::reporter(&pb);
    let rec = reconstruct_edited(&db, &input, &args.set, &choice, edits.as_ref(), Work::new(&cancel, &rep))?;
    pb.finish_and_clear();
    let want = match args.character.hand {
        Some(HandArg::L) => Some(Side::Left),
        Some(HandArg::R) => Some(Side::Right),
        Some(HandArg::Both) => anyhow::bail!("--hand both: a pose database holds one hand"),
        None => None,
    };
    let layout = fit_layout(&db, want)?;
    let fit = fit_with_progress(&rec.take, std::slice::from_ref(&layout), &job, args.json)?;
    let report = HandoverReport {
        reconstruct: ReconstructSummary {
            method: kind.id().to_string(),
            db: args.db.clone(),
            input: args.input.clone(),
            set: args.set.clone(),
            frames: rec.take.n_frames(),
            filter_width: rec.local.smooth_width,
            frames_partial_set: rec.local.frames_partial,
            frames_pose_carried: rec.local.frames_filled,
            edits: edits.as_ref().map_or(0, |e| e.edits.len()),
            error_mm_mean: rec.error.as_ref().map(|e| e.mean_mm),
        },
        fit,
    };
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        let r = &report.reconstruct;
        outln!(
            "reconstructed {} frames of {} from {} ({} filter width {}){}",
            r.frames,
            r.input.display(),
            r.set.join(","),
            r.db.display(),
            r.filter_width,
            r.error_mm_mean
                .map(|e| format!(", error {e:.2} mm against the input's own markers"))
                .unwrap_or_default()
        )?;
        print_text(&report.fit)?;
    }
    Ok(())
}
