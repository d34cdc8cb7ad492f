//! Integration tests: every bad input refused in one line (issue 22 items 10, 17, 19, 20, 21
//! and 23): a name given twice (a mapping's bone, a fixed set's marker), usage errors and
//! negative or non-finite numbers, errors that name their file even when its path holds a
//! newline, a search that says its work before it starts, and what a missing glTF validator
//! means for the user.

use std::path::{Path, PathBuf};
use std::process::Command;

use handover::method::synth;
use handover::rig::naming::MappingFile;
use handover::rig::synth::SynthOptions;

use crate::common::s;
use crate::rig::{load_bytes, write_tmp};

/// Exit code, stdout and stderr of `handover args`.
fn run(args: &[&str]) -> (Option<i32>, String, String) {
    run_in(Command::new(env!("CARGO_BIN_EXE_handover")).args(args))
}

fn run_in(c: &mut Command) -> (Option<i32>, String, String) {
    let out = c.output().expect("the binary runs");
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (out.status.code(), text(&out.stdout), text(&out.stderr))
}

/// `err` is one line that holds each of `wants`.
fn assert_one_line(err: &str, wants: &[&str]) {
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for w in wants {
        assert!(err.contains(w), "{w:?} missing from: {err}");
    }
}

/// A generated corpus (600 frames), a test take (90 frames) and their database (p = 20) in
/// `dir`.
fn setup(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let corpus = dir.join("corpus.trc");
    let test = dir.join("test.trc");
    handover::io::trc::write(&synth::hand_take(600, 1, &synth::SynthOptions::default()), &corpus).unwrap();
    handover::io::trc::write(&synth::hand_take(90, 2, &synth::SynthOptions::default()), &test).unwrap();
    let db = dir.join("db.hodb");
    let (code, _, err) =
        run(&["build-db", "--corpus", s(&corpus), "--align", "A0,A1,A2", "--p", "20", "--out", s(&db)]);
    assert_eq!(code, Some(0), "{err}");
    (corpus, db, test)
}

// ---------------------------------------------------------------- item 10: a name twice

#[test]
fn a_mapping_that_names_a_bone_twice_is_refused_naming_the_bone_and_the_file() {
    use handover::rig::naming::Convention;
    let o = SynthOptions { convention: Convention::Unreal, tips: false, ..Default::default() };
    let mut ch = load_bytes(&handover::rig::synth::synth_glb(&o), "u.glb").unwrap();
    let names = |f: &str| (1..=3).map(|i| format!("\"{f}_0{i}_l\"")).collect::<Vec<_>>().join(", ");
    let side = |middle: &str, hand: &str| {
        format!(
            "{{\"hand\": {hand}, \"thumb\": [{}], \"index\": [{}], \"middle\": [{middle}], \"ring\": [{}], \"pinky\": [{}]}}",
            names("thumb"),
            names("index"),
            names("ring"),
            names("pinky")
        )
    };
    let mut refused = |json: String, bone: &str| {
        let m = MappingFile::parse(&json, Path::new("map.json")).unwrap();
        let e = ch.apply_mapping(&m, Path::new("dir/map.json")).expect_err(&json).to_string();
        assert_one_line(&e, &[&format!("bone \"{bone}\" is named twice"), "dir/map.json"]);
        assert!(e.ends_with("in dir/map.json"), "path last: {e}");
    };
    // the middle finger given the index's bones: two channels on each of three nodes
    refused(format!("{{\"left\": {}}}", side(&names("index"), "\"hand_l\"")), "index_01_l");
    // the hand named as a finger's bone
    refused(format!("{{\"left\": {}}}", side(&names("middle"), "\"thumb_01_l\"")), "thumb_01_l");
    // both sides mapped onto the same bones
    let left = side(&names("middle"), "\"hand_l\"");
    refused(format!("{{\"left\": {left}, \"right\": {left}}}"), "hand_l");
    // the same file without a repeat maps
    let ok = MappingFile::parse(&format!("{{\"left\": {left}}}"), Path::new("map.json")).unwrap();
    ch.apply_mapping(&ok, Path::new("map.json")).unwrap();
}

