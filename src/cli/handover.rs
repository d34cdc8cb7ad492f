//! `handover handover`: the one shot — reconstruct the full hand from a low-resolution take
//! with a pose database, fit it to a character's fingers and export glTF.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::args::{CharacterArgs, HandArg, HandsArgs, MethodArgs, UnitsArgs};
use super::character::{fit_with_progress, print_text};
use super::out::outln;
use crate::layout::Side;
use crate::ops::character::{FitReport, fit_layouts};
use crate::ops::corpus::load_take_in;
use crate::ops::reconstruct::{HandJob, load_hands, reconstruct_hands};
use crate::work::Work;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub hands: HandsArgs,
    /// Low-resolution take (any supported capture format).
    #[arg(long)]
    pub input: PathBuf,
    #[command(flatten)]
    pub method: MethodArgs,
    #[command(flatten)]
    pub units: UnitsArgs,
    #[command(flatten)]
    pub character: CharacterArgs,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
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

#[derive(Debug, Serialize)]
pub struct HandoverReport {
    /// The first (or only) hand's reconstruction.
    pub reconstruct: ReconstructSummary,
    /// Every hand's, in the order of `--db`.
    pub reconstructions: Vec<ReconstructSummary>,
    #[serde(flatten)]
    pub fit: FitReport,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let choice = args.method.choice()?;
    let sets = args.hands.sets()?;
    let kind = choice.method;
    let mut read = args.hands.read();
    read.push(args.input.clone());
    let job = args.character.job(read);
    // before the reconstruction: a refused output costs nothing
    job.check_outputs()?;
    let want = match (args.character.hand, args.hands.db.len()) {
        (Some(HandArg::L), 1) => Some(Side::Left),
        (Some(HandArg::R), 1) => Some(Side::Right),
        (Some(HandArg::Both), 1) => {
            anyhow::bail!("--hand both: a pose database holds one hand; give a --db and a --set per hand")
        }
        (Some(HandArg::L | HandArg::R), n) => anyhow::bail!(
            "--hand {}: {n} databases are given, and each hand is fitted; give only that hand's --db and --set",
            if args.character.hand == Some(HandArg::L) { "L" } else { "R" }
        ),
        _ => None,
    };
    let input = load_take_in(&args.input, args.units.units)?;
    // before the reconstruction: a bad sidecar costs nothing
    let loaded = super::args::load_hand_sidecars(load_hands(&args.hands.db, &args.hands.edits, &input)?);
    let jobs: Vec<HandJob> =
        loaded.iter().zip(&sets).map(|((db, e), set)| HandJob { db, set, edits: e.as_ref() }).collect();
    let layouts = fit_layouts(&jobs, want)?;
    let cancel = AtomicBool::new(false);
    let pb = super::progress::bar("reconstruct", args.json);
    let rep = super::progress::reporter(&pb);
    let all = reconstruct_hands(&jobs, &input, &choice, Work::new(&cancel, &rep))?;
    pb.finish_and_clear();
    let parts: Vec<_> = layouts.iter().map(|l| (&all.take, l)).collect();
    let fit = fit_with_progress(&parts, &job, args.json)?;
    let reconstructions: Vec<ReconstructSummary> = all
        .hands
        .iter()
        .enumerate()
        .map(|(i, h)| {
            let rec = &h.reconstruction;
            ReconstructSummary {
                side: layouts[i].side,
                method: kind.id().to_string(),
                db: args.hands.db[i].clone(),
                input: args.input.clone(),
                set: sets[i].clone(),
                frames: rec.take.n_frames(),
                filter_width: rec.local.smooth_width,
                frames_partial_set: rec.local.frames_partial,
                frames_pose_carried: rec.local.frames_filled,
                edits: jobs[i].edits.map_or(0, |e| e.edits.len()),
                error_mm_mean: rec.error.as_ref().map(|e| e.mean_mm),
            }
        })
        .collect();
    let report = HandoverReport { reconstruct: reconstructions[0].clone(), reconstructions, fit };
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        for r in &report.reconstructions {
            outln!(
                "reconstructed {} frames of {}{} from {} ({} filter width {}){}",
                r.frames,
                r.input.display(),
                if report.reconstructions.len() > 1 { format!(", {} hand,", r.side) } else { String::new() },
                r.set.join(","),
                r.db.display(),
                r.filter_width,
                r.error_mm_mean
                    .map(|e| format!(", error {e:.2} mm against the input's own markers"))
                    .unwrap_or_default()
            )?;
        }
        print_text(&report.fit)?;
    }
    Ok(())
}
