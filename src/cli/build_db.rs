//! `handover build-db`: cluster full-resolution corpus takes into a pose database file.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use serde_json::json;

use super::args::{LayoutArgs, whole};
use super::out::outln;
use crate::io::refuse_outputs;
use crate::ops::corpus::load_corpus_with;
use crate::ops::database::{DbOptions, build_db};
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
    /// Output database file.
    #[arg(long)]
    pub out: PathBuf,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let choice = args.layout.choice()?;
    refuse_outputs(&[&args.out], &args.corpus)?;
    let corpus = load_corpus_with(&args.corpus, &choice, &args.layout.corpus_options()?)?;
    let skipped = corpus.frames_without_wrist();
    let pb = super::progress::bar("k-means", args.json);
    let cancel = AtomicBool::new(false);
    let rep = super::progress::reporter(&pb);
    let t0 = std::time::Instant::now();
    let db = build_db(&corpus, &DbOptions { p: args.p, seed: args.seed }, Work::new(&cancel, &rep))?;
    let secs = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    db.save(&args.out)?;
    let h = &db.header;
    if args.json {
        let v = json!({
            "out": args.out.display().to_string(),
            "p": h.p,
            "markers": h.markers,
            "align": h.layout.align,
            "side": h.layout.side,
            "preset": h.layout.preset,
            "corpus_hand_mm": h.corpus_hand_mm,
            "corpus_frames": h.corpus_frames,
            "frames_without_wrist_frame": skipped,
            "sources": h.sources,
            "mirrored": h.mirrored.iter().map(|&i| &h.sources[i].path).collect::<Vec<_>>(),
            "coverage": corpus.coverage,
            "notes": corpus.notes.iter().map(|n| json!({"note": n, "message": n.to_string()})).collect::<Vec<_>>(),
            "seed": h.seed,
            "inertia_mm2": h.inertia_mm2,
            "iterations": h.iterations,
            "converged": h.converged,
            "kmeans_s": secs,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
    } else {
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
            skipped
        )?;
        outln!(
            "k-means: inertia {:.4e} mm², {} iterations{}, {:.2} s",
            h.inertia_mm2,
            h.iterations,
            if h.converged { "" } else { " (not converged)" },
            secs
        )?;
        outln!("wrote {}", args.out.display())?;
    }
    Ok(())
}
