//! Argument groups several subcommands share (`#[command(flatten)]`), and the parsers of
//! argument values; each turns into the orchestration layer's plain option structs.

use std::ops::Range;
use std::path::PathBuf;

use anyhow::{Context, anyhow, bail};
use clap::ArgAction;
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};

use crate::layout::Side;
use crate::method::Method;
use crate::ops::OpsError;
use crate::ops::character::ExportJob;
use crate::ops::corpus::LayoutChoice;
use crate::ops::reconstruct::MethodChoice;
use crate::ops::refine::CorpusOptions;
use crate::ops::search::{AUTO_GPU_MIN_WORK, Device, Engine, engine_for};
use crate::take::Units;

/// `L`/`R` (also `left`/`right`).
pub fn parse_side(s: &str) -> anyhow::Result<Side> {
    match s.to_ascii_lowercase().as_str() {
        "l" | "left" => Ok(Side::Left),
        "r" | "right" => Ok(Side::Right),
        _ => bail!("--hand must be L or R, got {s:?}"),
    }
}

/// `A..B` (0-based, end exclusive).
pub fn parse_range(s: &str) -> anyhow::Result<Range<usize>> {
    let (a, b) = s.split_once("..").with_context(|| format!("frame range must look like A..B, got {s:?}"))?;
    let a: usize = a.trim().parse().with_context(|| format!("bad range start in {s:?}"))?;
    let b: usize = b.trim().parse().with_context(|| format!("bad range end in {s:?}"))?;
    if a >= b {
        bail!("empty frame range {s:?}");
    }
    Ok(a..b)
}

/// A whole-number option (a count, a seed): clap names the option and the value it refuses,
/// a negative one too (see [`super::command`]).
pub fn whole<T: std::str::FromStr>(s: &str) -> Result<T, String> {
    s.trim().parse().map_err(|_| "wants a whole number of 0 or more".to_string())
}

/// A number option, refused at parse time unless finite: NaN or an infinity would pass every
/// later range check that compares with it.
pub fn finite<T: std::str::FromStr + Copy + Into<f64>>(s: &str) -> Result<T, String> {
    match s.trim().parse::<T>() {
        Ok(x) if x.into().is_finite() => Ok(x),
        Ok(_) => Err("wants a finite number (not NaN or an infinity)".into()),
        Err(_) => Err("wants a number".into()),
    }
}

/// `--device`: where `search` and `table` score the marker subsets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DeviceArg {
    /// The GPU where a hardware adapter with compute shaders is found, else the CPU (with a note).
    Auto,
    /// The CPU walk.
    Cpu,
    /// The GPU, a software adapter (lavapipe) too; an error without one.
    Gpu,
}

#[derive(Debug, Clone, clap::Args)]
pub struct DeviceArgs {
    /// Where to score the marker subsets (the same ranking on each).
    #[arg(long, value_enum, default_value_t = DeviceArg::Auto)]
    pub device: DeviceArg,
    /// Work (subset·frame·pose) below which `auto` stays on the CPU without opening the GPU
    /// (hidden: for the tests of what `auto` says on a machine's adapters).
    #[arg(long, hide = true, value_parser = parse_min_work, default_value_t = AUTO_GPU_MIN_WORK as f64)]
    pub auto_gpu_min_work: f64,
}

impl DeviceArgs {
    /// The scorer for a search of `work` subset·frame·pose (`gpu` without a GPU, or in a build
    /// without GPU support, is an error; `auto` keeps a small search on the CPU).
    pub fn engine(&self, work: u128) -> anyhow::Result<Engine> {
        let device = match self.device {
            DeviceArg::Auto => Device::Auto,
            DeviceArg::Cpu => Device::Cpu,
            DeviceArg::Gpu => Device::Gpu,
        };
        Ok(engine_for(device, work, self.auto_gpu_min_work as u128)?)
    }
}

