//! `handover build-db`: cluster full-resolution corpus takes into a pose database file; also
//! the loading and layout helpers the other method commands share.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::{Context, bail};
use serde_json::json;

use crate::layout::{self, HandLayout, Side};
use crate::method::align::{Aligned, align_take};
use crate::method::posedb::{BuildOptions, PoseDb, SourceFile};
use crate::take::Take;
use crate::work::Work;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Full-resolution corpus takes (any supported format), concatenated after alignment.
    #[arg(long, num_args = 1.., required = true)]
    pub corpus: Vec<PathBuf>,
    /// Which hand (L or R) when the takes hold both.
    #[arg(long)]
    pub hand: Option<String>,
    /// Alignment markers origin,primary,plane (default: the detected layout's).
    #[arg(long, value_delimiter = ',')]
    pub align: Option<Vec<String>>,
    /// Candidate markers (default: the detected layout's).
    #[arg(long, value_delimiter = ',')]
    pub markers: Option<Vec<String>>,
    /// Number of poses.
    #[arg(long)]
    pub p: usize,
    /// k-means++ seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output database file.
    #[arg(long)]
    pub out: PathBuf,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Loads any supported capture file.
pub(crate) fn load_take(path: &Path) -> anyhow::Result<Take> {
    Ok(crate::io::load(path)?.1)
}

/// `L`/`R` (also `left`/`right`).
pub(crate) fn parse_side(s: &str) -> anyhow::Result<Side> {
    match s.to_ascii_lowercase().as_str() {
        "l" | "left" => Ok(Side::Left),
        "r" | "right" => Ok(Side::Right),
        _ => bail!("--hand must be L or R, got {s:?}"),
    }
}

/// `A..B` (0-based, end exclusive).
pub(crate) fn parse_range(s: &str) -> anyhow::Result<Range<usize>> {
    let (a, b) = s.split_once("..").with_context(|| format!("frame range must look like A..B, got {s:?}"))?;
    let a: usize = a.trim().parse().with_context(|| format!("bad range start in {s:?}"))?;
    let b: usize = b.trim().parse().with_context(|| format!("bad range end in {s:?}"))?;
    if a >= b {
        bail!("empty frame range {s:?}");
    }
    Ok(a..b)
}

/// The hand layout of a take: detected (optionally for one side), or given explicitly.
pub(crate) fn resolve_layout(
    take: &Take,
    hand: Option<&str>,
    align: Option<&[String]>,
    markers: Option<&[String]>,
) -> anyhow::Result<HandLayout> {
    let side = hand.map(parse_side).transpose()?;
    let src = take.source.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
    if let Some(a) = align {
        if a.len() != 3 {
            bail!("--align needs exactly three markers (origin,primary,plane), got {}", a.len());
        }
        let side = side
            .or_else(|| layout::detect_side(&take.markers, None).ok().map(|l| l.side))
            .unwrap_or(Side::Left);
        let arr = [a[0].clone(), a[1].clone(), a[2].clone()];
        return layout::explicit(&take.markers, side, arr, markers)
            .with_context(|| format!("layout of {src}"));
    }
    let mut l = layout::detect_side(&take.markers, side).with_context(|| format!("layout of {src}"))?;
    if let Some(m) = markers {
        if let Some(bad) = m.iter().find(|n| take.marker_index(n).is_none()) {
            bail!("unknown marker {bad:?} in --markers; the take has: {}", take.markers.join(", "));
        }
        l.candidates = m.to_vec();
    }
    Ok(l)
}

/// A loaded corpus: its layout, the aligned takes, their source files and the mean hand size.
pub(crate) type Corpus = (HandLayout, Vec<Aligned>, Vec<SourceFile>, Option<f32>);

/// Loads corpus takes, finds the layout on the first, aligns every take with it, measures the
/// hand ([`crate::method::beyond::handsize`]).
pub(crate) fn load_corpus(
    paths: &[PathBuf],
    hand: Option<&str>,
    align: Option<&[String]>,
    markers: Option<&[String]>,
) -> anyhow::Result<Corpus> {
    let mut layout = None;
    let mut aligned = Vec::new();
    let mut sources = Vec::new();
    let mut sizes = Vec::new();
    for p in paths {
        let take = load_take(p)?;
        let l = match &layout {
            Some(l) => l,
            None => layout.insert(resolve_layout(&take, hand, align, markers)?),
        };
        let al = align_take(&take, &l.align, &l.candidates)
            .with_context(|| format!("aligning {}", p.display()))?;
        sources.push(SourceFile::hash(p, 0)?);
        aligned.push(al);
        sizes.extend(crate::method::beyond::handsize::hand_size_mm(&take, &l.align, &[])?);
    }
    let hand_mm = crate::method::beyond::handsize::mean_size(&sizes);
    Ok((layout.context("no corpus file given")?, aligned, sources, hand_mm))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (layout, corpus, sources, hand_mm) =
        load_corpus(&args.corpus, args.hand.as_deref(), args.align.as_deref(), args.markers.as_deref())?;
    let skipped: usize = corpus.iter().map(|a| a.skipped.len()).sum();
    let pb = super::progress::bar("k-means", args.json);
    let cancel = AtomicBool::new(false);
    let rep = super::progress::reporter(&pb);
    let t0 = std::time::Instant::now();
    let mut db = PoseDb::build(
        &layout,
        &corpus,
        sources,
        &BuildOptions { seed: args.seed, ..BuildOptions::new(args.p) },
        Work::new(&cancel, &rep),
    )?;
    db.header.corpus_hand_mm = hand_mm;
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
            "seed": h.seed,
            "inertia_mm2": h.inertia_mm2,
            "iterations": h.iterations,
            "converged": h.converged,
            "kmeans_s": secs,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} poses of {} markers from {} frames ({} takes; {} frames without a wrist frame skipped)",
            h.p,
            h.markers.len(),
            h.corpus_frames,
            h.sources.len(),
            skipped
        );
        println!(
            "k-means: inertia {:.4e} mm², {} iterations{}, {:.2} s",
            h.inertia_mm2,
            h.iterations,
            if h.converged { "" } else { " (not converged)" },
            secs
        );
        println!("wrote {}", args.out.display());
    }
    Ok(())
}
