//! `handover compare --corpus A B ... --test T [--m 2,3,4,6] [--p 500,1000] [--drop 0,0.1,0.3]
//! [--methods nn-cone,lwr,...] [--json]`: the paper's nearest pose + cone filter against the
//! methods beyond it (blend, locally weighted regression, Viterbi coherence, hand-size
//! normalisation), error and jitter per p, m and drop fraction, with the Full bound. The JSON is
//! [`crate::method::beyond::compare::Comparison`], documented in docs/cli.md.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, bail};

use super::args::{UnitsArgs, finite, parse_range, parse_side, whole};
use super::out::{out, outln};
use crate::method::beyond::compare::{CompareOptions, Comparison, DEFAULT_METHODS, MethodSpec, compare};
use crate::method::beyond::occlusion::DropPattern;
use crate::ops::corpus::{LayoutChoice, compare_layout, load_take_in, load_test_take, resolve_layout};
use crate::ops::refine::CorpusOptions;
use crate::work::Work;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Full-resolution corpus takes.
    #[arg(long, num_args = 1.., required = true)]
    pub corpus: Vec<PathBuf>,
    /// Held-out test take with every candidate marker (the ground truth).
    #[arg(long)]
    pub test: PathBuf,
    /// Which hand (L or R) when the takes hold both.
    #[arg(long)]
    pub hand: Option<String>,
    /// Marker counts.
    #[arg(long, value_parser = whole::<usize>, value_delimiter = ',', default_value = "2,3,4,6")]
    pub m: Vec<usize>,
    /// Database sizes.
    #[arg(long, value_parser = whole::<usize>, value_delimiter = ',', default_value = "500,1000")]
    pub p: Vec<usize>,
    /// Fractions of the set's samples dropped from the input.
    #[arg(long, value_parser = finite::<f64>, value_delimiter = ',', default_value = "0,0.1,0.3")]
    pub drop: Vec<f64>,
    /// `runs` (10..=60 frames, like occlusion) or `random` (single samples).
    #[arg(long, default_value = "runs")]
    pub pattern: String,
    #[arg(long, value_delimiter = ',', help = methods_help())]
    pub methods: Option<Vec<String>>,
    /// Fraction of each corpus take held out to choose the marker sets (0: choose on the test).
    #[arg(long, value_parser = finite::<f64>, default_value_t = 0.2)]
    pub holdout: f64,
    /// Use only these frames of the test take, `A..B` (0-based, end exclusive).
    #[arg(long)]
    pub test_frames: Option<String>,
    /// Override the neighbour count of the new methods.
    #[arg(long, value_parser = whole::<usize>)]
    pub k: Option<usize>,
    /// Override the ridge of `lwr`.
    #[arg(long, value_parser = finite::<f32>)]
    pub ridge: Option<f32>,
    /// Override the ridge's growth with extrapolation of `lwr` (0 = fixed ridge).
    #[arg(long, value_parser = finite::<f32>)]
    pub ridge_adapt: Option<f32>,
    /// Override the Savitzky–Golay window (odd, at 120 Hz; 1 = none) of the new methods.
    #[arg(long, value_parser = whole::<usize>)]
    pub smooth: Option<usize>,
    /// Override the transition cost of `coherent`.
    #[arg(long, value_parser = finite::<f32>)]
    pub transition: Option<f32>,
    /// Override the longest bridged gap (frames; 0 = off) of the new methods.
    #[arg(long, value_parser = whole::<usize>)]
    pub gap_fill: Option<usize>,
    #[arg(long, value_parser = whole::<u64>, default_value_t = 1)]
    pub seed: u64,
    /// Least coverage (0..=1) a candidate needs in the corpus; 0 keeps every marker.
    #[arg(long, value_parser = finite::<f64>, default_value_t = crate::method::coverage::MIN_COVERAGE)]
    pub min_coverage: f64,
    #[command(flatten)]
    pub units: UnitsArgs,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn methods_help() -> String {
    format!(
        "Methods: {}, default; `@db`/`@corpus` picks the neighbours' source, `+scale` normalises the hand size, `+keep`/`+nokeep` keeps the captured markers or not",
        crate::method::Method::list()
    )
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let side = args.hand.as_deref().map(parse_side).transpose()?;
    let pattern = match args.pattern.as_str() {
        "runs" => DropPattern::OCCLUSION,
        "random" => DropPattern::Random,
        other => bail!("--pattern must be runs or random, got {other:?}"),
    };
    let labels: Vec<String> =
        args.methods.clone().unwrap_or_else(|| DEFAULT_METHODS.iter().map(|s| s.to_string()).collect());
    let mut methods: Vec<MethodSpec> =
        labels.iter().map(|l| MethodSpec::parse(l)).collect::<Result<_, _>>()?;
    for m in methods.iter_mut().filter(|m| !m.opts.method.is_paper()) {
        let o = &mut m.opts;
        o.k = args.k.unwrap_or(o.k);
        o.ridge = args.ridge.unwrap_or(o.ridge);
        o.ridge_adapt = args.ridge_adapt.unwrap_or(o.ridge_adapt);
        o.smooth_width = args.smooth.unwrap_or(o.smooth_width);
        o.transition = args.transition.unwrap_or(o.transition);
        o.gap_fill_max = args.gap_fill.unwrap_or(o.gap_fill_max);
    }
    let frames = args.test_frames.as_deref().map(parse_range).transpose()?;
    let corpus: Vec<crate::take::Take> =
        args.corpus.iter().map(|p| load_take_in(p, args.units.units)).collect::<Result<_, _>>()?;
    let test = load_test_take(&args.test, frames, args.units.units)?;
    let first = corpus.first().context("no corpus take given")?;
    let layout = resolve_layout(first, &LayoutChoice { side, ..Default::default() })?;
    // the candidates every corpus take holds with enough coverage, less what the test lacks
    let (layout, notes) = compare_layout(
        layout,
        &corpus,
        &args.corpus,
        &test,
        &args.test,
        &CorpusOptions { min_coverage: args.min_coverage, units: args.units.units, ..Default::default() },
    )?;
    let opts = CompareOptions {
        ps: args.p.clone(),
        ms: args.m.clone(),
        drops: args.drop.clone(),
        pattern,
        methods,
        seed: args.seed,
        holdout: args.holdout,
    };
    let pb = super::progress::bar("compare", args.json);
    let cancel = AtomicBool::new(false);
    let rep = super::progress::reporter(&pb);
    let mut c = compare(&layout, &corpus, &test, &opts, Work::new(&cancel, &rep))?;
    pb.finish_and_clear();
    c.notes = notes.iter().map(ToString::to_string).collect();
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&c)?)?;
    } else {
        out!("{}", text(&c))?;
    }
    Ok(())
}

