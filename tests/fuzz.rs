//! Mutation fuzzer over every reader: byte flips, inserts, deletes, splices and numeric-token
//! replacements of small generated fixtures, with a fixed seed.
//!
//! Targets: C3D in all six encodings (and with analog samples), TRC, Motive CSV, Qualisys TSV,
//! per-column CSV, BVH, the pose database (`.hodb`: its bytes, and its header's values, which
//! must be values a database may hold) and the glTF character through load, fit,
//! export and re-load. Every mutant runs on a thread of its own under `catch_unwind`; it fails
//! on a panic, on running past [`HANG_LIMIT`] (a hang cannot block the suite: the harness stops
//! waiting) and on allocating more than [`memory_limit`] (the counting allocator of this test
//! binary records the peak), and for C3D when the in-memory and the streaming reader disagree.
//!
//! `fuzz_short` runs in `cargo test`; `fuzz_long` (100 000 mutants) is `#[ignore]`d:
//! `cargo test --release --no-default-features --test fuzz -- --ignored --nocapture`. Inputs
//! that failed are kept, shrunk, in `tests/fixtures/fuzz/` and replayed by `fuzz_regressions`.
//! The mutant under test is always on disk (its path is printed), so an abort leaves it behind.

use std::alloc::{GlobalAlloc, Layout, System};
use std::fmt::Write as _;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use handover::io::{self, c3d, c3d::testkit, plain_csv, qualisys, trc};
use handover::layout::HandLayout;
use handover::method::Method;
use handover::method::align::align_take;
use handover::method::posedb::{BuildOptions, PoseDb, SourceFile};
use handover::method::reconstruct::{Options, reconstruct_with_db};
use handover::method::synth::{self, SynthOptions};
use handover::rig::character::Character;
use handover::rig::export::{ExportOptions, export};
use handover::rig::fit::{FitOptions, fit_hand};
use handover::take::{RawTake, Take};
use handover::work::Work;

// ---------------------------------------------------------------- counting allocator

/// The system allocator, counting the bytes in use and their peak.
struct Counting;

static IN_USE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            let now = IN_USE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(l) };
        if !p.is_null() {
            let now = IN_USE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        IN_USE.fetch_sub(l.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            if new >= l.size() {
                let now = IN_USE.fetch_add(new - l.size(), Ordering::Relaxed) + new - l.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                IN_USE.fetch_sub(l.size() - new, Ordering::Relaxed);
            }
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The tests of this binary run one at a time, so a mutant's peak is its own.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

// ---------------------------------------------------------------- limits

/// A mutant running longer than this is a hang.
const HANG_LIMIT: Duration = Duration::from_secs(10);

/// Bytes a mutant of `len` bytes may allocate at its peak: a reader holds the file and a few
/// copies of what it decodes from it, never what a count in a header claims.
fn memory_limit(len: usize) -> usize {
    64 * 1024 * 1024 + 64 * len
}

// ---------------------------------------------------------------- PRNG and mutations

/// splitmix64: small, fixed, the same on every platform.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 { 0 } else { (self.next() % n as u64) as usize }
    }
    fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }
    fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[self.below(v.len())]
    }
}

/// Numbers that break parsers: huge, negative, not finite, at integer limits, empty.
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1e30",
    "-1e30",
    "1e308",
    "1e-45",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "65535",
    "65536",
    "-32768",
    "2147483648",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999",
    "-0",
    "",
    "1.",
    ".",
    "1e",
    "0x10",
    "+",
];

/// Bytes that mean something to one of the formats.
const TOKENS: &[&[u8]] = &[
    b",",
    b"\t",
    b"\n",
    b"\r\n",
    b"\"",
    b" ",
    b"-",
    b".",
    b"e",
    b"{",
    b"}",
    b"[",
    b"]",
    b":",
    b"\0",
    b"\xff",
    b"\xc3",
    b"\xef\xbb\xbf",
    b"MOTION\n",
    b"Frames: ",
    b"JOINT ",
    b"End Site",
];

/// Interesting little-endian and big-endian words for binary formats.
const WORDS: &[u32] =
    &[0, 1, 2, 0x7f, 0x80, 0xff, 0x7fff, 0x8000, 0xffff, 0x1_0000, 0x7fff_ffff, 0x8000_0000, 0xffff_ffff];

/// Ranges of digits, signs, points and exponents holding at least one digit.
fn number_tokens(b: &[u8]) -> Vec<(usize, usize)> {
    let is_num = |c: u8| c.is_ascii_digit() || matches!(c, b'-' | b'+' | b'.' | b'e' | b'E');
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if is_num(b[i]) {
            let s = i;
            while i < b.len() && is_num(b[i]) {
                i += 1;
            }
            if b[s..i].iter().any(u8::is_ascii_digit) {
                out.push((s, i));
            }
        } else {
            i += 1;
        }
    }
    out
}

