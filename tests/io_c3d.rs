//! Integration tests: io_c3d (the six c3d.org encodings, vendor quirks, round trips, fuzzing).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use glam::Vec3;
use handover::io::IoError;
use handover::io::c3d::testkit::{Enc, TestAnalog, to_bytes_as};
use handover::io::c3d::{self, C3dError, Processor};
use handover::take::{RawTake, Take, Units, UpAxis};
use handover::work::Work;
use proptest::prelude::*;

use crate::common::shared_data;

const ENCODINGS: [&str; 6] = ["pc_int", "dec_int", "sgi_int", "pc_real", "dec_real", "sgi_real"];

fn sample(name: &str) -> Option<PathBuf> {
    shared_data(&format!("c3d/{name}"))
}

/// A take in mm / Y-up with a deterministic pattern and some missing samples.
fn pattern_take(markers: usize, frames: usize, first_frame: i64) -> Take {
    let names = (0..markers).map(|i| format!("mk_{i}")).collect();
    let mut pos = Vec::with_capacity(markers * frames);
    let mut present = Vec::with_capacity(markers * frames);
    for f in 0..frames {
        for m in 0..markers {
            let t = f as f32 * 0.37 + m as f32;
            pos.push([t.sin() * 512.25, 900.0 + m as f32 * 0.001, -(t * 1.3).cos() * 77.7]);
            present.push((f * 7 + m * 3) % 11 != 0);
        }
    }
    Take::from_raw(RawTake {
        format: "generated",
        markers: names,
        rate_hz: 120.0,
        first_frame,
        units: Units::Mm,
        up: UpAxis::Y,
        pos,
        present,
        source: None,
    })
    .unwrap()
}

/// Median of the frame-to-frame steps (mm) of markers present in both frames: small
/// for real motion, huge when frames are misaligned (a wrong analog skip reads analog words as
/// points and shifts every later frame).
fn median_step_mm(t: &Take) -> f32 {
    let mut steps = Vec::new();
    for f in 1..t.n_frames() {
        for m in 0..t.n_markers() {
            if let (Some(a), Some(b)) = (t.get(f - 1, m), t.get(f, m)) {
                steps.push(a.distance(b));
            }
        }
    }
    steps.sort_by(f32::total_cmp);
    steps[steps.len() / 2]
}

fn assert_bit_exact(a: &Take, b: &Take) {
    assert_eq!(a.markers, b.markers);
    assert_eq!(a.n_frames(), b.n_frames());
    assert_eq!(a.present_mask(), b.present_mask());
    for (i, (p, q)) in a.positions_mm().iter().zip(b.positions_mm()).enumerate() {
        assert_eq!(p.map(f32::to_bits), q.map(f32::to_bits), "sample {i}: {p:?} vs {q:?}");
    }
}

