//! Files in and out: format sniffing by content, one importer module per format, writers.
//!
//! [`load_with`] reads a short prefix, [`sniff`]s the format from the content (the extension
//! only breaks ties) and dispatches to the format's `load`. Every reader parses into a
//! [`crate::take::RawTake`] first; [`Take::from_raw`] then validates and converts.

use std::path::{Path, PathBuf};

pub mod atomic;
pub mod bvh;
pub mod c3d;
pub mod input;
pub mod motive;
pub mod outputs;
pub mod plain_csv;
pub mod qualisys;
pub mod text;
pub mod trc;
pub mod units;

use crate::take::{RawTake, Take, TakeError};
pub use atomic::{remove_live_temps, write_atomic, write_atomic_with};
pub use input::{Input, InputError, InputKind, read_input};
pub use outputs::{OutputRefused, refuse_outputs};

/// A capture file format the project reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    C3d,
    Trc,
    MotiveCsv,
    QualisysTsv,
    PlainCsv,
    Bvh,
}

impl Format {
    /// Every format, in the order content signatures are trusted (most specific first).
    pub const ALL: [Format; 6] =
        [Format::Bvh, Format::Trc, Format::QualisysTsv, Format::MotiveCsv, Format::PlainCsv, Format::C3d];

    /// The registry: each format's reader module declares its [`FormatInfo`].
    pub fn info(self) -> &'static FormatInfo {
        match self {
            Format::C3d => &c3d::FORMAT,
            Format::Trc => &trc::FORMAT,
            Format::MotiveCsv => &motive::FORMAT,
            Format::QualisysTsv => &qualisys::FORMAT,
            Format::PlainCsv => &plain_csv::FORMAT,
            Format::Bvh => &bvh::FORMAT,
        }
    }

    /// The stable identifier used in JSON output (`c3d`, `trc`, `motive_csv`, `qualisys_tsv`,
    /// `plain_csv`, `bvh`).
    pub fn id(self) -> &'static str {
        self.info().id
    }

    /// A human name for messages.
    pub fn label(self) -> &'static str {
        self.info().label
    }

    /// File name extensions that usually hold this format (lower case, no dot).
    pub fn extensions(self) -> &'static [&'static str] {
        self.info().extensions
    }
}

/// What a reader declares about its format: names, extensions, its content signature and
/// its loader (see ARCHITECTURE.md, "Adding a capture format").
pub struct FormatInfo {
    pub format: Format,
    pub id: &'static str,
    pub label: &'static str,
    pub extensions: &'static [&'static str],
    /// Whether the file's first bytes carry this format's signature.
    pub sniff: fn(&Prefix<'_>) -> bool,
    /// Reads and validates the whole file.
    pub load: fn(&Path, &LoadOptions) -> Result<Take, IoError>,
}

/// A file's first bytes as the signatures look at them.
pub struct Prefix<'a> {
    /// The raw bytes (at most [`SNIFF_BYTES`]).
    pub bytes: &'a [u8],
    /// The first line, decoded (UTF-16/UTF-8/Latin-1), without its line break.
    pub first_line: &'a str,
    /// Whether the prefix holds the whole first line.
    pub first_line_complete: bool,
}