/// Line ranges (with their line break).
fn line_ranges(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut s = 0;
    for (i, &c) in b.iter().enumerate() {
        if c == b'\n' {
            out.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < b.len() {
        out.push((s, b.len()));
    }
    out
}

/// One mutation of `b` in place; `others` are the splice donors.
fn mutate_once(rng: &mut Rng, b: &mut Vec<u8>, others: &[&[u8]], text: bool) {
    let len = b.len();
    // where to hit: text anywhere, binary often in the first blocks (header, parameters)
    let at = |rng: &mut Rng, extra: usize| {
        if !text && rng.chance(2) { rng.below(len.min(1536) + extra) } else { rng.below(len + extra) }
    };
    let kinds = if text { 14 } else { 11 };
    match rng.below(kinds) {
        0 if len > 0 => {
            let i = at(rng, 0);
            b[i] ^= 1 << rng.below(8);
        }
        1 if len > 0 => {
            let i = at(rng, 0);
            b[i] = rng.next() as u8;
        }
        2 if len > 0 => {
            let i = at(rng, 0);
            b[i] = *rng.pick(&[0u8, 1, 0x7f, 0x80, 0xff, 0x50, b'0', b'9']);
        }
        3 => {
            let i = at(rng, 1);
            let n = 1 + rng.below(16);
            let ins: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            b.splice(i..i, ins);
        }
        4 if len > 0 => {
            let i = at(rng, 0);
            let n = 1 + rng.below(64.min(len - i));
            b.drain(i..i + n);
        }
        5 | 6 => {
            // splice: a chunk of a donor (or of the file itself) over or into the file
            let donor: Vec<u8> =
                if others.is_empty() || rng.chance(3) { b.clone() } else { rng.pick(others).to_vec() };
            if donor.is_empty() {
                return;
            }
            let s = rng.below(donor.len());
            let n = 1 + rng.below(256.min(donor.len() - s));
            let chunk = &donor[s..s + n];
            let i = at(rng, 1);
            if rng.chance(2) {
                b.splice(i..i, chunk.iter().copied());
            } else {
                let end = (i + n).min(b.len());
                b.splice(i..end, chunk.iter().copied());
            }
        }
        7 if len > 0 => {
            b.truncate(rng.below(len));
        }
        8 if len > 0 => {
            let i = at(rng, 0);
            let n = 1 + rng.below(512.min(len - i));
            let chunk = b[i..i + n].to_vec();
            b.splice(i + n..i + n, chunk);
        }
        9 | 10 if len >= 4 => {
            // a word: u16 or u32, either byte order, aligned as the binary formats store them
            let w = *rng.pick(WORDS);
            let wide = rng.chance(2);
            let size = if wide { 4 } else { 2 };
            let i = (at(rng, 0) & !(size - 1)).min(len - size);
            let bytes: Vec<u8> = match (wide, rng.chance(2)) {
                (true, true) => w.to_le_bytes().to_vec(),
                (true, false) => w.to_be_bytes().to_vec(),
                (false, true) => (w as u16).to_le_bytes().to_vec(),
                (false, false) => (w as u16).to_be_bytes().to_vec(),
            };
            b[i..i + size].copy_from_slice(&bytes);
        }
        11 | 12 => {
            // a number of the text replaced by one that breaks parsers
            let toks = number_tokens(b);
            if toks.is_empty() {
                return;
            }
            let (s, e) = *rng.pick(&toks);
            let with = if rng.chance(4) {
                // a nearby integer, or the number scaled
                format!("{}", (rng.next() % 100_000) as i64 - 50)
            } else {
                rng.pick(NUMBERS).to_string()
            };
            b.splice(s..e, with.into_bytes());
        }
        13 => {
            // lines: drop, duplicate or swap one, or insert a token
            let lines = line_ranges(b);
            match rng.below(4) {
                0 if !lines.is_empty() => {
                    let (s, e) = *rng.pick(&lines);
                    b.drain(s..e);
                }
                1 if !lines.is_empty() => {
                    let (s, e) = *rng.pick(&lines);
                    let l = b[s..e].to_vec();
                    b.splice(e..e, l);
                }
                2 if lines.len() >= 2 => {
                    let k = rng.below(lines.len() - 1);
                    let ((s1, e1), (s2, e2)) = (lines[k], lines[k + 1]);
                    let (a, c) = (b[s1..e1].to_vec(), b[s2..e2].to_vec());
                    let mut both = c;
                    both.extend(a);
                    b.splice(s1..e2, both);
                }
                _ => {
                    let i = rng.below(len + 1);
                    b.splice(i..i, rng.pick(TOKENS).iter().copied());
                }
            }
        }
        _ => {
            let i = rng.below(len + 1);
            b.splice(i..i, rng.pick(TOKENS).iter().copied());
        }
    }
}

/// One to four stacked mutations of `seed`.
fn mutate(rng: &mut Rng, seed: &[u8], others: &[&[u8]], text: bool) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        mutate_once(rng, &mut b, others, text);
    }
    b
}

// ---------------------------------------------------------------- fixtures

/// A small synthetic hand: 5 markers (the alignment three and two tips), `frames` frames, one
/// sample missing.
fn small_take(frames: usize) -> Take {
    let t = synth::hand_take(frames, 7, &SynthOptions::default());
    let mut t = t.select_markers(&["A0", "A1", "A2", "F0J3", "F1J3"]).unwrap();
    t.set_missing(1.min(frames - 1), 4);
    t
}

fn c3d_seeds(take: &Take) -> Vec<Vec<u8>> {
    use c3d::Processor::{Dec, Intel, Sgi};
    let mut v = Vec::new();
    for proc in [Intel, Dec, Sgi] {
        for int_scale in [None, Some(0.1)] {
            let enc = testkit::Enc { proc, int_scale, test_analog: None };
            v.push(testkit::to_bytes_as(take, enc).unwrap());
        }
    }
    // analog samples, the header's word 3 holding the channel count (the vendor layout)
    let analog = testkit::TestAnalog { channels: 2, rate_hz: 480.0, samples_per_frame: 4, header_word3: 2 };
    let enc = testkit::Enc { proc: Intel, int_scale: Some(0.1), test_analog: Some(analog) };
    v.push(testkit::to_bytes_as(take, enc).unwrap());
    v
}

fn fmt_num(s: &mut String, v: Option<f32>, scale: f32) {
    if let Some(v) = v {
        let _ = write!(s, "{}", v * scale);
    }
}

fn sample(take: &Take, f: usize, m: usize) -> Option<[f32; 3]> {
    take.get(f, m).map(|p| p.to_array())
}

fn motive_seed(take: &Take) -> Vec<u8> {
    let frames = take.n_frames();
    let mut s = format!(
        "Format Version,1.23,Take Name,Fuzz,Capture Frame Rate,120.000000,Export Frame Rate,120.000000,\
         Capture Start Frame,10,Total Frames in Take,{frames},Total Exported Frames,{frames},\
         Rotation Type,Quaternion,Length Units,Meters,Coordinate Space,Global\n\n"
    );
    let (mut ty, mut nm, mut id, mut pr, mut ax) = (
        ",Type".to_string(),
        ",Name".to_string(),
        ",ID".to_string(),
        ",".to_string(),
        "Frame,Time (Seconds)".to_string(),
    );
    for a in ["X", "Y", "Z"] {
        let _ = write!(ty, ",Rigid Body Marker");
        let _ = write!(nm, ",Hand:Marker1");
        let _ = write!(id, ",1");
        let _ = write!(pr, ",Position");
        let _ = write!(ax, ",{a}");
    }
    for (k, n) in take.markers.iter().enumerate() {
        for a in ["X", "Y", "Z"] {
            let _ = write!(ty, ",Marker");
            let _ = write!(nm, ",Hand:{n}");
            let _ = write!(id, ",{}", 50 + k);
            let _ = write!(pr, ",Position");
            let _ = write!(ax, ",{a}");
        }
    }
    for line in [ty, nm, id, pr, ax] {
        s.push_str(&line);
        s.push('\n');
    }
    for f in 0..frames {
        let _ = write!(s, "{},{:.6},0.1,0.2,0.3", 10 + f, f as f64 / 120.0);
        for m in 0..take.n_markers() {
            let p = sample(take, f, m);
            for c in 0..3 {
                s.push(',');
                fmt_num(&mut s, p.map(|p| p[c]), 0.001);
            }
        }
        s.push('\n');
    }
    s.into_bytes()
}

fn qualisys_seed(take: &Take) -> Vec<u8> {
    let names = take.markers.join("\t");
    let mut s = format!(
        "NO_OF_FRAMES\t{}\nNO_OF_CAMERAS\t8\nNO_OF_MARKERS\t{}\nFREQUENCY\t120\nNO_OF_ANALOG\t0\n\
         ANALOG_FREQUENCY\t0\nDESCRIPTION\t--\nTIME_STAMP\t2026-12-16, 05:00:00\nDATA_INCLUDED\t3D\n\
         MARKER_NAMES\t{names}\nTRAJECTORY_TYPES\t{}\nFrame\tTime",
        take.n_frames(),
        take.n_markers(),
        vec!["Measured"; take.n_markers()].join("\t"),
    );
    for n in &take.markers {
        let _ = write!(s, "\t{n} X\t{n} Y\t{n} Z");
    }
    s.push('\n');
    for f in 0..take.n_frames() {
        let _ = write!(s, "{}\t{:.5}", f + 1, f as f64 / 120.0);
        for m in 0..take.n_markers() {
            let p = sample(take, f, m);
            for c in 0..3 {
                s.push('\t');
                match p {
                    Some(p) => {
                        let _ = write!(s, "{:.3}", p[c]);
                    }
                    None => s.push_str("nan"),
                }
            }
        }
        s.push('\n');
    }
    s.into_bytes()
}

