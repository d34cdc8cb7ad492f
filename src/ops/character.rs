//! The character side: fit a take's hand markers to a character's finger bones, export the
//! glTF with the finger animation, read it back, and run the Khronos validator (the CLI's `fit`
//! and `handover`, the app's character export).

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::{Value, json};

use super::OpsError;
use super::corpus::db_hand;
use super::reconstruct::HandJob;
use crate::layout::{HandLayout, Place, Side};
use crate::method::posedb::PoseDb;
use crate::rig::RigError;
use crate::rig::character::{Character, HandReport, SkippedChannel};
use crate::rig::export::{ExportOptions, ExportReport, export_checked, offset_key_times_s, written_files};
use crate::rig::fit::{AlignmentWarning, FitOptions, HandFit, fit_hand};
use crate::take::Take;
use crate::work::Work;

/// What to fit and where to write it.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportJob {
    /// The character (.glb or .gltf); never overwritten.
    pub character: PathBuf,
    /// The output (.glb, or .gltf with a .bin beside it).
    pub out: PathBuf,
    /// Bone mapping file (JSON or TOML) overriding the naming-convention detection.
    pub mapping: Option<PathBuf>,
    /// Name of the new animation (without `merge_into`).
    pub animation: String,
    /// Merge the fingers into this existing animation (resampled onto its timeline).
    pub merge_into: Option<String>,
    /// Drop finger keys that interpolation reproduces within this many degrees.
    pub simplify_deg: Option<f32>,
    /// Seconds added to the capture's times (its first frame at 0 s) for the key times
    /// ([`ExportOptions::time_offset_s`]; `None`: 0, or merged, the animation's start).
    pub time_offset_s: Option<f64>,
    /// Calibrate the wrist/dorsum/knuckle markers' attachments (else their defaults).
    pub calibrate: bool,
    /// The other files the command read (the marker take, the pose database): no output may
    /// replace them either.
    pub read: Vec<PathBuf>,
}

impl ExportJob {
    pub fn new(character: PathBuf, out: PathBuf) -> ExportJob {
        ExportJob {
            character,
            out,
            mapping: None,
            animation: "fingers".into(),
            merge_into: None,
            simplify_deg: None,
            time_offset_s: None,
            calibrate: true,
            read: Vec::new(),
        }
    }

    /// Every file the job reads: the character, the mapping and [`ExportJob::read`].
    pub fn inputs(&self) -> Vec<PathBuf> {
        let mut v = vec![self.character.clone()];
        v.extend(self.mapping.iter().cloned());
        v.extend(self.read.iter().cloned());
        v
    }

    /// Every file the job writes: the output, and beside a `.gltf` its `.bin`.
    pub fn outputs(&self) -> Vec<PathBuf> {
        written_files(&self.out)
    }

    /// Refuses a job that would write over one of its inputs, over anything but a regular file
    /// or over a `.bin` not its own ([`crate::rig::export::refuse_foreign_buffer`]). [`fit_and_export`] calls it
    /// first; a command with work before the export (`handover` reconstructs first) calls it
    /// before that work.
    pub fn check_outputs(&self) -> Result<(), OpsError> {
        crate::io::refuse_outputs(&self.outputs(), &self.inputs())?;
        Ok(crate::rig::export::refuse_foreign_buffer(&self.out)?)
    }
}

/// The layout a reconstruction from `db` is fitted by (the CLI's `handover`, the app's fit and
/// export): the database's own, whose candidates and places are those its corpus kept, so no
/// marker merged away as coincident or left out for its coverage is looked for in the
/// reconstruction. `hand` asks for a side (`None`: the database's); ManipNet names carry no
/// side, so where nothing else says which hand the database holds ([`db_hand`]) the asked side
/// replaces the database's default, and any other layout of the other hand is refused.
pub fn fit_layout(db: &PoseDb, hand: Option<Side>) -> Result<HandLayout, OpsError> {
    let layout = db.header.layout.clone();
    match hand {
        Some(s) if s != layout.side && (layout.preset != "manipnet" || db_hand(db).is_some()) => {
            Err(OpsError::WrongHand { held: layout.side, asked: s, preset: layout.preset })
        }
        Some(s) => Ok(layout.with_side(s)),
        None => Ok(layout),
    }
}