#[test]
fn six_encodings_hold_the_same_capture() {
    let Some(dir) = sample("sample_02") else { return };
    let takes: Vec<Take> =
        ENCODINGS.iter().map(|e| c3d::load(&dir.join(format!("{e}.c3d"))).unwrap()).collect();
    let t0 = &takes[0];
    assert_eq!(t0.n_markers(), 36);
    assert_eq!(t0.n_frames(), 89);
    assert_eq!(t0.rate_hz, 50.0);
    assert_eq!(t0.first_frame, 1);
    assert_eq!(t0.up_read, UpAxis::Z);
    assert_eq!(t0.units_read, Units::Mm);
    assert_eq!(&t0.markers[..3], ["RFT1", "RFT2", "RFT3"]);
    // A capture of a walking subject: the markers are spread over metres, not near the origin.
    let spread = t0.positions_mm().iter().map(|p| Vec3::from_array(*p).length()).fold(0.0f32, f32::max);
    assert!(spread > 500.0, "{spread}");
    // 64 analog words follow the 36 points of every frame: skipped, so markers move smoothly.
    // (walking at 50 Hz: a median step of about 28 mm, 1.4 m/s)
    let step = median_step_mm(t0);
    assert!((10.0..50.0).contains(&step), "median step {step} mm");
    // int16 times POINT:SCALE = 0.28118: one quantum. The files do not hold identical numbers:
    // pc_int and sgi_int hold the same int16 words, the three float files the same floats, and
    // dec_int equals the float files, but pc_int/sgi_int differ from dec_int by one quantum in
    // 59 coordinates of 58 samples (in the files themselves, e.g. the z word of frame 3, marker 8 is 2043 in
    // pc_int and 2044 in dec_int). So: exact where the files agree, within |scale| (plus 1e-4 mm
    // of f32 rounding near 1 m) everywhere.
    let quantum = f32::from_bits(0x3e8f_f712);
    for (e, t) in ENCODINGS.iter().zip(&takes) {
        assert_eq!(t.markers, t0.markers, "{e}");
        assert_eq!(t.present_mask(), t0.present_mask(), "{e}: missing mask differs");
        let exact_with = match *e {
            "pc_int" | "sgi_int" => 0,
            _ => 3,
        };
        assert_bit_exact(t, &takes[exact_with]);
        let mut off_by_one = 0;
        for (p, q) in t.positions_mm().iter().zip(takes[0].positions_mm()) {
            for k in 0..3 {
                let d = (p[k] - q[k]).abs();
                assert!(d == 0.0 || (d - quantum).abs() < 1e-4, "{e}: {p:?} vs pc_int {q:?}");
                off_by_one += (d > 0.0) as usize;
            }
        }
        let expect = if exact_with == 0 { 0 } else { 59 };
        assert_eq!(off_by_one, expect, "{e}: coordinates one quantum off pc_int");
    }
    let missing = t0.present_mask().iter().filter(|p| !**p).count();
    eprintln!("sample_02: {missing} of {} samples missing", t0.present_mask().len());
}

#[test]
fn phoenix_golfswing_reads_despite_format_errors() {
    let Some(p) = sample("sample_13/golfswing.c3d") else { return };
    let t = c3d::load(&p).unwrap();
    // POINT:DATA_START is 0 (header block 7 is used) and POINT:FRAMES says 515: the header's
    // 514 frames are what the file holds.
    assert_eq!(t.n_markers(), 29);
    assert_eq!(t.n_frames(), 514);
    assert_eq!(t.markers[0], "Channel103");
    assert_eq!(t.up_read, UpAxis::Z);
    assert!((t.rate_hz - 107.527).abs() < 0.01, "{}", t.rate_hz);
    assert!(t.present_mask().iter().any(|p| *p));
    let step = median_step_mm(&t);
    assert!(step < 10.0, "median step {step} mm");
    // "Non-Z-up": the file says POINT:Y_SCREEN = +Z, but its data is X-up (x runs from 22 mm,
    // the club head at the ball, to 2.2 m, the club over the head; y and z span both signs).
    // The reader follows the parameters; a caller who knows better overrides the raw up axis.
    let mut raw = c3d::load_raw(&p, Work::none()).unwrap();
    assert_eq!(raw.up, UpAxis::Z);
    let xs = raw.pos.iter().zip(&raw.present).filter(|(_, ok)| **ok).map(|(p, _)| p[0]);
    let (lo, hi) = xs.fold((f32::MAX, f32::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)));
    assert!(lo > 0.0 && hi > 2000.0, "x from {lo} to {hi}");
    raw.up = UpAxis::X;
    let t = Take::from_raw(raw).unwrap();
    assert!(t.positions_mm().iter().zip(t.present_mask()).all(|(p, ok)| !ok || p[1] > 0.0));
}

#[test]
fn corrupt_parameter_section_reads_up_to_the_damage() {
    let Some(p) = sample("sample_18/bad_parameter_section.c3d") else { return };
    let t = c3d::load(&p).unwrap();
    assert_eq!(t.n_markers(), 45);
    assert_eq!(t.n_frames(), 332);
    assert_eq!(t.markers[0], "P1");
    assert_eq!(t.markers[44], "P45");
    assert_eq!(t.rate_hz, 120.0);
    let step = median_step_mm(&t);
    assert!(step < 20.0, "median step {step} mm (320 analog words a frame skipped)");
    // Damage before POINT:LABELS (at byte 3332) is an error naming the bad entry's offset.
    let mut bytes = std::fs::read(&p).unwrap();
    bytes[3332 + 1] = 0x11; // the LABELS entry's group id ...
    bytes[3332 + 2] = 0x00; // ... and a non-printable name
    let err = c3d::from_bytes(&bytes).unwrap_err();
    let C3dError::BadParameters { problems } = &err else { panic!("{err}") };
    assert_eq!(problems[0].offset, 3332, "{err}");
    assert!(err.to_string().contains("byte 3332"), "{err}");
    // Damage after the labels but before POINT:UNITS (byte 3869): the unit is unknown, so the
    // damage is still an error rather than a guess of millimetres.
    let mut bytes = std::fs::read(&p).unwrap();
    bytes[3869 + 2] = 0x01;
    let err = c3d::from_bytes(&bytes).unwrap_err().to_string();
    assert!(err.contains("byte 3869") && err.contains("POINT:UNITS not found"), "{err}");
    assert!(!err.contains("LABELS"), "{err}");
}

