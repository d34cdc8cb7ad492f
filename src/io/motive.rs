//! OptiTrack Motive CSV exports: marker positions.
//!
//! Layout (comma-separated):
//!
//! ```text
//! Format Version,1.23,Take Name,t1,...,Export Frame Rate,120.000000,...,Length Units,Meters,...
//! (blank)
//! ,Type,Rigid Body,...,Rigid Body Marker,...,Marker,Marker,Marker
//! ,Name,Hand,...,Hand:Marker1,...,LThumb,LThumb,LThumb
//! ,ID,1,...
//! ,,Rotation,...,Position,...,Position,Position,Position
//! Frame,Time (Seconds),X,Y,Z,W,...,X,Y,Z
//! 0,0.000000,...
//! ```
//!
//! Markers are the `Position` X/Y/Z column triplets of type `Marker` (labelled and unlabelled),
//! and with [`MotiveOptions::rigid_body_markers`] also `Rigid Body Marker` and `Bone Marker`
//! columns (renamed `<name> (rigid body)` where a name collides). Rotations, rigid-body and bone
//! poses, marker quality and error columns are skipped. The rate is `Export Frame Rate`
//! (`Capture Frame Rate` when absent), units are `Length Units` (metres when absent, as in
//! exports before Motive 2.0, which always wrote metres). Motive's default world is Y-up. Empty
//! cells are missing samples.

use std::path::Path;

use super::text::{self, Problems, TextError};
use super::{Format, IoError};
use crate::take::{RawTake, Take, Units, UpAxis};

/// Which columns become markers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MotiveOptions {
    /// Also take `Rigid Body Marker` and `Bone Marker` position columns.
    pub rigid_body_markers: bool,
}

/// Parses Motive CSV bytes.
pub fn from_bytes(bytes: &[u8], opts: MotiveOptions) -> Result<RawTake, TextError> {
    from_str(&text::decode(bytes), opts)
}

/// Parses Motive CSV text into the file's own units and axes.
pub fn from_str(s: &str, opts: MotiveOptions) -> Result<RawTake, TextError> {
    let mut lines = text::lines(s).peekable();
    let (first_line, l1) = lines.next().ok_or(TextError::MissingHeader { key: "Format Version".into() })?;
    let head: Vec<&str> = text::cells(l1, ',').collect();
    if head.first() != Some(&"Format Version") {
        return Err(TextError::MissingHeader { key: "Format Version".into() });
    }
    let header = |key: &str| head.iter().position(|k| *k == key).and_then(|i| head.get(i + 1).copied());
    let mut problems = Problems::default();
    let rate_key =
        if header("Export Frame Rate").is_some() { "Export Frame Rate" } else { "Capture Frame Rate" };
    let rate_hz = match header(rate_key) {
        None => {
            problems.push(TextError::MissingHeader { key: "Export Frame Rate".into() });
            f64::NAN
        }
        Some(v) => text::rate(v).unwrap_or_else(|| {
            problems.push(TextError::BadHeader { line: first_line, key: rate_key.into(), text: v.into() });
            f64::NAN
        }),
    };
    let units = match header("Length Units") {
        None => Units::M,
        Some(v) => Units::parse(v).unwrap_or_else(|| {
            problems.push(TextError::BadHeader {
                line: first_line,
                key: "Length Units".into(),
                text: v.into(),
            });
            Units::M
        }),
    };
    let total_frames = header("Total Exported Frames").and_then(|v| v.parse::<usize>().ok());

    // The label rows up to and including `Frame,Time (Seconds),X,Y,Z,...`.
    let mut types: Option<Vec<&str>> = None;
    let mut names: Option<(usize, Vec<&str>)> = None;
    let mut props: Option<Vec<&str>> = None;
    let (axis_line, axes) = loop {
        let Some((line, l)) = lines.next() else {
            return Err(TextError::MissingHeader { key: "Frame".into() });
        };
        let c: Vec<&str> = text::cells(l, ',').collect();
        match (c.first().copied().unwrap_or(""), c.get(1).copied().unwrap_or("")) {
            ("Frame", _) => break (line, c),
            ("Type", _) | ("", "Type") => types = Some(c),
            ("Name", _) | ("", "Name") => names = Some((line, c)),
            ("", "") if c.len() > 2 => props = Some(c),
            _ => {}
        }
    };
    let Some((names_line, names)) = names else {
        return Err(TextError::MissingHeader { key: "Name".into() });
    };
    let cell = |row: &Option<Vec<&str>>, j: usize, default: &'static str| -> String {
        match row {
            Some(r) => r.get(j).copied().unwrap_or("").to_string(),
            None => default.to_string(),
        }
    };
    let width = axes.len();
    let wanted = |t: &str| {
        t == "Marker" || (opts.rigid_body_markers && (t == "Rigid Body Marker" || t == "Bone Marker"))
    };
    let mut markers: Vec<String> = Vec::new();
    let mut columns: Vec<usize> = Vec::new();
    let mut is_plain: Vec<bool> = Vec::new();
    let mut j = 2;
    while j + 2 < width {
        let t = cell(&types, j, "Marker");
        let name = names.get(j).copied().unwrap_or("");
        let is_triplet = wanted(&t)
            && (0..3).all(|a| {
                cell(&props, j + a, "Position") == "Position"
                    && axes[j + a] == ["X", "Y", "Z"][a]
                    && names.get(j + a).copied().unwrap_or("") == name
                    && cell(&types, j + a, "Marker") == t
            });
        if !is_triplet {
            j += 1;
            continue;
        }
        if name.is_empty() {
            problems.push(TextError::BadColumn {
                line: names_line,
                column: j + 1,
                text: String::new(),
                expected: "a marker name".into(),
            });
        }
        markers.push(name.to_string());
        is_plain.push(t == "Marker");
        columns.push(j);
        j += 3;
    }
    if markers.is_empty() {
        return Err(TextError::NoMarkers { line: axis_line });
    }
    let plain: std::collections::HashSet<String> =
        markers.iter().zip(&is_plain).filter(|(_, p)| **p).map(|(n, _)| n.clone()).collect();
    for (n, p) in markers.iter_mut().zip(&is_plain) {
        if !p && plain.contains(n.as_str()) {
            n.push_str(" (rigid body)");
        }
    }

    let rows = text::read_marker_rows(lines, ',', width, text::FrameColumn::First, &columns, &mut problems);
    problems.check_frames(rows.frames, total_frames);
    problems.finish()?;
    Ok(RawTake {
        format: "motive_csv",
        markers,
        rate_hz,
        first_frame: rows.first_frame.unwrap_or(0),
        units,
        up: UpAxis::Y,
        pos: rows.pos,
        present: rows.present,
        source: None,
    })
}

