//! Integration tests: the character side refuses what would make an invalid glTF (issue 11
//! item 10: accessors and views beyond their data, absurd counts, key times that are not
//! strictly increasing) and says where the alignment markers cannot fix the hand (item 12).

use std::path::Path;

use glam::Vec3;
use handover::layout::{HandLayout, Side};
use handover::ops::character::{ExportJob, fit_and_export};
use handover::rig::Character;
use handover::rig::export::{ExportOptions, KeyTimesError, export, key_times_s};
use handover::rig::fit::{ALIGN_MIN_HEIGHT_MM, Degeneracy, FitOptions, fit_hand};
use handover::rig::synth::{SynthOptions, synth_glb};
use handover::take::Take;
use handover::work::Work;
use serde_json::{Value, json};

use crate::common::s;
use crate::rig::{
    Markers, glb_json, load_bytes, manipnet_take, patched_glb, run_cli, synth_fit, synth_truth, validate,
    virtual_take, write_tmp,
};

/// Index of the input accessor of "wave" (animation 0, sampler 0) and of its buffer view.
fn wave_input(doc: &Value) -> (usize, usize) {
    let a = doc["animations"][0]["samplers"][0]["input"].as_u64().unwrap() as usize;
    (a, doc["accessors"][a]["bufferView"].as_u64().unwrap() as usize)
}

fn synth_doc() -> Value {
    let glb = synth_glb(&SynthOptions::default());
    let g = gltf::binary::Glb::from_slice(&glb).unwrap();
    serde_json::from_slice(&g.json).unwrap()
}

/// The load error of the synth character with its JSON changed by `edit`, as text.
fn load_error(name: &str, edit: impl FnOnce(&mut Value)) -> String {
    let bytes = patched_glb(&SynthOptions::default(), edit);
    match load_bytes(&bytes, name) {
        Ok(_) => panic!("{name} loaded"),
        Err(e) => e.to_string(),
    }
}

fn assert_has(text: &str, wants: &[&str]) {
    for w in wants {
        assert!(text.contains(w), "{w:?} missing from: {text}");
    }
}

#[test]
fn an_accessor_count_of_1e15_is_refused_naming_the_accessor() {
    let (a, v) = wave_input(&synth_doc());
    let e = load_error("count.glb", |d| d["accessors"][a]["count"] = json!(1_000_000_000_000_000u64));
    assert_has(&e, &[&format!("accessor {a} has count 1000000000000000, more than the"), "count.glb"]);
    assert!(e.ends_with("in count.glb"), "path last: {e}");
    // a count within the buffers' bytes but beyond its view is named with the view
    let e = load_error("count.glb", |d| d["accessors"][a]["count"] = json!(1000));
    assert_has(
        &e,
        &[&format!(
            "accessor {a} (1000 elements of 4 bytes, stride 4, from byte 0) needs 4000 bytes of buffer view {v}, which is 124 bytes long"
        )],
    );
    let e = load_error("zero.glb", |d| d["accessors"][a]["count"] = json!(0));
    assert_has(&e, &[&format!("accessor {a} has count 0")]);
}

#[test]
fn a_buffer_view_beyond_its_buffer_is_refused_naming_the_view() {
    let doc = synth_doc();
    let (_, v) = wave_input(&doc);
    let buffer_len = doc["buffers"][0]["byteLength"].as_u64().unwrap();
    let e = load_error("view.glb", |d| d["bufferViews"][v]["byteOffset"] = json!(buffer_len));
    assert_has(
        &e,
        &[
            &format!(
                "buffer view {v} spans bytes {buffer_len}..{} of buffer 0, which is {buffer_len} bytes long",
                buffer_len + 124
            ),
            "view.glb",
        ],
    );
    // the buffer itself longer than the BIN chunk
    let glb = synth_glb(&SynthOptions::default());
    let chunk = gltf::binary::Glb::from_slice(&glb).unwrap().bin.unwrap().len();
    let e = load_error("bin.glb", |d| d["buffers"][0]["byteLength"] = json!(chunk + 64));
    assert_has(&e, &[&format!("buffer 0 declares {} bytes but the GLB BIN chunk holds {chunk}", chunk + 64)]);
}

#[test]
fn an_accessor_beyond_its_view_is_refused_and_every_problem_is_named() {
    let doc = synth_doc();
    let (a, v) = wave_input(&doc);
    let out_acc = doc["animations"][0]["samplers"][0]["output"].as_u64().unwrap() as usize;
    let e = load_error("both.glb", |d| {
        d["accessors"][a]["byteOffset"] = json!(8);
        d["accessors"][out_acc]["count"] = json!(1_000_000_000_000_000u64);
    });
    assert_has(
        &e,
        &[
            &format!(
                "accessor {a} (31 elements of 4 bytes, stride 4, from byte 8) needs 132 bytes of buffer view {v}, which is 124 bytes long"
            ),
            &format!("accessor {out_acc} has count 1000000000000000"),
            "both.glb",
        ],
    );
    assert_eq!(e.lines().count(), 1, "{e}");
}