#[test]
fn load_error_is_one_line_naming_file_and_offset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.c3d");
    let bytes = c3d::to_bytes(&pattern_take(4, 300, 1)).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 4000]).unwrap();
    let err = c3d::load(&path).unwrap_err();
    assert!(matches!(err, IoError::C3d { cause: C3dError::Truncated { .. }, .. }), "{err}");
    let msg = err.to_string();
    assert!(!msg.contains('\n') && msg.contains("cut.c3d") && msg.contains("cut short at byte"), "{msg}");
    assert!(msg.ends_with(&path.display().to_string()), "path last: {msg}");
}

#[test]
fn round_trip_is_bit_exact_through_disk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rt.c3d");
    // > 1 MiB of frames so the streaming reader crosses chunk boundaries mid-file.
    let t = pattern_take(7, 12_000, 42);
    c3d::write(&t, &path).unwrap();
    let back = c3d::load(&path).unwrap();
    assert_bit_exact(&t, &back);
    assert_eq!(back.first_frame, 42);
    assert_eq!(back.rate_hz, 120.0);
    assert_eq!(back.up_read, UpAxis::Y);
    assert_eq!(back.format, "c3d");
    // the in-memory parse agrees with the streamed one
    let raw = c3d::from_bytes(&std::fs::read(&path).unwrap()).unwrap();
    assert_bit_exact(&Take::from_raw(raw).unwrap(), &back);
    // nothing but the output in the folder (the temporary file was renamed)
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["rt.c3d"]);
}

#[test]
fn long_captures_and_many_markers_round_trip() {
    // 70 000 frames: the header's u16 frame words saturate, TRIAL carries the count.
    let t = pattern_take(1, 70_000, 70_001);
    let back = Take::from_raw(c3d::from_bytes(&c3d::to_bytes(&t).unwrap()).unwrap()).unwrap();
    assert_bit_exact(&t, &back);
    assert_eq!(back.first_frame, 70_001);
    // 600 markers: LABELS, LABELS2, LABELS3.
    let t = pattern_take(600, 3, 1);
    let back = Take::from_raw(c3d::from_bytes(&c3d::to_bytes(&t).unwrap()).unwrap()).unwrap();
    assert_bit_exact(&t, &back);
}

#[test]
fn writer_never_replaces_its_source_nor_leaves_half_files() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("in.c3d");
    c3d::write(&pattern_take(2, 10, 1), &path).unwrap();
    let before = std::fs::read(&path).unwrap();
    let mut t = c3d::load(&path).unwrap();
    t.set_missing(0, 0);
    let err = c3d::write(&t, &path).unwrap_err();
    assert!(matches!(err, IoError::OutputRefused(_)), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    // a folder that does not exist: an error, and no file appears anywhere
    let bad = dir.path().join("nope/out.c3d");
    assert!(matches!(c3d::write(&t, &bad), Err(IoError::Write { .. })));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    // names C3D cannot hold are refused, not mangled
    let mut odd = pattern_take(1, 2, 1);
    odd.markers[0] = "trailing ".into();
    assert!(matches!(c3d::to_bytes(&odd), Err(C3dError::BadName { index: 0, .. })));
    let mut fast = pattern_take(1, 2, 1);
    fast.rate_hz = 1e300;
    assert!(matches!(c3d::to_bytes(&fast), Err(C3dError::RateTooLarge { .. })));
}

