//! C3D motion-capture files: a purpose-written, streaming, never-panicking reader for all six
//! encodings (Intel / DEC / SGI processor × integer / float storage) and a float writer.
//!
//! # Why not the `c3dio` crate
//!
//! `c3dio` 0.8 reads the c3d.org samples, but cargo-fuzz finds a panic in its `from_bytes`
//! within seconds (a subtraction overflow), it rejects vendor files that lack optional
//! parameters (`POINT:UNITS`), it reads the whole file into memory, and it keeps analog data and
//! every parameter we do not need. The project needs the opposite on all four counts: corrupt
//! input must give one error naming a byte offset, vendor quirks must be tolerated, a 1 GB file
//! must stream straight into the take's vectors, and only points are needed. The format is
//! small (a 512-byte header, a parameter section, fixed-size frames), so this module is a
//! reader of a few hundred lines whose every index is checked; `proptest` feeds it arbitrary
//! and mutated files.
//!
//! # What is read
//!
//! * **Processor** from byte 4 of the parameter section: 84 Intel (little-endian IEEE),
//!   85 DEC (little-endian integers, VAX F-floats: swap the two 16-bit words, reinterpret as
//!   IEEE and divide by 4), 86 SGI/MIPS (big-endian IEEE).
//! * **Storage** from the sign of `POINT:SCALE` (header words 7-8 when the parameter is
//!   absent): negative = float (coordinates stored already scaled), positive = int16 times the
//!   scale.
//! * **Frames**: the header's first/last frame. When the header's last frame is saturated
//!   (65535, long captures) or inconsistent, or `TRIAL:ACTUAL_END_FIELD` (32-bit) is beyond
//!   65535 (a header that wrapped), `TRIAL:ACTUAL_START_FIELD`/`ACTUAL_END_FIELD` are used,
//!   else as many whole frames as the file holds. `POINT:FRAMES` is not
//!   trusted (Phoenix files store 515 for 514 frames). A file holding fewer frames than it
//!   declares is an error ([`C3dError::Truncated`]), never a short take.
//! * **Layout**: header word 2 (points) and word 3 (analog values per frame, skipped); the data
//!   starts at header word 9 (block number), or `POINT:DATA_START` when the header's is unusable
//!   (Phoenix files store `POINT:DATA_START = 0`).
//! * **Frame stride** (points × 4 words + analog values): the standard's count of analog values
//!   is header word 3, but some vendors store the channel count there while every frame holds
//!   `ANALOG:USED × ANALOG:RATE / POINT:RATE` samples (16 × 7); read with the header's stride,
//!   every frame after the first is analog samples. So the parameters' count is the
//!   alternative (`USED × ceil(ratio)` when the ratio is not an integer, 1000 / 60 Hz: 17 samples
//!   cover a frame; ezc3d's truncation to 16 misreads such files), and when the two differ the
//!   file's size decides: the layout whose declared frames end in the file's last 512-byte block
//!   is used, the header's when both do; neither is [`C3dError::FrameStride`], naming both
//!   strides and the bytes each needs. Without a declared frame count the header's is used.
//! * **Names**: `POINT:LABELS`, `LABELS2`, `LABELS3`... concatenated (each holds at most 255);
//!   trailing blanks are padding. A blank or absent label becomes `M001`, `M002`... (1-based
//!   point index). A repeated label is made unique (`LANK`, `LANK#2`, `LANK#3`), every point
//!   kept, with a note naming them ([`Take::notes`]): two subjects in one capture, or points
//!   left unlabelled under one name, repeat labels.
//! * **Analog only**: a file of no points but analog channels is [`C3dError::AnalogOnly`].
//! * **Rate** `POINT:RATE` (else header), **units** `POINT:UNITS` via [`Units::parse`] (absent
//!   or blank = mm; an unknown unit is an error, not a guess).
//! * **Up axis** from `POINT:Y_SCREEN` (the axis pointing up on screen): `+X`/`+Y`/`+Z` map to
//!   [`UpAxis::X`]/`Y`/`Z`; absent = Z. [`UpAxis`] has no negative axes, so `-X`/`-Y`/`-Z` map
//!   to the same axis (nearest expressible; such a take comes out upside down). `X_SCREEN` only
//!   fixes the horizontal heading, which the project does not use. Files can lie: c3d.org's
//!   Phoenix `golfswing.c3d` says `+Z` but its data is X-up; the reader follows the file (no
//!   guessing from data) and [`load_raw`] lets a caller override `up` before [`Take::from_raw`].
//! * **Missing**: a sample is missing exactly when its residual word is negative (for int16
//!   storage the sign of the word; for float storage a negative or NaN value). The C3D
//!   specification (c3d.org) defines only this; `(0, 0, 0)` with a non-negative residual is a
//!   valid point at the origin and stays present (some old software wrote zeros for gaps, but
//!   that is a convention the standard does not make).
//! * **Corrupt parameter sections** are read up to the first bad entry (a non-printable name,
//!   an entry pointing backwards or past the section) and the rest is ignored; the file then
//!   loads if `POINT:LABELS` and `POINT:UNITS` (which have no fallback) were read before the
//!   damage (c3d.org sample 18), else the error lists each problem with its byte offset.
//!   `POINT:Y_SCREEN` lost in the damage reads as the default, Z-up.
//!
//! # What is written
//!
//! [`to_bytes`]/[`write()`]: Intel float storage, `POINT:SCALE = -1`, millimetres, the
//! project's Y-up positions unchanged with `POINT:X_SCREEN = +X`, `Y_SCREEN = +Y`, so reading it
//! back is bit-exact (positions, mask, names). Missing samples are `(0, 0, 0)` with residual -1;
//! present ones have residual 0. No analog data (the test-only `testkit` module writes some, laid
//! out either way, for the frame-stride tests). Frame counts above 65535 go to
//! `TRIAL:ACTUAL_*_FIELD`; the header's frame words saturate. The rate is stored as f32.

