//! The character step that `fit` and `handover` both end with: the fit and export with a
//! progress bar and the report as text (a file the validator finds errors in is not written:
//! [`crate::ops::character::fit_and_export`] fails).

use std::sync::atomic::AtomicBool;

use super::out::outln;
use super::progress;
use crate::ops::character::{ExportJob, FitReport, fit_and_export_each};
use crate::work::Work;

/// Fits and exports with a progress bar, each layout over its take, every hand into the one
/// animation; the error names the hand layout's file.
pub fn fit_with_progress(
    parts: &[(&crate::take::Take, &crate::layout::HandLayout)],
    job: &ExportJob,
    quiet: bool,
) -> anyhow::Result<FitReport> {
    let pb = progress::bar("fit", quiet);
    let rep = progress::reporter(&pb);
    let cancel = AtomicBool::new(false);
    let (report, _) = fit_and_export_each(parts, job, Work::new(&cancel, &rep))?;
    pb.finish_and_clear();
    Ok(report)
}

/// Prints the report as text.
pub fn print_text(r: &FitReport) -> anyhow::Result<()> {
    for h in &r.mapping {
        outln!(
            "{:?} hand ({}): hand bone {}; skins: {}",
            h.side,
            h.convention,
            h.hand,
            if h.skins.is_empty() { "none".into() } else { h.skins.join(", ") }
        )?;
        for f in &h.fingers {
            let tip = f.tip.clone().unwrap_or_else(|| "extrapolated".into());
            outln!("  {:<6} {}  (tip {tip})", f.finger, f.bones.join(" "))?;
        }
    }
    for h in &r.hands {
        outln!(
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
        )?;
        for w in &h.alignment_warnings {
            outln!("  warning: {w}")?;
        }
        for (m, o) in &h.dropped {
            outln!("  {m} not used: it coincides with {o}")?;
        }
        if h.mirrored {
            outln!(
                "  the capture was mirrored (x -> -x): its fingers curl to the back of a {:?} hand (left-handed source?)",
                h.side
            )?;
        }
    }
    let e = &r.export;
    outln!(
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
    )?;
    for line in r.timing_lines() {
        outln!("{line}")?;
    }
    match &r.validator {
        Some(v) => outln!("glTF-Validator: {} errors, {} warnings", v["errors"], v["warnings"])?,
        None => outln!("glTF-Validator: {}", crate::ops::character::validator_missing())?,
    }
    Ok(())
}
