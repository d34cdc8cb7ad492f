//! `handover handover`: the one shot — reconstruct the full hand from a low-resolution take
//! with a pose database, fit it to a character's fingers and export glTF.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use super::args::{CharacterArgs, HandArg, MethodArgs, UnitsArgs};
use super::character::print_text;
use super::out::outln;
use crate::layout::Side;
use crate::ops::handover::{HandoverOptions, Stage, run_one};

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

pub fn run(args: Args) -> anyhow::Result<()> {
    let choice = args.method.choice()?;
    let hand = match args.character.hand {
        Some(HandArg::L) => Some(Side::Left),
        Some(HandArg::R) => Some(Side::Right),
        Some(HandArg::Both) => anyhow::bail!("--hand both: a pose database holds one hand"),
        None => None,
    };
    let opts = HandoverOptions {
        db: args.db.clone(),
        input: args.input.clone(),
        set: args.set.clone(),
        choice,
        units: args.units.units,
        edits: args.edits.clone(),
        hand,
        job: args.character.job(Vec::new()),
    };
    let cancel = AtomicBool::new(false);
    let rec_bar = super::progress::bar("reconstruct", args.json);
    let fit_bar = super::progress::bar("fit", args.json);
    let progress = |stage: Stage, f: f32| match stage {
        Stage::Reconstruct => rec_bar.set_position((f * 1000.0) as u64),
        Stage::Fit => {
            if !rec_bar.is_finished() {
                rec_bar.finish_and_clear();
            }
            fit_bar.set_position((f * 1000.0) as u64)
        }
    };
    let report = run_one(&opts, &cancel, &progress);
    rec_bar.finish_and_clear();
    fit_bar.finish_and_clear();
    let report = report?;
    for n in &report.notes {
        eprintln!("note: {n}");
    }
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