mod params;
mod write;

use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

pub use write::{to_bytes, write};

/// Test-only writers (feature `testkit`): every encoding, and analog samples in each frame laid
/// out as the standard says or as vendors do, so the reader's frame stride can be tested.
#[cfg(any(test, feature = "testkit"))]
pub mod testkit {
    pub use super::write::{Enc, TestAnalog, to_bytes_as};
}

use crate::io::IoError;
use crate::take::{RawTake, Take, Units, UpAxis};
use crate::work::Work;
use params::Params;

/// One problem in a parameter section, at a byte offset from the start of the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamProblem {
    pub offset: u64,
    pub message: String,
}

impl std::fmt::Display for ParamProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (byte {})", self.message, self.offset)
    }
}

/// Errors of the C3D reader and writer. Offsets are bytes from the start of the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum C3dError {
    #[error("not a C3D file: byte 2 is 0x{byte:02x}, not 0x50")]
    NotC3d { byte: u8 },
    #[error("file is cut short at byte {offset}: the {what} reaches to byte {needed}")]
    Truncated { what: &'static str, offset: u64, needed: u64 },
    #[error("unsupported processor type {byte} at byte {offset} (84 Intel, 85 DEC, 86 SGI)")]
    UnsupportedProcessor { byte: u8, offset: u64 },
    #[error("bad header: {message} (byte {offset})")]
    BadHeader { offset: u64, message: String },
    #[error("bad parameter section: {}", join(problems))]
    BadParameters { problems: Vec<ParamProblem> },
    #[error(
        "frame size unclear: header word 3 ({header_values} analog values a frame) makes \
         {header_stride}-byte frames ending at byte {header_end}, ANALOG:USED x ANALOG:RATE / \
         POINT:RATE ({param_values} values) makes {param_stride}-byte frames ending at byte \
         {param_end}; the file has {file_len} bytes ({frames} frames from byte {data_offset}) and \
         fits neither"
    )]
    FrameStride {
        data_offset: u64,
        frames: u64,
        header_values: u64,
        header_stride: u64,
        header_end: u64,
        param_values: u64,
        param_stride: u64,
        param_end: u64,
        file_len: u64,
    },
    #[error("unknown POINT:UNITS {units:?} (byte {offset})")]
    UnknownUnits { units: String, offset: u64 },
    #[error("cannot write marker {index} name {name:?}: {reason}")]
    BadName { index: usize, name: String, reason: &'static str },
    #[error("cannot write: {what} is {value}, C3D allows at most {max}")]
    TooLarge { what: &'static str, value: u64, max: u64 },
    #[error("cannot write: the frame rate {rate_hz} Hz does not fit the file's f32")]
    RateTooLarge { rate_hz: f64 },
    #[error("no marker data (analog only)")]
    AnalogOnly,
    #[error("cancelled")]
    Cancelled,
}

fn join(p: &[ParamProblem]) -> String {
    p.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; ")
}

/// Byte order and float format of a file, from byte 4 of its parameter section.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Processor {
    Intel,
    Dec,
    Sgi,
}

impl Processor {
    pub fn from_byte(b: u8) -> Option<Processor> {
        match b {
            84 => Some(Processor::Intel),
            85 => Some(Processor::Dec),
            86 => Some(Processor::Sgi),
            _ => None,
        }
    }

    #[inline]
    fn i16(self, b: [u8; 2]) -> i16 {
        match self {
            Processor::Sgi => i16::from_be_bytes(b),
            _ => i16::from_le_bytes(b),
        }
    }

    #[inline]
    fn u16(self, b: [u8; 2]) -> u16 {
        self.i16(b) as u16
    }

    #[inline]
    fn f32(self, b: [u8; 4]) -> f32 {
        match self {
            Processor::Intel => f32::from_le_bytes(b),
            Processor::Sgi => f32::from_be_bytes(b),
            Processor::Dec => dec_f32(b),
        }
    }
}

/// A DEC VAX F-float in file byte order as an IEEE f32: swap the 16-bit words, reinterpret,
/// divide by 4 (exactly, by lowering the exponent). VAX exponent 0 is zero.
#[inline]
pub fn dec_f32(b: [u8; 4]) -> f32 {
    let bits = u32::from_le_bytes([b[2], b[3], b[0], b[1]]);
    let exp = (bits >> 23) & 0xff;
    match exp {
        0 => 0.0,
        1 | 2 => f32::from_bits(bits) / 4.0,
        _ => f32::from_bits(bits - (2 << 23)),
    }
}

/// C3D in the format registry.
pub static FORMAT: super::FormatInfo = super::FormatInfo {
    format: super::Format::C3d,
    id: "c3d",
    label: "C3D",
    extensions: &["c3d"],
    sniff: |p| looks_like(p.bytes),
    load: |path, _| load(path),
};

/// Content sniffing: the first byte points at the parameter section (block 2 or later) and the
/// second is 0x50. When the prefix reaches the parameter section, its processor byte must be
/// 84, 85 or 86 as well.
pub fn looks_like(prefix: &[u8]) -> bool {
    if prefix.len() < 2 || prefix[1] != 0x50 || prefix[0] < 2 {
        return false;
    }
    let proc_at = (prefix[0] as usize - 1) * 512 + 3;
    prefix.len() <= proc_at || Processor::from_byte(prefix[proc_at]).is_some()
}

