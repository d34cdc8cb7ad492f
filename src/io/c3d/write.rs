//! The C3D writer: Intel float storage, mm, the take's Y-up positions as they are.

use std::io::Write;
use std::path::Path;

use super::{C3dError, Processor};
use crate::io::IoError;
use crate::take::Take;

/// Writes the take as a C3D file (Intel, float, mm, Y-up; see the module doc), atomically
/// ([`crate::io::write_atomic_with`]: a temporary file in the target folder, streamed, then
/// renamed over `path`). Refuses to replace the file the take was read from
/// ([`crate::io::refuse_outputs`]).
pub fn write(take: &Take, path: &Path) -> Result<(), IoError> {
    if let Some(src) = &take.source {
        crate::io::refuse_outputs(&[path], &[src])?;
    }
    let head = header_and_params(take, Enc::INTEL_FLOAT)
        .map_err(|cause| IoError::C3d { cause, path: path.to_path_buf() })?;
    crate::io::write_atomic_with(path, |w| {
        w.write_all(&head)?;
        write_frames(take, w, Enc::INTEL_FLOAT)
    })
}

/// The bytes of [`write()`]'s file.
pub fn to_bytes(take: &Take) -> Result<Vec<u8>, C3dError> {
    to_bytes_as(take, Enc::INTEL_FLOAT)
}

/// An encoding to write: processor, for int16 storage the scale (mm per count), and analog
/// samples to store in every frame. Only Intel float without analog is public ([`write()`],
/// [`to_bytes`]); the rest exists so tests can make every encoding and frame layout (feature
/// `testkit`, `c3d::testkit`).
#[derive(Debug, Clone, Copy)]
pub struct Enc {
    pub proc: Processor,
    pub int_scale: Option<f32>,
    /// Test-only: analog samples after each frame's points (`None`: no analog, as [`write()`]).
    pub test_analog: Option<TestAnalog>,
}

/// Analog data a test file stores after each frame's points, so tests can check the reader's
/// frame stride against files whose header and parameters disagree about it. The samples are
/// large (about ±20 000, in the storage's own type) so that a reader that skips the wrong number
/// of them reads marker jumps of metres, not a plausible take.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(not(any(test, feature = "testkit")), allow(dead_code))] // built only by tests
pub struct TestAnalog {
    /// `ANALOG:USED`.
    pub channels: u16,
    /// `ANALOG:RATE` in Hz; `ANALOG:RATE / POINT:RATE` need not be an integer.
    pub rate_hz: f32,
    /// Samples of every channel actually stored in each frame.
    pub samples_per_frame: u16,
    /// Header word 3 as written: the standard's `channels * samples_per_frame`, or what a
    /// vendor stores instead (e.g. the channel count alone).
    pub header_word3: u16,
}

impl TestAnalog {
    /// The `s`-th sample of channel `c` in frame `f`.
    fn value(f: usize, s: usize, c: usize) -> i16 {
        let k = ((f * 131 + s * 17 + c * 7) % 4000) as i16;
        if (f + s + c).is_multiple_of(2) { 20_000 + k } else { -20_000 - k }
    }
}

impl Enc {
    const INTEL_FLOAT: Enc = Enc { proc: Processor::Intel, int_scale: None, test_analog: None };

    fn i16(self, v: i16) -> [u8; 2] {
        match self.proc {
            Processor::Sgi => v.to_be_bytes(),
            _ => v.to_le_bytes(),
        }
    }

    fn f32(self, v: f32) -> [u8; 4] {
        match self.proc {
            Processor::Intel => v.to_le_bytes(),
            Processor::Sgi => v.to_be_bytes(),
            Processor::Dec => ieee_to_dec(v),
        }
    }
}

/// IEEE f32 to DEC VAX F-float bytes (inverse of [`super::dec_f32`] for normal values whose
/// exponent leaves room for the +2; smaller ones become 0).
fn ieee_to_dec(v: f32) -> [u8; 4] {
    let bits = v.to_bits();
    let exp = (bits >> 23) & 0xff;
    if exp == 0 || exp >= 254 {
        return [0; 4];
    }
    let b = bits + (2 << 23);
    let (w0, w1) = ((b >> 16) as u16, b as u16);
    let (a, c) = (w0.to_le_bytes(), w1.to_le_bytes());
    [a[0], a[1], c[0], c[1]]
}

/// The bytes of a file in any encoding (test-only beyond [`to_bytes`]'s Intel float).
pub fn to_bytes_as(take: &Take, enc: Enc) -> Result<Vec<u8>, C3dError> {
    let mut out = header_and_params(take, enc)?;
    out.reserve(take.positions_mm().len() * 16 + 512);
    write_frames(take, &mut out, enc).expect("writing to a Vec cannot fail");
    Ok(out)
}

