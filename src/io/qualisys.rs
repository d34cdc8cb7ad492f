//! Qualisys Track Manager (QTM) 3D TSV exports.
//!
//! Layout (tab-separated): header lines `KEY<TAB>value...` (`NO_OF_FRAMES`, `NO_OF_CAMERAS`,
//! `NO_OF_MARKERS`, `FREQUENCY`, `NO_OF_ANALOG`, `ANALOG_FREQUENCY`, `DESCRIPTION`,
//! `TIME_STAMP`, `DATA_INCLUDED`, `MARKER_NAMES`, `TRAJECTORY_TYPES`, ...), then optionally a
//! column header (`Frame  Time  <name> X  <name> Y  <name> Z ...`, or the same without `Frame
//! Time`), then one row a frame.
//! Without the column header a row is either `X Y Z` per marker or `Frame Time` and then the
//! triplets, told apart by whether any row holds more non-empty cells than the triplets (a row's
//! last cells are empty when its last marker is missing).
//!
//! The rate is `FREQUENCY`, units millimetres (QTM always exports mm), Z-up (QTM's default
//! global frame). Missing samples: `nan` or empty cells (current QTM) and the exact triplet
//! `0 0 0` (how older QTM versions wrote gaps; a real marker sits exactly at the origin
//! practically never). `NO_OF_FRAMES` and `NO_OF_MARKERS` are checked against the data; only
//! `DATA_INCLUDED 3D` exports are read (6D and skeleton TSVs are a different layout).

use std::path::Path;

use super::text::{self, Problems, TextError};
use super::{Format, IoError};
use crate::take::{RawTake, Take, Units, UpAxis};

/// Parses Qualisys TSV bytes.
pub fn from_bytes(bytes: &[u8]) -> Result<RawTake, TextError> {
    from_str(&text::decode(bytes))
}

fn is_key(c: &str) -> bool {
    c.starts_with(|ch: char| ch.is_ascii_uppercase())
        && c.chars().all(|ch| ch.is_ascii_uppercase() || ch.is_ascii_digit() || ch == '_')
}

