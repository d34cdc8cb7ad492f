//! Integration tests: the hand's side is kept and checked end to end (issue 22 items 7, 8, 12).
//! A database of one hand refuses a take of the other in every command that applies it; the
//! marker files `reconstruct` writes record their side, which `fit` and `inspect` honour; a
//! character whose first finger bones all sit at the hand's origin is refused, not a panic.
//!
//! The hands are the synth character's, as virtual joint markers named the way a ManipNet BVH
//! names them: the names carry no side, so only the file name or the file's own record can.

use std::path::{Path, PathBuf};

use handover::layout::Side;
use handover::method::posedb::PoseDb;
use handover::ops::OpsError;
use handover::ops::corpus::{HeldBy, check_db_hand, load_take};
use handover::ops::reconstruct::{MethodChoice, reconstruct};
use handover::rig::Character;
use handover::rig::fit::{FitOptions, fit_hand};
use handover::rig::synth::{SynthOptions, bone_name, hand_name, synth_glb};
use handover::take::Take;
use handover::work::Work;
use serde_json::Value;

use crate::common::s;
use crate::rig::{Markers, manipnet_take, patched_glb, run_cli, synth_truth, virtual_take, write_tmp};

/// The synth character's `side` hand moving through `frames` frames, as ManipNet-named joint
/// markers (no side in the names).
fn manipnet_hand(side: Side, frames: usize) -> Take {
    let ch =
        Character::from_slice(&synth_glb(&SynthOptions::default()), Path::new("."), Path::new("rig.glb"))
            .unwrap();
    let truth = synth_truth(&ch, side, frames);
    let (take, _) = virtual_take(&ch, side, &truth, Markers::Joints, 1.0);
    manipnet_take(&take)
}

