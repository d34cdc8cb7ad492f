//! Integration tests: error messages say each thing once, on one line (issue 11 items 11 and
//! 13): a cause is not printed twice, a BVH's frame count is called one, and a corpus whose
//! takes are of different hands is refused, naming each file and its hand.

use std::path::PathBuf;
use std::process::Command;

use handover::method::synth;
use handover::ops::corpus::{LayoutChoice, load_corpus};
use handover::take::Take;

use crate::common::{s, shared_data};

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

#[test]
fn a_directory_given_as_a_take_is_one_line_that_says_its_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("db.hdb");
    let (code, err) = run(&["build-db", "--corpus", s(dir.path()), "--p", "10", "--out", s(&out)]);
    assert_said_once(code, &err, &["cannot read a directory, not a regular file"]);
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

/// A generated take with ManipNet's marker names (which carry no side: the file name does).
fn manipnet_take() -> Take {
    let mut names = vec!["WRIST", "INDEX_MCP", "PINKY_MCP", "THUMB_CMC_FE", "THUMB_CMC_AA", "THUMB_MCP_FE"]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
    names.extend(["THUMB_IP_FE", "THUMB_IP_FE_end"].map(String::from));
    for f in ["INDEX", "MIDDLE", "RING", "PINKY"] {
        for j in ["MCP", "PIP_FE", "DIP_FE", "DIP_FE_end"] {
            let n = format!("{f}_{j}");
            if !names.contains(&n) {
                names.push(n);
            }
        }
    }
    let t = synth::hand_take(40, 1, &synth::SynthOptions::default());
    let mut t = t.select_markers(&t.markers[..names.len()]).unwrap();
    t.markers = names;
    t
}

/// `load_corpus` of `paths` refuses the mix, naming each file with its hand.
fn assert_mixed_hands_refused(paths: &[PathBuf]) {
    let e = load_corpus(paths, &LayoutChoice::default()).unwrap_err().to_string();
    assert_eq!(e.lines().count(), 1, "{e}");
    for (p, side) in paths.iter().zip(["left", "right"]) {
        let name = p.file_name().unwrap().to_str().unwrap();
        assert!(e.contains(&format!("{side} hand: {}", p.display())), "{side} {name} missing from: {e}");
    }
}

#[test]
fn a_generated_corpus_of_a_left_and_a_right_hand_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let left = dir.path().join("cup_leftHand.trc");
    let right = dir.path().join("cup_rightHand.trc");
    let t = manipnet_take();
    handover::io::trc::write(&t, &left).unwrap();
    handover::io::trc::write(&t, &right).unwrap();
    // one hand twice is a corpus
    assert!(load_corpus(&[left.clone(), left.clone()], &LayoutChoice::default()).is_ok());
    assert_mixed_hands_refused(&[left.clone(), right.clone()]);
    // the command line says the same, on one line
    let out = dir.path().join("db.hdb");
    let (code, err) = run(&["build-db", "--corpus", s(&left), s(&right), "--p", "10", "--out", s(&out)]);
    assert_said_once(code, &err, &["cup_leftHand.trc", "cup_rightHand.trc"]);
    assert!(!out.exists());
}

#[test]
fn the_manipnet_cup1_left_and_right_hands_are_not_one_corpus() {
    let Some(dir) = shared_data("bvh/manipnet_hands") else { return };
    assert_mixed_hands_refused(&[dir.join("cup1_leftHand.bvh"), dir.join("cup1_rightHand.bvh")]);
}