fn plain_csv_seed(take: &Take) -> Vec<u8> {
    let head: Vec<String> = take.markers.iter().map(|n| format!("{n}-X,{n}-Y,{n}-Z")).collect();
    let mut s = head.join(",");
    s.push('\n');
    for f in 0..take.n_frames() {
        let mut cells = Vec::new();
        for m in 0..take.n_markers() {
            match sample(take, f, m) {
                Some(p) => cells.extend(p.map(|c| format!("{c:.4}"))),
                None => cells.extend(["nan".to_string(), String::new(), "nan".to_string()]),
            }
        }
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s.into_bytes()
}

fn bvh_seed() -> Vec<u8> {
    let mut s = String::from(
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0.0 0.0 0.0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\
         \x20 JOINT LeftHand\n  {\n    OFFSET 10.0 0.0 0.0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n\
         \x20   JOINT LeftHandIndex1\n    {\n      OFFSET 4.0 0.5 0.0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n\
         \x20     End Site\n      {\n        OFFSET 2.0 0.0 0.0\n      }\n    }\n  }\n}\nMOTION\nFrames: 4\nFrame Time: 0.008333\n",
    );
    for f in 0..4 {
        let a = f as f32 * 5.0;
        let _ = writeln!(s, "1.0 {:.2} 3.0 0.0 {a:.1} 0.0 {a:.1} 0.0 10.0 0.0 {a:.1} -2.5", 2.0 + f as f32);
    }
    s.into_bytes()
}

/// A pose database of 6 poses over a two-finger hand, as [`PoseDb::save`] writes it.
fn hodb_seed(dir: &Path) -> Vec<u8> {
    let o = SynthOptions { fingers: 2, joints: 3, ..Default::default() };
    let take = synth::hand_take(40, 3, &o);
    let (align, cands) = synth::names(&take);
    let al = align_take(&take, &align, &cands).unwrap();
    let layout = HandLayout {
        side: handover::layout::Side::Left,
        preset: "explicit".into(),
        align,
        candidates: cands,
        places: vec![],
    };
    let db = PoseDb::build(&layout, &[al], vec![], &BuildOptions::new(6), Work::none()).unwrap();
    let p = dir.join("seed.hodb");
    db.save(&p).unwrap();
    std::fs::read(&p).unwrap()
}

/// What the checks share: made once, read from every mutant's thread.
struct Ctx {
    /// The input of the reconstruction with a mutated database (2 fingers × 3 joints).
    hodb_input: Take,
    /// The take fitted to a mutated character: 6 frames of the demo hand, and its layouts.
    fit_take: Take,
    fit_layouts: Vec<HandLayout>,
}

fn ctx() -> &'static Ctx {
    static CTX: OnceLock<Ctx> = OnceLock::new();
    CTX.get_or_init(|| {
        let o = SynthOptions { fingers: 2, joints: 3, ..Default::default() };
        let hand = handover::demo::HandSkeleton::left();
        let motion = handover::demo::hand_motion(&hand, 5, 0.05);
        let fit_take = handover::demo::motion_take(&hand, &motion);
        let fit_layouts = handover::layout::detect(&fit_take.markers);
        assert!(!fit_layouts.is_empty(), "the demo hand has a layout");
        Ctx { hodb_input: synth::hand_take(4, 11, &o), fit_take, fit_layouts }
    })
}

// ---------------------------------------------------------------- checks

/// How far a mutant got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Verdict {
    /// The reader refused it (an error, as it should for most mutants).
    Rejected,
    /// Read, but a later stage refused it (the fit or the export of a character, the
    /// reconstruction with a database, the take's validation).
    Later,
    /// Went all the way through.
    Accepted,
}

/// What a check may find wrong beyond a panic, hang or memory.
type Check = fn(&Path, &[u8]) -> Result<Verdict, String>;

/// An error a check met: its message must be one line of text (the CLI prints one line, the app
/// one label); a message that is not is kept for the harness to report.
fn message(e: &dyn std::fmt::Display) {
    let m = e.to_string();
    if m.trim().is_empty() || m.contains('\n') {
        BAD_MESSAGE.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert(m);
    }
}

static BAD_MESSAGE: Mutex<Option<String>> = Mutex::new(None);

/// Validates a parsed take, and writes an accepted one back in both writers (which must not
/// panic either).
fn finish_take(raw: RawTake) -> Verdict {
    match Take::from_raw(raw) {
        Err(e) => {
            message(&e);
            Verdict::Later
        }
        Ok(t) => {
            let _ = c3d::to_bytes(&t);
            let _ = trc::to_string(&t);
            Verdict::Accepted
        }
    }
}

fn text_verdict<E: std::fmt::Display>(r: Result<RawTake, E>) -> Verdict {
    match r {
        Err(e) => {
            message(&e);
            Verdict::Rejected
        }
        Ok(raw) => finish_take(raw),
    }
}

/// The sniffing loader on the file must not panic either (what `handover inspect` does).
fn sniff_load(path: &Path) {
    if let Err(e) = io::load(path) {
        message(&e);
    }
}

fn check_c3d(path: &Path, bytes: &[u8]) -> Result<Verdict, String> {
    sniff_load(path);
    let mem = c3d::from_bytes(bytes);
    let disk = c3d::load_raw(path, Work::none());
    match (&mem, &disk) {
        (Ok(a), Ok(b)) => {
            let same = a.markers == b.markers
                && a.rate_hz.to_bits() == b.rate_hz.to_bits()
                && a.first_frame == b.first_frame
                && a.present == b.present
                && a.pos.len() == b.pos.len()
                && a.pos.iter().zip(&b.pos).all(|(p, q)| p.map(f32::to_bits) == q.map(f32::to_bits));
            if !same {
                return Err("from_bytes and the streaming load_raw read different takes".into());
            }
        }
        (Err(a), Err(io::IoError::C3d { cause, .. })) if a == cause => {}
        (a, b) => {
            let a = a.as_ref().map(|_| "a take".to_string()).unwrap_or_else(|e| e.to_string());
            let b = b.as_ref().map(|_| "a take".to_string()).unwrap_or_else(|e| e.to_string());
            return Err(format!("from_bytes gives {a}, the streaming load_raw gives {b}"));
        }
    }
    Ok(text_verdict(mem))
}

fn check_trc(path: &Path, bytes: &[u8]) -> Result<Verdict, String> {
    sniff_load(path);
    Ok(text_verdict(trc::from_bytes(bytes)))
}

fn check_motive(path: &Path, bytes: &[u8]) -> Result<Verdict, String> {
    sniff_load(path);
    let opts = io::motive::MotiveOptions { rigid_body_markers: true };
    Ok(text_verdict(io::motive::from_bytes(bytes, opts)))
}

fn check_qualisys(path: &Path, bytes: &[u8]) -> Result<Verdict, String> {
    sniff_load(path);
    Ok(text_verdict(qualisys::from_bytes(bytes)))
}

