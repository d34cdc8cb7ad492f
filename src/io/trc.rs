//! OpenSim TRC (track row column) marker files: reader and writer.
//!
//! Layout (tab-separated):
//!
//! ```text
//! PathFileType  4  (X/Y/Z)  walk.trc
//! DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
//! 100  100  300  3  mm  100  1  300
//! Frame#  Time  RASI      LASI  ...
//!         X1  Y1  Z1  X2  Y2  Z2  ...
//! (optional blank line)
//! 1  0.000  12.5  ...
//! ```
//!
//! Units come from the `Units` header, the rate from `DataRate` (`CameraRate` when it is
//! missing), the first frame from the first row's `Frame#`. Each row is the frame its `Frame#`
//! names: the numbers must be whole and increase (a repeated, descending or fractional number is
//! an error naming its line), and the frames a gap skips are missing frames, up to as many as
//! the file has rows ([`text::FrameColumn::Numbered`]). TRC is Y-up (OpenSim). Empty cells
//! (and `nan`) are missing samples. The reader checks `NumFrames` and `NumMarkers` against the
//! data and reports every bad cell (up to [`super::text::MAX_PROBLEMS`]).
//!
//! The writer prints millimetres, Y-up (the take's own convention), floats in Rust's shortest
//! round-trip form, so write-then-read gives back the same bits; missing samples are empty cells.

use std::fmt::Write as _;
use std::path::Path;

use super::text::{self, Problems, TextError};
use super::{Format, IoError};
use crate::take::{RawTake, Take, Units, UpAxis};

/// Parses TRC bytes (UTF-8 or Latin-1).
pub fn from_bytes(bytes: &[u8]) -> Result<RawTake, TextError> {
    from_str(&text::decode(bytes))
}

/// Parses TRC text into the file's own units and axes.
pub fn from_str(s: &str) -> Result<RawTake, TextError> {
    let mut lines = text::lines(s);
    let mut next = |what: &str, expected_line: usize| {
        lines.next().ok_or_else(|| TextError::Truncated { line: expected_line, what: what.to_string() })
    };
    let (_, l1) = next("PathFileType line", 1)?;
    if text::cells(l1, '\t').next() != Some("PathFileType") {
        return Err(TextError::MissingHeader { key: "PathFileType".into() });
    }
    let (_, keys) = next("header keys", 2)?;
    let (values_line, values) = next("header values", 3)?;
    let keys: Vec<&str> = text::cells(keys, '\t').collect();
    let values: Vec<&str> = text::cells(values, '\t').collect();
    let header = |key: &str| keys.iter().position(|k| *k == key).and_then(|i| values.get(i).copied());

    let mut problems = Problems::default();
    let rate_key = if header("DataRate").is_some() { "DataRate" } else { "CameraRate" };
    let rate_hz = match header(rate_key) {
        None => {
            problems.push(TextError::MissingHeader { key: "DataRate".into() });
            f64::NAN
        }
        Some(v) => text::rate(v).unwrap_or_else(|| {
            problems.push(TextError::BadHeader { line: values_line, key: rate_key.into(), text: v.into() });
            f64::NAN
        }),
    };
    let units = match header("Units") {
        None => {
            problems.push(TextError::MissingHeader { key: "Units".into() });
            Units::Mm
        }
        Some(v) => Units::parse(v).unwrap_or_else(|| {
            problems.push(TextError::BadHeader { line: values_line, key: "Units".into(), text: v.into() });
            Units::Mm
        }),
    };
    let count = |key: &str, problems: &mut Problems| -> Option<usize> {
        let v = header(key)?;
        let n = v.parse::<usize>().ok();
        if n.is_none() {
            problems.push(TextError::BadHeader { line: values_line, key: key.into(), text: v.into() });
        }
        n
    };
    let num_frames = count("NumFrames", &mut problems);
    let num_markers = count("NumMarkers", &mut problems);

    let (names_line, names) = next("marker names row", 4)?;
    let names_cells: Vec<&str> = text::cells(names, '\t').collect();
    if names_cells.first() != Some(&"Frame#") {
        return Err(TextError::BadColumn {
            line: names_line,
            column: 1,
            text: names_cells.first().unwrap_or(&"").to_string(),
            expected: "Frame#".into(),
        });
    }
    let markers: Vec<String> =
        names_cells.iter().skip(2).filter(|c| !c.is_empty()).map(|c| c.to_string()).collect();
    if markers.is_empty() {
        return Err(TextError::NoMarkers { line: names_line });
    }
    if let Some(n) = num_markers
        && n != markers.len()
    {
        problems.push(TextError::MarkerCountMismatch { header: n, got: markers.len() });
    }
    let _ = next("X1 Y1 Z1 sub-header", 5)?;

    let n = markers.len();
    let width = 2 + 3 * n;
    let triplets: Vec<usize> = (0..n).map(|m| 2 + 3 * m).collect();
    let rows =
        text::read_marker_rows(lines, '\t', width, text::FrameColumn::Numbered, &triplets, &mut problems);
    // NumFrames counts the rows, or the frames with the gaps'
    problems.check_frames(rows.frames, num_frames.filter(|&h| h != rows.rows));
    problems.finish()?;
    Ok(RawTake {
        format: "trc",
        markers,
        rate_hz,
        first_frame: rows.first_frame.unwrap_or(1),
        units,
        up: UpAxis::Y,
        pos: rows.pos,
        present: rows.present,
        source: None,
    })
}

