//! What the text capture readers share: the [`TextError`] they report (with line and column
//! numbers), decoding, line and cell splitting without per-cell allocation, number parsing,
//! and the problem collector that lets a reader report every bad cell instead of the first.
//!
//! The formats themselves live beside this file: [`super::trc`], [`super::motive`],
//! [`super::qualisys`] and [`super::plain_csv`].
//!
//! Line and column numbers in errors are 1-based; a column is a cell (a field between
//! separators), as a spreadsheet counts it.

use std::borrow::Cow;

/// At most this many problems are kept; the rest are counted.
pub const MAX_PROBLEMS: usize = 20;

/// Errors of the text capture readers and writers (TRC, Motive CSV, Qualisys TSV, plain CSV).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TextError {
    #[error("missing header {key:?}")]
    MissingHeader { key: String },
    #[error("bad value {text:?} for header {key:?} at line {line}")]
    BadHeader { line: usize, key: String, text: String },
    #[error("bad number {text:?} at line {line}, column {column}")]
    BadNumber { line: usize, column: usize, text: String },
    #[error("row at line {line} has {got} cells, expected {expected}")]
    RaggedRow { line: usize, expected: usize, got: usize },
    #[error("bad column header {text:?} at line {line}, column {column}: expected {expected}")]
    BadColumn { line: usize, column: usize, text: String, expected: String },
    #[error("the header says {header} frames but the file has {got}")]
    FrameCountMismatch { header: usize, got: usize },
    #[error("the header says {header} markers but names {got}")]
    MarkerCountMismatch { header: usize, got: usize },
    #[error("unsupported content at line {line}: {what}")]
    Unsupported { line: usize, what: String },
    #[error("no marker position columns (line {line})")]
    NoMarkers { line: usize },
    #[error("no data rows")]
    NoData,
    #[error("the file ends before line {line} ({what})")]
    Truncated { line: usize, what: String },
    #[error("bad frame number {text:?} at line {line}: frame numbers are whole numbers")]
    BadFrameNumber { line: usize, text: String },
    #[error("frame number {frame} at line {line} does not follow {previous}: frame numbers must increase")]
    FrameNotIncreasing { line: usize, frame: i64, previous: i64 },
    #[error(
        "the frame numbers skip {skipped} frames (from {from} to {to} at line {line}), more than the {rows} rows the file holds"
    )]
    FrameGapsTooLong { line: usize, from: i64, to: i64, skipped: u64, rows: usize },
    #[error("cannot write marker name {name:?}: {why}")]
    Unwritable { name: String, why: String },
    #[error("{}{}", join(problems), more_suffix(*more))]
    Several { problems: Vec<TextError>, more: usize },
}

fn join(p: &[TextError]) -> String {
    p.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; ")
}

fn more_suffix(more: usize) -> String {
    if more == 0 { String::new() } else { format!("; and {more} more problems") }
}

/// Collects problems (up to [`MAX_PROBLEMS`], counting the rest).
#[derive(Debug, Default)]
pub struct Problems {
    list: Vec<TextError>,
    more: usize,
}

impl Problems {
    pub fn push(&mut self, e: TextError) {
        if self.list.len() < MAX_PROBLEMS {
            self.list.push(e);
        } else {
            self.more += 1;
        }
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// The end-of-data checks every reader makes: at least one frame, and as many as the
    /// header announced (when it announced any).
    pub fn check_frames(&mut self, frames: usize, header: Option<usize>) {
        if frames == 0 {
            self.push(TextError::NoData);
        } else if let Some(h) = header
            && h != frames
        {
            self.push(TextError::FrameCountMismatch { header: h, got: frames });
        }
    }

    /// `Ok` when nothing was collected, the one problem, or [`TextError::Several`].
    pub fn finish(self) -> Result<(), TextError> {
        self.into_error().map_or(Ok(()), Err)
    }

    /// `None` when nothing was collected, the one problem, or [`TextError::Several`].
    pub fn into_error(mut self) -> Option<TextError> {
        match (self.list.len(), self.more) {
            (0, _) => None,
            (1, 0) => self.list.pop(),
            _ => Some(TextError::Several { problems: self.list, more: self.more }),
        }
    }
}

/// Text from bytes: UTF-16 when the bytes open with its byte-order mark (what a spreadsheet's
/// "Unicode text" export writes), else UTF-8 (a leading BOM dropped) or, failing that, Latin-1,
/// which some capture software writes for marker names and descriptions. Never fails (bad
/// UTF-16 becomes U+FFFD, an odd last byte is dropped).
pub fn decode(bytes: &[u8]) -> Cow<'_, str> {
    let utf16 = |rest: &[u8], le: bool| -> Cow<'_, str> {
        let units = rest
            .chunks_exact(2)
            .map(|c| if le { u16::from_le_bytes([c[0], c[1]]) } else { u16::from_be_bytes([c[0], c[1]]) });
        Cow::Owned(char::decode_utf16(units).map(|c| c.unwrap_or(char::REPLACEMENT_CHARACTER)).collect())
    };
    if let Some(rest) = bytes.strip_prefix(b"\xFF\xFE") {
        return utf16(rest, true);
    }
    if let Some(rest) = bytes.strip_prefix(b"\xFE\xFF") {
        return utf16(rest, false);
    }
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    match std::str::from_utf8(bytes) {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(bytes.iter().map(|&b| b as char).collect()),
    }
}

