//! `handover build-db`: cluster full-resolution corpus takes into a pose database file.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::bail;
use serde_json::{Value, json};

use super::args::{LayoutArgs, whole};
use super::out::outln;
use crate::io::refuse_outputs;
use crate::layout::Side;
use crate::method::posedb::PoseDb;
use crate::ops::corpus::{Corpus, LayoutChoice, load_corpora_with, load_corpus_with};
use crate::ops::database::{DbOptions, build_db, hand_db_path};
use crate::work::Work;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Full-resolution corpus takes (any supported format), concatenated after alignment.
    #[arg(long, num_args = 1.., required = true)]
    pub corpus: Vec<PathBuf>,
    #[command(flatten)]
    pub layout: LayoutArgs,
    /// Number of poses.
    #[arg(long, value_parser = whole::<usize>)]
    pub p: usize,
    /// k-means++ seed.
    #[arg(long, value_parser = whole::<u64>, default_value_t = 1)]
    pub seed: u64,
    /// Output database file; with `--hand both` the name of the pair, each hand's written with
    /// its side before the extension (`db.hodb`: `db.left.hodb` and `db.right.hodb`).
    #[arg(long)]
    pub out: PathBuf,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `--hand both`: a database per hand.
fn both_hands(args: &Args) -> bool {
    args.layout.hand.as_deref().is_some_and(|h| h.eq_ignore_ascii_case("both"))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let both = both_hands(&args);
    let (outs, corpora) = if both {
        if args.layout.align.is_some() || args.layout.markers.is_some() {
            bail!(
                "--hand both: --align and --markers name one hand's markers; build each hand with its own --hand L|R"
            );
        }
        let sides = [Side::Left, Side::Right];
        let outs: Vec<PathBuf> = sides.map(|s| hand_db_path(&args.out, s)).to_vec();
        refuse_outputs(&outs, &args.corpus)?;
        let opts = args.layout.corpus_options()?;
        (outs, load_corpora_with(&args.corpus, &sides, &LayoutChoice::default(), &opts)?)
    } else {
        let choice = args.layout.choice()?;
        refuse_outputs(&[&args.out], &args.corpus)?;
        let c = load_corpus_with(&args.corpus, &choice, &args.layout.corpus_options()?)?;
        (vec![args.out.clone()], vec![c])
    };
    // every database is built before any is written: a failure leaves no half of a pair
    let mut built = Vec::with_capacity(corpora.len());
    for corpus in &corpora {
        let pb = super::progress::bar("k-means", args.json);
        let cancel = AtomicBool::new(false);
        let rep = super::progress::reporter(&pb);
        let t0 = std::time::Instant::now();
        let db = build_db(corpus, &DbOptions { p: args.p, seed: args.seed }, Work::new(&cancel, &rep))?;
        pb.finish_and_clear();
        built.push((db, t0.elapsed().as_secs_f64()));
    }
    for ((db, _), out) in built.iter().zip(&outs) {
        db.save(out)?;
    }
    if args.json {
        let reports: Vec<Value> = corpora
            .iter()
            .zip(&built)
            .zip(&outs)
            .map(|((c, (db, secs)), out)| report_json(c, db, *secs, out))
            .collect();
        let v = if both { json!({ "hands": reports }) } else { reports.into_iter().next().expect("one") };
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        for ((c, (db, secs)), out) in corpora.iter().zip(&built).zip(&outs) {
            if both {
                outln!("{} hand:", crate::ops::reconstruct::job_side(db))?;
            }
            report_text(c, db, *secs, out)?;
        }
    }
    Ok(())
}

fn report_json(corpus: &Corpus, db: &PoseDb, secs: f64, out: &Path) -> Value {
    let h = &db.header;
    json!({
        "out": out.display().to_string(),
        "p": h.p,
        "markers": h.markers,
        "align": h.layout.align,
        "side": h.layout.side,
        "preset": h.layout.preset,
        "corpus_hand_mm": h.corpus_hand_mm,
        "corpus_frames": h.corpus_frames,
        "frames_without_wrist_frame": corpus.frames_without_wrist(),
        "sources": h.sources,
        "mirrored": h.mirrored.iter().map(|&i| &h.sources[i].path).collect::<Vec<_>>(),
        "coverage": corpus.coverage,
        "notes": corpus.notes.iter().map(|n| json!({"note": n, "message": n.to_string()})).collect::<Vec<_>>(),
        "seed": h.seed,
        "inertia_mm2": h.inertia_mm2,
        "iterations": h.iterations,
        "converged": h.converged,
        "kmeans_s": secs,
    })
}

fn report_text(corpus: &Corpus, db: &PoseDb, secs: f64, out: &Path) -> anyhow::Result<()> {
    let h = &db.header;
    for n in &corpus.notes {
        outln!("note: {n}")?;
    }
    for &i in &h.mirrored {
        outln!("mirrored onto the {} hand: {}", h.layout.side, h.sources[i].path)?;
    }
    outln!("coverage of the candidates (frames with a wrist frame):")?;
    let width = corpus.coverage.iter().map(|c| c.name.chars().count()).max().unwrap_or(0);
    for c in &corpus.coverage {
        outln!("  {:<width$}  {:5.1}%", c.name, 100.0 * c.fraction)?;
    }
    outln!(
        "{} poses of {} markers from {} frames ({} takes; {} frames without a wrist frame skipped)",
        h.p,
        h.markers.len(),
        h.corpus_frames,
        h.sources.len(),
        corpus.frames_without_wrist()
    )?;
    outln!(
        "k-means: inertia {:.4e} mm², {} iterations{}, {:.2} s",
        h.inertia_mm2,
        h.iterations,
        if h.converged { "" } else { " (not converged)" },
        secs
    )?;
    outln!("wrote {}", out.display())?;
    Ok(())
}