/// Frames: x, y, z, residual (f32, or int16 counts of the scale); missing = (0, 0, 0) with
/// residual -1; then the test analog samples, if any (sample-major, every channel per sample).
/// Padded with zeros to a whole 512-byte block.
fn write_frames<W: Write + ?Sized>(take: &Take, w: &mut W, enc: Enc) -> std::io::Result<()> {
    let mut buf = Vec::with_capacity(1 << 16);
    let mut written = 0usize;
    let n = take.n_markers().max(1);
    let frames = take.positions_mm().chunks_exact(n).zip(take.present_mask().chunks_exact(n));
    for (f, (pos, mask)) in frames.enumerate() {
        for (p, &ok) in pos.iter().zip(mask) {
            let (xyz, r) = if ok { (*p, 0.0f32) } else { ([0.0; 3], -1.0) };
            match enc.int_scale {
                None => [xyz[0], xyz[1], xyz[2], r].iter().for_each(|v| buf.extend_from_slice(&enc.f32(*v))),
                Some(s) => {
                    // `as` saturates: coordinates beyond +-32767 counts are clipped.
                    xyz.iter().for_each(|v| buf.extend_from_slice(&enc.i16((v / s).round() as i16)));
                    buf.extend_from_slice(&enc.i16(r as i16));
                }
            }
        }
        if let Some(a) = enc.test_analog {
            for s in 0..a.samples_per_frame as usize {
                for c in 0..a.channels as usize {
                    let v = TestAnalog::value(f, s, c);
                    match enc.int_scale {
                        None => buf.extend_from_slice(&enc.f32(v as f32)),
                        Some(_) => buf.extend_from_slice(&enc.i16(v)),
                    }
                }
            }
        }
        if buf.len() >= (1 << 16) - 16 {
            w.write_all(&buf)?;
            written += buf.len();
            buf.clear();
        }
    }
    written += buf.len();
    let pad = (512 - written % 512) % 512;
    buf.resize(buf.len() + pad, 0);
    w.write_all(&buf)
}

/// Parameter section builder (Intel byte order).
struct Section {
    enc: Enc,
    bytes: Vec<u8>,
    /// Index of the last entry's offset field, patched to 0 at the end.
    last_offset_at: Option<usize>,
}

enum Value<'a> {
    I16(&'a [i16]),
    F32(f32),
    Chars { len: u8, items: &'a [&'a [u8]] },
}

impl Section {
    fn group(&mut self, id: u8, name: &str) {
        self.entry(-(id as i8), name, &[0]);
    }

    fn param(&mut self, group: u8, name: &str, dims: &[u8], value: Value<'_>) {
        let mut body = Vec::new();
        match value {
            Value::I16(v) => {
                body.extend_from_slice(&[2, dims.len() as u8]);
                body.extend_from_slice(dims);
                v.iter().for_each(|x| body.extend_from_slice(&self.enc.i16(*x)));
            }
            Value::F32(v) => {
                body.extend_from_slice(&[4, 0]);
                body.extend_from_slice(&self.enc.f32(v));
            }
            Value::Chars { len, items } => {
                body.extend_from_slice(&[0xff, dims.len() as u8]);
                body.extend_from_slice(dims);
                for it in items {
                    body.extend_from_slice(it);
                    body.resize(body.len() + len as usize - it.len(), b' ');
                }
            }
        }
        body.push(0); // no description
        self.entry(group as i8, name, &body);
    }

    fn entry(&mut self, id: i8, name: &str, body: &[u8]) {
        self.bytes.push(name.len() as u8);
        self.bytes.push(id as u8);
        self.bytes.extend_from_slice(name.as_bytes());
        self.last_offset_at = Some(self.bytes.len());
        let off = self.enc.i16((body.len() + 2) as i16);
        self.bytes.extend_from_slice(&off);
        self.bytes.extend_from_slice(body);
    }
}