#[test]
fn load_honours_cancel() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.c3d");
    c3d::write(&pattern_take(3, 100, 1), &path).unwrap();
    let cancel = AtomicBool::new(true);
    let err = c3d::load_with(&path, Work::new(&cancel, &|_| {})).unwrap_err();
    assert!(matches!(err, IoError::C3d { cause: C3dError::Cancelled, .. }), "{err}");
}

/// A slowly moving take (steps of about 10 mm a frame) with gaps, at `rate_hz`.
fn slow_take(markers: usize, frames: usize, rate_hz: f64) -> Take {
    let names = (0..markers).map(|i| format!("s_{i}")).collect();
    let frames = (0..frames)
        .map(|f| {
            (0..markers)
                .map(|m| {
                    let t = f as f32;
                    ((f * 5 + m * 3) % 13 != 0).then(|| {
                        Vec3::new(
                            400.0 * (0.02 * t + m as f32).sin(),
                            900.0 + 100.0 * (0.03 * t + 0.5 * m as f32).cos(),
                            -50.0 + 3.0 * t + 10.0 * m as f32,
                        )
                    })
                })
                .collect()
        })
        .collect();
    Take::from_mm(names, rate_hz, frames).unwrap()
}

/// A file layout for the frame-stride tests: the point rate and the analog data each frame holds.
struct Layout {
    name: &'static str,
    point_rate: f64,
    analog: TestAnalog,
}

/// What header word 3 holds, how many analog samples each frame really stores, and whether
/// `ANALOG:RATE / POINT:RATE` is an integer: the layouts writers produce.
fn layouts() -> Vec<Layout> {
    let a = |rate_hz, samples_per_frame, header_word3| TestAnalog {
        channels: 16,
        rate_hz,
        samples_per_frame,
        header_word3,
    };
    vec![
        // The standard: header word 3 = all analog samples of a frame (16 channels x 8).
        Layout { name: "standard, 960/120 Hz", point_rate: 120.0, analog: a(960.0, 8, 128) },
        // Issue 11's vendor file: header word 3 = the channel count, 16 x 7 samples stored.
        Layout { name: "channel count in header, 840/120 Hz", point_rate: 120.0, analog: a(840.0, 7, 16) },
        // 1000/60 is not an integer: the parameters give no whole count, the header's 17
        // samples a frame are right (ezc3d truncates to 16 and misreads such files).
        Layout { name: "standard, 1000/60 Hz", point_rate: 60.0, analog: a(1000.0, 17, 272) },
        // ... and the vendor quirk at that ratio: 16 x 17 samples stored, 16 in the header.
        Layout { name: "channel count in header, 1000/60 Hz", point_rate: 60.0, analog: a(1000.0, 17, 16) },
        // ANALOG:USED and RATE describe 16 x 8 samples, but none are stored (header word 3 = 0).
        Layout { name: "stale ANALOG:USED, nothing stored", point_rate: 120.0, analog: a(960.0, 0, 0) },
    ]
}

const PROCESSORS: [Processor; 3] = [Processor::Intel, Processor::Dec, Processor::Sgi];
const INT_SCALE: f32 = 0.1;

/// Every frame's markers, not just the first frame's or the counts, must come back as written,
/// whichever way the file states its analog layout, in all six encodings.
#[test]
fn frame_stride_follows_the_analog_layout_the_file_holds() {
    for layout in layouts() {
        let t = slow_take(6, 60, layout.point_rate);
        for proc in PROCESSORS {
            for int_scale in [None, Some(INT_SCALE)] {
                let storage = if int_scale.is_some() { "int" } else { "float" };
                let case = format!("{}, {proc:?}, {storage}", layout.name);
                let enc = Enc { proc, int_scale, test_analog: Some(layout.analog) };
                let bytes = to_bytes_as(&t, enc).unwrap();
                let raw = c3d::from_bytes(&bytes).unwrap_or_else(|e| panic!("{case}: {e}"));
                let back = Take::from_raw(raw).unwrap_or_else(|e| panic!("{case}: {e}"));
                assert_eq!(back.n_frames(), t.n_frames(), "{case}");
                assert_eq!(back.markers, t.markers, "{case}");
                assert_eq!(back.present_mask(), t.present_mask(), "{case}: missing mask");
                for (i, (p, q)) in t.positions_mm().iter().zip(back.positions_mm()).enumerate() {
                    let (f, m) = (i / t.n_markers(), i % t.n_markers());
                    let ok = match int_scale {
                        None => p.map(f32::to_bits) == q.map(f32::to_bits),
                        Some(s) => (0..3).all(|k| (p[k] - q[k]).abs() <= s / 2.0 + 1e-3),
                    };
                    assert!(ok, "{case}: frame {f}, marker {m}: wrote {p:?}, read {q:?}");
                }
                let step = median_step_mm(&back);
                assert!(step < 20.0, "{case}: median step {step} mm");
            }
        }
    }
}