/// Everything about a file needed to decode its frames.
#[derive(Debug, Clone)]
struct Meta {
    proc: Processor,
    float: bool,
    /// Multiplier for int16 coordinates (|POINT:SCALE|).
    scale: f32,
    points: usize,
    frames: usize,
    frame_bytes: usize,
    data_offset: u64,
    first_frame: i64,
    rate_hz: f64,
    units: Units,
    up: UpAxis,
    labels: Vec<String>,
    /// What the reader changed to read the file (repeated labels made unique).
    notes: Vec<String>,
}

fn truncated(what: &'static str, len: u64, needed: u64) -> C3dError {
    C3dError::Truncated { what, offset: len, needed }
}

/// Start of the parameter section (from header byte 1), checking the magic byte.
fn param_start(head: &[u8], file_len: u64) -> Result<usize, C3dError> {
    if head.len() < 2 {
        return Err(truncated("header", file_len, 512));
    }
    if head[1] != 0x50 {
        return Err(C3dError::NotC3d { byte: head[1] });
    }
    if head[0] < 2 {
        return Err(C3dError::BadHeader {
            offset: 0,
            message: format!("parameter section pointer is block {}", head[0]),
        });
    }
    Ok((head[0] as usize - 1) * 512)
}

/// The bytes `[0, end)` the header and parameter section occupy; `head` must reach at least
/// 4 bytes into the parameter section.
fn meta_extent(head: &[u8], file_len: u64) -> Result<(usize, usize, Processor), C3dError> {
    let ps = param_start(head, file_len)?;
    if head.len() < 512 {
        return Err(truncated("header", file_len, 512));
    }
    if head.len() < ps + 4 {
        return Err(truncated("parameter section", file_len, ps as u64 + 4));
    }
    let byte = head[ps + 3];
    let proc =
        Processor::from_byte(byte).ok_or(C3dError::UnsupportedProcessor { byte, offset: ps as u64 + 3 })?;
    let blocks = head[ps + 2] as usize;
    let data_start = proc.u16([head[16], head[17]]) as usize;
    let declared = ps + blocks * 512;
    // Some writers understate the block count: read up to the data when it starts later.
    let data = if data_start >= 2 { (data_start - 1) * 512 } else { 0 };
    let end = declared.max(data.min(ps + 255 * 512)).min(file_len as usize);
    Ok((ps, end.max(ps + 4), proc))
}