/// The 512-byte header and the parameter section, padded to whole blocks.
fn header_and_params(take: &Take, enc: Enc) -> Result<Vec<u8>, C3dError> {
    let n = take.n_markers();
    let frames = take.n_frames() as u64;
    if n > u16::MAX as usize {
        return Err(C3dError::TooLarge {
            what: "the number of markers",
            value: n as u64,
            max: u16::MAX as u64,
        });
    }
    let mut names: Vec<&[u8]> = Vec::with_capacity(n);
    for (index, name) in take.markers.iter().enumerate() {
        let bad = |reason| Err(C3dError::BadName { index, name: name.clone(), reason });
        if name.trim().is_empty() {
            return bad("blank");
        }
        if name.ends_with([' ', '\0']) || name.contains('\0') {
            return bad("NUL or trailing space (C3D pads labels with spaces)");
        }
        if name.len() > 255 {
            return bad("longer than 255 bytes");
        }
        names.push(name.as_bytes());
    }
    if !(take.rate_hz as f32).is_finite() {
        return Err(C3dError::RateTooLarge { rate_hz: take.rate_hz });
    }
    let label_len = names.iter().map(|s| s.len()).max().unwrap_or(1).max(1) as u8;
    let first = take.first_frame.clamp(1, u32::MAX as i64) as u64;
    let last = (first + frames.max(1) - 1).min(u32::MAX as u64);
    let field = |v: u64| [(v & 0xffff) as u16 as i16, (v >> 16) as u16 as i16];

    let proc_byte = match enc.proc {
        Processor::Intel => 84,
        Processor::Dec => 85,
        Processor::Sgi => 86,
    };
    let scale = enc.int_scale.unwrap_or(-1.0);
    let mut s = Section { enc, bytes: vec![1, 0x50, 0, proc_byte], last_offset_at: None };
    s.group(1, "POINT");
    s.group(2, "ANALOG");
    s.group(3, "TRIAL");
    s.param(1, "USED", &[], Value::I16(&[n as u16 as i16]));
    s.param(1, "SCALE", &[], Value::F32(scale));
    s.param(1, "RATE", &[], Value::F32(take.rate_hz as f32));
    // DATA_START is patched below once the section's size is known.
    s.param(1, "DATA_START", &[], Value::I16(&[0]));
    let data_start_at = s.bytes.len() - 3;
    if frames <= i16::MAX as u64 {
        s.param(1, "FRAMES", &[], Value::I16(&[frames as i16]));
    } else {
        s.param(1, "FRAMES", &[], Value::F32(frames as f32));
    }
    s.param(1, "UNITS", &[2], Value::Chars { len: 2, items: &[b"mm"] });
    s.param(1, "X_SCREEN", &[2], Value::Chars { len: 2, items: &[b"+X"] });
    s.param(1, "Y_SCREEN", &[2], Value::Chars { len: 2, items: &[b"+Y"] });
    for (k, chunk) in names.chunks(255).enumerate() {
        let pname = if k == 0 { "LABELS".to_string() } else { format!("LABELS{}", k + 1) };
        let dims = [label_len, chunk.len() as u8];
        s.param(1, &pname, &dims, Value::Chars { len: label_len, items: chunk });
    }
    let analog = enc.test_analog;
    s.param(2, "USED", &[], Value::I16(&[analog.map_or(0, |a| a.channels as i16)]));
    s.param(2, "RATE", &[], Value::F32(analog.map_or(take.rate_hz as f32, |a| a.rate_hz)));
    s.param(3, "ACTUAL_START_FIELD", &[2], Value::I16(&field(first)));
    s.param(3, "ACTUAL_END_FIELD", &[2], Value::I16(&field(last)));
    if let Some(at) = s.last_offset_at {
        s.bytes[at..at + 2].copy_from_slice(&[0, 0]);
    }
    let blocks = s.bytes.len().div_ceil(512);
    if blocks > 255 {
        return Err(C3dError::TooLarge {
            what: "the parameter section (blocks)",
            value: blocks as u64,
            max: 255,
        });
    }
    s.bytes.resize(blocks * 512, 0);
    s.bytes[2] = blocks as u8;
    let data_start = 2 + blocks as u16;
    s.bytes[data_start_at..data_start_at + 2].copy_from_slice(&enc.i16(data_start as i16));

    let mut h = vec![0u8; 512];
    let put = |h: &mut Vec<u8>, word: usize, b: &[u8]| h[2 * word..2 * word + b.len()].copy_from_slice(b);
    h[0] = 2;
    h[1] = 0x50;
    put(&mut h, 1, &enc.i16(n as u16 as i16));
    put(&mut h, 2, &enc.i16(analog.map_or(0, |a| a.header_word3 as i16)));
    put(&mut h, 3, &enc.i16(first.min(u16::MAX as u64) as u16 as i16));
    put(&mut h, 4, &enc.i16(last.min(u16::MAX as u64) as u16 as i16));
    put(&mut h, 6, &enc.f32(scale));
    put(&mut h, 8, &enc.i16(data_start as i16));
    put(&mut h, 10, &enc.f32(take.rate_hz as f32));
    h.extend_from_slice(&s.bytes);
    Ok(h)
}