/// Lines with their 1-based numbers, `\r` stripped. A final empty line (after the last
/// newline) is not yielded.
pub fn lines(s: &str) -> impl Iterator<Item = (usize, &str)> {
    let s = s.strip_suffix('\n').unwrap_or(s);
    let empty = s.is_empty();
    s.split('\n').filter(move |_| !empty).enumerate().map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
}

/// The cells of a line, trimmed, with a pair of surrounding double quotes removed.
pub fn cells(line: &str, sep: char) -> impl Iterator<Item = &str> {
    line.split(sep).map(clean_cell)
}

/// Trims a cell and removes one pair of surrounding double quotes.
pub fn clean_cell(c: &str) -> &str {
    let c = c.trim();
    c.strip_prefix('"').and_then(|c| c.strip_suffix('"')).map(str::trim).unwrap_or(c)
}

/// Cells of a line collected into `buf` (reused between rows to avoid allocation).
pub fn split_into<'a>(line: &'a str, sep: char, buf: &mut Vec<&'a str>) {
    buf.clear();
    buf.extend(cells(line, sep));
}

/// Whether a line holds nothing but separators and whitespace.
pub fn is_blank(line: &str, sep: char) -> bool {
    line.chars().all(|c| c == sep || c.is_whitespace())
}

/// Checks a row's length: exactly `expected` cells, or more when the extra cells are empty
/// (trailing separators). Returns the problem otherwise.
pub fn check_row_len(row: &[&str], expected: usize, line: usize) -> Result<(), TextError> {
    if row.len() == expected || (row.len() > expected && row[expected..].iter().all(|c| c.is_empty())) {
        Ok(())
    } else {
        let got = if row.len() < expected {
            row.len()
        } else {
            row.iter().rposition(|c| !c.is_empty()).map_or(0, |i| i + 1)
        };
        Err(TextError::RaggedRow { line, expected, got })
    }
}

/// What a coordinate cell holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Coord {
    /// A finite number.
    Value(f32),
    /// Empty, or `nan` in any case (also `-nan`, `1.#QNAN`, `nan(ind)`).
    Missing,
    /// Not a number, an infinity, or out of `f32` range.
    Bad,
}

/// Reads a coordinate cell (already trimmed).
pub fn coord(cell: &str) -> Coord {
    if cell.is_empty() || is_nan_word(cell) {
        return Coord::Missing;
    }
    match cell.parse::<f32>() {
        Ok(v) if v.is_finite() => Coord::Value(v),
        _ => Coord::Bad,
    }
}

fn is_nan_word(c: &str) -> bool {
    let c = c.strip_prefix(['-', '+']).unwrap_or(c);
    c.eq_ignore_ascii_case("nan") || c.eq_ignore_ascii_case("1.#qnan") || c.eq_ignore_ascii_case("nan(ind)")
}

/// A frame number: an integer, or a float with no fractional part (`12.0`, as some writers
/// print it).
pub fn frame_number(cell: &str) -> Option<i64> {
    cell.parse::<i64>().ok().or_else(|| {
        let v = cell.parse::<f64>().ok()?;
        (v.fract() == 0.0 && v.abs() < 1e15).then_some(v as i64)
    })
}

/// A positive, finite rate in Hz.
pub fn rate(text: &str) -> Option<f64> {
    text.trim().parse::<f64>().ok().filter(|r| r.is_finite() && *r > 0.0)
}

/// The frame rows of a marker table, read by [`read_marker_rows`].
#[derive(Debug, Default)]
pub struct MarkerRows {
    pub pos: Vec<[f32; 3]>,
    pub present: Vec<bool>,
    /// The first row's frame number, when the table has a frame column and it parsed.
    pub first_frame: Option<i64>,
    /// Frames: the rows, and with [`FrameColumn::Numbered`] the missing frames of the gaps.
    pub frames: usize,
    /// Rows read (`frames` less the gaps' frames).
    pub rows: usize,
}