/// Parses Qualisys TSV text into the file's own units and axes.
pub fn from_str(s: &str) -> Result<RawTake, TextError> {
    let mut lines = text::lines(s).peekable();
    let mut header: Vec<(usize, &str, Vec<&str>)> = Vec::new();
    while let Some(&(line, l)) = lines.peek() {
        let mut c = text::cells(l, '\t');
        let key = c.next().unwrap_or("");
        if !is_key(key) {
            break;
        }
        let mut values: Vec<&str> = c.collect();
        while values.last() == Some(&"") {
            values.pop();
        }
        header.push((line, key, values));
        lines.next();
    }
    let get = |key: &str| header.iter().find(|(_, k, _)| *k == key);
    if get("NO_OF_FRAMES").is_none() {
        return Err(TextError::MissingHeader { key: "NO_OF_FRAMES".into() });
    }
    let mut problems = Problems::default();
    let required = |key: &str, problems: &mut Problems| -> Option<(usize, String)> {
        match get(key) {
            None => {
                problems.push(TextError::MissingHeader { key: key.into() });
                None
            }
            Some((line, _, v)) => Some((*line, v.first().copied().unwrap_or("").to_string())),
        }
    };
    let count = |key: &str, problems: &mut Problems| {
        let (line, v) = required(key, problems)?;
        let n = v.parse::<usize>().ok();
        if n.is_none() {
            problems.push(TextError::BadHeader { line, key: key.into(), text: v });
        }
        n
    };
    let no_of_frames = count("NO_OF_FRAMES", &mut problems);
    let no_of_markers = count("NO_OF_MARKERS", &mut problems);
    let rate_hz = match required("FREQUENCY", &mut problems) {
        None => f64::NAN,
        Some((line, v)) => text::rate(&v).unwrap_or_else(|| {
            problems.push(TextError::BadHeader { line, key: "FREQUENCY".into(), text: v });
            f64::NAN
        }),
    };
    if let Some((line, _, v)) = get("DATA_INCLUDED")
        && v.first().is_some_and(|d| !d.eq_ignore_ascii_case("3D"))
    {
        return Err(TextError::Unsupported {
            line: *line,
            what: format!("DATA_INCLUDED {} (only 3D marker exports are read)", v[0]),
        });
    }
    let Some((names_line, _, names)) = get("MARKER_NAMES") else {
        problems.push(TextError::MissingHeader { key: "MARKER_NAMES".into() });
        return Err(problems.into_error().unwrap_or(TextError::MissingHeader { key: "MARKER_NAMES".into() }));
    };
    let markers: Vec<String> = names.iter().map(|n| n.to_string()).collect();
    if markers.is_empty() {
        return Err(TextError::NoMarkers { line: *names_line });
    }
    if let Some(h) = no_of_markers
        && h != markers.len()
    {
        problems.push(TextError::MarkerCountMismatch { header: h, got: markers.len() });
    }
    let n = markers.len();

    // Optional column header: `Frame  Time  <first> X ...`.
    let mut offset: Option<usize> = None;
    let mut has_frame = false;
    let want = format!("{} X", markers[0]);
    if let Some(&(line, l)) = lines.peek()
        && text::cells(l, '\t').next().is_some_and(|c| c == "Frame" || c == want)
    {
        let c: Vec<&str> = text::cells(l, '\t').collect();
        match c.iter().position(|h| *h == want) {
            Some(i) => offset = Some(i),
            None => {
                return Err(TextError::BadColumn {
                    line,
                    column: 3,
                    text: c.get(2).unwrap_or(&"").to_string(),
                    expected: want,
                });
            }
        }
        has_frame = c[0] == "Frame";
        lines.next();
    }

    let data: Vec<(usize, &str)> = lines.filter(|(_, l)| !text::is_blank(l, '\t')).collect();
    let off = match offset {
        Some(o) => o,
        None => {
            // Without a column header: `Frame Time` are there when any row holds more than the
            // triplets (a row's trailing cells may be empty, a missing last marker).
            let used = |l: &str| {
                text::cells(l, '\t')
                    .enumerate()
                    .filter(|(_, c)| !c.is_empty())
                    .map(|(i, _)| i + 1)
                    .last()
                    .unwrap_or(0)
            };
            has_frame = data.iter().any(|(_, l)| used(l) > 3 * n);
            if has_frame { 2 } else { 0 }
        }
    };
    let mut pos = Vec::new();
    let mut present = Vec::new();
    let mut first_frame = None;
    let mut row = Vec::new();
    let mut frames = 0usize;
    for &(line, l) in &data {
        text::split_into(l, '\t', &mut row);
        let width = off + 3 * n;
        if let Err(e) = text::check_row_len(&row, width, line) {
            problems.push(e);
            row.resize(width.max(row.len()), "");
        }
        if first_frame.is_none() {
            if has_frame {
                match text::frame_number(row[0]) {
                    Some(f) => first_frame = Some(f),
                    None => problems.push(TextError::BadNumber { line, column: 1, text: row[0].to_string() }),
                }
            } else {
                first_frame = Some(1);
            }
        }
        for m in 0..n {
            let c = off + 3 * m;
            text::push_triplet(
                [row[c], row[c + 1], row[c + 2]],
                line,
                c + 1,
                &mut pos,
                &mut present,
                &mut problems,
            );
            let k = pos.len() - 1;
            if present[k] && pos[k] == [0.0; 3] {
                present[k] = false;
            }
        }
        frames += 1;
    }
    problems.check_frames(frames, no_of_frames);
    problems.finish()?;
    Ok(RawTake {
        format: "qualisys_tsv",
        markers,
        rate_hz,
        first_frame: first_frame.unwrap_or(1),
        units: Units::Mm,
        up: UpAxis::Z,
        pos,
        present,
        source: None,
        side: None,
    })
}

/// Qualisys TSV in the format registry: the first cell is `NO_OF_FRAMES`.
pub static FORMAT: super::FormatInfo = super::FormatInfo {
    format: Format::QualisysTsv,
    id: "qualisys_tsv",
    label: "Qualisys TSV",
    extensions: &["tsv"],
    sniff: |p| p.first_cell('\t') == "NO_OF_FRAMES",
    load: |path, _| load(path),
};

