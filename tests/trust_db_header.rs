//! Integration tests: a pose database's header is checked for its values, not only its
//! checksums (issue 22 item 9). A header edited and its checksums recomputed, with a hand size
//! no human has, an alignment marker among the candidates or counts that disagree, is refused
//! on load in one line naming every problem and the file, and the commands refuse it too.

use std::path::{Path, PathBuf};

use handover::method::posedb::{MAX_HAND_MM, MIN_HAND_MM, PoseDb, PoseDbHeader, SourceFile};
use handover::method::synth;

use crate::common::s;

/// A database of the demo-like synth hand built by the command line, with its source listed.
fn built(dir: &Path) -> (PoseDb, PathBuf, PathBuf) {
    let take = synth::hand_take(300, 5, &synth::SynthOptions::default());
    let corpus = dir.join("corpus.trc");
    handover::io::trc::write(&take, &corpus).unwrap();
    let db = dir.join("db.hodb");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["build-db", "--corpus", s(&corpus), "--align", "A0,A1,A2", "--p", "30", "--out", s(&db)])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    (PoseDb::load(&db).unwrap(), db, corpus)
}

/// The database `db` with its header edited by `edit`, written (checksums recomputed) to `path`.
fn edited(db: &PoseDb, path: &Path, edit: impl FnOnce(&mut PoseDbHeader)) -> PathBuf {
    let mut h = db.header.clone();
    edit(&mut h);
    std::fs::write(path, PoseDb::from_parts(h, db.poses_mm().to_vec()).to_bytes()).unwrap();
    path.to_path_buf()
}

/// A change of a header, applied once.
type Edit = Box<dyn FnOnce(&mut PoseDbHeader)>;

#[test]
fn header_values_no_database_can_hold_are_refused_behind_valid_checksums() {
    let dir = tempfile::tempdir().unwrap();
    let (db, _, test) = built(dir.path());
    assert!(db.header.corpus_hand_mm.is_some_and(|h| (MIN_HAND_MM..=MAX_HAND_MM).contains(&h)));
    let align = db.header.layout.align.clone();
    let first = db.markers()[0].clone();
    let cases: Vec<(&str, Edit, Vec<String>)> = vec![
        (
            "tiny-hand",
            Box::new(|h| h.corpus_hand_mm = Some(1e-30)),
            vec![format!(
                "corpus hand size 0.000000000000000000000000000001 mm is not a human hand's ({MIN_HAND_MM} to {MAX_HAND_MM} mm)"
            )],
        ),
        (
            "huge-hand",
            Box::new(|h| h.corpus_hand_mm = Some(1e30)),
            vec!["corpus hand size 1000000000000000000000000000000 mm is not a human hand's".into()],
        ),
        (
            "align-candidate",
            Box::new({
                let a = align[1].clone();
                move |h| h.markers[0] = a
            }),
            vec![
                format!("alignment marker {:?} is also a candidate (a pose column)", align[1]),
                format!("the layout's candidate {first:?} has no pose column"),
            ],
        ),
        (
            "align-twice",
            Box::new({
                let a = align[0].clone();
                move |h| h.layout.align[2] = a
            }),
            vec![format!("alignment marker {:?} is named 2 times", align[0])],
        ),
        (
            "counts",
            Box::new(|h| {
                h.sources[0].frames_used += 1;
                h.origins[3].take = 7;
                h.layout.candidates.push("extra".into());
            }),
            vec![
                "pose 3 comes from take 7, but the database lists 1 source files".into(),
                "the source files used 301 frames, the corpus 300".into(),
                "the layout's candidate \"extra\" has no pose column".into(),
            ],
        ),
    ];
    for (name, edit, wants) in cases {
        let path = edited(&db, &dir.path().join(format!("{name}.hodb")), edit);
        let e = PoseDb::load(&path).unwrap_err().to_string();
        assert_eq!(e.lines().count(), 1, "{name}: {e}");
        assert!(e.starts_with("invalid pose database: "), "{name}: {e}");
        assert!(e.ends_with(s(&path)), "{name}: path last: {e}");
        for w in &wants {
            assert!(e.contains(w.as_str()), "{name}: {w:?} missing from: {e}");
        }
        // the search with it: the same one line, exit 1
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_handover"))
            .args(["search", "--db", s(&path), "--test", s(&test), "--m", "2"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        assert_eq!(err.trim(), format!("error: {e}"), "{name}");
    }
}

#[test]
fn a_database_of_takes_in_memory_lists_no_sources_and_is_not_held_to_them() {
    let dir = tempfile::tempdir().unwrap();
    let (db, _, _) = built(dir.path());
    let path = edited(&db, &dir.path().join("nosources.hodb"), |h| h.sources.clear());
    PoseDb::load(&path).unwrap();
    let path = edited(&db, &dir.path().join("more.hodb"), |h| {
        h.sources.push(SourceFile { path: "b.trc".into(), sha256: String::new(), frames_used: 0 })
    });
    PoseDb::load(&path).unwrap();
}
