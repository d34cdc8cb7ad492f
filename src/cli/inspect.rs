//! `handover inspect FILE... [--json] [--rate HZ]`: what is in capture files (format, frames,
//! rate, duration, units and up axis as read, markers with their missing fraction, hand
//! layouts). A bad file gets its own error entry; the others still print; the exit is then
//! non-zero. The JSON schema is documented in the README and is the [`Report`] type.

use super::args::finite;
use std::path::{Path, PathBuf};

use anyhow::bail;
use serde::{Deserialize, Serialize};

use super::out::{out, outln};
use crate::io::{self, LoadOptions};
use crate::layout::{self, HandLayout, Side};
use crate::method::posedb::{self, PoseDb};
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
    #[arg(long, value_parser = finite::<f64>, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Motive CSV: also read rigid-body marker columns.
    #[arg(long)]
    pub rigid_body_markers: bool,
    #[command(flatten)]
    pub units: super::args::UnitsArgs,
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
    Database(DbSummary),
    Failed { path: String, error: String },
}

/// What a pose database (`.hodb`) holds, from its header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DbSummary {
    pub path: String,
    /// The `.hodb` format version.
    pub database: u32,
    /// `left` or `right`: the hand the poses are of.
    pub side: String,
    pub preset: String,
    pub align: Vec<String>,
    /// The candidate markers, the columns of every pose.
    pub markers: Vec<String>,
    pub p: usize,
    pub corpus_frames: usize,
    /// The corpus files, as given to `build-db`.
    pub sources: Vec<String>,
    /// The corpus files of the other hand mirrored onto `side` (`build-db --mirror`).
    pub mirrored: Vec<String>,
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
    /// The unit of the file's numbers (`mm`, `cm`, `m`, ...); positions are converted to mm.
    pub units: String,
    /// How `units` was decided: `declared` (by the file), `format` (the format's unit, the file
    /// states none), `inferred` (from the hand or body proportions) or `given` (`--units`).
    #[serde(default)]
    pub units_from: String,
    /// The same in words, with the measure: `cm: inferred from a 186 mm hand`.
    #[serde(default)]
    pub units_note: String,
    /// Up axis of the file (`X`, `Y`, `Z`); positions are converted to Y-up.
    pub up_axis: String,
    pub markers: Vec<MarkerReport>,
    pub layouts: Vec<LayoutReport>,
    /// What the reader changed to read the file ([`Take::notes`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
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
    /// `preset` (recognised by the marker names) or `data` (found from the geometry when no
    /// preset matches: rigid triple, markers moving with it, side from names or chirality).
    #[serde(default = "by_preset")]
    pub found_by: String,
}

fn by_preset() -> String {
    "preset".into()
}

/// Whether the file is a pose database: named `.hodb`, or opening with its magic (a pipe or a
/// device is neither, and the capture reader refuses it in its turn).
fn is_database(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("hodb"))
        || io::Input::open(path, io::input::DATABASE)
            .and_then(|mut i| i.head(posedb::MAGIC.len()))
            .is_ok_and(|m| m == posedb::MAGIC)
}

/// Summarises one loaded pose database.
pub fn summarise_db(path: &Path, db: &PoseDb) -> DbSummary {
    let h = &db.header;
    DbSummary {
        path: path.display().to_string(),
        database: posedb::FORMAT_VERSION,
        side: layout_report(&h.layout).side,
        preset: h.layout.preset.clone(),
        align: h.layout.align.to_vec(),
        markers: h.markers.clone(),
        p: h.p,
        corpus_frames: h.corpus_frames,
        sources: h.sources.iter().map(|s| s.path.clone()).collect(),
        mirrored: h.mirrored.iter().map(|&i| h.sources[i].path.clone()).collect(),
    }
}