fn check_plain_csv(path: &Path, bytes: &[u8]) -> Result<Verdict, String> {
    sniff_load(path);
    Ok(text_verdict(plain_csv::from_bytes(bytes, plain_csv::DEFAULT_RATE_HZ)))
}

fn check_bvh(path: &Path, bytes: &[u8]) -> Result<Verdict, String> {
    sniff_load(path);
    Ok(text_verdict(io::bvh::from_bytes(bytes)))
}

fn check_hodb(path: &Path, bytes: &[u8]) -> Result<Verdict, String> {
    let db = match PoseDb::from_bytes(bytes, path) {
        Err(e) => {
            message(&e);
            return Ok(Verdict::Rejected);
        }
        Ok(db) => db,
    };
    for i in 0..db.p() {
        let _ = db.pose(i);
    }
    let set = ["F0J2", "F1J2"];
    let opts = Options::preset(Method::NnCone);
    Ok(match reconstruct_with_db(&db, &ctx().hodb_input, &set, &opts, Work::none()) {
        Ok(_) => Verdict::Accepted,
        Err(e) => {
            message(&e);
            Verdict::Later
        }
    })
}

fn check_glb(path: &Path, _bytes: &[u8]) -> Result<Verdict, String> {
    let ch = match Character::load(path) {
        Err(e) => {
            message(&e);
            return Ok(Verdict::Rejected);
        }
        Ok(ch) => ch,
    };
    let _ = ch.hand_reports();
    let c = ctx();
    let mut fits = Vec::new();
    for l in &c.fit_layouts {
        match fit_hand(&ch, &c.fit_take, l, &FitOptions::default(), Work::none()) {
            Ok(f) => fits.push(f),
            Err(e) => {
                message(&e);
                return Ok(Verdict::Later);
            }
        }
    }
    let out = path.with_extension("out.glb");
    let done = export(path, &ch, &fits, &ExportOptions::default(), &out);
    let verdict = match done {
        Err(e) => {
            message(&e);
            Verdict::Later
        }
        Ok(rep) => {
            // what `fit_and_export` checks: the written file loads and holds the animation
            let back = Character::load(&out).map_err(|e| format!("the exported file does not load: {e}"))?;
            if !back.animations.iter().any(|a| a.name.as_deref() == Some(rep.animation.as_str())) {
                return Err(format!("the exported file lacks the animation {:?}", rep.animation));
            }
            Verdict::Accepted
        }
    };
    let _ = std::fs::remove_file(&out);
    Ok(verdict)
}

// ---------------------------------------------------------------- structure-aware shapes

/// How a target's seeds are mutated.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Shape {
    Binary,
    Text,
    /// A GLB: the whole file, or its JSON chunk as text (re-wrapped).
    Glb,
    /// A pose database: the whole file, its JSON header as text (length fixed), or its payload
    /// (hash fixed), so mutants also get past the checks of length and hash.
    Hodb,
    /// A JSON document: as text, or its values replaced, copied and removed.
    Json,
    /// A pose database whose header's values are replaced by ones a database may not hold
    /// (hand sizes, alignment markers among the columns, counts), its checksums recomputed.
    HodbValues,
}

fn glb_split(b: &[u8]) -> (Vec<u8>, Vec<u8>) {
    let g = gltf::binary::Glb::from_slice(b).expect("a seed GLB parses");
    (g.json.into_owned(), g.bin.map(|c| c.into_owned()).unwrap_or_default())
}

fn glb_join(json: Vec<u8>, bin: Vec<u8>) -> Vec<u8> {
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: std::borrow::Cow::Owned(json),
        bin: Some(std::borrow::Cow::Owned(bin)),
    };
    glb.to_vec().expect("writing GLB to memory cannot fail")
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// A database's header and pose payload, less the whole-file SHA-256 that ends it.
fn hodb_split(b: &[u8]) -> (Vec<u8>, Vec<u8>) {
    let hlen = u64::from_le_bytes(b[12..20].try_into().unwrap()) as usize;
    (b[20..20 + hlen].to_vec(), b[20 + hlen..b.len() - 32].to_vec())
}

/// The file again, with a fresh whole-file checksum, so a mutant of the header or the poses
/// reaches the checks behind the checksum.
fn hodb_join(prefix: &[u8], header: &[u8], payload: &[u8]) -> Vec<u8> {
    use sha2::Digest;
    let mut out = prefix[..12].to_vec();
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(header);
    out.extend_from_slice(payload);
    let sum = sha2::Sha256::digest(&out);
    out.extend_from_slice(&sum);
    out
}

fn make_mutant(rng: &mut Rng, shape: Shape, seed: &[u8], others: &[&[u8]]) -> Vec<u8> {
    match shape {
        Shape::Binary => mutate(rng, seed, others, false),
        Shape::Text => mutate(rng, seed, others, true),
        Shape::Json if rng.chance(2) => mutate(rng, seed, others, true),
        Shape::Json => mutate_json(rng, seed),
        Shape::Glb => {
            if rng.chance(3) {
                return mutate(rng, seed, others, false);
            }
            let (json, mut bin) = glb_split(seed);
            let json = if rng.chance(2) { mutate_json(rng, &json) } else { mutate(rng, &json, &[], true) };
            if rng.chance(4) {
                bin = mutate(rng, &bin, &[], false);
            }
            glb_join(json, bin)
        }
        Shape::HodbValues => mutate_hodb_values(rng, seed),
        Shape::Hodb => {
            let (header, payload) = hodb_split(seed);
            match rng.below(3) {
                0 => mutate(rng, seed, others, false),
                1 if rng.chance(2) => hodb_join(seed, &mutate(rng, &header, &[], true), &payload),
                1 => hodb_join(seed, &mutate_json(rng, &header), &payload),
                _ => {
                    use sha2::Digest;
                    let new = mutate(rng, &payload, &[], false);
                    let old_hash = hex(&sha2::Sha256::digest(&payload));
                    let new_hash = hex(&sha2::Sha256::digest(&new));
                    let header = String::from_utf8_lossy(&header).replace(&old_hash, &new_hash);
                    let header = match rng.below(3) {
                        0 => mutate(rng, header.as_bytes(), &[], true),
                        1 => mutate_json(rng, header.as_bytes()),
                        _ => header.into_bytes(),
                    };
                    hodb_join(seed, &header, &new)
                }
            }
        }
    }
}

/// A step into a JSON document.
#[derive(Clone)]
enum Step {
    Key(String),
    Index(usize),
}

