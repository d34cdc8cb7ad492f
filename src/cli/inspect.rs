//! `handover inspect FILE... [--json] [--rate HZ]`: what is in capture files (format, frames,
//! rate, duration, units and up axis as read, markers with their missing fraction, hand
//! layouts). A bad file gets its own error entry; the others still print; the exit is then
//! non-zero. The JSON schema is documented in `docs/text.md` and is the [`Report`] type.

use std::path::{Path, PathBuf};

use anyhow::bail;
use serde::{Deserialize, Serialize};

use crate::io::{self, LoadOptions};
use crate::layout::{self, HandLayout, Side};
use crate::take::{Take, UpAxis};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Capture files (C3D, TRC, Motive CSV, Qualisys TSV, per-column CSV, BVH).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Frame rate in Hz for files that store none (per-column CSV); default 120.
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Motive CSV: also read rigid-body marker columns.
    #[arg(long)]
    pub rigid_body_markers: bool,
}

/// The whole `--json` output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub files: Vec<FileReport>,
}

/// One file: either the summary or the error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FileReport {
    Ok(Summary),
    Failed { path: String, error: String },
}

/// What was read from one file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub path: String,
    /// `c3d`, `trc`, `motive_csv`, `qualisys_tsv`, `plain_csv` or `bvh`.
    pub format: String,
    pub frames: usize,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub first_frame: i64,
    /// Units as the file states them (`mm`, `cm`, `m`, ...); positions are converted to mm.
    pub units: String,
    /// Up axis of the file (`X`, `Y`, `Z`); positions are converted to Y-up.
    pub up_axis: String,
    pub markers: Vec<MarkerReport>,
    pub layouts: Vec<LayoutReport>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MarkerReport {
    pub name: String,
    /// Fraction of frames (0..=1) in which the marker is missing.
    pub missing_fraction: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayoutReport {
    /// `left` or `right`.
    pub side: String,
    pub preset: String,
    /// The three alignment markers `[origin, primary, plane]`.
    pub align: Vec<String>,
    /// Candidate hand markers, in take order.
    pub candidates: Vec<String>,
}

/// Summarises one loaded take.
pub fn summarise(path: &Path, format: io::Format, take: &Take) -> Summary {
    let markers = (0..take.n_markers())
        .map(|m| MarkerReport { name: take.markers[m].clone(), missing_fraction: take.missing_fraction(m) })
        .collect();
    Summary {
        path: path.display().to_string(),
        format: format.id().to_string(),
        frames: take.n_frames(),
        rate_hz: take.rate_hz,
        duration_s: take.duration_s(),
        first_frame: take.first_frame,
        units: take.units_read.label(),
        up_axis: axis_label(take.up_read).to_string(),
        markers,
        layouts: layout::detect(&take.markers).iter().map(layout_report).collect(),
    }
}

fn axis_label(a: UpAxis) -> &'static str {
    match a {
        UpAxis::X => "X",
        UpAxis::Y => "Y",
        UpAxis::Z => "Z",
    }
}

fn layout_report(l: &HandLayout) -> LayoutReport {
    LayoutReport {
        side: match l.side {
            Side::Left => "left".into(),
            Side::Right => "right".into(),
        },
        preset: l.preset.clone(),
        align: l.align.to_vec(),
        candidates: l.candidates.clone(),
    }
}

/// Loads and summarises every file; a failure becomes that file's error entry.
pub fn report(files: &[PathBuf], opts: &LoadOptions) -> Report {
    let files = files
        .iter()
        .map(|p| match io::load_with(p, opts) {
            Ok((format, take)) => FileReport::Ok(summarise(p, format, &take)),
            Err(e) => FileReport::Failed { path: p.display().to_string(), error: e.to_string() },
        })
        .collect();
    Report { files }
}

/// The text form of one file's summary.
pub fn render_text(s: &Summary) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(o, "{}", s.path);
    let _ = writeln!(
        o,
        "  format {}, {} frames at {} Hz ({:.3} s), first frame {}, units {}, up axis {}",
        s.format, s.frames, s.rate_hz, s.duration_s, s.first_frame, s.units, s.up_axis
    );
    let _ = writeln!(o, "  {} markers (missing):", s.markers.len());
    let width = s.markers.iter().map(|m| m.name.chars().count()).max().unwrap_or(0);
    for m in &s.markers {
        let _ = writeln!(o, "    {:<width$}  {:5.1}%", m.name, 100.0 * m.missing_fraction);
    }
    if s.layouts.is_empty() {
        let _ = writeln!(o, "  hand layouts: none recognised");
    }
    for l in &s.layouts {
        let _ = writeln!(
            o,
            "  hand layout: {} hand ({}), align {}, {} candidates: {}",
            l.side,
            l.preset,
            l.align.join(", "),
            l.candidates.len(),
            l.candidates.join(", ")
        );
    }
    o
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(r) = args.rate
        && !(r.is_finite() && r > 0.0)
    {
        bail!("--rate {r} is not a positive number of Hz");
    }
    let opts = LoadOptions { rate_hz: args.rate, motive_rigid_body_markers: args.rigid_body_markers };
    let report = report(&args.files, &opts);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        for f in &report.files {
            match f {
                FileReport::Ok(s) => print!("{}", render_text(s)),
                FileReport::Failed { path, error } => println!("{path}\n  error: {error}"),
            }
        }
    }
    let failed: Vec<(&str, &str)> = report
        .files
        .iter()
        .filter_map(|f| match f {
            FileReport::Failed { path, error } => Some((path.as_str(), error.as_str())),
            FileReport::Ok(_) => None,
        })
        .collect();
    match failed.as_slice() {
        [] => {}
        [(path, error)] if error.contains(path) => bail!("{error}"),
        [(path, error)] => bail!("{error}: {path}"),
        _ => {
            let paths: Vec<&str> = failed.iter().map(|(p, _)| *p).collect();
            bail!("{} of {} files could not be read: {}", failed.len(), report.files.len(), paths.join(", "))
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn summary_counts_missing_and_labels() {
        let t = Take::from_mm(
            vec!["a".into(), "b".into()],
            50.0,
            vec![vec![Some(Vec3::ONE), None], vec![Some(Vec3::ONE), Some(Vec3::ZERO)]],
        )
        .unwrap();
        let s = summarise(Path::new("x.trc"), io::Format::Trc, &t);
        assert_eq!((s.frames, s.rate_hz, s.duration_s), (2, 50.0, 0.04));
        assert_eq!(s.markers[1], MarkerReport { name: "b".into(), missing_fraction: 0.5 });
        assert_eq!((s.units.as_str(), s.up_axis.as_str(), s.format.as_str()), ("mm", "Y", "trc"));
        let text = render_text(&s);
        assert!(text.contains("2 frames at 50 Hz") && text.contains(" 50.0%"), "{text}");
        let json = serde_json::to_string(&Report { files: vec![FileReport::Ok(s.clone())] }).unwrap();
        let back: Report = serde_json::from_str(&json).unwrap();
        assert_eq!(back.files[0], FileReport::Ok(s));
    }
}