/// Data offset (from header word 9) and frame stride of a generated file, for the expected error.
fn stride_of(bytes: &[u8], markers: usize, analog_values: usize, int: bool) -> (u64, u64) {
    let data_offset = (u16::from_le_bytes([bytes[16], bytes[17]]) as u64 - 1) * 512;
    (data_offset, ((markers * 4 + analog_values) * if int { 2 } else { 4 }) as u64)
}

/// When the header's and the parameters' layouts disagree and the file's size fits neither, the
/// reader refuses, naming both strides and the bytes each needs, rather than guess.
#[test]
fn a_size_fitting_neither_analog_layout_is_refused() {
    let layout = &layouts()[1];
    let (markers, frames) = (6, 60);
    let t = slow_take(markers, frames, layout.point_rate);
    for int_scale in [None, Some(INT_SCALE)] {
        let enc = Enc { proc: Processor::Intel, int_scale, test_analog: Some(layout.analog) };
        let whole = to_bytes_as(&t, enc).unwrap();
        let (data_offset, header_stride) = stride_of(&whole, markers, 16, int_scale.is_some());
        let (_, param_stride) = stride_of(&whole, markers, 16 * 7, int_scale.is_some());
        let ends = (data_offset + frames as u64 * header_stride, data_offset + frames as u64 * param_stride);
        assert!(ends.0 + 512 < ends.1 && ends.1 <= whole.len() as u64);
        // A block of something else appended, and the last frame cut short.
        let mut longer = whole.clone();
        longer.extend_from_slice(&[0x55; 1024]);
        let cut = &whole[..ends.1 as usize - 10];
        for bytes in [&longer[..], cut] {
            let err = match c3d::from_bytes(bytes) {
                Ok(raw) => panic!("{} bytes: loaded {} samples, not refused", bytes.len(), raw.pos.len()),
                Err(e) => e,
            };
            let expect = C3dError::FrameStride {
                data_offset,
                frames: frames as u64,
                header_values: 16,
                header_stride,
                header_end: ends.0,
                param_values: 16 * 7,
                param_stride,
                param_end: ends.1,
                file_len: bytes.len() as u64,
            };
            assert_eq!(err, expect, "{err}");
            let msg = err.to_string();
            for n in [header_stride, param_stride, ends.0, ends.1, bytes.len() as u64] {
                assert!(msg.contains(&n.to_string()), "{n} not in: {msg}");
            }
        }
    }
    // Through `load`: one line, the path last.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("vendor.c3d");
    let enc = Enc { proc: Processor::Sgi, int_scale: Some(INT_SCALE), test_analog: Some(layout.analog) };
    let mut bytes = to_bytes_as(&t, enc).unwrap();
    bytes.extend_from_slice(&[0; 2048]);
    std::fs::write(&path, &bytes).unwrap();
    let err = c3d::load(&path).unwrap_err();
    assert!(matches!(err, IoError::C3d { cause: C3dError::FrameStride { .. }, .. }), "{err}");
    let msg = err.to_string();
    assert!(!msg.contains('\n') && msg.ends_with(&path.display().to_string()), "{msg}");
}

fn arb_take() -> impl Strategy<Value = Take> {
    (1usize..40, 1usize..30, 1i64..200_000, 1.0f64..2000.0).prop_flat_map(|(m, f, first, rate)| {
        let samples = prop::collection::vec(
            (
                any::<bool>(),
                // any finite f32, folded into what a take may hold (fmod is exact)
                prop::array::uniform3(any::<f32>().prop_filter("finite", |v| v.is_finite()).prop_map(|v| {
                    if v.abs() <= handover::take::MAX_POS_MM { v } else { v % handover::take::MAX_POS_MM }
                })),
            ),
            m * f,
        );
        let names = prop::collection::vec("[A-Za-z0-9_:. éß-]{0,20}[A-Za-z0-9_é]", m);
        (names, samples).prop_filter_map("unique names", move |(names, samples)| {
            let (present, pos) = samples.into_iter().unzip();
            Take::from_raw(RawTake {
                format: "generated",
                markers: names,
                rate_hz: rate,
                first_frame: first,
                units: Units::Mm,
                up: UpAxis::Y,
                pos,
                present,
                source: None,
            })
            .ok()
        })
    })
}