/// Motive CSV in the format registry: the first cell is `Format Version`.
pub static FORMAT: super::FormatInfo = super::FormatInfo {
    format: Format::MotiveCsv,
    id: "motive_csv",
    label: "Motive CSV",
    extensions: &["csv"],
    sniff: |p| p.first_cell(',') == "Format Version",
    load: |path, o| load(path, MotiveOptions { rigid_body_markers: o.motive_rigid_body_markers }),
};

/// Reads a Motive CSV file.
pub fn load(path: &Path, opts: MotiveOptions) -> Result<Take, IoError> {
    super::load_text(path, Format::MotiveCsv, |b| from_bytes(b, opts))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "Format Version,1.23,Take Name,t,Capture Frame Rate,240,Export Frame Rate,120.000000,Total Exported Frames,2,Length Units,Millimeters\n\
        \n\
        ,Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body Marker,Rigid Body Marker,Rigid Body Marker,Marker,Marker,Marker\n\
        ,Name,RB,RB,RB,RB:M1,RB:M1,RB:M1,RB:M1,RB:M1,RB:M1\n\
        ,ID,1,1,1,2,2,2,3,3,3\n\
        ,,Position,Position,Position,Position,Position,Position,Position,Position,Position\n\
        Frame,Time (Seconds),X,Y,Z,X,Y,Z,X,Y,Z\n\
        10,0.0,1,2,3,4,5,6,7,8,9\n\
        11,0.008333,1,2,3,4,5,6,,,\n";

    #[test]
    fn takes_marker_columns_only_by_default() {
        let r = from_str(SAMPLE, MotiveOptions::default()).unwrap();
        assert_eq!(r.markers, vec!["RB:M1"]);
        assert_eq!(r.rate_hz, 120.0);
        assert_eq!(r.units, Units::Mm);
        assert_eq!(r.first_frame, 10);
        assert_eq!(r.pos[0], [7.0, 8.0, 9.0]);
        assert_eq!(r.present, vec![true, false]);
    }

    #[test]
    fn centimetres_become_mm_y_up_unchanged() {
        let cm = SAMPLE.replace("Length Units,Millimeters", "Length Units,Centimeters");
        let t = Take::from_raw(from_str(&cm, MotiveOptions::default()).unwrap()).unwrap();
        assert_eq!(t.units_read, Units::Cm);
        assert_eq!(t.get(0, 0), Some(glam::Vec3::new(70.0, 80.0, 90.0)));
        // exports without Length Units (before Motive 2.0) are metres
        let old = SAMPLE.replace(",Length Units,Millimeters", "");
        let t = Take::from_raw(from_str(&old, MotiveOptions::default()).unwrap()).unwrap();
        assert_eq!(t.get(0, 0), Some(glam::Vec3::new(7000.0, 8000.0, 9000.0)));
    }

    #[test]
    fn rigid_body_markers_on_request_renamed_on_collision() {
        let r = from_str(SAMPLE, MotiveOptions { rigid_body_markers: true }).unwrap();
        assert_eq!(r.markers, vec!["RB:M1 (rigid body)", "RB:M1"]);
        assert_eq!(r.pos[0], [4.0, 5.0, 6.0]);
        assert_eq!(r.pos[1], [7.0, 8.0, 9.0]);
    }

    #[test]
    fn bad_cells_and_counts_are_reported() {
        let bad = SAMPLE.replace("10,0.0,1,2,3,4,5,6,7,8,9", "10,0.0,1,2,3,4,5,6,7,oops,9");
        let e = from_str(&bad, MotiveOptions::default()).unwrap_err();
        assert_eq!(e, TextError::BadNumber { line: 8, column: 10, text: "oops".into() });
        let short = SAMPLE.replace("Total Exported Frames,2", "Total Exported Frames,3");
        assert_eq!(
            from_str(&short, MotiveOptions::default()).unwrap_err(),
            TextError::FrameCountMismatch { header: 3, got: 2 }
        );
    }
}
