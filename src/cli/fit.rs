//! `handover fit`: fit a take's hand markers to a character's fingers and export glTF.

use std::path::{Path, PathBuf};

use super::args::{CharacterArgs, UnitsArgs};
use super::character::{fit_with_progress, print_text};
use super::out::outln;
use crate::ops::corpus::{choose_hand_layouts, load_take_in};
use crate::take::Take;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Marker take with the full hand markers (c3d, trc, csv, tsv, bvh...); once, or once per
    /// hand (a file per hand: `--markers left.trc --markers right.trc`), on one timeline.
    #[arg(long, visible_alias = "input", required = true, action = clap::ArgAction::Append)]
    pub markers: Vec<PathBuf>,
    #[command(flatten)]
    pub character: CharacterArgs,
    #[command(flatten)]
    pub units: UnitsArgs,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let job = args.character.job(args.markers.clone());
    job.check_outputs()?;
    let takes: Vec<Take> =
        args.markers.iter().map(|p| load_take_in(p, args.units.units)).collect::<Result<_, _>>()?;
    let files: Vec<(&Take, &Path)> = takes.iter().zip(&args.markers).map(|(t, p)| (t, p.as_path())).collect();
    let sides = args.character.hand.map(|h| h.sides());
    let layouts = choose_hand_layouts(&files, sides)?;
    let parts: Vec<_> = layouts.iter().map(|(i, l)| (&takes[*i], l)).collect();
    let report = fit_with_progress(&parts, &job, args.json)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        print_text(&report)?;
    }
    Ok(())
}
