//! Plain per-column marker CSV (as the NOKOV guitar recordings are exported): a header
//! `<name>-X,<name>-Y,<name>-Z,...`, then one row a frame, no frame or time column.
//!
//! The file carries no rate: it is given ([`super::LoadOptions::rate_hz`], default
//! [`DEFAULT_RATE_HZ`]). Units are millimetres, `nan` (and empty cells) are missing samples.
//! Up axis: **Z**. In the guitar recordings every marker's Z lies between about 640 and 900 mm
//! and varies least (a seated player's hands and the guitar held at lap-to-chest height above a
//! floor at Z = 0), while X and Y span the floor around the origin (Y runs along the guitar neck,
//! from the headstock markers at Y ≈ -440 mm to the strumming hand at Y ≈ +240 mm); with Y as up,
//! half the hand markers would be below the floor. The first frame is numbered 1.

use std::path::Path;

use super::text::{self, Problems, TextError};
use super::{Format, IoError};
use crate::take::{RawTake, Take, Units, UpAxis};

/// Rate assumed when none is given (the NOKOV guitar recordings' 120 Hz).
pub const DEFAULT_RATE_HZ: f64 = 120.0;

/// The marker name of a `<name>-X` style column for axis `axis` (`'X'`, `'Y'`, `'Z'`).
fn column_name(cell: &str, axis: char) -> Option<&str> {
    let name = cell.strip_suffix(axis)?.strip_suffix('-')?;
    (!name.trim().is_empty()).then_some(name)
}

/// Whether a header line (possibly cut short, as a sniffing prefix is) is all
/// `<name>-X,<name>-Y,<name>-Z` triplets; at least one full triplet is needed.
pub fn looks_like_header(line: &str, complete: bool) -> bool {
    let c: Vec<&str> = text::cells(line, ',').collect();
    let whole = if complete { c.len() } else { c.len().saturating_sub(1) / 3 * 3 };
    if whole < 3 || (complete && !c.len().is_multiple_of(3)) {
        return false;
    }
    c[..whole].chunks(3).all(|t| {
        let n = column_name(t[0], 'X');
        n.is_some() && column_name(t[1], 'Y') == n && column_name(t[2], 'Z') == n
    })
}

/// Parses plain CSV bytes with the given rate.
pub fn from_bytes(bytes: &[u8], rate_hz: f64) -> Result<RawTake, TextError> {
    from_str(&text::decode(bytes), rate_hz)
}

/// Parses plain CSV text with the given rate.
pub fn from_str(s: &str, rate_hz: f64) -> Result<RawTake, TextError> {
    let mut lines = text::lines(s);
    let Some((hline, h)) = lines.next() else {
        return Err(TextError::MissingHeader { key: "<name>-X,<name>-Y,<name>-Z".into() });
    };
    let head: Vec<&str> = text::cells(h, ',').collect();
    let mut problems = Problems::default();
    let mut markers = Vec::new();
    let used = head.iter().rposition(|c| !c.is_empty()).map_or(0, |i| i + 1);
    for (k, t) in head[..used].chunks(3).enumerate() {
        let name = column_name(t[0], 'X');
        match name {
            None => problems.push(TextError::BadColumn {
                line: hline,
                column: 3 * k + 1,
                text: t[0].to_string(),
                expected: "<name>-X".into(),
            }),
            Some(n) => {
                for (a, axis) in [(1, 'Y'), (2, 'Z')] {
                    match t.get(a) {
                        Some(c) if column_name(c, axis) == Some(n) => {}
                        c => problems.push(TextError::BadColumn {
                            line: hline,
                            column: 3 * k + a + 1,
                            text: c.unwrap_or(&"").to_string(),
                            expected: format!("{n}-{axis}"),
                        }),
                    }
                }
                markers.push(n.to_string());
            }
        }
    }
    if !problems.is_empty() {
        return Err(problems.into_error().unwrap_or(TextError::NoMarkers { line: hline }));
    }
    if markers.is_empty() {
        return Err(TextError::NoMarkers { line: hline });
    }
    let n = markers.len();
    let width = 3 * n;
    let triplets: Vec<usize> = (0..n).map(|m| 3 * m).collect();
    let rows = text::read_marker_rows(lines, ',', width, text::FrameColumn::None, &triplets, &mut problems);
    problems.check_frames(rows.frames, None);
    problems.finish()?;
    Ok(RawTake {
        format: "plain_csv",
        markers,
        rate_hz,
        first_frame: 1,
        units: Units::Mm,
        up: UpAxis::Z,
        pos: rows.pos,
        present: rows.present,
        source: None,
    })
}

/// The per-column CSV in the format registry: a first line of `<name>-X,<name>-Y,<name>-Z`.
pub static FORMAT: super::FormatInfo = super::FormatInfo {
    format: Format::PlainCsv,
    id: "plain_csv",
    label: "per-column CSV",
    extensions: &["csv"],
    sniff: |p| looks_like_header(p.first_line, p.first_line_complete),
    load: |path, o| load(path, o.rate_hz),
};

/// Reads a plain per-column CSV at `rate_hz` (default [`DEFAULT_RATE_HZ`]).
pub fn load(path: &Path, rate_hz: Option<f64>) -> Result<Take, IoError> {
    let rate = rate_hz.unwrap_or(DEFAULT_RATE_HZ);
    super::load_text(path, Format::PlainCsv, |b| from_bytes(b, rate))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_triplets_and_nan() {
        let r = from_str("L-A1-X,L-A1-Y,L-A1-Z,b-X,b-Y,b-Z\n1,2,3,nan,nan,nan\n4,5,6,7,8,9", 120.0).unwrap();
        assert_eq!(r.markers, vec!["L-A1", "b"]);
        assert_eq!(r.present, vec![true, false, true, true]);
        assert_eq!(r.pos[3], [7.0, 8.0, 9.0]);
        assert_eq!((r.rate_hz, r.units, r.up), (120.0, Units::Mm, UpAxis::Z));
    }

    #[test]
    fn header_problems_name_the_column() {
        let e = from_str("a-X,a-Y,b-Z\n1,2,3\n", 120.0).unwrap_err();
        assert_eq!(
            e,
            TextError::BadColumn { line: 1, column: 3, text: "b-Z".into(), expected: "a-Z".into() }
        );
        let e = from_str("a-X,a-Y,a-Z\n1,2\n1,2,x\n", 120.0).unwrap_err();
        let TextError::Several { problems, .. } = e else { panic!() };
        assert_eq!(problems[0], TextError::RaggedRow { line: 2, expected: 3, got: 2 });
        assert_eq!(problems[1], TextError::BadNumber { line: 3, column: 3, text: "x".into() });
    }

    #[test]
    fn sniffs_header_lines() {
        assert!(looks_like_header("a-X,a-Y,a-Z,b-X,b-Y,b-Z", true));
        assert!(looks_like_header("a-X,a-Y,a-Z,b-X,b-", false));
        assert!(!looks_like_header("a-X,a-Y,a-Z,b-X", true));
        assert!(!looks_like_header("x,y,z", true));
        assert!(!looks_like_header("a-X,a-Y,c-Z", true));
    }
}