#[test]
fn an_accessor_of_another_type_than_its_role_is_refused_not_a_panic() {
    let (a, _) = wave_input(&synth_doc());
    let e = load_error("type.glb", |d| d["accessors"][a]["componentType"] = json!(5123));
    assert_has(
        &e,
        &[&format!(
            "accessor {a} is SCALAR UNSIGNED_SHORT, but the input of animation 0 sampler 0 must be SCALAR FLOAT"
        )],
    );
    let e = load_error("rot.glb", |d| {
        let o = d["animations"][0]["samplers"][0]["output"].as_u64().unwrap() as usize;
        d["accessors"][o]["type"] = json!("VEC3");
    });
    assert_has(&e, &["is VEC3 FLOAT, but the output of animation 0 sampler 0 must be VEC4"]);
}

#[test]
fn the_export_and_the_cli_refuse_a_faulty_character_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, ch, fit) = synth_fit(true);
    let doc = synth_doc();
    let (a, _) = wave_input(&doc);
    let bad = patched_glb(&SynthOptions::default(), |d| {
        d["accessors"][a]["count"] = json!(1_000_000_000_000_000u64)
    });
    let input = write_tmp(dir.path(), "bad.glb", &bad);
    // the export reads the file again: what it copies is checked there too
    let out = dir.path().join("out.glb");
    let e = export(&input, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &out).unwrap_err();
    assert_has(&e.to_string(), &[&format!("accessor {a} has count 1000000000000000"), s(&input)]);
    assert!(!out.exists());
    // the command line: one line, exit 1, no output
    let truth = synth_truth(&ch, Side::Left, 10);
    let (take, _) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let trc = dir.path().join("take.trc");
    handover::io::trc::write(&manipnet_take(&take), &trc).unwrap();
    let o =
        run_cli(&["fit", "--character", s(&input), "--markers", s(&trc), "--hand", "L", "--out", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert_has(&err, &[&format!("accessor {a} has count 1000000000000000")]);
    assert!(!out.exists());
}

// ---------------------------------------------------------------- key times

/// Fits the synth rig's left hand to `frames` frames of virtual markers at `rate_hz` and
/// exports a new animation to `out` through the ops layer.
fn fit_at(dir: &Path, rate_hz: f64, frames: usize, out: &Path) -> Result<Vec<f32>, String> {
    let input = write_tmp(dir, "rig.glb", &synth_glb(&SynthOptions::default()));
    let ch = Character::load(&input).unwrap();
    let truth = synth_truth(&ch, Side::Left, frames);
    let (mut take, layout) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    take.rate_hz = rate_hz;
    let job = ExportJob::new(input, out.to_path_buf());
    let (report, _) = fit_and_export(&take, &[layout], &job, Work::none()).map_err(|e| e.to_string())?;
    assert_eq!(report.export.keys, 15 * frames);
    let back = Character::load(out).unwrap();
    Ok(back.animations[back.animation_index("fingers").unwrap()].channels[0].times.clone())
}

#[test]
fn exports_at_the_extreme_rates_have_strictly_increasing_times_and_validate() {
    let dir = tempfile::tempdir().unwrap();
    for (rate_hz, frames) in [(handover::take::MAX_RATE_HZ, 3000), (1e-3, 40)] {
        let out = dir.path().join(format!("out_{rate_hz}.glb"));
        let times = fit_at(dir.path(), rate_hz, frames, &out).unwrap();
        assert_eq!(times.len(), frames);
        assert!(times.windows(2).all(|w| w[1] > w[0]), "{rate_hz} Hz: strictly increasing");
        assert_eq!(times[frames - 1], ((frames - 1) as f64 / rate_hz) as f32, "{rate_hz} Hz");
        let doc = glb_json(&out);
        let acc = &doc["accessors"][doc["animations"][1]["samplers"][0]["input"].as_u64().unwrap() as usize];
        assert_eq!(acc["max"][0].as_f64().unwrap() as f32, times[frames - 1], "{acc}");
        if let Some((errors, _, text)) = validate(&out) {
            assert_eq!(errors, 0, "{rate_hz} Hz: {text}");
        }
    }
}

#[test]
fn a_rate_whose_key_times_overflow_f32_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.glb");
    // frame 4 at 1e-38 Hz is 4e38 s, beyond f32's 3.4e38
    let e = fit_at(dir.path(), 1e-38, 6, &out).unwrap_err();
    assert_has(
        &e,
        &[
            "frame 4 at 0.00000000000000000000000000000000000001 Hz is at 4e38 s",
            "at most 4 frames",
            "has 6",
            s(&out),
        ],
    );
    assert!(!out.exists());
}

