//! Integration tests: error messages say each thing once, on one line (issue 11 item 13): a
//! cause is not printed twice and a BVH's frame count is called one.

use std::path::Path;
use std::process::Command;

/// Exit code and stderr of `handover args`.
fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_handover")).args(args).output().expect("the binary runs");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Exit 1, one line on stderr holding each of `must`, and no clause said twice: the message
/// cut at its separators (`: `, ` in `) has no piece of more than a few letters twice.
fn assert_said_once(code: Option<i32>, err: &str, must: &[&str]) {
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for m in must {
        assert_eq!(err.matches(m).count(), 1, "{m:?} once in: {err}");
    }
    let pieces: Vec<&str> = err
        .trim_end()
        .split(": ")
        .flat_map(|p| p.split(" in "))
        .map(str::trim)
        .filter(|p| p.len() > 6)
        .collect();
    for (i, p) in pieces.iter().enumerate() {
        assert!(!pieces[i + 1..].contains(p), "{p:?} twice in: {err}");
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_directory_given_as_a_take_is_one_line_that_says_its_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("db.hdb");
    let (code, err) = run(&["build-db", "--corpus", s(dir.path()), "--p", "10", "--out", s(&out)]);
    assert_said_once(code, &err, &["os error 21"]);
    assert!(err.trim_end().ends_with(s(dir.path())), "path last: {err}");
}

/// A BVH of one position-only root and `frames_line` as its frame count line.
fn bvh(frames_line: &str, rows: &str) -> String {
    format!(
        "HIERARCHY\nROOT WRIST\n{{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n}}\nMOTION\n{frames_line}\nFrame Time: 0.01\n{rows}"
    )
}

#[test]
fn a_bad_bvh_line_is_named_once() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.bvh");
    std::fs::write(&p, bvh("Frames: 2", "1 2 3\n1 x 3\n")).unwrap();
    let out = dir.path().join("db.hdb");
    let (code, err) = run(&["build-db", "--corpus", s(&p), "--p", "10", "--out", s(&out)]);
    assert_said_once(code, &err, &["line 11", "\"x\""]);
    assert!(err.trim_end().ends_with("f.bvh"), "path last: {err}");
}

#[test]
fn a_negative_bvh_frame_count_is_not_called_a_bad_number() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.bvh");
    std::fs::write(&p, bvh("Frames: -1", "1 2 3\n")).unwrap();
    let out = dir.path().join("db.hdb");
    let (code, err) = run(&["build-db", "--corpus", s(&p), "--p", "10", "--out", s(&out)]);
    assert_said_once(code, &err, &["line 8", "\"-1\"", "not a frame count"]);
    assert!(!err.contains("finite"), "{err}");
}

#[test]
fn a_take_without_an_alignable_frame_is_refused_once() {
    let dir = tempfile::tempdir().unwrap();
    let demo = handover::demo::generate(3);
    let character = handover::demo::write_assets(&demo, dir.path()).unwrap();
    // two markers a frame, each marker in some frame: no frame has 3 rigid ones
    let mut take = demo.test.select_frames(0..60).unwrap();
    let n = take.n_markers();
    for f in 0..take.n_frames() {
        for m in (0..n).filter(|&m| m != (2 * f) % n && m != (2 * f + 1) % n) {
            take.set_missing(f, m);
        }
    }
    let markers = dir.path().join("take.trc");
    handover::io::trc::write(&take, &markers).unwrap();
    let out = dir.path().join("out.glb");
    let (code, err) = run(&[
        "fit",
        "--markers",
        s(&markers),
        "--character",
        s(&character),
        "--out",
        s(&out),
        "--no-calibrate",
    ]);
    assert_said_once(code, &err, &["no frame has 3 rigid hand markers"]);
}