fn sample_file() -> Vec<u8> {
    c3d::to_bytes(&pattern_take(5, 20, 1)).unwrap()
}

proptest! {
    // 256 cases each by default; PROPTEST_CASES=30000 for a longer hunt.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..4096), magic in any::<bool>()) {
        let mut bytes = bytes;
        if magic && bytes.len() > 520 {
            bytes[0] = 2;
            bytes[1] = 0x50;
            bytes[512 + 3] = 84 + bytes[512 + 3] % 3;
        }
        let _ = c3d::from_bytes(&bytes);
    }

    #[test]
    fn mutated_files_never_panic(edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..12),
                                 cut in any::<prop::sample::Index>()) {
        let mut bytes = sample_file();
        for (i, v) in edits {
            let i = i.index(bytes.len());
            bytes[i] = v;
        }
        let _ = c3d::from_bytes(&bytes);
        let _ = c3d::from_bytes(&bytes[..cut.index(bytes.len())]);
    }

    #[test]
    fn round_trip_holds_for_arbitrary_takes(t in arb_take()) {
        let back = Take::from_raw(c3d::from_bytes(&c3d::to_bytes(&t).unwrap()).unwrap()).unwrap();
        prop_assert_eq!(&back.markers, &t.markers);
        prop_assert_eq!(back.present_mask(), t.present_mask());
        prop_assert_eq!(back.first_frame, t.first_frame);
        prop_assert_eq!(back.rate_hz as f32, t.rate_hz as f32);
        for (p, q) in t.positions_mm().iter().zip(back.positions_mm()) {
            prop_assert_eq!(p.map(f32::to_bits), q.map(f32::to_bits));
        }
    }
}

/// Path and size of the large-file measurement (see the README, C3D section), from the environment.
fn big_file() -> Option<(PathBuf, usize)> {
    let path = PathBuf::from(std::env::var_os("HANDOVER_C3D_BIG")?);
    let mb: usize = std::env::var("HANDOVER_C3D_BIG_MB").ok().and_then(|s| s.parse().ok()).unwrap_or(1000);
    Some((path, mb))
}

const BIG_MARKERS: usize = 40;

/// Writes the large measurement file: `HANDOVER_C3D_BIG=/tmp/big.c3d cargo test --release
/// --no-default-features --test tests -- --ignored --exact io_c3d::big_c3d_generate`.
#[test]
#[ignore = "tool for the large-file measurement in the README, C3D section"]
fn big_c3d_generate() {
    let Some((path, mb)) = big_file() else { panic!("set HANDOVER_C3D_BIG") };
    let frames = mb * 1_000_000 / (BIG_MARKERS * 16);
    let t = pattern_take(BIG_MARKERS, frames, 1);
    c3d::write(&t, &path).unwrap();
    assert!(std::fs::metadata(&path).unwrap().len() >= (frames * BIG_MARKERS * 16) as u64);
}

/// Loads it (run under `/usr/bin/time -v` for the peak RSS): `... --exact io_c3d::big_c3d_load`.
#[test]
#[ignore = "tool for the large-file measurement in the README, C3D section"]
fn big_c3d_load() {
    let Some((path, mb)) = big_file() else { panic!("set HANDOVER_C3D_BIG") };
    let frames = mb * 1_000_000 / (BIG_MARKERS * 16);
    let t = c3d::load(&path).unwrap();
    assert_eq!((t.n_frames(), t.n_markers()), (frames, BIG_MARKERS));
    let probe = pattern_take(BIG_MARKERS, 3, 1);
    assert_eq!(t.frame(2), probe.frame(2));
    eprintln!(
        "loaded {} samples = {} bytes of positions+mask",
        t.present_mask().len(),
        t.present_mask().len() * 13
    );
}