#[test]
fn a_take_too_long_for_f32_key_times_is_refused_naming_the_first_frame() {
    // measured: at 10 kHz frame 10240003 (1024.0003 s, 17 min) rounds to frame 10240002's
    // f32 (1024.000244 s, where f32 steps by 0.000122 s); at 120 Hz frame 15728642 (131072.017 s,
    // 36 h) to frame 15728641's (131072.016 s, steps of 0.0156 s)
    for (rate_hz, frame) in [(10_000.0, 10_240_003usize), (120.0, 15_728_642)] {
        let ok = key_times_s(frame, rate_hz).unwrap();
        assert!(ok.windows(2).all(|w| w[1] > w[0]), "{rate_hz} Hz");
        match key_times_s(frame + 1000, rate_hz) {
            Err(KeyTimesError::Repeated { frame: f, frames, .. }) => {
                assert_eq!((f, frames), (frame, frame + 1000), "{rate_hz} Hz")
            }
            other => panic!("{rate_hz} Hz: {other:?}"),
        }
    }
}

// ---------------------------------------------------------------- degenerate alignment markers

/// The synth rig's left hand, `frames` frames of joint markers, with a layout whose rigid
/// (alignment) markers are only WRIST, INDEX_0 and PINKY_0.
fn three_marker_take(frames: usize) -> (Character, Take, HandLayout) {
    let ch =
        Character::from_slice(&synth_glb(&SynthOptions::default()), Path::new("."), Path::new("rig.glb"))
            .unwrap();
    let truth = synth_truth(&ch, Side::Left, frames);
    let (take, mut layout) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let gone = ["THUMB_0", "MIDDLE_0", "RING_0"];
    layout.places.retain(|(n, _)| !gone.contains(&n.as_str()));
    layout.candidates.retain(|n| !gone.contains(&n.as_str()));
    (ch, take, layout)
}

/// `take` with marker `m` at `at(wrist, index, n)` in `frames`, `n` the unit vector from the
/// line wrist-index towards the marker (rigid with the hand).
fn moved(
    take: &Take,
    m: &str,
    frames: std::ops::RangeInclusive<usize>,
    at: impl Fn(Vec3, Vec3, Vec3) -> Vec3,
) -> Take {
    let mut t = take.clone();
    let (w, i, k) =
        (t.marker_index("WRIST").unwrap(), t.marker_index("INDEX_0").unwrap(), t.marker_index(m).unwrap());
    for f in frames {
        let (pw, pi, pk) = (t.get(f, w).unwrap(), t.get(f, i).unwrap(), t.get(f, k).unwrap());
        let u = (pi - pw).normalize();
        let n = ((pk - pw) - (pk - pw).dot(u) * u).normalize();
        t.set(f, k, at(pw, pi, n));
    }
    t
}

#[test]
fn collinear_or_coincident_alignment_markers_are_warned_per_frame_range() {
    let (ch, take, layout) = three_marker_take(80);
    let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
    assert_eq!(fit.alignment_warnings, vec![], "a clean take has no warning");
    // frames 20-39: PINKY_0 0.8 mm off the middle of WRIST-INDEX_0; frames 50-59: 0.5 mm from INDEX_0
    let t = moved(&take, "PINKY_0", 20..=39, |w, i, n| (w + i) / 2.0 + 0.8 * n);
    let t = moved(&t, "PINKY_0", 50..=59, |_, i, n| i + 0.5 * n);
    let fit = fit_hand(&ch, &t, &layout, &FitOptions::default(), Work::none()).unwrap();
    let text: Vec<String> = fit.alignment_warnings.iter().map(|w| w.to_string()).collect();
    assert_eq!(
        text,
        vec![
            "frames 20-39: alignment markers WRIST, INDEX_0, PINKY_0 are nearly collinear (height 0.8 mm)",
            "frames 50-59: alignment markers INDEX_0 and PINKY_0 coincide (0.5 mm apart), so WRIST, INDEX_0, PINKY_0 do not fix the hand's rotation",
        ]
    );
    let w = &fit.alignment_warnings[0];
    assert_eq!((w.first_frame, w.last_frame), (20, 39));
    match w.problem {
        Degeneracy::Collinear { height_mm } => assert!((height_mm - 0.8).abs() < 1e-3, "{height_mm}"),
        ref p => panic!("{p:?}"),
    }
}