/// What column 0 of a marker table holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameColumn {
    /// No frame numbers.
    None,
    /// A frame number, of which only the first row's is read (the first frame).
    First,
    /// Every row's frame number: whole numbers that increase, each row the frame it names. A
    /// number that does not increase (repeated, descending) or is not whole is an error naming
    /// its line; the frames a gap skips are missing frames, as long as the gaps add no more
    /// frames than the file has rows (a typo such as `1000000` in a take of 1000 frames would
    /// otherwise be a million frames).
    Numbered,
}

/// Reads the data rows shared by the TRC, Motive and per-column CSV readers: blank lines are
/// skipped, each row is `width` cells (a ragged row is reported and padded as missing), column 0
/// holds the frame number as `frames` says, and each entry of `triplets` is the 0-based column
/// of one marker's X cell. Bad cells go to `problems`.
pub fn read_marker_rows<'a>(
    lines: impl IntoIterator<Item = (usize, &'a str)>,
    sep: char,
    width: usize,
    frames: FrameColumn,
    triplets: &[usize],
    problems: &mut Problems,
) -> MarkerRows {
    let frame_column = frames != FrameColumn::None;
    let mut out = MarkerRows::default();
    let mut row = Vec::with_capacity(width + 1);
    // Numbered: (row, line, frame) of each row after a gap, and the first bad number seen
    let mut gaps: Vec<(usize, usize, i64)> = Vec::new();
    let (mut previous, mut numbering_failed) = (None::<i64>, false);
    for (line, l) in lines {
        if is_blank(l, sep) {
            continue;
        }
        split_into(l, sep, &mut row);
        if let Err(e) = check_row_len(&row, width, line) {
            problems.push(e);
            row.resize(width.max(row.len()), "");
        }
        if frame_column && out.first_frame.is_none() {
            match frame_number(row[0]) {
                Some(f) => out.first_frame = Some(f),
                None if frames == FrameColumn::Numbered => {
                    problems.push(TextError::BadFrameNumber { line, text: row[0].to_string() });
                    numbering_failed = true;
                }
                None => problems.push(TextError::BadNumber { line, column: 1, text: row[0].to_string() }),
            }
        }
        if frames == FrameColumn::Numbered && !numbering_failed {
            match (frame_number(row[0]), previous) {
                (None, _) => {
                    problems.push(TextError::BadFrameNumber { line, text: row[0].to_string() });
                    numbering_failed = true;
                }
                (Some(f), Some(p)) if f <= p => {
                    problems.push(TextError::FrameNotIncreasing { line, frame: f, previous: p });
                    numbering_failed = true;
                }
                (Some(f), Some(p)) if f > p + 1 => gaps.push((out.rows, line, f)),
                _ => {}
            }
            previous = frame_number(row[0]).or(previous);
        }
        for &c in triplets {
            push_triplet(
                [row[c], row[c + 1], row[c + 2]],
                line,
                c + 1,
                &mut out.pos,
                &mut out.present,
                problems,
            );
        }
        out.rows += 1;
    }
    out.frames = out.rows;
    if !numbering_failed && !gaps.is_empty() {
        fill_gaps(&mut out, triplets.len(), &gaps, problems);
    }
    out
}

/// Inserts the missing frames of the gaps (`(row, line, frame)` of each row after one) into
/// `rows`, or reports gaps that add more frames than there are rows ([`FrameColumn::Numbered`]).
fn fill_gaps(rows: &mut MarkerRows, n: usize, gaps: &[(usize, usize, i64)], problems: &mut Problems) {
    let first = rows.first_frame.unwrap_or(0);
    let mut skipped = 0u64;
    for &(row, line, frame) in gaps {
        // the frame a gapless take would have at this row, and the frames it skips to get here
        let expected = first as i128 + row as i128 + skipped as i128;
        skipped += (frame as i128 - expected) as u64;
        if skipped > rows.rows as u64 {
            problems.push(TextError::FrameGapsTooLong {
                line,
                from: (expected - 1) as i64,
                to: frame,
                skipped,
                rows: rows.rows,
            });
            return;
        }
    }
    let frames = rows.rows + skipped as usize;
    let (mut pos, mut present) = (Vec::with_capacity(frames * n), Vec::with_capacity(frames * n));
    let mut done = 0;
    let mut skipped = 0u64;
    for &(row, _, frame) in gaps {
        pos.extend_from_slice(&rows.pos[done * n..row * n]);
        present.extend_from_slice(&rows.present[done * n..row * n]);
        let gap = (frame as i128 - (first as i128 + row as i128 + skipped as i128)) as usize;
        pos.resize(pos.len() + gap * n, [0.0; 3]);
        present.resize(present.len() + gap * n, false);
        skipped += gap as u64;
        done = row;
    }
    pos.extend_from_slice(&rows.pos[done * n..]);
    present.extend_from_slice(&rows.present[done * n..]);
    (rows.pos, rows.present, rows.frames) = (pos, present, frames);
}