/// Parses the header and the parameter section; `prefix` must hold `[0, meta_extent)`.
fn parse_meta(prefix: &[u8], file_len: u64) -> Result<Meta, C3dError> {
    let (ps, end, proc) = meta_extent(prefix, file_len)?;
    if prefix.len() < end {
        return Err(truncated("parameter section", file_len, end as u64));
    }
    let w = |i: usize| proc.u16([prefix[2 * i], prefix[2 * i + 1]]);
    let f = |i: usize| proc.f32([prefix[2 * i], prefix[2 * i + 1], prefix[2 * i + 2], prefix[2 * i + 3]]);
    let points = w(1) as usize;
    let analog_words = w(2) as usize;
    let (hdr_first, hdr_last) = (w(3), w(4));
    let hdr_scale = f(6);
    let hdr_data_start = w(8) as usize;
    let hdr_rate = f(10);

    let params = Params::parse(prefix, ps, end, proc);
    let num = |g: &str, n: &str| params.numbers(prefix, proc, g, n);
    let first_num = |g: &str, n: &str| num(g, n).and_then(|v| v.first().copied());
    // a force plate's or an EMG's file: nothing to reconstruct from, and no invalid take either
    if points == 0 && (analog_words > 0 || first_num("ANALOG", "USED").is_some_and(|u| u > 0.0)) {
        return Err(C3dError::AnalogOnly);
    }

    // Storage and scale.
    let scale = match first_num("POINT", "SCALE") {
        Some(s) if s.is_finite() && s != 0.0 => s as f32,
        _ => hdr_scale,
    };
    if !scale.is_finite() || scale == 0.0 {
        return Err(C3dError::BadHeader { offset: 12, message: format!("point scale factor is {scale}") });
    }
    let float = scale < 0.0;
    let word = if float { 4 } else { 2 };

    // Where the frames start.
    let block = if hdr_data_start > head_block(prefix) {
        hdr_data_start
    } else {
        match params.words(prefix, proc, "POINT", "DATA_START").and_then(|v| v.first().copied()) {
            Some(b) if b as usize > head_block(prefix) => b as usize,
            _ => {
                return Err(C3dError::BadHeader {
                    offset: 16,
                    message: format!("data start block {hdr_data_start} is not after the parameters"),
                });
            }
        }
    };
    let data_offset = (block as u64 - 1) * 512;

    let rate_hz = match first_num("POINT", "RATE") {
        Some(r) if r.is_finite() && r > 0.0 => r,
        _ => hdr_rate as f64,
    };

    // How many frames the header or TRIAL declare (`None`: as many as the file holds).
    let trial = |n: &str| {
        params
            .words(prefix, proc, "TRIAL", n)
            .filter(|v| v.len() >= 2)
            .map(|v| v[0] as u64 | (v[1] as u64) << 16)
    };
    let (t_start, t_end) = (trial("ACTUAL_START_FIELD"), trial("ACTUAL_END_FIELD"));
    let header_ok = hdr_last >= hdr_first && hdr_last < u16::MAX;
    let trial_long = matches!((t_start, t_end), (Some(s), Some(e)) if e >= s && e > u16::MAX as u64);
    let (first_frame, declared) = if header_ok && !trial_long {
        (hdr_first as i64, Some((hdr_last - hdr_first) as u64 + 1))
    } else if let (Some(s), Some(e)) = (t_start, t_end)
        && e >= s
    {
        (s as i64, Some(e - s + 1))
    } else {
        (hdr_first as i64, None)
    };

    let analog = AnalogCounts {
        header: analog_words as u64,
        params: param_analog_values(
            params.words(prefix, proc, "ANALOG", "USED").and_then(|v| v.first().copied()),
            first_num("ANALOG", "RATE"),
            rate_hz,
        ),
    };
    let frame_bytes = frame_stride(points as u64, word as u64, analog, data_offset, declared, file_len)?;

    let available =
        if frame_bytes == 0 { u64::MAX } else { file_len.saturating_sub(data_offset) / frame_bytes as u64 };
    let frames = match declared {
        Some(n) => n,
        None if frame_bytes > 0 => available,
        None => 0,
    };
    if frames > available {
        let needed = data_offset.saturating_add(frames.saturating_mul(frame_bytes as u64));
        return Err(truncated("frame data", file_len, needed));
    }
    let frames = frames as usize;

    let units = match params.strings(prefix, "POINT", "UNITS").and_then(|v| v.into_iter().next()) {
        None => Units::Mm,
        Some(u) if u.trim().is_empty() => Units::Mm,
        Some(u) => Units::parse(&u).ok_or_else(|| C3dError::UnknownUnits {
            units: u.trim().to_string(),
            offset: params.get("POINT", "UNITS").map_or(0, |p| p.offset as u64),
        })?,
    };

    let up = match params.strings(prefix, "POINT", "Y_SCREEN").and_then(|v| v.into_iter().next()) {
        Some(s) => match s.trim().trim_start_matches(['+', '-']).to_ascii_uppercase().as_str() {
            "X" => UpAxis::X,
            "Y" => UpAxis::Y,
            _ => UpAxis::Z,
        },
        None => UpAxis::Z,
    };

    let mut labels: Vec<String> = Vec::with_capacity(points);
    let mut found_labels = false;
    for k in 1.. {
        let name = if k == 1 { "LABELS".to_string() } else { format!("LABELS{k}") };
        match params.strings(prefix, "POINT", &name) {
            Some(v) => {
                found_labels = true;
                labels.extend(v);
            }
            None => break,
        }
        if labels.len() >= points {
            break;
        }
    }
    // A damaged section may have lost parameters that have no fallback: names and units
    // (scale and rate fall back on the header). Then the damage is the error.
    if points > 0 && !params.problems.is_empty() {
        let mut problems = params.problems.clone();
        for (found, name) in [(found_labels, "LABELS"), (params.get("POINT", "UNITS").is_some(), "UNITS")] {
            if !found {
                problems.push(ParamProblem { offset: ps as u64, message: format!("POINT:{name} not found") });
            }
        }
        if problems.len() > params.problems.len() {
            return Err(C3dError::BadParameters { problems });
        }
    }
    labels.truncate(points);
    labels.resize(points, String::new());
    for (i, l) in labels.iter_mut().enumerate() {
        if l.trim().is_empty() {
            *l = format!("M{:03}", i + 1);
        }
    }
    let notes = unique_labels(&mut labels).into_iter().collect();

    Ok(Meta {
        proc,
        float,
        scale: scale.abs(),
        points,
        frames,
        frame_bytes,
        data_offset,
        first_frame,
        rate_hz,
        units,
        up,
        labels,
        notes,
    })
}

/// Makes repeated labels unique, keeping every point: the second `LANK` becomes `LANK#2`, the
/// third `LANK#3` (a number already taken by another label is skipped). Two subjects in one
/// capture, or points left unlabelled under one name, repeat labels; each point is still a
/// marker of its own. Returns the note naming what was renamed.
fn unique_labels(labels: &mut [String]) -> Option<String> {
    let mut count: std::collections::HashMap<String, usize> = Default::default();
    for l in labels.iter() {
        *count.entry(l.clone()).or_default() += 1;
    }
    let mut repeated: Vec<(String, usize)> =
        count.iter().filter(|(_, c)| **c > 1).map(|(l, c)| (l.clone(), *c)).collect();
    if repeated.is_empty() {
        return None;
    }
    let mut taken: std::collections::HashSet<String> = count.into_keys().collect();
    let mut seen: std::collections::HashMap<String, usize> = Default::default();
    let mut renamed: std::collections::HashMap<String, Vec<String>> = Default::default();
    for l in labels.iter_mut() {
        let k = seen.entry(l.clone()).or_default();
        *k += 1;
        if *k == 1 {
            continue;
        }
        let base = l.clone();
        let mut name = format!("{base}#{k}");
        while taken.contains(&name) {
            *k += 1;
            name = format!("{base}#{k}");
        }
        taken.insert(name.clone());
        renamed.entry(base).or_default().push(name.clone());
        *l = name;
    }
    // in the order the labels first appear
    repeated.sort_by_key(|(l, _)| labels.iter().position(|x| x == l));
    let list: Vec<String> =
        repeated.iter().map(|(l, c)| format!("{l} {c} times (now {l}, {})", renamed[l].join(", "))).collect();
    Some(format!("repeated point labels made unique: {}", list.join("; ")))
}