#[test]
fn the_cli_prints_alignment_warnings_and_json_holds_them() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_tmp(dir.path(), "rig.glb", &synth_glb(&SynthOptions::default()));
    let ch = Character::load(&input).unwrap();
    let truth = synth_truth(&ch, Side::Left, 60);
    let (take, _) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    // every rigid marker of the manipnet layout (wrist, the knuckles, THUMB_CMC_AA a copy of
    // the thumb's) on the wrist-index line, the pinky's 0.3 mm off it, in frames 30-44
    let mut t = take.clone();
    let rigid = ["THUMB_0", "MIDDLE_0", "RING_0", "PINKY_0"];
    for (k, m) in rigid.iter().enumerate() {
        let off = if *m == "PINKY_0" { 0.3 } else { 0.0 };
        t = moved(&t, m, 30..=44, |w, i, n| w + (i - w) * (0.2 + 0.2 * k as f32) + off * n);
    }
    let trc = dir.path().join("take.trc");
    handover::io::trc::write(&manipnet_take(&t), &trc).unwrap();
    let out = dir.path().join("out.glb");
    let args = ["fit", "--character", s(&input), "--markers", s(&trc), "--hand", "L", "--out", s(&out)];
    let o = run_cli(&args);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<&str> = text.lines().filter(|l| l.contains("warning:")).collect();
    assert_eq!(lines.len(), 1, "{text}");
    assert!(lines[0].starts_with("  warning: frames 30-44: alignment markers WRIST, "), "{text}");
    assert!(lines[0].ends_with("are nearly collinear (height 0.3 mm)"), "{text}");
    let o = run_cli(&[&args[..], &["--json"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let w = &v["hands"][0]["alignment_warnings"];
    assert_eq!(w.as_array().unwrap().len(), 1, "{w}");
    assert_eq!((w[0]["first_frame"].as_u64(), w[0]["last_frame"].as_u64()), (Some(30), Some(44)), "{w}");
    assert_eq!(w[0]["kind"], "collinear", "{w}");
    assert_eq!(w[0]["markers"].as_array().unwrap().len(), 7, "{w}");
    assert_eq!(w[0]["markers"][6], "THUMB_CMC_AA", "{w}");
}

/// Deterministic uniform noise in ±`mm` (xorshift).
fn noise(state: &mut u32, mm: f64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 17;
    *state ^= *state << 5;
    (*state as f64 / u32::MAX as f64 - 0.5) * 2.0 * mm
}

/// Mean displacement (mm) of a point 80 mm out from the wrist (a fingertip) caused by aligning a
/// wrist, knuckle, knuckle triangle of 90 mm base and `height_mm` whose markers carry ±0.5 mm of
/// noise: the hand rotation that the alignment gets wrong, at the fingers.
fn tip_error_mm(height_mm: f64) -> f64 {
    use glam::{DQuat, DVec3};
    let model = [DVec3::ZERO, DVec3::new(90.0, 0.0, 0.0), DVec3::new(45.0, height_mm, 0.0)];
    let tip = DVec3::new(45.0, 0.0, 80.0);
    let mut state = 0x2545_f491u32;
    let trials = 400;
    let mut sum = 0.0;
    for k in 0..trials {
        let r = DQuat::from_euler(glam::EulerRot::YXZ, k as f64 * 0.7, k as f64 * 0.3, k as f64 * 0.11);
        let seen: Vec<DVec3> = model
            .iter()
            .map(|p| {
                r * *p + DVec3::new(noise(&mut state, 0.5), noise(&mut state, 0.5), noise(&mut state, 0.5))
            })
            .collect();
        let (s, q, t) = handover::rig::fit::umeyama(&seen, &model, Some(1.0)).unwrap();
        sum += ((s * (q * (r * tip)) + t) - tip).length();
    }
    sum / trials as f64
}

#[test]
fn the_alignment_error_grows_as_its_markers_line_up() {
    let errors: Vec<(f64, f64)> =
        [60.0, 40.0, 20.0, 10.0, 5.0, 2.0, 1.0, 0.5].iter().map(|&h| (h, tip_error_mm(h))).collect();
    for (h, e) in &errors {
        eprintln!("height {h} mm: fingertip error {e:.2} mm");
    }
    assert!(errors.windows(2).all(|w| w[1].1 > w[0].1), "{errors:?}");
    // the threshold: 4 times the error of a hand's 60 mm, within a clean fit's residual; a
    // quarter of it several times that
    assert!(errors[0].1 < 1.0, "{errors:?}");
    let at = tip_error_mm(ALIGN_MIN_HEIGHT_MM);
    assert!((2.0..3.0).contains(&at), "{at}");
    assert!(tip_error_mm(ALIGN_MIN_HEIGHT_MM / 4.0) > 8.0);
}