/// `auto`'s one-line note on standard error when it fell back to the CPU, said once the output
/// is written so that a failure stays the one line on standard error.
pub fn device_note(engine: &Engine) {
    if let Some(note) = &engine.note {
        eprintln!("note: {note}");
    }
}

/// `--edits FILE`: each database with its sidecar, read and checked against the database and
/// the input before any work ([`crate::ops::reconstruct::load_hands`]: `reconstruct`,
/// `handover`), the sidecars' notes (poses a version 1 sidecar names by index, taken from its
/// database) on standard error.
pub fn load_hand_sidecars(
    loaded: Vec<(crate::method::posedb::PoseDb, Option<crate::ops::reconstruct::LoadedEdits>)>,
) -> Vec<(crate::method::posedb::PoseDb, Option<crate::method::edits::Edits>)> {
    loaded
        .into_iter()
        .map(|(db, e)| {
            let edits = e.map(|l| {
                for n in &l.notes {
                    eprintln!("note: {n}");
                }
                l.edits
            });
            (db, edits)
        })
        .collect()
}

/// `--max-work`: a positive count of subset·frame·pose, plain or in e-notation (`5e12`).
pub fn parse_max_work(s: &str) -> Result<f64, String> {
    parse_work(s, 1.0).map_err(|e| format!("--max-work {e} such as 2e12, got {s:?}"))
}

/// `--auto-gpu-min-work`: a count of subset·frame·pose of at least 0.
fn parse_min_work(s: &str) -> Result<f64, String> {
    parse_work(s, 0.0).map_err(|e| format!("{e} such as 1e10, got {s:?}"))
}

/// A count of subset·frame·pose of at least `min`, plain or in e-notation.
fn parse_work(s: &str, min: f64) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x >= min => Ok(x),
        _ => Err(format!("wants a count of at least {min}")),
    }
}

/// `--units`: the unit of the takes' numbers, for every take the command reads.
#[derive(Debug, Clone, clap::Args)]
pub struct UnitsArgs {
    /// Unit of the takes' numbers, overriding the one inferred from the hand and body
    /// proportions and the one a file declares (default: decided from the data; see
    /// docs/formats.md, "Units").
    #[arg(long, value_parser = units_parser())]
    pub units: Option<Units>,
}

fn units_parser() -> impl TypedValueParser<Value = Units> {
    PossibleValuesParser::new(["mm", "cm", "dm", "m", "in"])
        .try_map(|s| Units::parse(&s).ok_or("unknown unit"))
}

/// The hand layout of a corpus: detected, for one hand, or named.
#[derive(Debug, Clone, clap::Args)]
pub struct LayoutArgs {
    /// Which hand (L or R) when the takes hold both; `build-db` takes `both` too, for a
    /// database per hand.
    #[arg(long)]
    pub hand: Option<String>,
    /// Alignment markers origin,primary,plane (default: the detected layout's).
    #[arg(long, value_delimiter = ',')]
    pub align: Option<Vec<String>>,
    /// Candidate markers (default: the detected layout's).
    #[arg(long, value_delimiter = ',')]
    pub markers: Option<Vec<String>>,
    /// Least coverage (0..=1, share of the corpus frames with a wrist frame) a candidate needs;
    /// markers below it are left out with a note. 0 keeps every marker.
    #[arg(long, value_parser = finite::<f64>, default_value_t = crate::method::coverage::MIN_COVERAGE)]
    pub min_coverage: f64,
    /// Mirror the corpus takes of the other hand onto this one (`--hand`) in the wrist frame
    /// instead of refusing a corpus that mixes hands; the database records which.
    #[arg(long)]
    pub mirror: bool,
    /// Scale each corpus take's hand to the corpus's mean instead of refusing takes whose hand
    /// sizes differ by more than 1.5x (units that disagree, or people of very different size).
    #[arg(long)]
    pub scale_hand: bool,
    #[command(flatten)]
    pub units: UnitsArgs,
}

