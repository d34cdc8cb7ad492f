//! `handover reconstruct`: synthesize every candidate marker from a few (a low-resolution take)
//! with the pose database, and write them to C3D or TRC; prints the error when the input holds
//! every marker (ground truth).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use anyhow::bail;
use serde_json::{Value, json};

use super::args::{HandsArgs, MethodArgs, UnitsArgs};
use super::out::outln;
use crate::io::refuse_outputs;
use crate::method::reconstruct::Reconstruction;
use crate::ops::corpus::load_take_in;
use crate::ops::reconstruct::{HandJob, load_hands, reconstruct_hands};
use crate::work::Work;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub hands: HandsArgs,
    /// Low-resolution take: the sets' markers and the alignment markers (more are ignored).
    #[arg(long)]
    pub input: PathBuf,
    #[command(flatten)]
    pub method: MethodArgs,
    #[command(flatten)]
    pub units: UnitsArgs,
    /// Output file, `.c3d` or `.trc` (every hand's markers).
    #[arg(long)]
    pub out: PathBuf,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The per-hand members of the JSON report.
fn hand_json(r: &Reconstruction, set: &[String], edits: usize) -> serde_json::Map<String, Value> {
    let v = json!({
        "set": set,
        "edits": edits,
        "filter_width": r.local.smooth_width,
        "frames_partial_set": r.local.frames_partial,
        "frames_pose_carried": r.local.frames_filled,
        "frames_wrist_carried": r.frames_wrist_carried.len(),
        "samples_kept": r.local.samples_kept,
        "hand_scale": r.local.scale,
        "error": r.error.as_ref().map(|e| json!({
            "frames": e.frames,
            "mean_mm": e.mean_mm,
            "std_mm": e.std_mm,
            "per_marker_mm": e.per_marker_mm.iter().map(|(n, v)| json!({"marker": n, "mean_mm": v})).collect::<Vec<_>>(),
        })),
    });
    match v {
        Value::Object(m) => m,
        _ => unreachable!("a JSON object literal"),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let ext = args.out.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    if ext != "c3d" && ext != "trc" {
        bail!("--out must end in .c3d or .trc: {}", crate::names::path(&args.out));
    }
    let choice = args.method.choice()?;
    let sets = args.hands.sets()?;
    let kind = choice.method;
    let mut read = args.hands.read();
    read.push(args.input.clone());
    refuse_outputs(&[&args.out], &read)?;
    let input = load_take_in(&args.input, args.units.units)?;
    // before the reconstruction: a bad sidecar costs nothing
    let pairs: Vec<_> = args
        .hands
        .db
        .iter()
        .enumerate()
        .map(|(i, db)| (db.as_path(), args.hands.edits.get(i).map(PathBuf::as_path)))
        .collect();
    let loaded = super::args::load_hand_sidecars(load_hands(&pairs, &input)?);
    let jobs: Vec<HandJob> =
        loaded.iter().zip(&sets).map(|((db, e), set)| HandJob { db, set, edits: e.as_ref() }).collect();
    let pb = super::progress::bar("reconstruct", args.json);
    let cancel = AtomicBool::new(false);
    let rep = super::progress::reporter(&pb);
    let t0 = std::time::Instant::now();
    let all = reconstruct_hands(&jobs, &input, &choice, Work::new(&cancel, &rep))?;
    let secs = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    if ext == "c3d" {
        crate::io::c3d::write(&all.take, &args.out)?;
    } else {
        crate::io::trc::write(&all.take, &args.out)?;
    }
    let n_edits = |i: usize| jobs[i].edits.map_or(0, |e| e.edits.len());
    if args.json {
        // the first hand's members at the top, as with one --db; every hand's in `hands`
        let mut v = json!({
            "out": args.out.display().to_string(),
            "frames": all.take.n_frames(),
            "markers": all.take.markers,
            "method": kind.id(),
            "seconds": secs,
        });
        let obj = v.as_object_mut().expect("an object");
        obj.extend(hand_json(&all.hands[0].reconstruction, &sets[0], n_edits(0)));
        let hands: Vec<Value> = all
            .hands
            .iter()
            .enumerate()
            .map(|(i, h)| {
                let mut m = hand_json(&h.reconstruction, &sets[i], n_edits(i));
                m.insert("side".into(), json!(h.side));
                m.insert("db".into(), json!(args.hands.db[i].display().to_string()));
                Value::Object(m)
            })
            .collect();
        obj.insert("hands".into(), Value::Array(hands));
        outln!("{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    let many = all.hands.len() > 1;
    for (h, set) in all.hands.iter().zip(&sets) {
        let r = &h.reconstruction;
        outln!(
            "{}{} frames, {} markers from {} ({}), method {}, filter {} samples{}",
            if many { format!("{} hand: ", h.side) } else { String::new() },
            r.take.n_frames(),
            r.take.n_markers(),
            set.len(),
            set.join(","),
            kind.id(),
            r.local.smooth_width,
            if many { String::new() } else { format!(", {secs:.3} s") },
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
    }
    if many {
        outln!("{} hands in {secs:.3} s", all.hands.len())?;
    }
    outln!("wrote {}", args.out.display())?;
    Ok(())
}