fn json_paths(v: &serde_json::Value, at: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(at.clone());
    match v {
        serde_json::Value::Object(m) => {
            for (k, c) in m {
                at.push(Step::Key(k.clone()));
                json_paths(c, at, out);
                at.pop();
            }
        }
        serde_json::Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                at.push(Step::Index(i));
                json_paths(c, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn json_at<'a>(v: &'a mut serde_json::Value, path: &[Step]) -> Option<&'a mut serde_json::Value> {
    path.iter().try_fold(v, |v, s| match s {
        Step::Key(k) => v.get_mut(k.as_str()),
        Step::Index(i) => v.get_mut(*i),
    })
}

/// Values that break a glTF or a pose database header where they stand: indices out of range,
/// counts of zero or past any buffer, negative and huge numbers, the wrong JSON type.
fn json_value(rng: &mut Rng) -> serde_json::Value {
    use serde_json::json;
    match rng.below(4) {
        0 => json!(rng.below(64)),
        1 => (*rng.pick(&[
            json!(0),
            json!(-1),
            json!(4_294_967_295u64),
            json!(4_294_967_296u64),
            json!(u64::MAX),
            json!(1e30),
            json!(-1e30),
            json!(0.5),
            json!(65535),
            json!(5126),
            json!(5121),
            json!(5123),
            json!(5125),
        ]))
        .clone(),
        2 => (*rng.pick(&[
            json!(null),
            json!("x"),
            json!(""),
            json!([]),
            json!({}),
            json!(true),
            json!("VEC4"),
            json!("MAT4"),
            json!("SCALAR"),
        ]))
        .clone(),
        _ => json!(rng.below(8)),
    }
}

/// Structure-aware mutations of a JSON document: a value replaced (by a breaking one or by
/// another value of the document), removed, or duplicated in its array. Text that is not JSON
/// gets the text mutations.
fn mutate_json(rng: &mut Rng, text: &[u8]) -> Vec<u8> {
    let Ok(mut v) = serde_json::from_slice::<serde_json::Value>(text) else {
        return mutate(rng, text, &[], true);
    };
    for _ in 0..1 + rng.below(3) {
        let mut paths = Vec::new();
        json_paths(&v, &mut Vec::new(), &mut paths);
        let path = rng.pick(&paths).clone();
        match rng.below(5) {
            0 | 1 => {
                let new = json_value(rng);
                if let Some(at) = json_at(&mut v, &path) {
                    *at = new;
                }
            }
            2 => {
                let donor = rng.pick(&paths).clone();
                let new = json_at(&mut v, &donor).map(|d| d.clone());
                if let (Some(new), Some(at)) = (new, json_at(&mut v, &path)) {
                    *at = new;
                }
            }
            3 => {
                let Some((last, parent)) = path.split_last() else { continue };
                match (json_at(&mut v, parent), last) {
                    (Some(serde_json::Value::Object(m)), Step::Key(k)) => {
                        m.remove(k);
                    }
                    (Some(serde_json::Value::Array(a)), Step::Index(i)) if *i < a.len() => {
                        a.remove(*i);
                    }
                    _ => {}
                }
            }
            _ => {
                let Some((Step::Index(i), parent)) = path.split_last() else { continue };
                if let Some(serde_json::Value::Array(a)) = json_at(&mut v, parent) {
                    let c = a[*i].clone();
                    a.insert(*i, c);
                }
            }
        }
    }
    serde_json::to_vec(&v).expect("a JSON value serialises")
}

/// An edits sidecar with one edit of each kind, valid against [`edits_limits`].
fn edits_seed() -> handover::method::edits::Edits {
    use handover::method::edits::{Edit, EditKind, Edits, PosePick};
    let pick = PosePick {
        index: 3,
        database: Some("5d41402abc4b2a76b9719d911017c592".into()),
        markers: vec!["F0J3".into(), "F1J3".into()],
        pose_mm: vec![[12.5, -3.0, 80.25], [30.0, 1.5, 95.0]],
    };
    let finger =
        EditKind::Finger { finger: handover::layout::Finger::Index, curl_deg: 10.0, spread_deg: -5.0 };
    Edits {
        edits: vec![
            Edit { first: 10, last: 40, blend: 6, kind: EditKind::Pose(pick) },
            Edit { first: 50, last: 60, blend: 0, kind: EditKind::Hold },
            Edit { first: 0, last: 199, blend: 12, kind: finger },
        ],
    }
}

fn edits_limits() -> handover::method::edits::Limits {
    use handover::layout::Finger;
    handover::method::edits::Limits {
        frames: 200,
        poses: 50,
        fingers: vec![Finger::Thumb, Finger::Index],
        markers: vec!["F0J3".into()],
    }
}

/// A sidecar that loads is within the limits and writes back to the same edits.
fn check_edits(path: &Path, _bytes: &[u8]) -> Result<Verdict, String> {
    use handover::method::edits::Edits;
    let lim = edits_limits();
    match Edits::load(path, &lim) {
        Err(e) => {
            message(&e);
            Ok(Verdict::Rejected)
        }
        Ok(e) => {
            use handover::method::edits::EditKind;
            // a pose named by index only (a version 1 sidecar's) loads, and is applied only once
            // taken from a database: the one problem a loaded sidecar may have
            let index_only = |i: usize| matches!(&e.edits[i].kind, EditKind::Pose(p) if p.is_index_only());
            let problems: Vec<_> = e.problems(&lim).into_iter().filter(|p| !index_only(p.index)).collect();
            if !problems.is_empty() {
                return Err(format!("loaded edits with problems: {problems:?}"));
            }
            match Edits::from_json(&e.to_json(), &lim, path) {
                Ok(back) if back == e => Ok(Verdict::Accepted),
                other => Err(format!("written back as {other:?}, loaded as {e:?}")),
            }
        }
    }
}

/// The edits seed as an editor may save it: with a UTF-8 byte-order mark, and in UTF-16 (little
/// endian, with its mark).
fn edits_encoded_seeds() -> Vec<Vec<u8>> {
    let json = edits_seed().to_json();
    let bom: Vec<u8> = b"\xEF\xBB\xBF".iter().copied().chain(json.bytes()).collect();
    let utf16: Vec<u8> =
        [0xFF, 0xFE].into_iter().chain(json.encode_utf16().flat_map(u16::to_le_bytes)).collect();
    vec![bom, utf16]
}

/// The character a mapping file is applied to: the synthetic one with Unreal names, no tips.
fn mapping_glb() -> &'static [u8] {
    static G: OnceLock<Vec<u8>> = OnceLock::new();
    G.get_or_init(|| {
        use handover::rig::naming::Convention;
        use handover::rig::synth::{SynthOptions, synth_glb};
        synth_glb(&SynthOptions { convention: Convention::Unreal, tips: false, ..Default::default() })
    })
}

/// Mapping files of [`mapping_glb`]'s left hand: JSON, TOML, and JSON with a byte-order mark.
fn mapping_seeds() -> Vec<Vec<u8>> {
    let names = |f: &str| (1..=3).map(|i| format!("\"{f}_0{i}_l\"")).collect::<Vec<_>>().join(", ");
    let fingers = ["thumb", "index", "middle", "ring", "pinky"];
    let json = format!(
        "{{\"left\": {{\"hand\": \"hand_l\", {}}}}}",
        fingers.map(|f| format!("\"{f}\": [{}]", names(f))).join(", ")
    );
    let toml = format!("[left]\n{}", fingers.map(|f| format!("{f} = [{}]\n", names(f))).concat());
    let bom: Vec<u8> = b"\xEF\xBB\xBF".iter().copied().chain(json.bytes()).collect();
    vec![json.into_bytes(), toml.into_bytes(), bom]
}

/// A mapping file that reads is applied to the character; one that applies gives hands whose
/// report can be made.
fn check_mapping(path: &Path, _bytes: &[u8]) -> Result<Verdict, String> {
    if let Err(e) = handover::rig::naming::read_mapping(path) {
        message(&e);
        return Ok(Verdict::Rejected);
    }
    let glb = path.with_file_name("mapped-character.glb");
    std::fs::write(&glb, mapping_glb()).map_err(|e| format!("cannot write the character: {e}"))?;
    Ok(match Character::load_mapped(&glb, Some(path)) {
        Err(e) => {
            message(&e);
            Verdict::Later
        }
        Ok(ch) => {
            let _ = ch.hand_reports();
            Verdict::Accepted
        }
    })
}

