//! `handover handover`: the one shot — reconstruct the full hand from a low-resolution take
//! with a pose database, fit it to a character's fingers and export glTF.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use super::args::{CharacterArgs, HandArg, HandsArgs, MethodArgs, UnitsArgs};
use super::character::print_text;
use super::out::outln;
use crate::layout::Side;
use crate::ops::handover::{HandOptions, HandoverOptions, Stage, run_one};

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

pub fn run(args: Args) -> anyhow::Result<()> {
    let choice = args.method.choice()?;
    let sets = args.hands.sets()?;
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
    let hands: Vec<HandOptions> = args
        .hands
        .db
        .iter()
        .zip(sets)
        .enumerate()
        .map(|(i, (db, set))| HandOptions { db: db.clone(), set, edits: args.hands.edits.get(i).cloned() })
        .collect();
    let opts = HandoverOptions {
        hands,
        input: args.input.clone(),
        choice,
        units: args.units.units,
        hand: want,
        job: args.character.job(Vec::new()),
    };
    let cancel = AtomicBool::new(false);
    let rec_bar = super::progress::bar("reconstruct", args.json);
    let rec = super::progress::reporter(&rec_bar);
    // the fit's bar is made when the fit starts, after the reconstruction's is cleared: two
    // bars at once would draw over each other on one line
    let fit_bar = std::sync::OnceLock::new();
    let progress = |stage: Stage, f: f32| match stage {
        Stage::Reconstruct => rec(f),
        Stage::Fit => {
            if !rec_bar.is_finished() {
                rec_bar.finish_and_clear();
            }
            super::progress::reporter(fit_bar.get_or_init(|| super::progress::bar("fit", args.json)))(f)
        }
    };
    let report = run_one(&opts, &cancel, &progress);
    rec_bar.finish_and_clear();
    if let Some(b) = fit_bar.get() {
        b.finish_and_clear();
    }
    let report = report?;
    for n in &report.notes {
        eprintln!("note: {n}");
    }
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