/// TRC in the format registry: the first cell is `PathFileType`.
pub static FORMAT: super::FormatInfo = super::FormatInfo {
    format: Format::Trc,
    id: "trc",
    label: "TRC",
    extensions: &["trc"],
    sniff: |p| p.first_cell('\t') == "PathFileType",
    load: |path, _| load(path),
};

/// Reads a TRC file.
pub fn load(path: &Path) -> Result<Take, IoError> {
    super::load_text(path, Format::Trc, from_bytes)
}

/// The take as TRC text (mm, Y-up). Fails on marker names a TRC cannot hold (tabs, line
/// breaks, surrounding spaces).
pub fn to_string(take: &Take) -> Result<String, TextError> {
    render(take, "take.trc")
}

fn render(take: &Take, file_name: &str) -> Result<String, TextError> {
    for name in &take.markers {
        if name.contains(['\t', '\n', '\r']) {
            return Err(TextError::Unwritable {
                name: name.clone(),
                why: "it holds a tab or line break".into(),
            });
        }
        if name.trim() != name || name.starts_with('"') {
            return Err(TextError::Unwritable {
                name: name.clone(),
                why: "it starts or ends with a space or quote".into(),
            });
        }
    }
    let n = take.n_markers();
    let frames = take.n_frames();
    let rate = take.rate_hz;
    let mut s = String::with_capacity(64 + frames * (16 + n * 30));
    let _ = writeln!(s, "PathFileType\t4\t(X/Y/Z)\t{file_name}");
    s.push_str("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n");
    let _ = writeln!(s, "{rate}\t{rate}\t{frames}\t{n}\tmm\t{rate}\t{}\t{frames}", take.first_frame);
    s.push_str("Frame#\tTime");
    for name in &take.markers {
        let _ = write!(s, "\t{name}\t\t");
    }
    s.push_str("\n\t");
    for m in 1..=n {
        let _ = write!(s, "\tX{m}\tY{m}\tZ{m}");
    }
    s.push_str("\n\n");
    for f in 0..frames {
        let _ = write!(s, "{}\t{}", take.first_frame + f as i64, f as f64 / rate);
        let (p, ok) = take.frame(f);
        for (p, ok) in p.iter().zip(ok) {
            if *ok {
                let _ = write!(s, "\t{}\t{}\t{}", p[0], p[1], p[2]);
            } else {
                s.push_str("\t\t\t");
            }
        }
        s.push('\n');
    }
    Ok(s)
}