/// A pose database whose header records a hand size and a source file, so every value the
/// header's checks read is there to be broken.
fn hodb_values_seed(dir: &Path) -> Vec<u8> {
    let mut db = PoseDb::from_bytes(&hodb_seed(dir), Path::new("seed.hodb")).unwrap();
    db.header.corpus_hand_mm = Some(64.0);
    let frames_used = db.header.corpus_frames;
    db.header.sources =
        vec![SourceFile { path: "corpus_leftHand.trc".into(), sha256: String::new(), frames_used }];
    db.to_bytes()
}

/// Values a pose database header may not hold, where they stand: hand sizes at and past the
/// human range, alignment markers among the columns (and columns among them), candidates
/// added or lost, origins of no source, counts off by one.
fn mutate_hodb_values(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    use serde_json::json;
    let (header, payload) = hodb_split(seed);
    let mut h: serde_json::Value = serde_json::from_slice(&header).expect("the seed's header is JSON");
    let key = |k: &str| Step::Key(k.to_string());
    let strings = |v: Option<&mut serde_json::Value>| -> Vec<String> {
        let a = v.and_then(|v| v.as_array().cloned()).unwrap_or_default();
        a.iter().filter_map(|x| x.as_str().map(String::from)).collect()
    };
    // sets the value at `path` where there is one (a mutation may have removed it)
    let set = |h: &mut serde_json::Value, path: &[Step], new: serde_json::Value| {
        if let Some(at) = json_at(h, path) {
            *at = new;
        }
    };
    let bump = |h: &mut serde_json::Value, path: &[Step], d: i64| {
        if let Some(at) = json_at(h, path)
            && let Some(n) = at.as_i64()
        {
            *at = json!(n.saturating_add(d).max(0));
        }
    };
    for _ in 0..1 + rng.below(3) {
        let align = strings(json_at(&mut h, &[key("layout"), key("align")]));
        let markers = strings(json_at(&mut h, &[key("markers")]));
        let any_of =
            |rng: &mut Rng, v: &[String]| if v.is_empty() { "x".to_string() } else { rng.pick(v).clone() };
        match rng.below(9) {
            0 => {
                let v = *rng.pick(&[1e-30, 1e30, 0.0, -1.0, 9.99, 10.0, 400.0, 400.5, 1e6, 64.0, f64::NAN]);
                set(&mut h, &[key("corpus_hand_mm")], if v.is_nan() { json!(null) } else { json!(v) });
            }
            1 => {
                let i = rng.below(markers.len());
                let a = any_of(rng, &align);
                set(&mut h, &[key("markers"), Step::Index(i)], json!(a));
            }
            2 => {
                let j = rng.below(3);
                let donor = if rng.chance(2) { any_of(rng, &markers) } else { any_of(rng, &align) };
                set(&mut h, &[key("layout"), key("align"), Step::Index(j)], json!(donor));
            }
            3 => {
                let a = any_of(rng, &align);
                let choice = rng.below(3);
                let at = rng.next() as usize;
                if let Some(c) =
                    json_at(&mut h, &[key("layout"), key("candidates")]).and_then(|c| c.as_array_mut())
                {
                    match choice {
                        0 => c.push(json!(a)),
                        1 if !c.is_empty() => {
                            c.remove(at % c.len());
                        }
                        _ => c.push(json!("extra")),
                    }
                }
            }
            4 => {
                let i = rng.below(8);
                let take = *rng.pick(&[0u64, 1, 2, 1000, u32::MAX as u64]);
                set(&mut h, &[key("origins"), Step::Index(i), key("take")], json!(take));
            }
            5 => {
                let k = *rng.pick(&[-1i64, 1, 40, -40]);
                let path = match rng.below(3) {
                    0 => vec![key("sources"), Step::Index(0), key("frames_used")],
                    1 => vec![key("corpus_frames")],
                    _ => vec![key("cluster_sizes"), Step::Index(rng.below(6))],
                };
                bump(&mut h, &path, k);
            }
            6 => {
                let src = json!({"path": "b.trc", "sha256": "", "frames_used": rng.below(50)});
                let mirrored = json!(*rng.pick(&[vec![0], vec![1], vec![0, 0]]));
                let choice = rng.below(3);
                match (choice, json_at(&mut h, &[key("sources")]).and_then(|a| a.as_array_mut())) {
                    (0, Some(a)) => a.push(src),
                    (1, Some(a)) => a.clear(),
                    _ => set(&mut h, &[key("mirrored")], mirrored),
                }
            }
            7 => {
                let d = *rng.pick(&[-1i64, 1]);
                bump(&mut h, &[key("p")], d);
            }
            _ => return hodb_join(seed, &mutate_json(rng, &serde_json::to_vec(&h).unwrap()), &payload),
        }
    }
    hodb_join(seed, &serde_json::to_vec(&h).unwrap(), &payload)
}

/// What a database that loads holds, checked here without the loader's own code: a human hand
/// size, three distinct alignment markers none of which is a column, the columns the layout's
/// candidates, and counts that agree.
fn header_value_problems(h: &handover::method::posedb::PoseDbHeader) -> Vec<String> {
    use handover::method::posedb::{MAX_HAND_MM, MIN_HAND_MM};
    let mut v = Vec::new();
    if let Some(mm) = h.corpus_hand_mm
        && !(MIN_HAND_MM..=MAX_HAND_MM).contains(&mm)
    {
        v.push(format!("hand size {mm} mm"));
    }
    let a = &h.layout.align;
    if a[0] == a[1] || a[1] == a[2] || a[0] == a[2] {
        v.push(format!("alignment markers {a:?}"));
    }
    if let Some(m) = h.markers.iter().find(|m| a.contains(m)) {
        v.push(format!("alignment marker {m} is a column"));
    }
    let mut cols: Vec<&String> = h.markers.iter().collect();
    let mut cands: Vec<&String> = h.layout.candidates.iter().filter(|c| !a.contains(c)).collect();
    cols.sort();
    cands.sort();
    if cols != cands {
        v.push(format!("columns {cols:?}, candidates {cands:?}"));
    }
    if h.origins.len() != h.p || h.cluster_sizes.len() != h.p {
        v.push(format!("{} origins, {} clusters, p = {}", h.origins.len(), h.cluster_sizes.len(), h.p));
    }
    if h.cluster_sizes.iter().map(|&c| c as u64).sum::<u64>() != h.corpus_frames as u64 {
        v.push("cluster sizes against corpus frames".into());
    }
    if !h.sources.is_empty() {
        if h.origins.iter().any(|o| o.take as usize >= h.sources.len()) {
            v.push("an origin of no source".into());
        }
        if h.sources.iter().map(|s| s.frames_used as u64).sum::<u64>() != h.corpus_frames as u64 {
            v.push("frames used against corpus frames".into());
        }
    }
    v
}

