//! `handover fit`: fit a take's hand markers to a character's fingers and export glTF.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use serde::Serialize;
use serde_json::Value;

use crate::layout::{self, HandLayout, Place, Side};
use crate::rig::character::{Character, HandReport};
use crate::rig::export::{ExportOptions, ExportReport, export};
use crate::rig::fit::{FitOptions, HandFit, fit_hand};
use crate::rig::naming::read_mapping;
use crate::take::Take;
use crate::work::Work;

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

/// Options shared with `handover handover`: the character side of the pipeline.
#[derive(Debug, Clone, clap::Args)]
pub struct CharacterArgs {
    /// Character to animate (.glb or .gltf).
    #[arg(long)]
    pub character: PathBuf,
    /// Output file (.glb, or .gltf with a .bin beside it). Never the input.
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
    #[arg(long, value_name = "TOL")]
    pub simplify: Option<f32>,
    /// Keep the default attachments of the wrist/dorsum/knuckle markers (no calibration).
    #[arg(long)]
    pub no_calibrate: bool,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Marker take with the full hand markers (c3d, trc, csv, tsv, bvh...).
    #[arg(long)]
    pub markers: PathBuf,
    #[command(flatten)]
    pub character: CharacterArgs,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// One fitted hand in the report.
#[derive(Debug, Serialize)]
pub struct HandSummary {
    pub side: Side,
    /// Marker layout preset that placed the markers.
    pub layout: String,
    pub frames: usize,
    pub rate_hz: f64,
    pub residual_mm_mean: f32,
    pub residual_mm_max: f32,
    pub scale_rig_per_mm: f64,
    /// Frames aligned with the previous wrist frame (fewer than 3 rigid markers present).
    pub held_frames: usize,
    /// Markers attached to bones, and the layout's markers the rig cannot attach.
    pub attached: Vec<String>,
    pub unattached: Vec<String>,
    /// Mean residual per attached marker (mm), same order as `attached`.
    pub marker_residual_mm: Vec<f32>,
    /// Markers not used because they coincide with a lower joint's marker: `[marker, other]`.
    pub dropped: Vec<(String, String)>,
    /// The capture was mirrored (x → −x) to match the hand's chirality.
    pub mirrored: bool,
    /// Mean finger curl towards the palm for this side (mm; negative = mirrored capture).
    pub chirality_mm: Option<f64>,
}

/// The report of `fit` (and the character part of `handover`).
#[derive(Debug, Serialize)]
pub struct FitReport {
    pub character: PathBuf,
    pub mapping: Vec<HandReport>,
    pub hands: Vec<HandSummary>,
    pub export: ExportReport,
    /// Khronos glTF-Validator summary of the written file, `null` where node or the validator
    /// package is not available.
    pub validator: Option<Value>,
}

/// The layouts to fit for `hand` among those recognised in `markers`. A layout whose marker
/// names carry no side (ManipNet BVH) is taken as the requested hand.
pub fn choose_layouts(markers: &[String], hand: Option<HandArg>) -> anyhow::Result<Vec<HandLayout>> {
    let found = layout::detect(markers);
    if found.is_empty() {
        return Err(layout::LayoutError::Unknown { found: markers.to_vec() }.into());
    }
    let want = |s: Side| -> anyhow::Result<HandLayout> {
        if let Some(l) = found.iter().find(|l| l.side == s) {
            return Ok(l.clone());
        }
        if found.len() == 1 && found[0].preset == "manipnet" {
            return Ok(found[0].clone().with_side(s));
        }
        Ok(layout::detect_side(markers, Some(s))?)
    };
    Ok(match hand {
        None => found,
        Some(HandArg::L) => vec![want(Side::Left)?],
        Some(HandArg::R) => vec![want(Side::Right)?],
        Some(HandArg::Both) => vec![want(Side::Left)?, want(Side::Right)?],
    })
}

/// Runs the Khronos validator through `node .ci/gltf-validate.mjs` when both are there
/// (looked up in `$HANDOVER_GLTF_VALIDATOR`, then `./.ci/`).
pub fn validate_gltf(file: &Path) -> Option<Value> {
    let script = std::env::var_os("HANDOVER_GLTF_VALIDATOR").map(PathBuf::from).unwrap_or_else(|| {
        // the working directory's copy first (a checkout), else the one this binary was built from
        let here = PathBuf::from(".ci/gltf-validate.mjs");
        if here.exists() { here } else { Path::new(env!("CARGO_MANIFEST_DIR")).join(".ci/gltf-validate.mjs") }
    });
    let modules = script.parent()?.join("node_modules/gltf-validator");
    if !script.exists() || !modules.exists() {
        return None;
    }
    let out = std::process::Command::new("node").arg(&script).arg(file).output().ok()?;
    let v: Value = serde_json::from_slice(&out.stdout).ok()?;
    v.get("files")?.get(0).cloned()
}

/// Loads the character, fits every layout's hand in `take`, exports, validates.
pub fn fit_and_export(
    take: &Take,
    layouts: &[HandLayout],
    a: &CharacterArgs,
    quiet: bool,
) -> anyhow::Result<(FitReport, Vec<HandFit>)> {
    let mut ch = Character::load(&a.character)?;
    if let Some(m) = &a.mapping {
        let mf = read_mapping(m).map_err(|(source, path)| crate::rig::RigError::Naming { source, path })?;
        ch.apply_mapping(&mf, m)?;
    }
    let opts = FitOptions { calibrate_rigid: !a.no_calibrate, ..Default::default() };
    let cancel = AtomicBool::new(false);
    let mut fits = Vec::new();
    let mut hands = Vec::new();
    for l in layouts {
        let pb = super::progress::bar(&format!("fit {:?}", l.side), quiet);
        let rep = super::progress::reporter(&pb);
        let fit = fit_hand(&ch, take, l, &opts, Work::new(&cancel, &rep))
            .with_context(|| format!("fitting the {:?} hand", l.side))?;
        pb.finish_and_clear();
        let (mean, max) = fit.residual_stats();
        let attached: Vec<String> = fit.attachments.iter().map(|a| a.marker.clone()).collect();
        let unattached = l
            .places
            .iter()
            .filter(|(n, p)| matches!(p, Place::Other) && !attached.contains(n))
            .map(|(n, _)| n.clone())
            .collect();
        hands.push(HandSummary {
            side: l.side,
            layout: l.preset.clone(),
            frames: fit.n_frames(),
            rate_hz: fit.rate_hz,
            residual_mm_mean: mean,
            residual_mm_max: max,
            scale_rig_per_mm: fit.scale_rig_per_mm,
            held_frames: fit.held_frames,
            attached,
            unattached,
            marker_residual_mm: fit.marker_residual_mm.clone(),
            mirrored: fit.mirrored,
            dropped: fit.dropped.clone(),
            chirality_mm: fit.chirality_mm,
        });
        fits.push(fit);
    }
    let eo =
        ExportOptions { name: a.name.clone(), merge_into: a.merge_into.clone(), simplify_deg: a.simplify };
    let export = export(&a.character, &ch, &fits, &eo, &a.out)?;
    let validator = validate_gltf(&a.out);
    Ok((
        FitReport { character: a.character.clone(), mapping: ch.hand_reports(), hands, export, validator },
        fits,
    ))
}

/// Prints the report as text.
pub fn print_text(r: &FitReport) {
    for h in &r.mapping {
        println!(
            "{:?} hand ({}): hand bone {}; skins: {}",
            h.side,
            h.convention,
            h.hand,
            if h.skins.is_empty() { "none".into() } else { h.skins.join(", ") }
        );
        for f in &h.fingers {
            let tip = f.tip.clone().unwrap_or_else(|| "extrapolated".into());
            println!("  {:<6} {}  (tip {tip})", f.finger, f.bones.join(" "));
        }
    }
    for h in &r.hands {
        println!(
            "fit {:?} ({} layout): {} frames at {} Hz, residual mean {:.2} mm, max {:.2} mm; {} markers attached{}",
            h.side,
            h.layout,
            h.frames,
            h.rate_hz,
            h.residual_mm_mean,
            h.residual_mm_max,
            h.attached.len(),
            if h.held_frames > 0 {
                format!(", {} frames with a held wrist frame", h.held_frames)
            } else {
                String::new()
            }
        );
        for (m, o) in &h.dropped {
            println!("  {m} not used: it coincides with {o}");
        }
        if h.mirrored {
            println!(
                "  the capture was mirrored (x -> -x): its fingers curl to the back of a {:?} hand (left-handed source?)",
                h.side
            );
        }
    }
    let e = &r.export;
    println!(
        "wrote {}{}: animation {:?} ({}), {} rotation channels, {} keys",
        e.out.display(),
        e.bin.as_ref().map(|b| format!(" + {}", b.display())).unwrap_or_default(),
        e.animation,
        if e.merged {
            format!("merged, {} finger channels replaced", e.replaced_channels)
        } else {
            "new".into()
        },
        e.channels,
        e.keys
    );
    match &r.validator {
        Some(v) => println!("glTF-Validator: {} errors, {} warnings", v["errors"], v["warnings"]),
        None => println!("glTF-Validator: not available (node + .ci/node_modules/gltf-validator)"),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (_, take) = crate::io::load(&args.markers)?;
    let layouts = choose_layouts(&take.markers, args.character.hand)
        .with_context(|| format!("hand layout of {}", args.markers.display()))?;
    let (report, _) = fit_and_export(&take, &layouts, &args.character, args.json)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&report);
    }
    if let Some(v) = &report.validator
        && v["errors"].as_u64().unwrap_or(0) > 0
    {
        anyhow::bail!("the glTF-Validator found {} errors in {}", v["errors"], report.export.out.display());
    }
    Ok(())
}
