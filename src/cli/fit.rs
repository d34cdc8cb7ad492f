//! `handover fit`: fit a take's hand markers to a character's fingers and export glTF.

use std::path::PathBuf;

use super::args::{CharacterArgs, UnitsArgs};
use super::character::{fit_with_progress, print_text};
use super::out::outln;
use crate::ops::corpus::{choose_layouts, load_take_in};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Marker take with the full hand markers (c3d, trc, csv, tsv, bvh...).
    #[arg(long)]
    pub markers: PathBuf,
    #[command(flatten)]
    pub character: CharacterArgs,
    #[command(flatten)]
    pub units: UnitsArgs,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let job = args.character.job(vec![args.markers.clone()]);
    job.check_outputs()?;
    let take = load_take_in(&args.markers, args.units.units)?;
    let sides = args.character.hand.map(|h| h.sides());
    let layouts = choose_layouts(&take, sides, &args.markers)?;
    let report = fit_with_progress(&take, &layouts, &job, args.json)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        print_text(&report)?;
    }
    Ok(())
}