/// A database whose header values were broken loads only when they are values a database may
/// hold ([`header_value_problems`]), and then reconstructs as [`check_hodb`] does.
fn check_hodb_values(path: &Path, bytes: &[u8]) -> Result<Verdict, String> {
    match PoseDb::from_bytes(bytes, path) {
        Err(e) => {
            message(&e);
            Ok(Verdict::Rejected)
        }
        Ok(db) => {
            let problems = header_value_problems(&db.header);
            if !problems.is_empty() {
                return Err(format!("a header the loader accepted holds: {}", problems.join("; ")));
            }
            check_hodb(path, bytes)
        }
    }
}

// ---------------------------------------------------------------- targets

struct Target {
    name: &'static str,
    /// Extension of the file the mutant is written to (the sniffing loaders read it).
    ext: &'static str,
    shape: Shape,
    seeds: Vec<Vec<u8>>,
    check: Check,
}

fn targets() -> &'static [Target] {
    static T: OnceLock<Vec<Target>> = OnceLock::new();
    T.get_or_init(|| {
        let take = small_take(4);
        let dir = tempfile::tempdir().unwrap();
        let hand = handover::demo::HandSkeleton::left();
        let mut glbs = vec![handover::demo::character_glb(&hand)];
        glbs.push(handover::rig::synth::synth_glb(&handover::rig::synth::SynthOptions::default()));
        let t = |name, ext, shape, seeds, check| Target { name, ext, shape, seeds, check };
        vec![
            t("edits_enc", "json", Shape::Text, edits_encoded_seeds(), check_edits as Check),
            t("mapping", "toml", Shape::Json, mapping_seeds(), check_mapping),
            t("c3d", "c3d", Shape::Binary, c3d_seeds(&take), check_c3d),
            t("trc", "trc", Shape::Text, vec![trc::to_string(&take).unwrap().into_bytes()], check_trc),
            t("motive", "csv", Shape::Text, vec![motive_seed(&take)], check_motive),
            t("qualisys", "tsv", Shape::Text, vec![qualisys_seed(&take)], check_qualisys),
            t("plain_csv", "csv", Shape::Text, vec![plain_csv_seed(&take)], check_plain_csv),
            t("bvh", "bvh", Shape::Text, vec![bvh_seed()], check_bvh),
            t("hodb", "hodb", Shape::Hodb, vec![hodb_seed(dir.path())], check_hodb),
            t("gltf", "glb", Shape::Glb, glbs, check_glb),
            t("edits", "json", Shape::Json, vec![edits_seed().to_json().into_bytes()], check_edits),
            t(
                "hodb_values",
                "hodb",
                Shape::HodbValues,
                vec![hodb_values_seed(dir.path())],
                check_hodb_values,
            ),
        ]
    })
}

fn target(name: &str) -> &'static Target {
    targets().iter().find(|t| t.name == name).unwrap_or_else(|| panic!("no fuzz target {name}"))
}

// ---------------------------------------------------------------- the guarded run

/// What went wrong with one input.
#[derive(Debug, Clone, PartialEq)]
enum Failure {
    Panic(String),
    Hang,
    Memory { peak_bytes: usize, limit_bytes: usize },
    Wrong(String),
}

impl Failure {
    fn kind(&self) -> &'static str {
        match self {
            Failure::Panic(_) => "panic",
            Failure::Hang => "hang",
            Failure::Memory { .. } => "memory",
            Failure::Wrong(_) => "wrong",
        }
    }
}

struct Run {
    outcome: Result<Verdict, Failure>,
    elapsed: Duration,
    peak_bytes: usize,
}

/// Panic messages of the mutants' threads go here instead of to stderr.
fn quiet_panics() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let fuzz = std::thread::current().name().is_some_and(|n| n.starts_with("fuzz-mutant"));
            if fuzz {
                let msg = info
                    .payload()
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| info.payload().downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                let at =
                    info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
                *LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()) = Some(format!("{msg}{at}"));
            } else {
                default(info);
            }
        }));
    });
}

static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);

/// The folder the mutant under test is written to: memory-backed where there is one.
fn work_dir() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let shm = Path::new("/dev/shm");
        let base = if shm.is_dir() { shm.to_path_buf() } else { std::env::temp_dir() };
        let d = base.join(format!("handover-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        eprintln!("fuzz: the mutant under test is kept in {}", d.display());
        d
    })
}

/// Runs `t`'s check on `bytes` on a thread of its own and judges it.
fn run_one(t: &'static Target, bytes: Vec<u8>) -> Run {
    quiet_panics();
    // made again after a passing run removed it
    std::fs::create_dir_all(work_dir()).unwrap();
    let path = work_dir().join(format!("mutant.{}", t.ext));
    std::fs::write(&path, &bytes).unwrap();
    let limit = memory_limit(bytes.len());
    BAD_MESSAGE.lock().unwrap_or_else(|e| e.into_inner()).take();
    let (tx, rx) = std::sync::mpsc::channel();
    let base = IN_USE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let start = Instant::now();
    let worker = std::thread::Builder::new().name(format!("fuzz-mutant-{}", t.name)).spawn(move || {
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| (t.check)(&path, &bytes)));
        let _ = tx.send(r);
    });
    let worker = worker.expect("cannot start a thread");
    let got = rx.recv_timeout(HANG_LIMIT);
    let elapsed = start.elapsed();
    let peak_bytes = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    let outcome = match got {
        Err(_) => Err(Failure::Hang), // the thread is left behind; the run reports it
        Ok(r) => {
            let _ = worker.join();
            match r {
                Err(_) => Err(Failure::Panic(
                    LAST_PANIC.lock().unwrap_or_else(|e| e.into_inner()).take().unwrap_or_default(),
                )),
                Ok(Err(wrong)) => Err(Failure::Wrong(wrong)),
                Ok(Ok(_)) if let Some(m) = BAD_MESSAGE.lock().unwrap_or_else(|e| e.into_inner()).take() => {
                    Err(Failure::Wrong(format!("an error message that is not one line: {m:?}")))
                }
                Ok(Ok(_)) if peak_bytes > limit => Err(Failure::Memory { peak_bytes, limit_bytes: limit }),
                Ok(Ok(v)) => Ok(v),
            }
        }
    };
    Run { outcome, elapsed, peak_bytes }
}

/// Shrinks a failing input while it fails the same way (chunks, then bytes, removed).
fn shrink(t: &'static Target, mut bytes: Vec<u8>, kind: &str) -> Vec<u8> {
    if kind == "hang" {
        return bytes; // each try would take the limit
    }
    let mut chunk = bytes.len() / 2;
    let mut tries = 0;
    while chunk >= 1 && tries < 2000 {
        let mut i = 0;
        let mut progressed = false;
        while i + chunk <= bytes.len() && tries < 2000 {
            let mut cand = bytes.clone();
            cand.drain(i..i + chunk);
            tries += 1;
            if matches!(&run_one(t, cand.clone()).outcome, Err(f) if f.kind() == kind) {
                bytes = cand;
                progressed = true;
            } else {
                i += chunk;
            }
        }
        if !progressed {
            chunk /= 2;
        }
    }
    bytes
}

#[derive(Default)]
struct Stats {
    mutants: usize,
    rejected: usize,
    later: usize,
    accepted: usize,
    failures: Vec<(String, Failure)>,
    max_time: Duration,
    max_peak_bytes: usize,
}