/// Analog values stored after each frame's points, as the two sources of a file state them.
#[derive(Debug, Clone, Copy)]
struct AnalogCounts {
    /// Header word 3: all analog samples of a frame, says the standard (channels × samples).
    header: u64,
    /// `ANALOG:USED` × samples a frame from `ANALOG:RATE / POINT:RATE`, when both are present.
    params: Option<u64>,
}

/// `ANALOG:USED` × samples a frame. An integer rate ratio gives the count; a ratio that is not
/// one (1000 / 60 Hz) gives no whole count, so the samples that cover a frame, `ceil`, are the
/// only alternative to the header's count (never `floor`: ezc3d truncates 16.7 to 16 and
/// misreads files that store 17).
fn param_analog_values(used: Option<u16>, analog_rate: Option<f64>, point_rate: f64) -> Option<u64> {
    let (used, analog_rate) = (used?, analog_rate?);
    let ratio = analog_rate / point_rate;
    // f32 rates: 59.94 × 10 stored as f32 is an integer ratio to within 1e-5.
    let near = ratio.round();
    if !ratio.is_finite() || near < 1.0 || ratio > u16::MAX as f64 {
        return None;
    }
    let per_frame = if (ratio - near).abs() < 1e-3 { near } else { ratio.ceil() };
    Some(used as u64 * per_frame as u64)
}

/// Bytes from the end of a file's frames to the end of the file that still count as the file
/// holding exactly those frames: writers pad the data to a whole 512-byte block.
const BLOCK_SLACK: u64 = 512;

/// The frame stride in bytes: the points (4 words each) and the analog values of one frame.
///
/// When the header and the parameters agree on the analog count (or the parameters are silent)
/// that is the count, as before. When they disagree, the file's size decides: a layout fits
/// when the declared frames end inside the file's last block (`0..BLOCK_SLACK` bytes after them).
/// The header's is taken when it fits (the standard's word; for a ratio that is not an integer
/// the parameters give no exact count), else the parameters' (vendors that store the channel
/// count in word 3);
/// when neither fits the file is refused ([`C3dError::FrameStride`]) rather than read with a
/// stride that turns every frame after the first into analog samples. Without a declared frame
/// count the size cannot decide, and the header's count is used.
fn frame_stride(
    points: u64,
    word: u64,
    analog: AnalogCounts,
    data_offset: u64,
    declared: Option<u64>,
    file_len: u64,
) -> Result<usize, C3dError> {
    let stride = |values: u64| (points * 4 + values) * word;
    let header_stride = stride(analog.header);
    let (Some(param_values), Some(frames)) = (analog.params.filter(|&v| v != analog.header), declared) else {
        return Ok(header_stride as usize);
    };
    let param_stride = stride(param_values);
    let end = |stride: u64| data_offset.saturating_add(frames.saturating_mul(stride));
    let fits = |end: u64| end <= file_len && file_len - end < BLOCK_SLACK;
    let (header_end, param_end) = (end(header_stride), end(param_stride));
    if fits(header_end) {
        Ok(header_stride as usize)
    } else if fits(param_end) {
        Ok(param_stride as usize)
    } else {
        Err(C3dError::FrameStride {
            data_offset,
            frames,
            header_values: analog.header,
            header_stride,
            header_end,
            param_values,
            param_stride,
            param_end,
            file_len,
        })
    }
}

/// Block number of the parameter section (header byte 1).
fn head_block(prefix: &[u8]) -> usize {
    prefix[0] as usize
}

/// Decoding of one point (four words) for one encoding; monomorphised in the frame loop.
trait PointCodec {
    const POINT_BYTES: usize;
    fn point(b: &[u8], scale: f32) -> ([f32; 3], bool);
}

macro_rules! int_codec {
    ($name:ident, $from:ident) => {
        struct $name;
        impl PointCodec for $name {
            const POINT_BYTES: usize = 8;
            #[inline(always)]
            fn point(b: &[u8], scale: f32) -> ([f32; 3], bool) {
                let v = |i: usize| i16::$from([b[2 * i], b[2 * i + 1]]);
                ([v(0) as f32 * scale, v(1) as f32 * scale, v(2) as f32 * scale], v(3) >= 0)
            }
        }
    };
}
int_codec!(IntLe, from_le_bytes);
int_codec!(IntBe, from_be_bytes);

macro_rules! float_codec {
    ($name:ident, $f:expr) => {
        struct $name;
        impl PointCodec for $name {
            const POINT_BYTES: usize = 16;
            #[inline(always)]
            fn point(b: &[u8], _scale: f32) -> ([f32; 3], bool) {
                let v = |i: usize| $f([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]]);
                let r = v(3);
                ([v(0), v(1), v(2)], r >= 0.0)
            }
        }
    };
}
float_codec!(FloatLe, f32::from_le_bytes);
float_codec!(FloatBe, f32::from_be_bytes);
float_codec!(FloatDec, dec_f32);

fn decode_with<C: PointCodec>(chunk: &[u8], m: &Meta, pos: &mut Vec<[f32; 3]>, present: &mut Vec<bool>) {
    let point_bytes = m.points * C::POINT_BYTES;
    for frame in chunk.chunks_exact(m.frame_bytes) {
        // Two passes over the frame (in cache): `extend` over exact-size iterators writes
        // without per-sample capacity checks.
        let points = frame[..point_bytes].chunks_exact(C::POINT_BYTES);
        pos.extend(points.clone().map(|p| C::point(p, m.scale).0));
        present.extend(points.map(|p| C::point(p, m.scale).1));
    }
}

