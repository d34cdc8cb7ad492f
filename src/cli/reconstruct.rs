//! `handover reconstruct`: synthesize every candidate marker from a few (a low-resolution take)
//! with the pose database, and write them to C3D or TRC; prints the error when the input holds
//! every marker (ground truth).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use anyhow::bail;
use serde_json::json;

use super::args::{MethodArgs, UnitsArgs};
use super::out::outln;
use crate::io::refuse_outputs;
use crate::method::posedb::PoseDb;
use crate::ops::corpus::load_take_in;
use crate::ops::reconstruct::reconstruct_edited;
use crate::work::Work;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pose database (from `handover build-db`).
    #[arg(long)]
    pub db: PathBuf,
    /// Low-resolution take: the set's markers and the alignment markers (more are ignored).
    #[arg(long)]
    pub input: PathBuf,
    /// The captured marker set, comma-separated database marker names.
    #[arg(long, value_delimiter = ',', required = true)]
    pub set: Vec<String>,
    #[command(flatten)]
    pub method: MethodArgs,
    #[command(flatten)]
    pub units: UnitsArgs,
    /// Edits sidecar (`<take>.edits.json`, written by the app) applied to the reconstruction.
    #[arg(long, value_name = "FILE.json")]
    pub edits: Option<PathBuf>,
    /// Output file, `.c3d` or `.trc`.
    #[arg(long)]
    pub out: PathBuf,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let ext = args.out.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    if ext != "c3d" && ext != "trc" {
        bail!("--out must end in .c3d or .trc: {}", crate::names::path(&args.out));
    }
    let choice = args.method.choice()?;
    let kind = choice.method;
    let mut read = vec![&args.db, &args.input];
    read.extend(args.edits.as_ref());
    refuse_outputs(&[&args.out], &read)?;
    let db = PoseDb::load(&args.db)?;
    let input = load_take_in(&args.input, args.units.units)?;
    // before the reconstruction: a bad sidecar costs nothing
    let edits = super::args::load_sidecar(args.edits.as_deref(), &db, &input)?;
    let pb = super::progress::bar("reconstruct", args.json);
    let cancel = AtomicBool::new(false);
    let rep = super::progress::reporter(&pb);
    let t0 = std::time::Instant::now();
    let r = reconstruct_edited(&db, &input, &args.set, &choice, edits.as_ref(), Work::new(&cancel, &rep))?;
    let secs = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    if ext == "c3d" {
        crate::io::c3d::write(&r.take, &args.out)?;
    } else {
        crate::io::trc::write(&r.take, &args.out)?;
    }
    if args.json {
        let v = json!({
            "out": args.out.display().to_string(),
            "frames": r.take.n_frames(),
            "markers": r.take.markers,
            "set": args.set,
            "method": kind.id(),
            "edits": edits.as_ref().map_or(0, |e| e.edits.len()),
            "filter_width": r.local.smooth_width,
            "frames_partial_set": r.local.frames_partial,
            "frames_pose_carried": r.local.frames_filled,
            "frames_wrist_carried": r.frames_wrist_carried.len(),
            "samples_kept": r.local.samples_kept,
            "hand_scale": r.local.scale,
            "seconds": secs,
            "error": r.error.as_ref().map(|e| json!({
                "frames": e.frames,
                "mean_mm": e.mean_mm,
                "std_mm": e.std_mm,
                "per_marker_mm": e.per_marker_mm.iter().map(|(n, v)| json!({"marker": n, "mean_mm": v})).collect::<Vec<_>>(),
            })),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    outln!(
        "{} frames, {} markers from {} ({}), method {}, filter {} samples, {:.3} s",
        r.take.n_frames(),
        r.take.n_markers(),
        args.set.len(),
        args.set.join(","),
        kind.id(),
        r.local.smooth_width,
        secs
    )?;
    if r.local.frames_partial + r.local.frames_filled + r.frames_wrist_carried.len() > 0 {
        outln!(
            "frames with part of the set: {}; pose carried from a neighbour: {}; wrist frame carried: {}",
            r.local.frames_partial,
            r.local.frames_filled,
            r.frames_wrist_carried.len()
        )?;
    }
    if let Some(e) = &r.error {
        outln!(
            "error against the input's markers: {:.3} cm (σ {:.3}) over {} frames",
            e.mean_mm / 10.0,
            e.std_mm / 10.0,
            e.frames
        )?;
    }
    outln!("wrote {}", args.out.display())?;
    Ok(())
}