/// Runs `n` mutants of `t` from `seed`; failures are shrunk and kept under the target dir.
fn fuzz(t: &'static Target, n: usize, seed: u64) -> Stats {
    let mut rng = Rng(seed ^ t.name.bytes().fold(0u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64)));
    let mut s = Stats::default();
    // every seed is a valid file: else the mutants test little
    for (i, b) in t.seeds.iter().enumerate() {
        let r = run_one(t, b.clone());
        assert_eq!(r.outcome, Ok(Verdict::Accepted), "{} seed {i} is not accepted", t.name);
    }
    let others: Vec<&[u8]> = t.seeds.iter().map(|s| s.as_slice()).collect();
    let keep = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-failures");
    for k in 0..n {
        let seed_file = rng.pick(&t.seeds).clone();
        let bytes = make_mutant(&mut rng, t.shape, &seed_file, &others);
        let r = run_one(t, bytes.clone());
        s.mutants += 1;
        s.max_time = s.max_time.max(r.elapsed);
        s.max_peak_bytes = s.max_peak_bytes.max(r.peak_bytes);
        match r.outcome {
            Ok(Verdict::Rejected) => s.rejected += 1,
            Ok(Verdict::Later) => s.later += 1,
            Ok(Verdict::Accepted) => s.accepted += 1,
            Err(f) => {
                let small = shrink(t, bytes, f.kind());
                std::fs::create_dir_all(&keep).unwrap();
                let file = keep.join(format!("{}-{}-{k}.{}", t.name, f.kind(), t.ext));
                std::fs::write(&file, &small).unwrap();
                eprintln!(
                    "fuzz {}: mutant {k}: {f:?}; shrunk to {} bytes: {}",
                    t.name,
                    small.len(),
                    file.display()
                );
                s.failures.push((file.display().to_string(), f.clone()));
                if f == Failure::Hang || s.failures.len() >= 20 {
                    break;
                }
            }
        }
    }
    s
}

/// Fuzzes every target, prints a table and fails on any failure.
fn fuzz_all(per_target: &[(&str, usize)], seed: u64) {
    let _g = serial();
    let mut table =
        String::from("target      mutants  rejected  later  accepted  failures  max ms  peak KiB\n");
    let mut failures = Vec::new();
    for &(name, n) in per_target {
        let t = target(name);
        let s = fuzz(t, n, seed);
        let _ = writeln!(
            table,
            "{:<10} {:>8} {:>9} {:>6} {:>9} {:>9} {:>7.1} {:>9}",
            name,
            s.mutants,
            s.rejected,
            s.later,
            s.accepted,
            s.failures.len(),
            s.max_time.as_secs_f64() * 1e3,
            s.max_peak_bytes / 1024
        );
        failures.extend(s.failures.into_iter().map(|(f, e)| format!("{name}: {e:?} ({f})")));
    }
    eprintln!("{table}");
    if failures.is_empty() {
        let _ = std::fs::remove_dir_all(work_dir());
    }
    assert!(failures.is_empty(), "{} failing inputs:\n{}", failures.len(), failures.join("\n"));
}

/// The run in `cargo test`: sized to stay well under a minute in a debug build on two cores.
#[test]
fn fuzz_short() {
    fuzz_all(
        &[
            ("edits_enc", 1000),
            ("mapping", 1000),
            ("c3d", 6000),
            ("trc", 2000),
            ("motive", 2000),
            ("qualisys", 2000),
            ("plain_csv", 2000),
            ("bvh", 2000),
            ("hodb", 2000),
            ("gltf", 2000),
            ("edits", 2000),
            ("hodb_values", 2000),
        ],
        0x5EED_F022,
    );
}

/// 100 000 mutants: `cargo test --release --no-default-features --test fuzz -- --ignored --nocapture`
/// (`HANDOVER_FUZZ_SEED=<u64>` for other mutants than the fixed seed's).
#[test]
#[ignore]
fn fuzz_long() {
    fuzz_all(
        &[
            ("edits_enc", 5_000),
            ("mapping", 10_000),
            ("c3d", 30_000),
            ("trc", 10_000),
            ("motive", 10_000),
            ("qualisys", 10_000),
            ("plain_csv", 10_000),
            ("bvh", 10_000),
            ("hodb", 10_000),
            ("gltf", 10_000),
            ("edits", 10_000),
            ("hodb_values", 10_000),
        ],
        std::env::var("HANDOVER_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0x10C6_F022),
    );
}

/// Every input that ever failed, replayed: `<target>-<what>.<ext>` in `tests/fixtures/fuzz/`.
#[test]
fn fuzz_regressions() {
    let _g = serial();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/fuzz");
    let mut files: Vec<PathBuf> = match std::fs::read_dir(&dir) {
        Ok(d) => d.map(|e| e.unwrap().path()).filter(|p| p.is_file()).collect(),
        Err(_) => Vec::new(),
    };
    files.sort();
    let mut bad = Vec::new();
    for f in &files {
        let stem = f.file_name().unwrap().to_string_lossy().into_owned();
        let name = stem.split('-').next().unwrap();
        let r = run_one(target(name), std::fs::read(f).unwrap());
        if let Err(e) = r.outcome {
            bad.push(format!("{}: {e:?}", f.display()));
        }
    }
    if bad.is_empty() {
        let _ = std::fs::remove_dir_all(work_dir());
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The mutations change the file (else the counts above would be of the seeds).
#[test]
fn mutants_differ_from_their_seed_and_hit_numbers() {
    let _g = serial();
    let mut rng = Rng(1);
    let seed = b"a-X,a-Y,a-Z\n1.5,2,3\n".to_vec();
    let mut changed = 0;
    let mut numbers = 0;
    for _ in 0..200 {
        let m = mutate(&mut rng, &seed, &[], true);
        changed += usize::from(m != seed);
        let s = String::from_utf8_lossy(&m);
        numbers += usize::from(NUMBERS.iter().any(|n| n.len() > 2 && s.contains(n)));
    }
    assert!(changed > 180, "{changed} of 200 mutants differ");
    assert!(numbers > 10, "{numbers} of 200 mutants carry a parser-breaking number");
    assert_eq!(number_tokens(b"x 1.5e3,-2 a"), vec![(2, 7), (8, 10)]);
}

/// An error message of several lines is a failure of the mutant that produced it.
#[test]
fn an_error_message_of_several_lines_is_a_failure() {
    let _g = serial();
    fn two_lines(_: &Path, _: &[u8]) -> Result<Verdict, String> {
        message(&"first\nsecond");
        Ok(Verdict::Rejected)
    }
    static T: OnceLock<Target> = OnceLock::new();
    let t = T.get_or_init(|| Target {
        name: "two-lines",
        ext: "txt",
        shape: Shape::Text,
        seeds: vec![],
        check: two_lines,
    });
    let r = run_one(t, b"x".to_vec());
    assert_eq!(
        r.outcome,
        Err(Failure::Wrong("an error message that is not one line: \"first\\nsecond\"".into()))
    );
    // the next mutant starts clean
    let ok = run_one(target("trc"), target("trc").seeds[0].clone());
    assert_eq!(ok.outcome, Ok(Verdict::Accepted));
}