/// Reads a Qualisys TSV file.
pub fn load(path: &Path) -> Result<Take, IoError> {
    super::load_text(path, Format::QualisysTsv, from_bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(with_columns: bool, with_frame: bool) -> String {
        let mut s = String::from(
            "NO_OF_FRAMES\t2\nNO_OF_CAMERAS\t7\nNO_OF_MARKERS\t2\nFREQUENCY\t100\nNO_OF_ANALOG\t0\n\
             ANALOG_FREQUENCY\t0\nDESCRIPTION\t--\nTIME_STAMP\t2021-08-26, 15:19:24.317\t1.5\n\
             DATA_INCLUDED\t3D\nMARKER_NAMES\ta\tb\nTRAJECTORY_TYPES\tMeasured\tMixed\n",
        );
        if with_columns {
            s.push_str(if with_frame { "Frame\tTime\t" } else { "" });
            s.push_str("a X\ta Y\ta Z\tb X\tb Y\tb Z\n");
        }
        let rows = [("7\t0.00\t", "1.5\t2\t3\tnan\tnan\tnan"), ("8\t0.01\t", "0.000\t0.000\t0.000\t4\t5\t6")];
        for (fr, data) in rows {
            if with_frame {
                s.push_str(fr);
            }
            s.push_str(data);
            s.push('\n');
        }
        s
    }

    #[test]
    fn reads_all_layouts() {
        for (cols, frame) in [(true, true), (false, true), (false, false), (true, false)] {
            let r = from_str(&sample(cols, frame)).unwrap();
            assert_eq!(r.markers, vec!["a", "b"]);
            assert_eq!(r.rate_hz, 100.0);
            assert_eq!((r.units, r.up), (Units::Mm, UpAxis::Z));
            assert_eq!(r.first_frame, if frame { 7 } else { 1 }, "{cols} {frame}");
            assert_eq!(r.pos[0], [1.5, 2.0, 3.0]);
            assert_eq!(r.present, vec![true, false, false, true], "nan and 0 0 0 are missing");
        }
    }

    #[test]
    fn frame_column_is_found_when_the_first_row_ends_in_empty_cells() {
        // no column header, Frame/Time present, the last marker missing as empty cells in the
        // first row: the frame number must not be read as a coordinate
        let s = sample(false, true).replace("1.5\t2\t3\tnan\tnan\tnan", "1.5\t2\t3\t\t\t");
        let r = from_str(&s).unwrap();
        assert_eq!(r.first_frame, 7);
        assert_eq!(r.pos[0], [1.5, 2.0, 3.0]);
        assert_eq!(r.present, vec![true, false, false, true]);
        assert_eq!(r.pos[3], [4.0, 5.0, 6.0]);
    }

    #[test]
    fn z_up_mm_becomes_y_up_keeping_handedness() {
        let t = Take::from_raw(from_str(&sample(true, true)).unwrap()).unwrap();
        // source (x, y, z) = (1.5, 2, 3), Z up -> project (x, z, -y)
        assert_eq!(t.get(0, 0), Some(glam::Vec3::new(1.5, 3.0, -2.0)));
        assert_eq!(t.get(1, 1), Some(glam::Vec3::new(4.0, 6.0, -5.0)));
    }

    #[test]
    fn header_mismatches_are_collected() {
        let s = sample(true, true)
            .replace("NO_OF_FRAMES\t2", "NO_OF_FRAMES\t3")
            .replace("NO_OF_MARKERS\t2", "NO_OF_MARKERS\t5");
        let Err(TextError::Several { problems, .. }) = from_str(&s) else { panic!() };
        assert!(problems.contains(&TextError::FrameCountMismatch { header: 3, got: 2 }));
        assert!(problems.contains(&TextError::MarkerCountMismatch { header: 5, got: 2 }));
        let no_rate = sample(true, true).replace("FREQUENCY\t100\n", "");
        assert_eq!(from_str(&no_rate).unwrap_err(), TextError::MissingHeader { key: "FREQUENCY".into() });
        let six = sample(true, true).replace("DATA_INCLUDED\t3D", "DATA_INCLUDED\t6D");
        assert!(matches!(from_str(&six), Err(TextError::Unsupported { line: 9, .. })));
    }
}