impl LayoutArgs {
    /// How the corpus picks its candidates.
    pub fn corpus_options(&self) -> anyhow::Result<CorpusOptions> {
        if !(0.0..=1.0).contains(&self.min_coverage) {
            bail!("--min-coverage must be between 0 and 1, got {}", self.min_coverage);
        }
        Ok(CorpusOptions {
            min_coverage: self.min_coverage,
            mirror: self.mirror,
            scale_hand: self.scale_hand,
            units: self.units.units,
        })
    }

    pub fn choice(&self) -> anyhow::Result<LayoutChoice> {
        Ok(LayoutChoice {
            side: self.hand.as_deref().map(parse_side).transpose()?,
            align: self.align.clone(),
            markers: self.markers.clone(),
        })
    }
}

/// `--method` values with each method's summary from the registry as their help.
fn method_parser() -> impl TypedValueParser<Value = Method> {
    PossibleValuesParser::new(Method::ALL.map(|m| PossibleValue::new(m.id()).help(m.info().summary)))
        .try_map(|s| Method::parse(&s).ok_or("unknown method"))
}

/// The reconstruction method and its switches.
#[derive(Debug, Clone, clap::Args)]
pub struct MethodArgs {
    /// Reconstruction method.
    #[arg(long, default_value_t = Method::DEFAULT, value_parser = method_parser())]
    pub method: Method,
    /// Scale the database hand to the capture's (hand-size normalisation, from the alignment
    /// markers; the new methods only).
    #[arg(long)]
    pub scale_hand: bool,
    /// The temporal filter's window in samples (odd), used as is; default: the method's window
    /// at 120 Hz (15 for nn-cone, 9 for the new methods) scaled to the take's rate.
    #[arg(long, value_parser = whole::<usize>)]
    pub filter_width: Option<usize>,
}

impl MethodArgs {
    /// The choice, checked before any file is read.
    pub fn choice(&self) -> anyhow::Result<MethodChoice> {
        let c = MethodChoice {
            scale_hand: self.scale_hand,
            filter_width: self.filter_width,
            ..MethodChoice::new(self.method)
        };
        c.validate().map_err(|e| match e {
            OpsError::ScaleHandPaper { .. } => anyhow!("--scale-hand: {e}"),
            OpsError::NoFilter { .. } | OpsError::Reconstruct(_) => anyhow!("--filter-width: {e}"),
            e => e.into(),
        })?;
        Ok(c)
    }
}

/// The pose databases of a run, one per hand, each with its marker set and edits, paired by
/// order (`reconstruct`, `handover`): `--db left.hodb --set a,b,c --db right.hodb --set d,e,f`.
#[derive(Debug, Clone, clap::Args)]
pub struct HandsArgs {
    /// Pose database (from `handover build-db`); once per hand, each paired with the --set (and
    /// the --edits) in the same place.
    #[arg(long, required = true, action = ArgAction::Append)]
    pub db: Vec<PathBuf>,
    /// The captured marker set of the --db in the same place: database marker names, comma
    /// separated; one --set per --db.
    #[arg(long, required = true, action = ArgAction::Append)]
    pub set: Vec<String>,
    /// Edits sidecar (`<take>.edits.json`, written by the app) applied to the reconstruction;
    /// none, or one per --db, paired by order (a sidecar's poses are its database's).
    #[arg(long, value_name = "FILE.json", action = ArgAction::Append)]
    pub edits: Vec<PathBuf>,
}

impl HandsArgs {
    /// Each --set's markers, one list per --db; the counts must agree.
    pub fn sets(&self) -> anyhow::Result<Vec<Vec<String>>> {
        let (dbs, sets, edits) = (self.db.len(), self.set.len(), self.edits.len());
        if sets != dbs {
            bail!(
                "{dbs} --db but {sets} --set: give one --set per --db, in the same order (--db L.hodb --set a,b --db R.hodb --set c,d)"
            );
        }
        if edits != 0 && edits != dbs {
            bail!("{dbs} --db but {edits} --edits: give none, or one --edits per --db in the same order");
        }
        Ok(self.set.iter().map(|g| g.split(',').map(str::to_string).collect()).collect())
    }

