//! `handover search`: rank every m-marker subset of the database's candidates by the
//! reconstruction error on a held-out test take, then re-rank the best by marker spread.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde_json::json;

use super::args::{DeviceArgs, UnitsArgs, device_note, parse_max_work, parse_range, whole};
use super::out::outln;
use crate::method::posedb::PoseDb;
use crate::method::search::{Criterion, DEFAULT_MAX_WORK, SearchOptions, SubsetScore};
use crate::ops::OpsError;
use crate::ops::corpus::load_test_take;
use crate::ops::search::plan;
use crate::work::Work;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CriterionArg {
    /// Error over all candidate markers (the paper's Table 1).
    All,
    /// Error over the subset's markers only (the paper's Fig. 1 pseudo-code).
    Subset,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pose database (from `handover build-db`).
    #[arg(long)]
    pub db: PathBuf,
    /// Held-out test take holding every candidate marker.
    #[arg(long)]
    pub test: PathBuf,
    /// Frames of the test take to use, `A..B` (0-based, end exclusive).
    #[arg(long)]
    pub test_frames: Option<String>,
    /// Markers per subset.
    #[arg(long, value_parser = whole::<usize>)]
    pub m: usize,
    /// How many of the ranking to keep and print (0 = all: memory then grows with the
    /// number of subsets).
    #[arg(long, value_parser = whole::<usize>, default_value_t = 10)]
    pub top: usize,
    /// How many of the best by error to re-rank by spread.
    #[arg(long, value_parser = whole::<usize>, default_value_t = 50)]
    pub spread_top: usize,
    #[arg(long, value_enum, default_value_t = CriterionArg::All)]
    pub criterion: CriterionArg,
    /// Most work (subsets × test frames × (poses + 50), a subset·frame costing about 50 poses) to start; the default takes a few minutes
    /// on two cores.
    #[arg(long, value_parser = parse_max_work, default_value_t = DEFAULT_MAX_WORK as f64)]
    pub max_work: f64,
    #[command(flatten)]
    pub device: DeviceArgs,
    #[command(flatten)]
    pub announce: super::progress::AnnounceArgs,
    #[command(flatten)]
    pub units: UnitsArgs,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn entry(rank: usize, s: &SubsetScore) -> serde_json::Value {
    json!({"rank": rank, "markers": s.names, "mean_mm": s.mean_mm, "std_mm": s.std_mm, "spread_mm": s.spread_mm})
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let db = PoseDb::load(&args.db)?;
    let frames = args.test_frames.as_deref().map(parse_range).transpose()?;
    let test = load_test_take(&args.test, frames, args.units.units)?;
    let criterion = match args.criterion {
        CriterionArg::All => Criterion::AllMarkers,
        CriterionArg::Subset => Criterion::SubsetOnly,
    };
    let keep = if args.top == 0 { usize::MAX } else { args.top };
    // each physical marker once, and only those the test holds (the notes say what was left out)
    let plan = plan(&db, &test, &[args.m])?;
    let est = &plan.estimate;
    // refused before a word of the plan: the refusal is the one line, with the figures
    est.check(args.max_work as u128).map_err(OpsError::from)?;
    let engine = args.device.engine(est.work)?;
    let opts = SearchOptions {
        m: args.m,
        criterion,
        spread_top: args.spread_top,
        keep,
        max_work: args.max_work as u128,
        scorer: engine.scorer,
    };
    let pb = super::progress::bar("search", args.json);
    args.announce.announce(&pb, &format!("search: {est}"), est.seconds());
    let cancel = AtomicBool::new(false);
    let rep = super::progress::reporter(&pb);
    let t0 = std::time::Instant::now();
    let r = plan.search(&opts, Work::new(&cancel, &rep))?;
    let (db, notes) = (&plan.db, &plan.notes);
    let secs = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let top = if args.top == 0 { r.ranking.len() } else { args.top.min(r.ranking.len()) };
    if args.json {
        let v = json!({
            "m": r.m,
            "criterion": r.criterion,
            "p": db.p(),
            "candidates": db.markers(),
            "subsets": r.subsets,
            // saturating: the JSON number is a u64
            "work": u64::try_from(r.work.work).unwrap_or(u64::MAX),
            "frames_used": r.frames_used,
            "frames_skipped": r.frames_skipped,
            "notes": notes.iter().map(ToString::to_string).collect::<Vec<_>>(),
            "seconds": secs,
            "device": engine.label(),
            "ranking": r.ranking[..top].iter().enumerate().map(|(i, s)| entry(i + 1, s)).collect::<Vec<_>>(),
            "by_spread": r.by_spread.iter().enumerate().map(|(i, s)| entry(i + 1, s)).collect::<Vec<_>>(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
        device_note(&engine);
        return Ok(());
    }
    for n in notes {
        outln!("note: {n}")?;
    }
    outln!(
        "{} subsets of {} markers from {} candidates, p = {}, {} test frames ({} skipped), {:.2} s on the {}; work {}",
        r.subsets,
        r.m,
        db.n_markers(),
        db.p(),
        r.frames_used,
        r.frames_skipped,
        secs,
        engine.label(),
        r.work
    )?;
    outln!("by error ({}):", if criterion == Criterion::AllMarkers { "all markers" } else { "subset only" })?;
    for (i, s) in r.ranking[..top].iter().enumerate() {
        outln!(
            "{:>4}. {:.3} cm (σ {:.3})  spread {:.2} cm  {}",
            i + 1,
            s.mean_mm / 10.0,
            s.std_mm / 10.0,
            s.spread_mm / 10.0,
            s.names.join(",")
        )?;
    }
    outln!("top {} re-ranked by spread:", r.by_spread.len())?;
    for (i, s) in r.by_spread.iter().take(top).enumerate() {
        outln!(
            "{:>4}. spread {:.2} cm  {:.3} cm (σ {:.3})  {}",
            i + 1,
            s.spread_mm / 10.0,
            s.mean_mm / 10.0,
            s.std_mm / 10.0,
            s.names.join(",")
        )?;
    }
    device_note(&engine);
    Ok(())
}