/// Parses one marker's three coordinate cells into `pos`/`present`, reporting bad cells.
/// `first_column` is the 1-based column of the X cell.
pub fn push_triplet(
    xyz: [&str; 3],
    line: usize,
    first_column: usize,
    pos: &mut Vec<[f32; 3]>,
    present: &mut Vec<bool>,
    problems: &mut Problems,
) {
    let mut p = [0.0f32; 3];
    let mut ok = true;
    for (a, cell) in xyz.iter().enumerate() {
        match coord(cell) {
            Coord::Value(v) => p[a] = v,
            Coord::Missing => ok = false,
            Coord::Bad => {
                ok = false;
                problems.push(TextError::BadNumber {
                    line,
                    column: first_column + a,
                    text: cell.to_string(),
                });
            }
        }
    }
    pos.push(if ok { p } else { [0.0; 3] });
    present.push(ok);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_number_from_one_and_strip_cr() {
        let v: Vec<_> = lines("a\r\nb\n\nc\n").collect();
        assert_eq!(v, vec![(1, "a"), (2, "b"), (3, ""), (4, "c")]);
        assert_eq!(lines("").count(), 0);
        assert_eq!(lines("x").collect::<Vec<_>>(), vec![(1, "x")]);
    }

    #[test]
    fn coords_missing_and_bad() {
        assert_eq!(coord(""), Coord::Missing);
        assert_eq!(coord("NaN"), Coord::Missing);
        assert_eq!(coord("-nan"), Coord::Missing);
        assert_eq!(coord("1.5"), Coord::Value(1.5));
        assert!(matches!(coord("-0"), Coord::Value(v) if v == 0.0 && v.is_sign_negative()));
        assert_eq!(coord("inf"), Coord::Bad);
        assert_eq!(coord("1e60"), Coord::Bad);
        assert_eq!(coord("1,5"), Coord::Bad);
    }

    #[test]
    fn frame_numbers() {
        assert_eq!(frame_number("12"), Some(12));
        assert_eq!(frame_number("-3"), Some(-3));
        assert_eq!(frame_number("12.0"), Some(12));
        assert_eq!(frame_number("12.5"), None);
        assert_eq!(frame_number("NaN"), None);
        assert_eq!(frame_number("1e300"), None);
    }

    #[test]
    fn cells_trim_and_unquote() {
        let v: Vec<_> = cells(" a ,\"b c\", ", ',').collect();
        assert_eq!(v, vec!["a", "b c", ""]);
    }

    #[test]
    fn row_length_allows_trailing_empty_cells_only() {
        assert!(check_row_len(&["1", "2", ""], 2, 1).is_ok());
        assert!(check_row_len(&["1", "2"], 2, 1).is_ok());
        assert_eq!(check_row_len(&["1"], 2, 7), Err(TextError::RaggedRow { line: 7, expected: 2, got: 1 }));
        assert_eq!(
            check_row_len(&["1", "2", "3"], 2, 3),
            Err(TextError::RaggedRow { line: 3, expected: 2, got: 3 })
        );
    }

    #[test]
    fn problems_collect_and_count() {
        let mut p = Problems::default();
        for i in 0..MAX_PROBLEMS + 3 {
            p.push(TextError::NoMarkers { line: i });
        }
        let Err(TextError::Several { problems, more }) = p.finish() else { panic!("expected several") };
        assert_eq!(problems.len(), MAX_PROBLEMS);
        assert_eq!(more, 3);
        let mut one = Problems::default();
        one.push(TextError::NoData);
        assert_eq!(one.finish(), Err(TextError::NoData));
    }

    #[test]
    fn latin1_fallback() {
        assert_eq!(decode(b"caf\xe9"), "café");
        assert_eq!(decode(b"\xEF\xBB\xBFabc"), "abc");
    }

    #[test]
    fn utf16_with_a_byte_order_mark() {
        let text = "a\tb\r\nä€\n";
        let le: Vec<u8> =
            [0xFF, 0xFE].into_iter().chain(text.encode_utf16().flat_map(u16::to_le_bytes)).collect();
        let be: Vec<u8> =
            [0xFE, 0xFF].into_iter().chain(text.encode_utf16().flat_map(u16::to_be_bytes)).collect();
        assert_eq!(decode(&le), text);
        assert_eq!(decode(&be), text);
        // an odd trailing byte (a cut prefix) and a lone surrogate do not fail
        assert_eq!(decode(&le[..le.len() - 1]), "a\tb\r\nä€");
        assert_eq!(decode(&[0xFF, 0xFE, 0x00, 0xD8]), "\u{FFFD}");
    }
}
