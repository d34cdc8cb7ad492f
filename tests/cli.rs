//! Integration tests: cli — runs the built `handover` binary (`inspect --json` on real files,
//! error entries and exit codes).

use std::process::{Command, Output};

use serde_json::Value;

use crate::common::{s, shared_data};

fn handover(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handover")).args(args).output().expect("the handover binary runs")
}

#[test]
fn inspect_json_on_real_files() {
    let (Some(csv), Some(tsv)) = (
        shared_data("markers/guitar_nokov/Arpeggio.csv"),
        shared_data("markers/dfki_qualisys/recording.tsv"),
    ) else {
        return;
    };
    let out = handover(&["inspect", "--json", s(&csv), s(&tsv)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let files = v["files"].as_array().unwrap();
    assert_eq!(files.len(), 2);

    let g = &files[0];
    assert_eq!(g["path"], s(&csv));
    assert_eq!(g["format"], "plain_csv");
    assert_eq!(g["frames"], 2968);
    assert_eq!(g["rate_hz"], 120.0);
    assert_eq!(g["first_frame"], 1);
    assert_eq!((g["units"].as_str(), g["up_axis"].as_str()), (Some("mm"), Some("Z")));
    assert!((g["duration_s"].as_f64().unwrap() - 2968.0 / 120.0).abs() < 1e-9);
    let markers = g["markers"].as_array().unwrap();
    assert_eq!(markers.len(), 42);
    assert_eq!(markers[0]["name"], "Marker1");
    let rd1 = markers.iter().find(|m| m["name"] == "R-D1").unwrap();
    let f = rd1["missing_fraction"].as_f64().unwrap();
    assert!(f > 0.9 && f < 1.0, "R-D1 is missing most of Arpeggio: {f}");
    // both guitar hands are recognised, each with three alignment markers of its own side
    let layouts = g["layouts"].as_array().unwrap();
    let sides: Vec<&str> = layouts.iter().map(|l| l["side"].as_str().unwrap()).collect();
    assert_eq!(sides, vec!["left", "right"]);
    for (l, prefix) in layouts.iter().zip(["L-", "R-"]) {
        assert_eq!(l["preset"], "guitar");
        let align = l["align"].as_array().unwrap();
        assert_eq!(align.len(), 3);
        assert!(align.iter().all(|a| a.as_str().unwrap().starts_with(prefix)), "{align:?}");
        let cands = l["candidates"].as_array().unwrap();
        assert!(cands.len() >= 15 && cands.iter().all(|c| c.as_str().unwrap().starts_with(prefix)));
    }

    let q = &files[1];
    assert_eq!(q["format"], "qualisys_tsv");
    assert_eq!(q["frames"], 6000);
    assert_eq!(q["rate_hz"], 100.0);
    assert_eq!(q["markers"].as_array().unwrap().len(), 21);
    assert_eq!(q["duration_s"], 60.0);
    assert_eq!(q["layouts"][0]["side"], "right");
}

#[test]
fn inspect_json_on_binary_formats() {
    let (Some(c3d), Some(bvh)) =
        (shared_data("c3d/sample_02/pc_real.c3d"), shared_data("bvh/manipnet_hands/cup1_leftHand.bvh"))
    else {
        return;
    };
    let out = handover(&["inspect", "--json", s(&c3d), s(&bvh)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let (c, b) = (&v["files"][0], &v["files"][1]);
    assert_eq!((c["format"].as_str(), c["rate_hz"].as_f64()), (Some("c3d"), Some(50.0)));
    assert_eq!(c["markers"].as_array().unwrap().len(), 36);
    assert_eq!(b["format"], "bvh");
    assert_eq!(b["up_axis"], "Y");
    assert_eq!(b["layouts"][0]["side"], "left");
    if let Some(right) = shared_data("bvh/manipnet_hands/cup1_rightHand.bvh") {
        let out = handover(&["inspect", "--json", s(&right)]);
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["files"][0]["layouts"][0]["side"], "right", "{v}");
    }
}

#[test]
fn inspect_rate_option_and_text_output() {
    let Some(csv) = shared_data("markers/guitar_nokov/BendDual.csv") else { return };
    let out = handover(&["inspect", "--rate", "60", s(&csv)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("2310 frames at 60 Hz (38.500 s)"), "{text}");
    assert!(text.contains("39 markers"), "{text}");
    let bad = handover(&["inspect", "--rate", "-3", s(&csv)]);
    assert!(!bad.status.success());
}

#[test]
fn inspect_bad_file_gets_an_entry_and_a_nonzero_exit() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.trc");
    std::fs::write(
        &good,
        "PathFileType\t4\t(X/Y/Z)\tgood.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n\
         50\t50\t2\t1\tm\nFrame#\tTime\tLWRA\t\t\n\t\tX1\tY1\tZ1\n\n1\t0\t1\t2\t3\n2\t0.02\t\t\t\n",
    )
    .unwrap();
    let bad = dir.path().join("broken.tsv");
    std::fs::write(&bad, "NO_OF_FRAMES\t2\nNO_OF_MARKERS\t1\nFREQUENCY\tfast\nMARKER_NAMES\ta\n1\t2\t3\n")
        .unwrap();

    let out = handover(&["inspect", "--json", s(&good), s(&bad)]);
    assert!(!out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let files = v["files"].as_array().unwrap();
    assert_eq!(files[0]["format"], "trc");
    assert_eq!(files[0]["frames"], 2);
    assert_eq!(files[0]["units"], "m");
    assert_eq!(files[0]["up_axis"], "Y");
    assert_eq!(files[0]["markers"][0]["missing_fraction"], 0.5);
    assert_eq!(files[1]["path"], s(&bad));
    let err = files[1]["error"].as_str().unwrap();
    assert!(err.contains("FREQUENCY") && err.contains("fast"), "{err}");
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.starts_with("error: 1 of 2 files could not be read: "), "{stderr}");
    assert!(stderr.contains("broken.tsv"), "{stderr}");
    assert!(!stderr.contains("good.trc"), "{stderr}");

    // text mode: the good file still prints, the bad one gets its error line
    let out = handover(&["inspect", s(&bad), s(&good)]);
    assert!(!out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("format trc, 2 frames at 50 Hz"), "{text}");
    assert!(text.contains("error: Qualisys TSV: bad value \"fast\" for header \"FREQUENCY\""), "{text}");
    // the cause is printed once (in the listing); stderr only sums up
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.trim(), format!("error: 1 of 2 files could not be read: {}", s(&bad)), "{stderr}");

    let unknown = dir.path().join("notes.txt");
    std::fs::write(&unknown, "hello\n").unwrap();
    let out = handover(&["inspect", s(&unknown)]);
    assert!(!out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("error: unknown capture format") && text.contains("notes.txt"), "{text}");
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("1 of 1 file could not be read") && stderr.contains("notes.txt"), "{stderr}");

    // a directory and a missing file are readable errors too, never a panic
    let missing = dir.path().join("nope.trc");
    let out = handover(&["inspect", s(dir.path()), s(&missing)]);
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("error: cannot read") && text.contains("nope.trc"), "{text}");
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(stderr.contains("2 of 2 files could not be read"), "{stderr}");
}

#[test]
fn inspect_text_rate_is_rounded_and_manipnet_side_follows_the_file_name() {
    let dir = tempfile::tempdir().unwrap();
    let bvh = dir.path().join("x_rightHand.bvh");
    std::fs::write(
        &bvh,
        "HIERARCHY\nROOT WRIST\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n\
         JOINT INDEX_MCP\n{\nOFFSET 1 0 0\nJOINT INDEX_PIP_FE\n{\nOFFSET 1 0 0\nEnd Site\n{\nOFFSET 1 0 0\n}\n}\n}\n\
         JOINT PINKY_MCP\n{\nOFFSET 0 0 1\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.0093\n0 0 0\n",
    )
    .unwrap();
    let out = handover(&["inspect", s(&bvh)]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("1 frames at 107.527 Hz ("), "{text}");
    assert!(text.contains("hand layout: right hand (manipnet)"), "{text}");
    let out = handover(&["inspect", "--json", s(&bvh)]);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    // JSON keeps full precision (not the text output's 3 decimals)
    assert!((v["files"][0]["rate_hz"].as_f64().unwrap() - 1.0 / 0.0093).abs() < 1e-9, "{v}");
    assert_eq!(v["files"][0]["layouts"][0]["side"], "right");
}
