//! `handover reconstruct`: synthesize every candidate marker from a few (a low-resolution take)
//! with the pose database, and write them to C3D or TRC; prints the error when the input holds
//! every marker (ground truth).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use anyhow::bail;
use serde_json::json;

use super::build_db::load_take;
use crate::method::beyond;
use crate::method::posedb::PoseDb;
use crate::method::reconstruct::{self as paper, ReconstructOptions};
use crate::take::Take;
use crate::work::Work;

/// The reconstruction method named on the command line (`--method`, `--scale-hand`,
/// `--filter-width`), checked before any file is read; shared by `reconstruct` and `handover`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MethodChoice {
    pub kind: beyond::Method,
    scale_hand: bool,
    filter_width: Option<usize>,
}

impl MethodChoice {
    pub(crate) fn parse(name: &str, scale_hand: bool, filter_width: Option<usize>) -> anyhow::Result<Self> {
        let Some(kind) = beyond::Method::parse(name) else {
            bail!("unknown --method {name:?}; methods are nn, nn-cone, blend, lwr, coherent");
        };
        if scale_hand && kind.is_paper() {
            bail!(
                "--scale-hand applies to the new methods (lwr, blend, coherent), not the paper's {}",
                kind.id()
            );
        }
        Ok(MethodChoice { kind, scale_hand, filter_width })
    }

    /// Reconstructs `set` of `input` with the database: the paper's `nn-cone` exactly (with the
    /// filter width), the others through [`beyond::reconstruct_with_db`].
    pub(crate) fn run(
        &self,
        db: &PoseDb,
        input: &Take,
        set: &[String],
        work: Work<'_>,
    ) -> anyhow::Result<paper::Reconstruction> {
        Ok(if self.kind == beyond::Method::NnCone {
            let o = ReconstructOptions { method: paper::Method::NearestCone { width: self.filter_width } };
            paper::reconstruct(db, input, set, &o, work)?
        } else {
            let o = beyond::Options { scale_hand: self.scale_hand, ..beyond::Options::preset(self.kind) };
            beyond::reconstruct_with_db(db, input, set, &o, work)?
        })
    }
}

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
    /// Reconstruction method: `lwr` (default: locally weighted regression over the database's
    /// nearest poses), `blend`, `coherent`, `nn`, or the paper's `nn-cone` (see the README).
    #[arg(long, default_value = "lwr")]
    pub method: String,
    /// Scale the database hand to the capture's (hand-size normalisation, from the alignment
    /// markers; the new methods only).
    #[arg(long)]
    pub scale_hand: bool,
    /// Cone filter width of `nn-cone` in samples (odd; default: 15 at 120 Hz scaled to the take's rate).
    #[arg(long)]
    pub filter_width: Option<usize>,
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
        bail!("--out must end in .c3d or .trc: {}", args.out.display());
    }
    let choice = MethodChoice::parse(&args.method, args.scale_hand, args.filter_width)?;
    let kind = choice.kind;
    let db = PoseDb::load(&args.db)?;
    let input = load_take(&args.input)?;
    let pb = super::progress::bar("reconstruct", args.json);
    let cancel = AtomicBool::new(false);
    let rep = super::progress::reporter(&pb);
    let t0 = std::time::Instant::now();
    let r = choice.run(&db, &input, &args.set, Work::new(&cancel, &rep))?;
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
            "filter_width": r.filter_width,
            "frames_partial_set": r.frames_partial_set,
            "frames_pose_carried": r.frames_pose_carried,
            "frames_wrist_carried": r.frames_wrist_carried.len(),
            "samples_kept": r.samples_kept,
            "hand_scale": r.hand_scale,
            "seconds": secs,
            "error": r.error.as_ref().map(|e| json!({
                "frames": e.frames,
                "mean_mm": e.mean_mm,
                "std_mm": e.std_mm,
                "per_marker_mm": e.per_marker_mm.iter().map(|(n, v)| json!({"marker": n, "mean_mm": v})).collect::<Vec<_>>(),
            })),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "{} frames, {} markers from {} ({}), method {}, filter {} samples, {:.3} s",
        r.take.n_frames(),
        r.take.n_markers(),
        args.set.len(),
        args.set.join(","),
        kind.id(),
        r.filter_width,
        secs
    );
    if r.frames_partial_set + r.frames_pose_carried + r.frames_wrist_carried.len() > 0 {
        println!(
            "frames with part of the set: {}; pose carried from a neighbour: {}; wrist frame carried: {}",
            r.frames_partial_set,
            r.frames_pose_carried,
            r.frames_wrist_carried.len()
        );
    }
    if let Some(e) = &r.error {
        println!(
            "error against the input's markers: {:.3} cm (σ {:.3}) over {} frames",
            e.mean_mm / 10.0,
            e.std_mm / 10.0,
            e.frames
        );
    }
    println!("wrote {}", args.out.display());
    Ok(())
}