/// The text form of one database's summary.
pub fn render_db_text(d: &DbSummary) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(o, "{}", d.path);
    let _ = writeln!(
        o,
        "  pose database (format {}): {} poses of the {} hand ({}), align {}, from {} frames",
        d.database,
        d.p,
        d.side,
        d.preset,
        d.align.join(", "),
        d.corpus_frames
    );
    let _ = writeln!(o, "  {} markers: {}", d.markers.len(), d.markers.join(", "));
    for s in &d.sources {
        let mirrored = if d.mirrored.contains(s) {
            format!(" (mirrored onto the {} hand)", d.side)
        } else {
            String::new()
        };
        let _ = writeln!(o, "  source {s}{mirrored}");
    }
    o
}

/// Summarises one loaded take.
pub fn summarise(path: &Path, format: io::Format, take: &Take) -> Summary {
    let markers = (0..take.n_markers())
        .map(|m| MarkerReport { name: take.markers[m].clone(), missing_fraction: take.missing_fraction(m) })
        .collect();
    let file_name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    Summary {
        path: path.display().to_string(),
        format: format.id().to_string(),
        frames: take.n_frames(),
        rate_hz: take.rate_hz,
        duration_s: take.duration_s(),
        first_frame: take.first_frame,
        units: take.units_read.label(),
        units_from: serde_json::to_value(take.units_from.how)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default(),
        units_note: io::units::describe(take.units_read, &take.units_from),
        up_axis: axis_label(take.up_read).to_string(),
        markers,
        layouts: layouts_of(take, &file_name),
        notes: take.notes.clone(),
    }
}

/// The layouts by the names, else found from the data.
fn layouts_of(take: &Take, file_name: &str) -> Vec<LayoutReport> {
    let by_names = layout::detect_named(&take.markers, file_name, take.side);
    if !by_names.is_empty() {
        return by_names.iter().map(layout_report).collect();
    }
    layout::discover::discover(take).iter().map(|h| layout_report(&h.layout)).collect()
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
        found_by: if l.preset == "data" { "data".into() } else { "preset".into() },
    }
}

/// Loads and summarises every file; a failure becomes that file's error entry.
pub fn report(files: &[PathBuf], opts: &LoadOptions) -> Report {
    let files = files
        .iter()
        .map(|p| {
            let failed = |error: String| FileReport::Failed { path: p.display().to_string(), error };
            if is_database(p) {
                return match PoseDb::load(p) {
                    Ok(db) => FileReport::Database(summarise_db(p, &db)),
                    Err(e) => failed(e.to_string()),
                };
            }
            match io::load_with(p, opts) {
                Ok((format, take)) => FileReport::Ok(summarise(p, format, &take)),
                Err(e) => failed(e.to_string()),
            }
        })
        .collect();
    Report { files }
}