/// The text table: one block per p, rows (m, drop), columns methods: error cm (jitter).
pub fn text(c: &Comparison) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    for n in &c.notes {
        let _ = writeln!(s, "note: {n}");
    }
    let _ = writeln!(
        s,
        "{} candidate markers; corpus {} frames; test {} frames ({} scored); sets chosen on {}",
        c.markers.len(),
        c.corpus_frames,
        c.test_frames,
        c.test_frames_scored,
        c.sets_chosen_on
    );
    let _ = writeln!(
        s,
        "ground-truth jitter {:.3} mm/frame²; cells: mean error cm (jitter mm/frame²)",
        c.truth_jitter
    );
    let mut methods: Vec<&str> = Vec::new();
    for r in &c.rows {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    for f in &c.full {
        let _ =
            writeln!(s, "\np = {}   Full bound {:.3} cm (σ {:.3})", f.p, f.mean_mm / 10.0, f.std_mm / 10.0);
        let _ = write!(s, "{:>3} {:>5}", "m", "drop");
        for m in &methods {
            let _ = write!(s, " {:>16}", m);
        }
        let _ = writeln!(s, "  set");
        let mut keys: Vec<(usize, u64)> = Vec::new();
        for r in c.rows.iter().filter(|r| r.p == f.p) {
            let k = (r.m, r.drop.to_bits());
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
        for (m, d) in keys {
            let d = f64::from_bits(d);
            let _ = write!(s, "{:>3} {:>5.2}", m, d);
            let mut set = Vec::new();
            for name in &methods {
                match c.rows.iter().find(|r| r.p == f.p && r.m == m && r.drop == d && r.method == *name) {
                    Some(r) => {
                        let _ = write!(s, " {:>7.3} ({:>6.3})", r.mean_mm / 10.0, r.jitter);
                        set = r.set.clone();
                    }
                    None => {
                        let _ = write!(s, " {:>16}", "-");
                    }
                }
            }
            let _ = writeln!(s, "  {}", set.join(","));
        }
    }
    s
}