/// Decodes whole frames (`chunk.len()` a multiple of `frame_bytes`), skipping analog words.
fn decode_frames(chunk: &[u8], m: &Meta, pos: &mut Vec<[f32; 3]>, present: &mut Vec<bool>) {
    if m.frame_bytes == 0 || m.points == 0 {
        return;
    }
    match (m.proc, m.float) {
        (Processor::Intel | Processor::Dec, false) => decode_with::<IntLe>(chunk, m, pos, present),
        (Processor::Sgi, false) => decode_with::<IntBe>(chunk, m, pos, present),
        (Processor::Intel, true) => decode_with::<FloatLe>(chunk, m, pos, present),
        (Processor::Sgi, true) => decode_with::<FloatBe>(chunk, m, pos, present),
        (Processor::Dec, true) => decode_with::<FloatDec>(chunk, m, pos, present),
    }
}

fn raw_take(m: Meta, pos: Vec<[f32; 3]>, present: Vec<bool>) -> (RawTake, Vec<String>) {
    let notes = m.notes;
    let raw = RawTake {
        format: "c3d",
        markers: m.labels,
        rate_hz: m.rate_hz,
        first_frame: m.first_frame,
        units: m.units,
        up: m.up,
        pos,
        present,
        source: None,
    };
    (raw, notes)
}

/// Parses a whole C3D file held in memory into its raw form (file units and axes).
pub fn from_bytes(bytes: &[u8]) -> Result<RawTake, C3dError> {
    let m = parse_meta(bytes, bytes.len() as u64)?;
    let n = m.frames * m.points;
    let (mut pos, mut present) = (Vec::with_capacity(n), Vec::with_capacity(n));
    if m.frames > 0 && m.frame_bytes > 0 {
        // `parse_meta` checked that the declared frames lie inside the file.
        let start = m.data_offset as usize;
        let data = &bytes[start..start + m.frames * m.frame_bytes];
        decode_frames(data, &m, &mut pos, &mut present);
    }
    Ok(raw_take(m, pos, present).0)
}

/// Loads a C3D file into a validated [`Take`] (mm, Y-up), streaming frames from disk.
pub fn load(path: &Path) -> Result<Take, IoError> {
    load_with(path, Work::none())
}

/// [`load`] with cancellation (checked between chunks) and progress.
pub fn load_with(path: &Path, work: Work<'_>) -> Result<Take, IoError> {
    let (raw, notes) = load_noted(path, work)?;
    let mut take = Take::from_raw(raw)?;
    take.notes = notes;
    Ok(take)
}

/// Streams a file into its raw form (file units and axes, `source` set), for callers that
/// must override what the file claims (e.g. `golfswing.c3d` says Z-up but is X-up) before
/// [`Take::from_raw`].
pub fn load_raw(path: &Path, work: Work<'_>) -> Result<RawTake, IoError> {
    Ok(load_noted(path, work)?.0)
}

/// [`load_raw`] with the reader's notes ([`Take::notes`]).
fn load_noted(path: &Path, work: Work<'_>) -> Result<(RawTake, Vec<String>), IoError> {
    let (mut raw, notes) = read_raw(path, work).map_err(|e| match e {
        LoadError::Io(cause) => IoError::Read { path: path.to_path_buf(), cause },
        LoadError::C3d(cause) => IoError::C3d { cause, path: path.to_path_buf() },
        LoadError::Input(e) => IoError::Input(e),
    })?;
    raw.source = Some(path.to_path_buf());
    Ok((raw, notes))
}

enum LoadError {
    Io(std::io::Error),
    C3d(C3dError),
    Input(crate::io::InputError),
}

impl From<crate::io::InputError> for LoadError {
    fn from(e: crate::io::InputError) -> Self {
        LoadError::Input(e)
    }
}

impl From<std::io::Error> for LoadError {
    fn from(e: std::io::Error) -> Self {
        LoadError::Io(e)
    }
}

impl From<C3dError> for LoadError {
    fn from(e: C3dError) -> Self {
        LoadError::C3d(e)
    }
}

/// Bytes read per chunk of frames.
const CHUNK_BYTES: usize = 1 << 20;

/// Reads `[buf.len(), upto)` of the file onto `buf`.
fn read_to(r: &mut impl Read, buf: &mut Vec<u8>, upto: usize) -> std::io::Result<()> {
    if upto > buf.len() {
        let have = buf.len();
        buf.resize(upto, 0);
        r.read_exact(&mut buf[have..])?;
    }
    Ok(())
}

