//! Integration tests: a pose database that is written can be read back (issue 11 item 5). A
//! corpus sample whose square overflows is refused before clustering, naming the file, marker
//! and frame; the file's checksum covers the header, and a header that is wrong (rate, hand
//! size, repeated markers, counts) is refused on save and on load, naming the file last.

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::Vec3;
use handover::method::posedb::PoseDb;
use handover::ops::corpus::{LayoutChoice, load_corpus};
use handover::ops::database::{DbOptions, build_db};
use handover::work::Work;

use crate::common::{read_back_db, s, save_db};

/// Exit code and stderr of `handover args`.
fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_handover")).args(args).output().expect("the binary runs");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// 300 frames of the demo corpus as TRC (mm) in `dir`, with marker 5's x at frame index 40
/// set to `x_mm` when given; returns the file and that marker's name.
fn corpus(dir: &Path, name: &str, x_mm: Option<f32>) -> (PathBuf, String) {
    let mut take = handover::demo::generate(1).corpus.select_frames(0..300).unwrap();
    if let Some(x) = x_mm {
        let p = take.get(40, 5).unwrap();
        take.set(40, 5, Vec3::new(x, p.y, p.z));
    }
    let path = dir.join(name);
    handover::io::trc::write(&take, &path).unwrap();
    (path, take.markers[5].clone())
}

#[test]
fn a_sample_whose_square_overflows_is_refused_naming_file_marker_and_frame() {
    let dir = tempfile::tempdir().unwrap();
    // 1e30 mm squares to inf in f32 (the inertia was written as null); 3.4e38 mm overflows
    // already when aligned (the error ended in an empty path); 2e6 mm is past the bound
    for x in [1e30f32, 3.4e38, -3.4e38, 2e6] {
        let (path, marker) = corpus(dir.path(), "corpus.trc", Some(x));
        let out = dir.path().join("db.hodb");
        let (code, err) = run(&["build-db", "--corpus", s(&path), "--p", "10", "--out", s(&out)]);
        assert_eq!(code, Some(1), "{x}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{x}: one line: {err}");
        assert!(err.contains(&format!("marker {marker:?} at frame index 40")), "{x}: {err}");
        assert!(err.contains("1000000 mm"), "{x}: the bound is named: {err}");
        assert!(err.trim_end().ends_with(s(&path)), "{x}: path last: {err}");
        assert!(!err.contains("corrupt"), "{x}: {err}");
        assert!(!out.exists(), "{x}: no database written");
    }
    // within the bound the same corpus builds, and the database reads back
    let (path, _) = corpus(dir.path(), "corpus.trc", Some(9e5));
    let out = dir.path().join("db.hodb");
    let (code, err) = run(&["build-db", "--corpus", s(&path), "--p", "10", "--out", s(&out)]);
    assert_eq!(code, Some(0), "{err}");
    let db = read_back_db(&out);
    assert!(db.header.inertia_mm2.is_finite() && db.header.inertia_mm2 > 0.0, "{}", db.header.inertia_mm2);
}

/// A database of the demo corpus, saved (and read back) in `dir`.
fn saved_db(dir: &Path) -> (PoseDb, PathBuf) {
    let (path, _) = corpus(dir, "corpus.trc", None);
    let c = load_corpus(&[path], &LayoutChoice::default()).unwrap();
    let db = build_db(&c, &DbOptions::new(12), Work::none()).unwrap();
    let out = dir.join("db.hodb");
    save_db(&db, &out);
    (db, out)
}

/// The file's bytes with its JSON header replaced by `edit(header)` and the header length
/// fixed; everything after the header (poses, checksum) is kept as it was.
fn with_header(bytes: &[u8], edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let hlen = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[20..20 + hlen]).unwrap();
    edit(&mut header);
    let h = serde_json::to_vec(&header).unwrap();
    let mut out = bytes[..12].to_vec();
    out.extend_from_slice(&(h.len() as u64).to_le_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(&bytes[20 + hlen..]);
    out
}

type HeaderEdit = fn(&mut serde_json::Value);

#[test]
fn a_header_edited_behind_the_checksum_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (_, path) = saved_db(dir.path());
    let bytes = std::fs::read(&path).unwrap();
    let edits: [(&str, HeaderEdit); 3] = [
        ("rate", |h| h["rate_hz"] = serde_json::json!(60.0)),
        ("seed", |h| h["seed"] = serde_json::json!(7)),
        ("markers", |h| {
            let m = h["markers"][0].clone();
            h["markers"][1] = m;
        }),
    ];
    for (what, edit) in edits {
        let bad = dir.path().join(format!("{what}.hodb"));
        std::fs::write(&bad, with_header(&bytes, edit)).unwrap();
        let e = PoseDb::load(&bad).unwrap_err().to_string();
        assert!(e.contains("checksum"), "{what}: {e}");
        assert!(e.ends_with(s(&bad)), "{what}: path last: {e}");
        let (code, err) =
            run(&["search", "--db", s(&bad), "--test", s(&dir.path().join("corpus.trc")), "--m", "2"]);
        assert_eq!(code, Some(1), "{what}: {err}");
        assert!(err.contains("checksum") && err.trim_end().ends_with(s(&bad)), "{what}: {err}");
    }
}

#[test]
fn a_wrong_header_is_refused_on_save_with_every_problem() {
    let dir = tempfile::tempdir().unwrap();
    let (db, _) = saved_db(dir.path());
    let mut header = db.header.clone();
    header.markers[1] = header.markers[0].clone();
    header.rate_hz = 0.0;
    header.corpus_hand_mm = Some(0.0);
    let bad = PoseDb::from_parts(header, db.poses_mm().to_vec());
    let path = dir.path().join("bad.hodb");
    let e = bad.save(&path).unwrap_err().to_string();
    assert!(e.contains(&format!("marker {:?} appears 2 times", db.markers()[0])), "{e}");
    assert!(e.contains("frame rate 0 Hz"), "{e}");
    assert!(e.contains("hand size 0 mm"), "{e}");
    assert!(e.ends_with(s(&path)), "path last: {e}");
    assert!(!path.exists(), "nothing written");
}

#[test]
fn an_older_format_version_is_called_a_version_not_corrupt() {
    let dir = tempfile::tempdir().unwrap();
    let (_, path) = saved_db(dir.path());
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[8..12].copy_from_slice(&1u32.to_le_bytes());
    let old = dir.path().join("old.hodb");
    std::fs::write(&old, &bytes).unwrap();
    let e = PoseDb::load(&old).unwrap_err().to_string();
    assert!(e.contains("format version 1") && e.contains("build-db"), "{e}");
    assert!(!e.contains("corrupt"), "{e}");
    assert!(e.ends_with(s(&old)), "path last: {e}");
}