    /// The files read besides the take: every database and sidecar (no output may replace one).
    pub fn read(&self) -> Vec<PathBuf> {
        self.db.iter().chain(&self.edits).cloned().collect()
    }
}

/// Which hand(s) to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum HandArg {
    #[value(name = "L", alias = "l", alias = "left")]
    L,
    #[value(name = "R", alias = "r", alias = "right")]
    R,
    #[value(name = "both")]
    Both,
}

impl HandArg {
    pub fn sides(self) -> &'static [Side] {
        match self {
            HandArg::L => &[Side::Left],
            HandArg::R => &[Side::Right],
            HandArg::Both => &[Side::Left, Side::Right],
        }
    }
}

/// The character side of the pipeline (`fit`, `handover`).
#[derive(Debug, Clone, clap::Args)]
pub struct CharacterArgs {
    /// Character to animate (.glb or .gltf).
    #[arg(long)]
    pub character: PathBuf,
    /// Output file (.glb, or .gltf with a .bin beside it, which may replace only the buffer of
    /// the .gltf already there). Never an input, a link or a device.
    #[arg(long)]
    pub out: PathBuf,
    /// Hand(s) to fit; default: every hand the marker layout recognises.
    #[arg(long, value_enum)]
    pub hand: Option<HandArg>,
    /// Merge the fingers into this existing animation (resampled onto its timeline).
    #[arg(long, value_name = "NAME")]
    pub merge_into: Option<String>,
    /// Bone mapping file (JSON or TOML) overriding the naming-convention detection.
    #[arg(long, value_name = "FILE")]
    pub mapping: Option<PathBuf>,
    /// Name of the new animation (without --merge-into).
    #[arg(long, value_name = "ANIM", default_value = "fingers")]
    pub name: String,
    /// Drop finger keys that interpolation reproduces within TOL degrees.
    #[arg(long, value_parser = finite::<f32>, value_name = "TOL")]
    pub simplify: Option<f32>,
    /// Keep the default attachments of the wrist/dorsum/knuckle markers (no calibration).
    #[arg(long)]
    pub no_calibrate: bool,
    /// Seconds added to the capture's times (its first frame at 0 s) for the key times: with
    /// --merge-into, where the capture starts on the animation's time line (default: at the
    /// animation's start); else the new animation's start (default 0). Capture frames outside
    /// the merged animation are kept as keys extending it, and named in the report; a key
    /// before 0 s is refused.
    #[arg(long, value_name = "SECONDS", value_parser = finite::<f64>, allow_negative_numbers = true)]
    pub time_offset: Option<f64>,
}

impl CharacterArgs {
    /// The export job; `read` names the command's other inputs (the take, the database).
    pub fn job(&self, read: Vec<PathBuf>) -> ExportJob {
        ExportJob {
            character: self.character.clone(),
            out: self.out.clone(),
            mapping: self.mapping.clone(),
            animation: self.name.clone(),
            merge_into: self.merge_into.clone(),
            simplify_deg: self.simplify,
            time_offset_s: self.time_offset,
            calibrate: !self.no_calibrate,
            read,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_counts_are_parsed_and_a_bad_one_named() {
        assert_eq!(parse_max_work(" 2e12 "), Ok(2e12));
        assert_eq!(
            parse_max_work("0.5"),
            Err("--max-work wants a count of at least 1 such as 2e12, got \"0.5\"".into())
        );
        assert_eq!(parse_min_work("0"), Ok(0.0));
        assert_eq!(parse_min_work("-1"), Err("wants a count of at least 0 such as 1e10, got \"-1\"".into()));
        assert!(parse_min_work("inf").is_err() && parse_max_work("nan").is_err());
    }
}