#[test]
fn table_refuses_a_fixed_set_that_names_a_marker_twice_as_reconstruct_does() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, db, test) = setup(dir.path());
    let (code, out, err) = run(&[
        "table",
        "--corpus",
        s(&corpus),
        "--test",
        s(&test),
        "--align",
        "A0,A1,A2",
        "--p",
        "10",
        "--m",
        "1",
        "--fixed",
        "F0J3,F1J3,F0J3",
    ]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert_one_line(&err, &["marker \"F0J3\" appears twice in the fixed set"]);
    assert_eq!(out, "", "refused before Table 1 is computed");
    // reconstruct says the same of its set
    let rec = dir.path().join("rec.trc");
    let (code, _, err) =
        run(&["reconstruct", "--db", s(&db), "--input", s(&test), "--set", "F0J3,F0J3", "--out", s(&rec)]);
    assert_eq!(code, Some(1), "{err}");
    assert_one_line(&err, &["marker \"F0J3\" appears twice in the set"]);
}

// ---------------------------------------------------------------- item 17: usage errors

#[test]
fn usage_errors_are_one_line_and_exit_2_and_a_negative_number_is_named() {
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["build-db", "--corpus", "c.trc", "--out", "db.hodb", "--p", "-1"],
            &["invalid value '-1' for '--p <P>'", "a whole number of 0 or more"],
        ),
        (&["search", "--db", "a", "--test", "b", "--m", "-3"], &["'-3'", "--m <M>"]),
        (&["table", "--corpus", "c.trc", "--test", "t.trc", "--p", "10,-5"], &["'-5'", "--p <P>"]),
        (
            &["search", "--db", "a", "--test", "b", "--m", "2", "--device", "tpu"],
            &["invalid value 'tpu' for '--device <DEVICE>' [possible values: auto, cpu, gpu]", "tip:"],
        ),
        (
            &["search", "--dbb", "x"],
            &["unexpected argument '--dbb' found", "tip: a similar argument exists: '--db'"],
        ),
        (
            &["reconstruct"],
            &[
                "the following required arguments were not provided: --db <DB>, --set <SET>, --input <INPUT>, --out <OUT>",
            ],
        ),
    ];
    for (args, wants) in cases {
        let (code, out, err) = run(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert_eq!(out, "", "{args:?}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        assert_one_line(&err, wants);
        assert!(!err.contains("Usage:") && !err.contains("For more information"), "{args:?}: {err}");
    }
    // help and version are still clap's, on standard output, exit 0
    let (code, out, _) = run(&["search", "--help"]);
    assert_eq!(code, Some(0));
    assert!(out.contains("Usage: handover search") && out.lines().count() > 5, "{out}");
    let (code, out, _) = run(&["--version"]);
    assert_eq!((code, out.trim()), (Some(0), format!("handover {}", env!("CARGO_PKG_VERSION")).as_str()));
}

// ---------------------------------------------------------------- item 19: the file named

#[test]
fn errors_about_a_take_or_a_database_name_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let (_, db, test) = setup(dir.path());
    // more markers than the database's candidates: the database is named
    let (code, _, err) = run(&["search", "--db", s(&db), "--test", s(&test), "--m", "30"]);
    assert_eq!(code, Some(1), "{err}");
    assert_one_line(&err, &["the database has 20 candidate markers"]);
    assert!(err.trim_end().ends_with(&format!(" in {}", s(&db))), "{err}");

    // an input without a marker of the set: the input is named
    let mut take = synth::hand_take(90, 2, &synth::SynthOptions::default());
    let j = take.marker_index("F0J3").unwrap();
    take.markers[j] = "ZZ".into();
    let lacking = dir.path().join("lacking.trc");
    handover::io::trc::write(&take, &lacking).unwrap();
    let rec = dir.path().join("rec.trc");
    let (code, _, err) =
        run(&["reconstruct", "--db", s(&db), "--input", s(&lacking), "--set", "F0J3,F1J3", "--out", s(&rec)]);
    assert_eq!(code, Some(1), "{err}");
    assert_one_line(&err, &["the input take lacks markers the database needs: F0J3"]);
    assert!(err.trim_end().ends_with(&format!(" in {}", s(&lacking))), "{err}");
    // one-shot handover says it once
    let demo = handover::demo::generate(3);
    let character = handover::demo::write_assets(&demo, dir.path()).unwrap();
    let glb = dir.path().join("out.glb");
    let (code, _, err) = run(&[
        "handover",
        "--db",
        s(&db),
        "--input",
        s(&lacking),
        "--set",
        "F0J3,F1J3",
        "--character",
        s(&character),
        "--out",
        s(&glb),
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert_one_line(&err, &["the input take lacks markers"]);
    assert_eq!(err.matches(s(&lacking)).count(), 1, "{err}");

    // an input whose set markers are never there: no frame matched, the input named
    let mut take = synth::hand_take(90, 2, &synth::SynthOptions::default());
    let set: Vec<usize> = ["F0J3", "F1J3"].iter().map(|n| take.marker_index(n).unwrap()).collect();
    for f in 0..take.n_frames() {
        for &m in &set {
            take.set_missing(f, m);
        }
    }
    let empty = dir.path().join("empty-set.trc");
    handover::io::trc::write(&take, &empty).unwrap();
    let (code, _, err) =
        run(&["reconstruct", "--db", s(&db), "--input", s(&empty), "--set", "F0J3,F1J3", "--out", s(&rec)]);
    assert_eq!(code, Some(1), "{err}");
    assert_one_line(&err, &["no frame of the input can be matched"]);
    assert!(err.trim_end().ends_with(&format!(" in {}", s(&empty))), "{err}");
}

#[test]
fn table_names_the_test_take_that_lacks_the_corpus_markers_once() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, _, _) = setup(dir.path());
    let mut take = synth::hand_take(90, 2, &synth::SynthOptions::default());
    let j = take.marker_index("F2J1").unwrap();
    take.markers[j] = "ZZ".into();
    let test = dir.path().join("lacking.trc");
    handover::io::trc::write(&take, &test).unwrap();
    let (code, _, err) = run(&[
        "table",
        "--corpus",
        s(&corpus),
        "--test",
        s(&test),
        "--align",
        "A0,A1,A2",
        "--p",
        "10",
        "--m",
        "1",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert_one_line(&err, &["the test take lacks the database's markers: F2J1"]);
    assert!(err.trim_end().ends_with(&format!(" in {}", s(&test))), "{err}");
    assert_eq!(err.matches("test take").count(), 1, "said once: {err}");
}

#[test]
fn a_path_holding_a_newline_stays_on_the_one_line_of_its_error() {
    let dir = tempfile::tempdir().unwrap();
    let odd = dir.path().join("two\nlines\t.trc");
    std::fs::write(&odd, "not a capture\n").unwrap();
    let missing = dir.path().join("gone\r\n.trc");
    let db = dir.path().join("db.hodb");
    for corpus in [&odd, &missing] {
        let (code, _, err) = run(&["build-db", "--corpus", s(corpus), "--p", "3", "--out", s(&db)]);
        assert_eq!(code, Some(1), "{err}");
        let shown = s(corpus).replace('\n', "\\n").replace('\r', "\\r").replace('\t', "\\t");
        assert_one_line(&err, &[&shown]);
    }
    let (code, out, err) = run(&["inspect", s(&odd)]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert_one_line(&err, &["1 of 1 file could not be read", "two\\nlines\\t.trc"]);
}

// ---------------------------------------------------------------- item 20: finite numbers

#[test]
fn non_finite_numbers_are_refused_when_the_options_are_parsed() {
    let fit = ["fit", "--character", "c.glb", "--markers", "m.trc", "--out", "o.glb"];
    let compare = ["compare", "--corpus", "c.trc", "--test", "t.trc"];
    let cases: Vec<(Vec<&str>, &str)> = vec![
        ([&fit[..], &["--simplify", "NaN"]].concat(), "--simplify <TOL>"),
        ([&fit[..], &["--simplify", "inf"]].concat(), "--simplify <TOL>"),
        ([&fit[..], &["--simplify", "1e39"]].concat(), "--simplify <TOL>"),
        (
            vec!["build-db", "--corpus", "c.trc", "--out", "d.hodb", "--p", "5", "--min-coverage", "NaN"],
            "--min-coverage",
        ),
        ([&compare[..], &["--holdout", "nan"]].concat(), "--holdout"),
        ([&compare[..], &["--drop", "0,NaN"]].concat(), "--drop"),
        ([&compare[..], &["--ridge", "inf"]].concat(), "--ridge"),
        ([&compare[..], &["--ridge-adapt", "NaN"]].concat(), "--ridge-adapt"),
        ([&compare[..], &["--transition", "-inf"]].concat(), "--transition"),
        (vec!["inspect", "--rate", "NaN", "x.csv"], "--rate <HZ>"),
    ];
    for (args, option) in &cases {
        let (code, _, err) = run(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert_one_line(&err, &[option, "wants a finite number"]);
    }
}

// ---------------------------------------------------------------- item 21: the search's work

#[test]
fn a_search_says_its_work_and_time_before_it_starts_and_refuses_too_much() {
    let dir = tempfile::tempdir().unwrap();
    let (_, db, test) = setup(dir.path());
    // standard error is a pipe here, not a terminal: a quick search keeps it for its errors
    let (code, out, err) = run(&["search", "--db", s(&db), "--test", s(&test), "--m", "3"]);
    assert_eq!((code, err.as_str()), (Some(0), ""), "{out}");
    assert!(out.contains("1140 subsets of 3 markers"), "{out}");
    // one estimated above --announce-after-s (10 s by default) says its plan before it starts,
    // with --json too
    for json in [false, true] {
        let mut args =
            vec!["search", "--db", s(&db), "--test", s(&test), "--m", "3", "--announce-after-s", "0"];
        if json {
            args.push("--json");
        }
        let (code, _, err) = run(&args);
        assert_eq!(code, Some(0), "{err}");
        assert_one_line(
            &err,
            &[
                "search: 1140 subsets × 90 frames × (20 poses + 50) = 7.182e6 subset·frame·pose",
                "s on two cores",
            ],
        );
    }
    // over the bound: one line with the figures and the option that raises it, nothing else
    let (code, out, err) =
        run(&["search", "--db", s(&db), "--test", s(&test), "--m", "3", "--max-work", "1000"]);
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(out, "");
    assert_one_line(
        &err,
        &["1140 subsets × 90 test frames × (20 poses + 50)", "over the limit of 1000", "--max-work"],
    );
}

// ---------------------------------------------------------------- item 23: no validator

#[test]
fn a_fit_without_the_validator_says_the_file_was_not_validated_and_how_to_install_it() {
    let dir = tempfile::tempdir().unwrap();
    let demo = handover::demo::generate(3);
    let character = handover::demo::write_assets(&demo, dir.path()).unwrap();
    let markers = dir.path().join("take.trc");
    handover::io::trc::write(&demo.test.select_frames(0..60).unwrap(), &markers).unwrap();
    let out = dir.path().join("out.glb");
    let fit = |script: &Path| {
        run_in(
            Command::new(env!("CARGO_BIN_EXE_handover"))
                .args(["fit", "--markers", s(&markers), "--character", s(&character), "--out", s(&out)])
                .env("HANDOVER_GLTF_VALIDATOR", script),
        )
    };
    // no script where the variable points
    let nowhere = dir.path().join("nowhere/gltf-validate.mjs");
    let (code, text, err) = fit(&nowhere);
    assert_eq!(code, Some(0), "{err}");
    let line = text.lines().find(|l| l.starts_with("glTF-Validator: ")).unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("not validated: the Khronos glTF validator is not installed"), "{line}");
    assert!(line.contains(&format!("there is no {}", s(&nowhere))), "{line}");
    assert!(
        line.contains("install Node.js and run `npm ci` in ") && line.contains("HANDOVER_GLTF_VALIDATOR"),
        "{line}"
    );
    assert!(!line.contains("cd .ci"), "{line}");
    // the script without its package beside it
    let script = write_tmp(dir.path(), "gltf-validate.mjs", b"// not run\n");
    let (_, text, _) = fit(&script);
    assert!(text.contains(&format!("{} has no node_modules/gltf-validator", s(dir.path()))), "{text}");
}