/// Streams a file into a [`RawTake`]: header and parameters first, then fixed-size chunks of
/// frames decoded straight into vectors preallocated from the frame count.
fn read_raw(path: &Path, work: Work<'_>) -> Result<(RawTake, Vec<String>), LoadError> {
    let (file, len) = crate::io::Input::open(path, crate::io::input::CAPTURE)?.into_file()?;
    let mut r = BufReader::with_capacity(64 << 10, file);
    let mut head = Vec::new();
    read_to(&mut r, &mut head, len.min(512) as usize)?;
    let ps = param_start(&head, len)?;
    read_to(&mut r, &mut head, len.min(ps as u64 + 4) as usize)?;
    let (_, end, _) = meta_extent(&head, len)?;
    read_to(&mut r, &mut head, end)?;
    let m = parse_meta(&head, len)?;
    drop(head);

    let n = m.frames * m.points;
    let (mut pos, mut present) = (Vec::with_capacity(n), Vec::with_capacity(n));
    if m.frame_bytes > 0 && m.points > 0 && m.frames > 0 {
        r.seek(SeekFrom::Start(m.data_offset))?;
        let per_chunk = (CHUNK_BYTES / m.frame_bytes).max(1);
        let mut buf = vec![0u8; per_chunk * m.frame_bytes];
        let mut done = 0;
        while done < m.frames {
            work.check().map_err(|_| C3dError::Cancelled)?;
            let k = per_chunk.min(m.frames - done);
            let chunk = &mut buf[..k * m.frame_bytes];
            r.read_exact(chunk).map_err(|e| match e.kind() {
                std::io::ErrorKind::UnexpectedEof => LoadError::C3d(truncated(
                    "frame data",
                    len,
                    m.data_offset + (m.frames * m.frame_bytes) as u64,
                )),
                _ => LoadError::Io(e),
            })?;
            decode_frames(chunk, &m, &mut pos, &mut present);
            done += k;
            work.report(done as f32 / m.frames as f32);
        }
    }
    Ok(raw_take(m, pos, present))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dec_floats_convert() {
        // VAX 1.0: word0 = 0x4080 (exponent 129), word1 = 0, each word little-endian.
        assert_eq!(dec_f32([0x80, 0x40, 0, 0]), 1.0);
        assert_eq!(dec_f32([0x80, 0xc0, 0, 0]), -1.0);
        assert_eq!(dec_f32([0, 0, 0, 0]), 0.0);
        // 0.28 round trips through the VAX layout (IEEE bits * 4 = exponent + 2).
        let bits = 0.28f32.to_bits() + (2 << 23);
        let w0 = ((bits >> 16) as u16).to_le_bytes();
        let w1 = (bits as u16).to_le_bytes();
        assert_eq!(dec_f32([w0[0], w0[1], w1[0], w1[1]]), 0.28);
        // The largest VAX exponent is finite in IEEE after the division.
        assert!(dec_f32([0xff, 0x7f, 0xff, 0xff]).is_finite());
    }

    #[test]
    fn sniffs_magic_and_processor() {
        let mut b = vec![0u8; 1024];
        b[0] = 2;
        b[1] = 0x50;
        b[512 + 3] = 84;
        assert!(looks_like(&b));
        assert!(looks_like(&b[..2]));
        b[512 + 3] = 7;
        assert!(!looks_like(&b));
        assert!(!looks_like(b"PathFileType\t4"));
        assert!(!looks_like(b"\x01P"));
        assert!(!looks_like(b""));
    }

    #[test]
    fn rejects_short_and_foreign_input() {
        assert!(matches!(from_bytes(&[2, 0x50]), Err(C3dError::Truncated { .. })));
        assert!(matches!(from_bytes(b"HIERARCHY\nROOT"), Err(C3dError::NotC3d { byte: b'I' })));
    }

    fn small_file() -> Vec<u8> {
        let frames = vec![vec![Some(glam::Vec3::new(1.0, 2.0, 3.0)), None]; 3];
        let t = Take::from_mm(vec!["a".into(), "b".into()], 100.0, frames).unwrap();
        to_bytes(&t).unwrap()
    }

    fn find(hay: &[u8], needle: &[u8]) -> usize {
        hay.windows(needle.len()).position(|w| w == needle).unwrap()
    }

    #[test]
    fn data_start_past_the_end_is_an_error_or_empty_never_a_panic() {
        let mut b = small_file();
        b[16..18].copy_from_slice(&60000u16.to_le_bytes());
        assert!(matches!(from_bytes(&b), Err(C3dError::Truncated { .. })));
        // header last frame < first frame and no TRIAL fields: as many frames as the file holds
        b[8..10].copy_from_slice(&0u16.to_le_bytes());
        let at = find(&b, b"ACTUAL_START_FIELD");
        b[at] = b'X';
        let raw = from_bytes(&b).unwrap();
        assert!(raw.pos.is_empty());
    }

    #[test]
    fn a_wrapped_header_frame_count_defers_to_trial() {
        let frames = vec![vec![Some(glam::Vec3::ONE)]; 70_000];
        let t = Take::from_mm(vec!["a".into()], 100.0, frames).unwrap();
        let mut b = to_bytes(&t).unwrap();
        // a writer that stored the last frame modulo 65536
        b[8..10].copy_from_slice(&((70_000u32 % 65_536) as u16).to_le_bytes());
        assert_eq!(from_bytes(&b).unwrap().pos.len(), 70_000);
    }

    /// Every encoding the reader supports, made by the test-only side of the writer: the same
    /// take must come back from all six (floats bit-exact, int16 within half a quantum).
    #[test]
    fn all_six_encodings_decode_alike() {
        use write::{Enc, to_bytes_as};
        let names: Vec<String> = (0..5).map(|i| format!("m{i}")).collect();
        let frames: Vec<Vec<Option<glam::Vec3>>> = (0..40)
            .map(|f| {
                (0..5)
                    .map(|m| {
                        let t = (f * 5 + m) as f32;
                        ((f + m) % 7 != 0)
                            .then(|| glam::Vec3::new(t * 3.1 - 90.0, 1200.5 - t, t.sin() * 400.0))
                    })
                    .collect()
            })
            .collect();
        let t = Take::from_mm(names, 240.0, frames).unwrap();
        let scale = 0.1f32;
        let mut ints: Vec<Take> = Vec::new();
        for proc in [Processor::Intel, Processor::Dec, Processor::Sgi] {
            for int_scale in [None, Some(scale)] {
                let b = to_bytes_as(&t, Enc { proc, int_scale, test_analog: None }).unwrap();
                let raw = from_bytes(&b).unwrap_or_else(|e| panic!("{proc:?} {int_scale:?}: {e}"));
                assert_eq!(raw.rate_hz, 240.0, "{proc:?}");
                let back = Take::from_raw(raw).unwrap();
                assert_eq!(back.markers, t.markers);
                assert_eq!(back.present_mask(), t.present_mask(), "{proc:?} {int_scale:?}");
                for (p, q) in t.positions_mm().iter().zip(back.positions_mm()) {
                    match int_scale {
                        None => assert_eq!(p, q, "{proc:?} float"),
                        Some(s) => (0..3).for_each(|k| assert!((p[k] - q[k]).abs() <= s / 2.0 + 1e-3)),
                    }
                }
                if int_scale.is_some() {
                    ints.push(back);
                }
            }
        }
        assert!(ints.windows(2).all(|w| w[0].positions_mm() == w[1].positions_mm()));
    }

    proptest::proptest! {
        /// Mutated and truncated files of every encoding never panic the reader.
        #[test]
        fn mutated_encodings_never_panic(
            which in 0usize..12,
            edits in proptest::collection::vec((proptest::prelude::any::<proptest::sample::Index>(), proptest::prelude::any::<u8>()), 1..10),
            cut in proptest::prelude::any::<proptest::sample::Index>(),
        ) {
            use write::{Enc, to_bytes_as};
            let proc = [Processor::Intel, Processor::Dec, Processor::Sgi][which % 3];
            let int_scale = (which % 6 >= 3).then_some(0.5);
            // Half the files carry analog samples with the channel count in header word 3, so
            // mutations reach the frame-stride choice between header and parameters.
            let test_analog = (which >= 6).then_some(write::TestAnalog {
                channels: 3,
                rate_hz: 240.0,
                samples_per_frame: 4,
                header_word3: 3,
            });
            let frames = vec![vec![Some(glam::Vec3::new(1.0, -2.0, 300.0)), None, Some(glam::Vec3::ONE)]; 12];
            let names = vec!["a".into(), "b".into(), "c".into()];
            let t = Take::from_mm(names, 60.0, frames).unwrap();
            let mut b = to_bytes_as(&t, Enc { proc, int_scale, test_analog }).unwrap();
            for (i, v) in edits {
                let i = i.index(b.len());
                b[i] = v;
            }
            let _ = from_bytes(&b);
            let _ = from_bytes(&b[..cut.index(b.len())]);
        }
    }

    #[test]
    fn analog_values_a_frame_from_the_parameters() {
        // integer ratios: channels × ratio
        assert_eq!(param_analog_values(Some(16), Some(840.0), 120.0), Some(112));
        assert_eq!(param_analog_values(Some(8), Some(107.52688), 107.52688), Some(8));
        assert_eq!(param_analog_values(Some(16), Some(599.4f32 as f64), 59.94f32 as f64), Some(160));
        // 1000 / 60 = 16.7: the 17 samples that cover a frame, never ezc3d's truncated 16
        assert_eq!(param_analog_values(Some(16), Some(1000.0), 60.0), Some(16 * 17));
        // silent, slower than the points, or nonsense: no count from the parameters
        assert_eq!(param_analog_values(None, Some(1000.0), 100.0), None);
        assert_eq!(param_analog_values(Some(16), None, 100.0), None);
        assert_eq!(param_analog_values(Some(16), Some(30.0), 100.0), None);
        assert_eq!(param_analog_values(Some(16), Some(f64::NAN), 100.0), None);
        assert_eq!(param_analog_values(Some(16), Some(1e30), 100.0), None);
        assert_eq!(param_analog_values(Some(16), Some(1000.0), 0.0), None);
    }

    #[test]
    fn reads_its_own_file_raw() {
        let raw = from_bytes(&small_file()).unwrap();
        assert_eq!(raw.markers, ["a", "b"]);
        assert_eq!(raw.up, UpAxis::Y);
        assert_eq!(raw.units, Units::Mm);
        assert_eq!(raw.rate_hz, 100.0);
        assert_eq!(raw.pos[0], [1.0, 2.0, 3.0]);
        assert_eq!(raw.present, [true, false, true, false, true, false]);
    }

    #[test]
    fn unknown_units_are_an_error_blank_labels_get_numbers() {
        let mut b = small_file();
        let at = find(&b, b"UNITS") + 5 + 2 + 3;
        assert_eq!(&b[at..at + 2], b"mm");
        b[at..at + 2].copy_from_slice(b"zz");
        let err = from_bytes(&b).unwrap_err();
        assert!(matches!(&err, C3dError::UnknownUnits { units, .. } if units == "zz"), "{err}");
        let mut b = small_file();
        let at = find(&b, b"LABELS") + 6 + 2 + 4;
        assert_eq!(b[at], b'a');
        b[at] = b' ';
        assert_eq!(from_bytes(&b).unwrap().markers, ["M001", "b"]);
    }

    #[test]
    fn y_screen_sets_the_up_axis() {
        for (s, up) in [(b"+Z", UpAxis::Z), (b"+X", UpAxis::X), (b"-Y", UpAxis::Y)] {
            let mut b = small_file();
            let at = find(&b, b"Y_SCREEN") + 8 + 2 + 3;
            b[at..at + 2].copy_from_slice(s);
            assert_eq!(from_bytes(&b).unwrap().up, up);
        }
    }
}