/// The layouts a run over `jobs` fits, one per database in their order ([`fit_layout`]; `hand`
/// asks for a side where there is one database): `handover handover`, and the app's export of
/// both hands.
pub fn fit_layouts(jobs: &[HandJob<'_>], hand: Option<Side>) -> Result<Vec<HandLayout>, OpsError> {
    match jobs {
        [one] => Ok(vec![fit_layout(one.db, hand)?]),
        all => all.iter().map(|j| fit_layout(j.db, None)).collect(),
    }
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
    /// Frame ranges whose alignment markers are coincident or nearly collinear, so the hand's
    /// rotation there is poorly fixed (its `Display` is the warning's text).
    pub alignment_warnings: Vec<AlignmentWarning>,
}

/// The report of a fit and export.
#[derive(Debug, Serialize)]
pub struct FitReport {
    pub character: PathBuf,
    pub mapping: Vec<HandReport>,
    pub hands: Vec<HandSummary>,
    pub export: ExportReport,
    /// The character's animation channels the fit did not read (KHR_animation_pointer's); the
    /// export keeps them as they are.
    pub skipped_channels: Vec<SkippedChannel>,
    /// Khronos glTF-Validator summary of the written file, `null` where node or the validator
    /// package is not available.
    pub validator: Option<Value>,
    /// The file's number of the capture's first frame (a C3D's header, a TRC's `FirstFrame`,
    /// a Qualisys TSV's frame column): the key times count from this frame, which is at
    /// [`crate::rig::export::Timing::offset_s`], whatever its number.
    pub capture_first_frame: i64,
}

impl FitReport {
    /// The report's timing, as lines for the faces: each distinct [`Timing`] line (both hands
    /// of one take share one), and where the capture's file numbers its first frame past 1,
    /// the start that was assumed for it.
    ///
    /// [`Timing`]: crate::rig::export::Timing
    pub fn timing_lines(&self) -> Vec<String> {
        let mut lines: Vec<String> = Vec::new();
        for t in &self.export.timing {
            let l = t.to_string();
            if !lines.contains(&l) {
                lines.push(l);
            }
        }
        if let (true, Some(t)) = (self.capture_first_frame > 1, self.export.timing.first()) {
            lines.push(format!(
                "timing: the capture's file starts at its frame {} ({:.3} s into its recording at {} Hz); that frame was taken as the capture's start, at {:.3} s{}",
                self.capture_first_frame,
                (self.capture_first_frame - 1) as f64 / t.rate_hz,
                t.rate_hz,
                t.offset_s,
                if t.offset_given { "" } else { " (a time offset sets another)" }
            ));
        }
        lines
    }
}

/// Runs the Khronos validator through `node .ci/gltf-validate.mjs` when both are there
/// (looked up in `$HANDOVER_GLTF_VALIDATOR`, then `./.ci/`, then the source checkout's).
pub fn validate_gltf(file: &Path) -> Option<Value> {
    let script = validator_script();
    let modules = script.parent()?.join(VALIDATOR_PACKAGE);
    if !script.exists() || !modules.exists() {
        return None;
    }
    let out = std::process::Command::new("node").arg(&script).arg(file).output().ok()?;
    let v: Value = serde_json::from_slice(&out.stdout).ok()?;
    v.get("files")?.get(0).cloned()
}

/// The validator's package, installed beside its script by `npm ci`.
const VALIDATOR_PACKAGE: &str = "node_modules/gltf-validator";

/// The script [`validate_gltf`] runs: `$HANDOVER_GLTF_VALIDATOR`, else `./.ci/gltf-validate.mjs`
/// where it exists, else the source checkout's.
fn validator_script() -> PathBuf {
    std::env::var_os("HANDOVER_GLTF_VALIDATOR").map(PathBuf::from).unwrap_or_else(|| {
        let here = PathBuf::from(".ci/gltf-validate.mjs");
        if here.exists() { here } else { Path::new(env!("CARGO_MANIFEST_DIR")).join(".ci/gltf-validate.mjs") }
    })
}

/// What a report without the validator's verdict ([`FitReport::validator`] `None`) means for
/// the user, and how to get the validator, in one line for the CLI's report and the app's
/// status: which of the script, its package and Node.js is missing.
pub fn validator_missing() -> String {
    let script = validator_script();
    let dir = script.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let node_runs =
        || std::process::Command::new("node").arg("--version").output().is_ok_and(|o| o.status.success());
    let why = if !script.exists() {
        format!("there is no {}", crate::names::path(&script))
    } else if !dir.join(VALIDATOR_PACKAGE).exists() {
        format!("{} has no {VALIDATOR_PACKAGE}", crate::names::path(dir))
    } else if !node_runs() {
        "Node.js (`node`) is not installed".to_string()
    } else {
        return format!("not validated: the glTF validator ({}) gave no report", crate::names::path(&script));
    };
    format!(
        "not validated: the Khronos glTF validator is not installed ({why}); to validate, install Node.js and run `npm ci` in {}, or set HANDOVER_GLTF_VALIDATOR to a gltf-validate.mjs with the gltf-validator package installed beside it",
        crate::names::path(dir)
    )
}

/// The validator's first message, `CODE at POINTER: MESSAGE` (or that there is none).
fn first_message(v: &Value) -> String {
    let m = &v["messages"][0];
    let text = |k: &str| m[k].as_str().unwrap_or_default().to_string();
    match (text("code"), text("pointer"), text("message")) {
        (c, _, _) if c.is_empty() => "no message given".into(),
        (c, p, msg) if p.is_empty() => format!("first: {c}: {msg}"),
        (c, p, msg) => format!("first: {c} at {p}: {msg}"),
    }
}

fn summary(l: &HandLayout, fit: &HandFit) -> HandSummary {
    let (mean, max) = fit.residual_stats();
    let attached: Vec<String> = fit.attachments.iter().map(|a| a.marker.clone()).collect();
    let unattached = l
        .places
        .iter()
        .filter(|(n, p)| matches!(p, Place::Other) && !attached.contains(n))
        .map(|(n, _)| n.clone())
        .collect();
    HandSummary {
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
        alignment_warnings: fit.alignment_warnings.clone(),
    }
}

/// Refuses an output it may not write ([`ExportJob::check_outputs`]) and a take too long for
/// `f32` key times at its rate and offset, or with a key before 0 s ([`offset_key_times_s`]),
/// loads the character, fits every layout's hand in `take` and exports. The written file is read back (its animation must be there)
/// and validated before it replaces the output ([`export_checked`]): a file the validator
/// finds errors in is an error ([`RigError::Invalid`]), and the old output stays.
pub fn fit_and_export(
    take: &Take,
    layouts: &[HandLayout],
    job: &ExportJob,
    work: Work<'_>,
) -> Result<(FitReport, Vec<HandFit>), OpsError> {
    let parts: Vec<(&Take, &HandLayout)> = layouts.iter().map(|l| (take, l)).collect();
    fit_and_export_each(&parts, job, work)
}

/// [`fit_and_export`] of hands each in a take of its own (`fit` with a marker file per hand):
/// every hand's channels go into the one animation.
pub fn fit_and_export_each(
    parts: &[(&Take, &HandLayout)],
    job: &ExportJob,
    work: Work<'_>,
) -> Result<(FitReport, Vec<HandFit>), OpsError> {
    job.check_outputs()?;
    if job.merge_into.is_none() || job.time_offset_s.is_some() {
        // the export's own check, before the fit rather than after it
        for (take, _) in parts {
            offset_key_times_s(take.n_frames(), take.rate_hz, job.time_offset_s.unwrap_or(0.0))
                .map_err(|cause| RigError::KeyTimes { cause, path: job.out.clone() })?;
        }
    }
    let ch = Character::load_mapped(&job.character, job.mapping.as_deref())?;
    let opts = FitOptions { calibrate_rigid: job.calibrate, ..Default::default() };
    let n = parts.len().max(1) as f32;
    let mut fits = Vec::new();
    let mut hands = Vec::new();
    for (i, (take, l)) in parts.iter().enumerate() {
        let progress = |f: f32| work.report((i as f32 + f) / n);
        let fit = fit_hand(&ch, take, l, &opts, Work::new(work.cancel, &progress))?;
        hands.push(summary(l, &fit));
        fits.push(fit);
    }
    let eo = ExportOptions {
        name: job.animation.clone(),
        merge_into: job.merge_into.clone(),
        simplify_deg: job.simplify_deg,
        time_offset_s: job.time_offset_s,
    };
    // the written file is read back and validated before it replaces the output
    let mut validator = None;
    let export = export_checked(&job.character, &ch, &fits, &eo, &job.out, |written| {
        // it has the input's bone names, so it needs the same mapping to load
        let back = Character::load_mapped(written, job.mapping.as_deref())?;
        let name = job.merge_into.as_ref().unwrap_or(&job.animation);
        if back.animation_index(name).is_none() {
            return Err(RigError::NoAnimation {
                name: name.clone(),
                valid: back.animations.iter().filter_map(|a| a.name.clone()).collect(),
                path: job.out.clone(),
            });
        }
        validator = validate_gltf(written).map(|mut v| {
            v["file"] = json!(job.out.display().to_string());
            v
        });
        match &validator {
            Some(v) if v["errors"].as_u64().unwrap_or(0) > 0 => Err(RigError::Invalid {
                errors: v["errors"].as_u64().unwrap_or(0),
                first: first_message(v),
                path: job.out.clone(),
            }),
            _ => Ok(()),
        }
    })?;
    Ok((
        FitReport {
            character: job.character.clone(),
            mapping: ch.hand_reports(),
            hands,
            export,
            skipped_channels: ch.skipped_channels.clone(),
            validator,
            capture_first_frame: parts.first().map_or(0, |(t, _)| t.first_frame),
        },
        fits,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CLI's `--hand` and the app's side are asked alike: the database's layout, on the side
    /// asked where its names carry no side (ManipNet), refused for the other hand otherwise.
    #[test]
    fn the_fit_layout_is_the_databases_on_the_side_asked() {
        let (_, mut db) = crate::method::posedb::tests::small_db(4, 60, 1);
        let held = db.header.layout.clone();
        let other = if held.side == Side::Left { Side::Right } else { Side::Left };
        assert_eq!(fit_layout(&db, None).unwrap(), held);
        assert_eq!(fit_layout(&db, Some(held.side)).unwrap(), held);
        let e = fit_layout(&db, Some(other)).unwrap_err();
        assert!(
            matches!(&e, OpsError::WrongHand { held: h, asked, .. } if *h == held.side && *asked == other),
            "{e}"
        );
        db.header.layout.preset = "manipnet".into();
        let l = fit_layout(&db, Some(other)).unwrap();
        assert_eq!(l, HandLayout { side: other, preset: "manipnet".into(), ..held });
    }
}