impl Prefix<'_> {
    /// The first cell of the first line, cells separated by `sep`.
    pub fn first_cell(&self, sep: char) -> &str {
        text::cells(self.first_line, sep).next().unwrap_or("")
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// Errors of reading and writing capture files. Paths come last in messages.
///
/// The crate's rule for a wrapped error: its message is part of the variant's message, and the
/// field is a `cause`, not a `source`. The faces print one line (`{e:#}` walks the sources,
/// the app shows `to_string()`), so a cause that were both would be printed twice, and one that
/// were only a source would be lost in the app and come after the path.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("cannot read: {cause}: {}", crate::names::path(path))]
    Read { path: PathBuf, cause: std::io::Error },
    #[error("cannot write: {cause}: {}", crate::names::path(path))]
    Write { path: PathBuf, cause: std::io::Error },
    #[error("the file is empty: {}", crate::names::path(path))]
    Empty { path: PathBuf },
    #[error(
        "unknown capture format (not C3D, TRC, Motive CSV, Qualisys TSV, per-column CSV or BVH): {}",
        crate::names::path(path)
    )]
    UnknownFormat { path: PathBuf },
    #[error("C3D: {cause} in {}", crate::names::path(path))]
    C3d { cause: c3d::C3dError, path: PathBuf },
    #[error("BVH: {cause} in {}", crate::names::path(path))]
    Bvh { cause: bvh::BvhError, path: PathBuf },
    #[error("{format}: {cause} in {}", crate::names::path(path))]
    Text { format: Format, cause: text::TextError, path: PathBuf },
    #[error(transparent)]
    Input(#[from] InputError),
    #[error(transparent)]
    Take(#[from] TakeError),
    #[error(transparent)]
    OutputRefused(#[from] OutputRefused),
}

/// Options a format cannot carry itself.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Rate for formats without one (the plain per-column CSV); default 120 Hz
    /// ([`plain_csv::DEFAULT_RATE_HZ`]). Ignored for formats that store their rate.
    pub rate_hz: Option<f64>,
    /// Motive CSV: also read rigid-body (and bone) marker columns, not only `Marker` ones.
    pub motive_rigid_body_markers: bool,
    /// The unit of the file's numbers (`--units`), overriding the one inferred from the data
    /// and the one the file declares ([`units::settle`]).
    pub units: Option<crate::take::Units>,
}

/// How many leading bytes [`load_with`] reads to sniff the format.
pub const SNIFF_BYTES: usize = 64 * 1024;

/// Every format whose content signature matches `prefix`, most specific first.
///
/// C3D: byte 1 is 0x50 ([`c3d::looks_like`]); BVH: `HIERARCHY` after whitespace; TRC:
/// `PathFileType`; Qualisys TSV: `NO_OF_FRAMES`; Motive CSV: `Format Version`; plain CSV: a
/// first line of `<name>-X,<name>-Y,<name>-Z` triplets.
pub fn sniff_all(prefix: &[u8]) -> Vec<Format> {
    let mut head = &prefix[..prefix.len().min(SNIFF_BYTES)];
    // a prefix may cut a UTF-8 character in two: keep the valid part
    if let Err(e) = std::str::from_utf8(head)
        && e.error_len().is_none()
    {
        head = &head[..e.valid_up_to()];
    }
    let t = text::decode(head);
    let t = t.trim_start_matches(['\u{feff}']);
    let first_line_end = t.find('\n');
    let first = &t[..first_line_end.unwrap_or(t.len())];
    let first = first.strip_suffix('\r').unwrap_or(first);
    let p = Prefix { bytes: prefix, first_line: first, first_line_complete: first_line_end.is_some() };
    Format::ALL.into_iter().filter(|f| (f.info().sniff)(&p)).collect()
}

/// The format of a file from its first bytes, by content only (see [`sniff_all`]); when
/// several signatures match, the most specific one.
pub fn sniff(prefix: &[u8]) -> Option<Format> {
    sniff_all(prefix).first().copied()
}

/// Like [`sniff`], but when several content signatures match, the one the extension names
/// wins (a CSV whose second byte happens to be `P` is not a C3D).
pub fn sniff_path(path: &Path, prefix: &[u8]) -> Option<Format> {
    let all = sniff_all(prefix);
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
    if let Some(ext) = ext
        && let Some(f) = all.iter().find(|f| f.extensions().contains(&ext.as_str()))
    {
        return Some(*f);
    }
    all.first().copied()
}

/// Loads any supported capture file with default options.
pub fn load(path: &Path) -> Result<(Format, Take), IoError> {
    load_with(path, &LoadOptions::default())
}

/// Sniffs the format from the first [`SNIFF_BYTES`] and loads the file with it. Only a regular
/// file within [`input::CAPTURE`]'s limit is read ([`Input::open`]).
pub fn load_with(path: &Path, opts: &LoadOptions) -> Result<(Format, Take), IoError> {
    // a pipe, a device or a file above the limit is refused here, before a byte is read
    let prefix = Input::open(path, input::CAPTURE)?.head(SNIFF_BYTES)?;
    if prefix.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(IoError::Empty { path: path.to_path_buf() });
    }
    let format =
        sniff_path(path, &prefix).ok_or_else(|| IoError::UnknownFormat { path: path.to_path_buf() })?;
    let take = load_as(path, format, opts)?;
    Ok((format, take))
}

/// Loads a file as the given format (no sniffing), its unit decided from the data unless
/// `opts.units` gives it ([`units::settle`]).
pub fn load_as(path: &Path, format: Format, opts: &LoadOptions) -> Result<Take, IoError> {
    let take = (format.info().load)(path, opts)?;
    Ok(units::settle(take, format, opts.units)?)
}