/// Writes the take as a TRC file, atomically (a temporary file in the same folder, renamed).
/// Refuses to replace the file the take was read from ([`super::refuse_outputs`]).
pub fn write(take: &Take, path: &Path) -> Result<(), IoError> {
    if let Some(src) = &take.source {
        super::refuse_outputs(&[path], &[src])?;
    }
    let name =
        path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "take.trc".into());
    let s = render(take, &name).map_err(|cause| IoError::Text {
        format: Format::Trc,
        cause,
        path: path.to_path_buf(),
    })?;
    super::write_atomic(path, s.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "PathFileType\t4\t(X/Y/Z)\tx.trc\r\n\
        DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\r\n\
        60.00\t60.00\t2\t2\tm\t60.00\t5\t2\r\n\
        Frame#\tTime\tA\t\t\tB\t\t\r\n\
        \t\tX1\tY1\tZ1\tX2\tY2\tZ2\r\n\
        \r\n\
        5\t0.0\t1\t2\t3\t\t\t\r\n\
        6\t0.016\t4\t5\t6\t7\t8\t9\r\n";

    #[test]
    fn reads_header_names_and_missing() {
        let r = from_str(SAMPLE).unwrap();
        assert_eq!(r.markers, vec!["A", "B"]);
        assert_eq!(r.rate_hz, 60.0);
        assert_eq!(r.units, Units::M);
        assert_eq!(r.up, UpAxis::Y);
        assert_eq!(r.first_frame, 5);
        assert_eq!(r.pos[0], [1.0, 2.0, 3.0]);
        assert_eq!(r.present, vec![true, false, true, true]);
        assert_eq!(r.pos[3], [7.0, 8.0, 9.0]);
    }

    #[test]
    fn collects_bad_cells_with_positions() {
        let bad = SAMPLE.replace("4\t5\t6", "4\tx\t6") + "7\t0.03\t1\t2\n";
        let e = from_str(&bad).unwrap_err();
        let TextError::Several { problems, .. } = &e else { panic!("{e}") };
        assert!(problems.contains(&TextError::BadNumber { line: 8, column: 4, text: "x".into() }), "{e}");
        assert!(problems.contains(&TextError::RaggedRow { line: 9, expected: 8, got: 4 }), "{e}");
        assert!(problems.contains(&TextError::FrameCountMismatch { header: 2, got: 3 }), "{e}");
        assert!(e.to_string().contains("line 8, column 4"), "{e}");
    }

    #[test]
    fn missing_units_header_is_named() {
        let s = SAMPLE.replace("\tUnits\t", "\tUnitz\t");
        assert_eq!(from_str(&s).unwrap_err(), TextError::MissingHeader { key: "Units".into() });
        assert_eq!(from_str("hello\n").unwrap_err(), TextError::MissingHeader { key: "PathFileType".into() });
        assert!(matches!(from_str("PathFileType\t4\n").unwrap_err(), TextError::Truncated { line: 2, .. }));
    }

    #[test]
    fn a_take_is_never_written_over_its_own_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.trc");
        std::fs::write(&p, SAMPLE).unwrap();
        let (_, take) = crate::io::load(&p).unwrap();
        let hard = dir.path().join("same.trc");
        std::fs::hard_link(&p, &hard).unwrap();
        for out in [p.clone(), dir.path().join(".").join("x.trc"), hard] {
            let e = write(&take, &out).unwrap_err();
            assert!(matches!(e, IoError::OutputRefused(_)), "{e}");
            assert!(crate::io::c3d::write(&take, &out).is_err());
        }
        assert_eq!(std::fs::read_to_string(&p).unwrap(), SAMPLE);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2, "no temporary file left");
        write(&take, &dir.path().join("y.trc")).unwrap();
    }

    #[test]
    fn writes_missing_as_empty_cells() {
        let t = Take::from_raw(from_str(SAMPLE).unwrap()).unwrap();
        let s = to_string(&t).unwrap();
        let row = s.lines().nth(6).unwrap();
        assert_eq!(row, "5\t0\t1000\t2000\t3000\t\t\t");
        let back = Take::from_raw(from_str(&s).unwrap()).unwrap();
        assert_eq!(back.positions_mm(), t.positions_mm());
        assert_eq!(back.present_mask(), t.present_mask());
        assert_eq!(back.first_frame, 5);
    }

    #[test]
    fn refuses_unwritable_names() {
        let t = Take::from_mm(vec!["a\tb".into()], 10.0, vec![vec![None]]).unwrap();
        assert!(matches!(to_string(&t), Err(TextError::Unwritable { .. })));
    }
}
