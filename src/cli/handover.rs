//! `handover handover`: the one shot — reconstruct the full hand from a low-resolution take
//! with a pose database, fit it to a character's fingers and export glTF.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use serde::Serialize;

use super::fit::{CharacterArgs, FitReport, HandArg, fit_and_export, print_text};
use super::reconstruct::MethodChoice;
use crate::layout::Side;
use crate::method::posedb::PoseDb;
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
    /// Reconstruction method: `lwr` (default), `blend`, `coherent`, `nn`, or the paper's `nn-cone`.
    #[arg(long, default_value = "lwr")]
    pub method: String,
    /// Scale the database hand to the capture's (hand-size normalisation, from the alignment
    /// markers; the new methods only).
    #[arg(long)]
    pub scale_hand: bool,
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
    let choice = MethodChoice::parse(&args.method, args.scale_hand, None)?;
    let kind = choice.kind;
    let db = PoseDb::load(&args.db)?;
    let (_, input) = crate::io::load(&args.input)?;
    let cancel = AtomicBool::new(false);
    let pb = super::progress::bar("reconstruct", args.json);
    let rep = super::progress::reporter(&pb);
    let rec = choice
        .run(&db, &input, &args.set, Work::new(&cancel, &rep))
        .with_context(|| format!("reconstructing {}", args.input.display()))?;
    pb.finish_and_clear();
    let mut layout = db.header.layout.clone();
    let want = match args.character.hand {
        Some(HandArg::L) => Some(Side::Left),
        Some(HandArg::R) => Some(Side::Right),
        Some(HandArg::Both) => anyhow::bail!("--hand both: a pose database holds one hand"),
        None => None,
    };
    if let Some(s) = want
        && s != layout.side
    {
        // ManipNet names carry no side: the database's side is a default the caller may correct.
        anyhow::ensure!(
            layout.preset == "manipnet",
            "the database holds the {:?} hand ({} layout), not the {s:?} hand",
            layout.side,
            layout.preset
        );
        layout = layout.with_side(s);
    }
    let (fit, _) = fit_and_export(&rec.take, std::slice::from_ref(&layout), &args.character, args.json)?;
    let report = HandoverReport {
        reconstruct: ReconstructSummary {
            method: kind.id().to_string(),
            db: args.db.clone(),
            input: args.input.clone(),
            set: args.set.clone(),
            frames: rec.take.n_frames(),
            filter_width: rec.filter_width,
            frames_partial_set: rec.frames_partial_set,
            frames_pose_carried: rec.frames_pose_carried,
            error_mm_mean: rec.error.as_ref().map(|e| e.mean_mm),
        },
        fit,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let r = &report.reconstruct;
        println!(
            "reconstructed {} frames of {} from {} ({} filter width {}){}",
            r.frames,
            r.input.display(),
            r.set.join(","),
            r.db.display(),
            r.filter_width,
            r.error_mm_mean
                .map(|e| format!(", error {e:.2} mm against the input's own markers"))
                .unwrap_or_default()
        );
        print_text(&report.fit);
    }
    if let Some(v) = &report.fit.validator
        && v["errors"].as_u64().unwrap_or(0) > 0
    {
        anyhow::bail!(
            "the glTF-Validator found {} errors in {}",
            v["errors"],
            report.fit.export.out.display()
        );
    }
    Ok(())
}