/// The command's exit code and stderr.
fn cli(args: &[&str]) -> (Option<i32>, String) {
    let o = run_cli(args);
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Files in `dir`: a left-hand corpus and database, the synth character, and a left- and a
/// right-hand take named as such.
struct Hands {
    dir: tempfile::TempDir,
    left_db: PathBuf,
    left: PathBuf,
    right: PathBuf,
    rig: PathBuf,
}

const SET: &str = "INDEX_DIP_FE_end,THUMB_IP_FE_end";

fn hands() -> Hands {
    let dir = tempfile::tempdir().unwrap();
    let corpus = dir.path().join("corpus_leftHand.trc");
    handover::io::trc::write(&manipnet_hand(Side::Left, 240), &corpus).unwrap();
    let left = dir.path().join("take_leftHand.trc");
    handover::io::trc::write(&manipnet_hand(Side::Left, 50), &left).unwrap();
    let right = dir.path().join("take_rightHand.trc");
    handover::io::trc::write(&manipnet_hand(Side::Right, 50), &right).unwrap();
    let left_db = dir.path().join("left.hodb");
    let (code, err) = cli(&["build-db", "--corpus", s(&corpus), "--p", "60", "--out", s(&left_db)]);
    assert_eq!(code, Some(0), "{err}");
    let rig = write_tmp(dir.path(), "rig.glb", &synth_glb(&SynthOptions::default()));
    Hands { dir, left_db, left, right, rig }
}

/// One line, exit 1, naming both hands and the take.
fn assert_other_hand(code: Option<i32>, err: &str, take: &Path, what: &str) {
    assert_eq!(code, Some(1), "{what}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{what}: {err}");
    for want in ["the take is of the right hand", "the left hand", s(take)] {
        assert!(err.contains(want), "{what}: {want:?} missing from: {err}");
    }
}

#[test]
fn every_command_refuses_a_take_of_the_other_hand_than_the_database() {
    let h = hands();
    let d = h.dir.path();
    let (db, rig) = (s(&h.left_db), s(&h.rig));
    // the database's own hand passes
    let (code, err) = cli(&["search", "--db", db, "--test", s(&h.left), "--m", "2", "--top", "1"]);
    assert_eq!(code, Some(0), "{err}");
    let (code, err) = cli(&["search", "--db", db, "--test", s(&h.right), "--m", "2"]);
    assert_other_hand(code, &err, &h.right, "search");
    let out = d.join("out.trc");
    let (code, err) =
        cli(&["reconstruct", "--db", db, "--input", s(&h.right), "--set", SET, "--out", s(&out)]);
    assert_other_hand(code, &err, &h.right, "reconstruct");
    assert!(!out.exists(), "reconstruct wrote {}", out.display());
    let glb = d.join("out.glb");
    let args = ["handover", "--db", db, "--input", s(&h.right), "--set", SET, "--character", rig];
    let (code, err) = cli(&[&args[..], &["--out", s(&glb)]].concat());
    assert_other_hand(code, &err, &h.right, "handover");
    assert!(!glb.exists(), "handover wrote {}", glb.display());
    let corpus = d.join("corpus_leftHand.trc");
    let compare =
        ["compare", "--corpus", s(&corpus), "--m", "2", "--p", "20", "--drop", "0", "--methods", "nn"];
    let (code, err) = cli(&[&compare[..], &["--test", s(&h.right)]].concat());
    assert_eq!(code, Some(1), "compare: {err}");
    assert!(
        err.contains("the take is of the right hand, but the corpus takes are of the left hand"),
        "{err}"
    );
    assert!(err.trim_end().ends_with(s(&h.right)), "compare: path last: {err}");
    let (code, err) = cli(&["table", "--corpus", s(&corpus), "--test", s(&h.right), "--p", "20", "--m", "2"]);
    assert_eq!(code, Some(1), "table: {err}");
    assert!(
        err.contains("the take is of the right hand, but the corpus takes are of the left hand"),
        "{err}"
    );
}

/// The app calls the same ops functions as the command line: the check lives there.
#[test]
fn the_ops_the_app_calls_refuse_the_other_hand_naming_both() {
    let h = hands();
    let db = PoseDb::load(&h.left_db).unwrap();
    let right = load_take(&h.right).unwrap();
    let e = check_db_hand(&db, &right).unwrap_err();
    assert!(
        matches!(e, OpsError::OtherHand { take: Side::Right, held: Side::Left, by: HeldBy::Database, .. }),
        "{e}"
    );
    let set: Vec<String> = SET.split(',').map(String::from).collect();
    let choice = MethodChoice::new(handover::method::Method::Lwr);
    let e = reconstruct(&db, &right, &set, &choice, Work::none()).unwrap_err();
    assert!(matches!(e, OpsError::OtherHand { .. }), "{e}");
    let e = handover::ops::search::plan(&db, &right, &[2]).err().expect("the search is refused");
    assert!(matches!(e, OpsError::OtherHand { .. }), "{e}");
    reconstruct(&db, &load_take(&h.left).unwrap(), &set, &choice, Work::none()).unwrap();
}

/// Runs a command that fits (`fit`, `handover`) with `--json`; the side of the first hand fitted.
fn fitted_side(args: &[&str]) -> String {
    let o = run_cli(&[args, &["--json"]].concat());
    assert_eq!(o.status.code(), Some(0), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{args:?}: {e}"));
    v["hands"][0]["side"].as_str().unwrap_or_else(|| panic!("no side in {v}")).to_string()
}

#[test]
fn reconstruct_then_fit_fits_the_hand_the_one_shot_fits_and_inspect_names_it() {
    let h = hands();
    let d = h.dir.path();
    let rig = s(&h.rig);
    // a right-hand database, from a right-hand corpus named as such
    let corpus = d.join("corpus_rightHand.trc");
    handover::io::trc::write(&manipnet_hand(Side::Right, 240), &corpus).unwrap();
    let db = d.join("right.hodb");
    let (code, err) = cli(&["build-db", "--corpus", s(&corpus), "--p", "60", "--out", s(&db)]);
    assert_eq!(code, Some(0), "{err}");
    let one_shot = d.join("one.glb");
    let args = ["handover", "--db", s(&db), "--input", s(&h.right), "--set", SET, "--character", rig];
    assert_eq!(fitted_side(&[&args[..], &["--out", s(&one_shot)]].concat()), "Right");
    // written under a name that spells no side, TRC and C3D alike
    for ext in ["trc", "c3d"] {
        let out = d.join(format!("rec.{ext}"));
        let (code, err) =
            cli(&["reconstruct", "--db", s(&db), "--input", s(&h.right), "--set", SET, "--out", s(&out)]);
        assert_eq!(code, Some(0), "{ext}: {err}");
        assert_eq!(load_take(&out).unwrap().side, Some(Side::Right), "{ext}");
        let o = run_cli(&["inspect", s(&out), "--json"]);
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        let layouts = &v["files"][0]["layouts"];
        assert_eq!(layouts[0]["side"], "right", "{ext}: {layouts}");
        let glb = d.join(format!("fit-{ext}.glb"));
        let fit = ["fit", "--markers", s(&out), "--character", rig, "--out", s(&glb)];
        assert_eq!(fitted_side(&fit), "Right", "{ext}");
        // the file's side is kept: asking for the other hand is refused, not relabelled
        let (code, err) = cli(&[&fit[..], &["--hand", "L"]].concat());
        assert_eq!(code, Some(1), "{ext}: {err}");
        assert!(err.contains("no left hand") && err.contains("right (manipnet)"), "{ext}: {err}");
    }
    // a file of sideless names that records nothing: the file name says which hand
    assert_eq!(
        fitted_side(&["fit", "--markers", s(&h.right), "--character", rig, "--out", s(&one_shot)]),
        "Right"
    );
}

#[test]
fn marker_files_record_their_side_and_refuse_a_side_that_is_none() {
    let d = tempfile::tempdir().unwrap();
    let mut t = manipnet_hand(Side::Left, 3);
    for side in [Side::Left, Side::Right] {
        t.side = Some(side);
        for ext in ["trc", "c3d"] {
            let p = d.path().join(format!("x.{ext}"));
            match ext {
                "trc" => handover::io::trc::write(&t, &p).unwrap(),
                _ => handover::io::c3d::write(&t, &p).unwrap(),
            }
            let back = load_take(&p).unwrap();
            assert_eq!(back.side, Some(side), "{ext}");
            assert_eq!(back.positions_mm(), t.positions_mm(), "{ext}");
        }
    }
    // none recorded: none read, and the header is the standard one
    t.side = None;
    let text = handover::io::trc::to_string(&t).unwrap();
    assert!(!text.lines().nth(1).unwrap().contains("Hand"), "{text}");
    let p = d.path().join("none.trc");
    handover::io::trc::write(&t, &p).unwrap();
    assert_eq!(load_take(&p).unwrap().side, None);
    // a value that is no side is an error naming it
    t.side = Some(Side::Right);
    let bad = handover::io::trc::to_string(&t).unwrap().replacen("\tright\n", "\tmiddle\n", 1);
    let p = d.path().join("bad.trc");
    std::fs::write(&p, bad).unwrap();
    let e = load_take(&p).unwrap_err().to_string();
    assert!(e.contains("Hand") && e.contains("middle"), "{e}");
}

/// Found by the black-box test (issue 22 item 12): a character whose five first finger bones
/// sit at the hand bone's origin panicked at `rig/fit.rs:872` (index out of bounds).
#[test]
fn a_hand_whose_first_finger_bones_sit_at_its_origin_is_refused_naming_them() {
    let o = SynthOptions::default();
    let firsts: Vec<String> =
        handover::rig::naming::FINGERS.iter().map(|f| bone_name(&o, Side::Left, *f, 0)).collect();
    let flat = patched_glb(&o, |doc| {
        for n in doc["nodes"].as_array_mut().unwrap() {
            if n["name"].as_str().is_some_and(|name| firsts.iter().any(|f| f == name)) {
                n["translation"] = serde_json::json!([0.0, 0.0, 0.0]);
            }
        }
    });
    let dir = tempfile::tempdir().unwrap();
    let path = write_tmp(dir.path(), "flat.glb", &flat);
    let ch = Character::load(&path).unwrap();
    let good = Character::from_slice(&synth_glb(&o), Path::new("."), Path::new("rig.glb")).unwrap();
    let truth = synth_truth(&good, Side::Left, 10);
    let (take, layout) = virtual_take(&good, Side::Left, &truth, Markers::Joints, 1.0);
    let r = std::panic::catch_unwind(|| fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()));
    let e = r.expect("the fit does not panic").expect_err("the fit is refused").to_string();
    assert_eq!(e.lines().count(), 1, "{e}");
    for want in
        [hand_name(&o, Side::Left).as_str(), s(&path)].into_iter().chain(firsts.iter().map(String::as_str))
    {
        assert!(e.contains(want), "{want:?} missing from: {e}");
    }
    // the command line: one line, exit 1, nothing written
    let trc = dir.path().join("take.trc");
    handover::io::trc::write(&manipnet_take(&take), &trc).unwrap();
    let out = dir.path().join("out.glb");
    let (code, err) =
        cli(&["fit", "--character", s(&path), "--markers", s(&trc), "--hand", "L", "--out", s(&out)]);
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("all sit at one place") && err.contains(&firsts[2]), "{err}");
    assert!(!out.exists());
}
