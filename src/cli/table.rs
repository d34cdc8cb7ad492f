//! `handover table`: the paper's Table 1 (p × m grid of the best set's error, with the Full
//! column) and Table 2 (best-error vs best-spread vs a fixed set) for a corpus and a test take.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use serde_json::json;

use super::args::{DeviceArgs, LayoutArgs, device_note, parse_max_work, parse_range, whole};
use super::out::outln;
use crate::method::align::align_take;
use crate::method::eval::{EvalError, check_fixed, table1, table1_work, table2};
use crate::method::search::{DEFAULT_MAX_WORK, SearchError, sci};
use crate::ops::OpsError;
use crate::ops::corpus::{HeldBy, check_hand, corpus_hand, load_corpus_with, load_test_take};
use crate::work::Work;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Full-resolution corpus takes.
    #[arg(long, num_args = 1.., required = true)]
    pub corpus: Vec<PathBuf>,
    /// Held-out test take with every candidate marker.
    #[arg(long)]
    pub test: PathBuf,
    /// Frames of the test take to use, `A..B` (0-based, end exclusive).
    #[arg(long)]
    pub test_frames: Option<String>,
    /// Database sizes (rows).
    #[arg(long, value_parser = whole::<usize>, value_delimiter = ',', default_value = "50,100,500,1000")]
    pub p: Vec<usize>,
    /// Marker counts (columns).
    #[arg(long, value_parser = whole::<usize>, value_delimiter = ',', default_value = "2,4,6")]
    pub m: Vec<usize>,
    #[command(flatten)]
    pub layout: LayoutArgs,
    /// A fixed marker set for Table 2 (for instance a hand-picked 6-marker set).
    #[arg(long, value_delimiter = ',')]
    pub fixed: Option<Vec<String>>,
    /// Table 2: how many of the best by error are re-ranked by spread.
    #[arg(long, value_parser = whole::<usize>, default_value_t = 50)]
    pub spread_top: usize,
    #[arg(long, value_parser = whole::<u64>, default_value_t = 1)]
    pub seed: u64,
    /// Most work (subsets × test frames × (poses + 50), a subset·frame costing about 50 poses) one database's searches may take; the
    /// default takes a few minutes on two cores.
    #[arg(long, value_parser = parse_max_work, default_value_t = DEFAULT_MAX_WORK as f64)]
    pub max_work: f64,
    #[command(flatten)]
    pub device: DeviceArgs,
    #[command(flatten)]
    pub announce: super::progress::AnnounceArgs,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let frames = args.test_frames.as_deref().map(parse_range).transpose()?;
    check_fixed(args.fixed.as_deref())?;
    let c = load_corpus_with(&args.corpus, &args.layout.choice()?, &args.layout.corpus_options()?)?;
    let take = load_test_take(&args.test, frames, args.layout.units.units)?;
    check_hand(corpus_hand(&c), HeldBy::Corpus, &take)?;
    let (layout, corpus, sources) = (&c.layout, &c.aligned, &c.sources);
    let missing: Vec<String> = layout
        .align
        .iter()
        .chain(&layout.candidates)
        .filter(|n| take.marker_index(n).is_none())
        .cloned()
        .collect();
    if !missing.is_empty() {
        return Err(OpsError::SearchIn {
            cause: SearchError::LayoutMismatch { missing },
            path: args.test.clone(),
        }
        .into());
    }
    // what the test take lacks is named with its file (the database here has none)
    let in_test = |e: EvalError| -> anyhow::Error {
        match e {
            EvalError::Search(e) => OpsError::search_in(e, None, Some(&args.test)).into(),
            e => e.into(),
        }
    };
    let test = align_take(&take, &layout.align, &layout.candidates)
        .map_err(|cause| OpsError::Align { cause, path: args.test.clone() })?;
    let est = table1_work(&test, &args.p, &args.m);
    let max_work = args.max_work as u128;
    // refused before a word of the plan, as Table 1 would refuse it: the refusal is the one line
    for e in &est {
        e.check(max_work).map_err(OpsError::from)?;
    }
    let planned = est.iter().fold(0u128, |a, e| a.saturating_add(e.work));
    let engine = args.device.engine(planned)?;
    let pb = super::progress::bar("table", args.json);
    for (p, e) in args.p.iter().zip(&est) {
        args.announce.announce(&pb, &format!("table: p = {p}: {e}"), e.seconds());
    }
    let cancel = AtomicBool::new(false);
    let rep = super::progress::reporter(&pb);
    let t0 = std::time::Instant::now();
    let mut t1 = table1(
        layout,
        corpus,
        sources,
        &test,
        &args.p,
        &args.m,
        args.seed,
        max_work,
        engine.scorer,
        Work::new(&cancel, &rep),
    )
    .map_err(in_test)?;
    // Table 2 on the largest database (Table 1 built it), m = the largest m
    let m2 = *args.m.iter().max().unwrap_or(&1);
    let db = t1.largest_db.take().context("Table 1 built no database")?;
    let p2 = db.header.p;
    let t2 = table2(&db, &test, m2, args.spread_top, args.fixed.as_deref(), engine.scorer, Work::none())
        .map_err(in_test)?;
    let secs = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    if args.json {
        let v = json!({"table1": t1, "table2": {"p": p2, "m": m2, "rows": t2}, "planned_work": u64::try_from(planned).unwrap_or(u64::MAX), "seconds": secs, "device": engine.label()});
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
        device_note(&engine);
        return Ok(());
    }
    outln!(
        "Table 1: average error per marker over all {} candidates, cm (σ); corpus {} frames, test {} frames ({} skipped)",
        t1.markers.len(),
        t1.corpus_frames,
        t1.test_frames_used,
        t1.test_frames_skipped
    )?;
    let mut head = format!("{:>6}", "p / m");
    for m in &t1.ms {
        head += &format!(" {:>15}", m);
    }
    head += &format!(" {:>15}", "Full");
    outln!("{head}")?;
    for r in &t1.rows {
        let mut line = format!("{:>6}", r.p);
        for c in &r.cells {
            line += &format!(" {:>15}", format!("{:.3} ({:.3})", c.mean_mm / 10.0, c.std_mm / 10.0));
        }
        line += &format!(" {:>15}", format!("{:.3} ({:.3})", r.full_mean_mm / 10.0, r.full_std_mm / 10.0));
        outln!("{line}")?;
    }
    outln!("best sets:")?;
    for r in &t1.rows {
        for c in &r.cells {
            outln!("  p={:<5} m={}: {}", c.p, c.m, c.best.join(","))?;
        }
    }
    outln!("Table 2 (p = {p2}, m = {m2}): error cm (σ), spread cm")?;
    for r in &t2 {
        outln!(
            "  {:<12} {:.3} ({:.3})  spread {:.2}  {}",
            r.label,
            r.mean_mm / 10.0,
            r.std_mm / 10.0,
            r.spread_mm / 10.0,
            r.names.join(",")
        )?;
    }
    outln!(
        "{:.1} s on the {}; work {} subset·frame·pose (planned {})",
        secs,
        engine.label(),
        sci(t1.work as u128),
        sci(planned)
    )?;
    device_note(&engine);
    Ok(())
}