/// Reads a whole text file, parses it with `parse`, and validates it into a [`Take`].
pub(crate) fn load_text(
    path: &Path,
    format: Format,
    parse: impl FnOnce(&[u8]) -> Result<RawTake, text::TextError>,
) -> Result<Take, IoError> {
    let bytes = read_input(path, input::CAPTURE)?;
    let mut raw = parse(&bytes).map_err(|cause| IoError::Text { format, cause, path: path.to_path_buf() })?;
    raw.source = Some(path.to_path_buf());
    Ok(Take::from_raw(raw)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_format_is_registered_under_its_own_variant() {
        for f in Format::ALL {
            assert_eq!(f.info().format, f, "{} registered under another variant", f.id());
            assert_eq!(serde_json::to_value(f).unwrap(), serde_json::Value::String(f.id().into()));
            assert!(!f.extensions().is_empty() && !f.label().is_empty());
        }
    }

    #[test]
    fn sniffs_each_signature() {
        assert_eq!(sniff(b"PathFileType\t4\t(X/Y/Z)\tx.trc\n"), Some(Format::Trc));
        assert_eq!(sniff(b"NO_OF_FRAMES\t6000\r\n"), Some(Format::QualisysTsv));
        assert_eq!(sniff(b"Format Version,1.23,Take Name,x\n"), Some(Format::MotiveCsv));
        assert_eq!(sniff(b"a-X,a-Y,a-Z\n1,2,3\n"), Some(Format::PlainCsv));
        assert_eq!(sniff(b"  \n HIERARCHY\nROOT Hips\n"), Some(Format::Bvh));
        assert_eq!(sniff(&[0x02, 0x50, 0, 0]), Some(Format::C3d));
        assert_eq!(sniff(b"hello,world\n"), None);
        assert_eq!(sniff(b""), None);
        // a prefix that ends inside a UTF-8 character still sniffs
        let mut cut = "é-X,é-Y,é-Z\nè".as_bytes().to_vec();
        cut.pop();
        assert_eq!(sniff(&cut), Some(Format::PlainCsv));
    }

    #[test]
    fn utf16_files_sniff_and_load() {
        let utf16 = |s: &str| -> Vec<u8> {
            [0xFF, 0xFE].into_iter().chain(s.encode_utf16().flat_map(u16::to_le_bytes)).collect()
        };
        let trc = "PathFileType\t4\t(X/Y/Z)\tx.trc\r\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\r\n\
                   50\t50\t1\t1\tm\r\nFrame#\tTime\tA\t\t\r\n\t\tX1\tY1\tZ1\r\n1\t0\t1\t2\t3\r\n";
        assert_eq!(sniff(&utf16(trc)), Some(Format::Trc));
        assert_eq!(sniff(&utf16("HIERARCHY\nROOT a\n")), Some(Format::Bvh));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.trc");
        std::fs::write(&p, utf16(trc)).unwrap();
        let (f, t) = load(&p).unwrap();
        assert_eq!((f, t.markers.as_slice()), (Format::Trc, ["A".to_string()].as_slice()));
        assert_eq!(t.get(0, 0), Some(glam::Vec3::new(1000.0, 2000.0, 3000.0)));
        let b = dir.path().join("x.bvh");
        let bvh = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xposition\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n2\n";
        std::fs::write(&b, utf16(bvh)).unwrap();
        let (f, t) = load(&b).unwrap();
        assert_eq!((f, t.n_frames()), (Format::Bvh, 1));
    }

    #[test]
    fn extension_breaks_ties_only() {
        // second byte 'P': the C3D signature also matches
        let csv = b"AP-X,AP-Y,AP-Z\n1,2,3\n";
        assert_eq!(sniff_all(csv), vec![Format::PlainCsv, Format::C3d]);
        assert_eq!(sniff_path(Path::new("x.c3d"), csv), Some(Format::C3d));
        assert_eq!(sniff_path(Path::new("x.csv"), csv), Some(Format::PlainCsv));
        // the extension never overrides content that matches one format only
        assert_eq!(sniff_path(Path::new("x.c3d"), b"PathFileType\t4\n"), Some(Format::Trc));
        assert_eq!(sniff_path(Path::new("x.trc"), b"nothing"), None);
    }

    #[test]
    fn unknown_format_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("notes.txt");
        std::fs::write(&p, "just some notes\n").unwrap();
        let e = load(&p).unwrap_err();
        assert!(matches!(e, IoError::UnknownFormat { .. }));
        assert!(e.to_string().ends_with("notes.txt"), "{e}");
    }

    #[test]
    fn an_empty_file_is_called_empty() {
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes) in [("a.trc", &b""[..]), ("b.csv", b" \r\n\n")] {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            let e = load(&p).unwrap_err();
            assert!(matches!(e, IoError::Empty { .. }), "{e}");
            assert!(e.to_string().starts_with("the file is empty: ") && e.to_string().ends_with(name), "{e}");
        }
    }

    #[test]
    fn unreadable_paths_are_named_last() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.trc");
        for p in [missing.as_path(), dir.path()] {
            let e = load(p).unwrap_err();
            assert!(matches!(e, IoError::Input(_)), "{e}");
            assert!(e.to_string().ends_with(&p.display().to_string()), "{e}");
        }
        let e = write_atomic(&dir.path().join("no-dir").join("a.trc"), b"x").unwrap_err().to_string();
        assert!(e.starts_with("cannot write: ") && e.ends_with("a.trc"), "{e}");
    }
}