/// A rate for the text output: at most 3 decimals, trailing zeros trimmed (`107.527`, `120`).
/// The JSON output keeps full precision.
pub fn fmt_rate(rate_hz: f64) -> String {
    let s = format!("{rate_hz:.3}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

/// The one stderr line when files failed: how many of how many, and which (the causes are in
/// the per-file listing).
pub fn failure_summary(failed: &[&str], total: usize) -> String {
    let files = if total == 1 { "file" } else { "files" };
    let names: Vec<String> =
        failed.iter().map(|p| crate::names::path(std::path::Path::new(p)).to_string()).collect();
    format!("{} of {total} {files} could not be read: {}", failed.len(), names.join(", "))
}

/// The text form of one file's summary.
pub fn render_text(s: &Summary) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(o, "{}", s.path);
    let _ = writeln!(
        o,
        "  format {}, {} frames at {} Hz ({:.3} s), first frame {}, units {} ({}), up axis {}",
        s.format,
        s.frames,
        fmt_rate(s.rate_hz),
        s.duration_s,
        s.first_frame,
        s.units,
        s.units_note.split_once(": ").map_or(s.units_from.as_str(), |(_, how)| how),
        s.up_axis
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
            if l.found_by == "data" { "found from the data" } else { l.preset.as_str() },
            l.align.join(", "),
            l.candidates.len(),
            l.candidates.join(", ")
        );
    }
    for n in &s.notes {
        let _ = writeln!(o, "  note: {n}");
    }
    o
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(r) = args.rate
        && !(r.is_finite() && r > 0.0)
    {
        bail!("--rate {r} is not a positive number of Hz");
    }
    let opts = LoadOptions {
        rate_hz: args.rate,
        motive_rigid_body_markers: args.rigid_body_markers,
        units: args.units.units,
    };
    let report = report(&args.files, &opts);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        for f in &report.files {
            match f {
                FileReport::Ok(s) => out!("{}", render_text(s))?,
                FileReport::Database(d) => out!("{}", render_db_text(d))?,
                FileReport::Failed { path, error } => outln!("{path}\n  error: {error}")?,
            }
        }
    }
    let failed: Vec<&str> = report
        .files
        .iter()
        .filter_map(|f| match f {
            FileReport::Failed { path, .. } => Some(path.as_str()),
            FileReport::Ok(_) | FileReport::Database(_) => None,
        })
        .collect();
    if !failed.is_empty() {
        bail!("{}", failure_summary(&failed, report.files.len()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn manipnet_right_hand_file_is_a_right_hand() {
        let names: Vec<String> =
            ["WRIST", "INDEX_MCP", "PINKY_MCP", "THUMB_CMC_FE"].map(String::from).to_vec();
        let t = Take::from_mm(names, 60.0, vec![vec![Some(Vec3::ONE); 4]]).unwrap();
        let s = summarise(Path::new("data/cup1_rightHand.bvh"), io::Format::Bvh, &t);
        assert_eq!(s.layouts.len(), 1);
        assert_eq!((s.layouts[0].side.as_str(), s.layouts[0].preset.as_str()), ("right", "manipnet"));
    }

    #[test]
    fn layouts_say_whether_the_names_or_the_data_found_them() {
        // the generated hand's names (A0.., F0J0..) match no preset: found from the geometry
        let t = crate::method::synth::hand_take(300, 1, &crate::method::synth::SynthOptions::default());
        let s = summarise(Path::new("hand.trc"), io::Format::Trc, &t);
        assert_eq!(s.layouts.len(), 1, "{:?}", s.layouts);
        let l = &s.layouts[0];
        assert_eq!((l.found_by.as_str(), l.preset.as_str()), ("data", "data"));
        // 23 markers: 3 align the wrist, the other 20 are candidates
        assert_eq!(l.candidates.len() + 3, t.n_markers(), "{l:?}");
        assert!(render_text(&s).contains("(found from the data)"), "{}", render_text(&s));
        let json = serde_json::to_value(&s).unwrap();
        assert_eq!(json["layouts"][0]["found_by"], "data");
        let names: Vec<String> =
            ["WRIST", "INDEX_MCP", "PINKY_MCP", "THUMB_CMC_FE"].map(String::from).to_vec();
        let m = Take::from_mm(names, 60.0, vec![vec![Some(Vec3::ONE); 4]]).unwrap();
        let s = summarise(Path::new("cup1_rightHand.bvh"), io::Format::Bvh, &m);
        assert_eq!(s.layouts[0].found_by, "preset");
    }

    #[test]
    fn rates_print_at_most_three_decimals() {
        assert_eq!(fmt_rate(107.5268783569336), "107.527");
        assert_eq!(fmt_rate(120.0), "120");
        assert_eq!(fmt_rate(59.94), "59.94");
        assert_eq!(fmt_rate(100.0004), "100");
        assert_eq!(fmt_rate(0.5), "0.5");
    }

    #[test]
    fn failure_summary_counts_and_names() {
        assert_eq!(failure_summary(&["b.tsv"], 3), "1 of 3 files could not be read: b.tsv");
        assert_eq!(failure_summary(&["b.tsv"], 1), "1 of 1 file could not be read: b.tsv");
    }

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
        let mut odd = s.clone();
        odd.rate_hz = 1.0 / 0.0093;
        assert!(render_text(&odd).contains(" at 107.527 Hz "), "{}", render_text(&odd));
        let json = serde_json::to_string(&Report { files: vec![FileReport::Ok(s.clone())] }).unwrap();
        let back: Report = serde_json::from_str(&json).unwrap();
        assert_eq!(back.files[0], FileReport::Ok(s));
    }
}
