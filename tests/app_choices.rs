//! Integration tests: the app's session on what changes results (issue 24): pose edits across a
//! rebuild, the hand the data holds, the fit shown after an undo, recent files and removing a
//! take, broken characters dropped on a good one, and the app's database against `build-db`'s.
//! They drive the session as the app's commands do; none needs a graphics adapter.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use handover::app::commands::Command;
use handover::app::edits_ui::{EditCommand, edit_label};
use handover::app::session::{Level, Session};
use handover::app::state::UiState;
use handover::layout::Side;
use handover::method::edits::EditKind;

use crate::common::{s, shared_data};

fn session(ui: UiState) -> Session {
    Session::new(UiState { auto_build_demo: false, ..ui }, Arc::new(|_| {}))
}

fn run(s: &mut Session, c: Command) {
    s.apply(c);
    s.wait_for_jobs();
    // as the app does after each frame's commands
    s.record_undo();
}

fn errors(s: &Session) -> Vec<String> {
    s.log.iter().filter(|m| m.level == Level::Error).map(|m| m.text.clone()).collect()
}

fn said(s: &Session, part: &str) -> bool {
    s.log.iter().any(|m| m.text.contains(part))
}

/// The demo with a database of `p` poses, searched at m = 2, its best set selected.
fn demo(p: usize) -> Session {
    let mut s = session(UiState::default());
    run(&mut s, Command::OpenDemo);
    build_and_search(&mut s, p);
    s
}

fn build_and_search(s: &mut Session, p: usize) {
    s.ui.p = p;
    s.ui.m = 2;
    run(s, Command::BuildDb);
    run(s, Command::RunSearch);
    assert_eq!(errors(s), Vec::<String>::new());
    assert!(s.recon.is_some(), "the best set is reconstructed");
}

/// The hand markers of the shown result over frames `range` (world mm).
fn hand_range(s: &Session, range: std::ops::RangeInclusive<usize>) -> Vec<Option<glam::Vec3>> {
    let r = s.recon.as_ref().unwrap();
    let align = &s.db.as_ref().unwrap().db.header.layout.align;
    let cols: Vec<usize> =
        (0..r.synth.n_markers()).filter(|&c| !align.contains(&r.synth.markers[c])).collect();
    range.flat_map(|f| cols.iter().map(move |&c| r.synth.get(f, c))).collect()
}

fn max_gap(a: &[Option<glam::Vec3>], b: &[Option<glam::Vec3>]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(p, q)| p.unwrap().distance(q.unwrap())).fold(0.0, f32::max)
}

/// Issue 24 item 3: the app's pose edit named a pose by index, so after a rebuild at another p
/// the edited hand silently took another shape. The edit keeps its pose, and the list says it
/// is of another database.
#[test]
fn a_pose_edit_keeps_its_shape_after_a_rebuild_at_another_p() {
    let mut s = demo(50);
    run(&mut s, Command::Edit(EditCommand::Select(Some((100, 160)))));
    run(&mut s, Command::Edit(EditCommand::SetBlend(6)));
    run(&mut s, Command::Edit(EditCommand::AddPose(7)));
    assert_eq!(errors(&s), Vec::<String>::new());
    let EditKind::Pose(pick) = &s.editing.edits.edits[0].kind else { panic!("a pose edit") };
    assert_eq!(pick.index, 7);
    assert!(pick.is_from(&s.db.as_ref().unwrap().db.header.payload_sha256));
    let edited = hand_range(&s, 100..=160);
    assert!(!edit_label(&s.editing.edits.edits[0], &s).contains("another database"));

    build_and_search(&mut s, 100);
    let db = s.db.clone().unwrap();
    assert_eq!(db.info.p, 100);
    assert_eq!(s.recon.as_ref().unwrap().edits_applied, 1, "the edit applies to the new result");
    let gap = max_gap(&hand_range(&s, 100..=160), &edited);
    assert!(gap < 1e-3, "the edited hand changed by {gap} mm after the rebuild");
    let label = edit_label(&s.editing.edits.edits[0], &s);
    assert!(
        label.starts_with("pose 7 (database ") && label.ends_with("of another database (its pose is kept)"),
        "{label}"
    );

    // an old index-only sidecar: loaded, its poses taken from this database, and said so
    let dir = tempfile::tempdir().unwrap();
    let side = dir.path().join("old.edits.json");
    let v1 =
        r#"{"version": 1, "edits": [{"first": 100, "last": 160, "blend": 6, "kind": "pose", "pose": 7}]}"#;
    std::fs::write(&side, v1).unwrap();
    run(&mut s, Command::Edit(EditCommand::Load(side.clone())));
    assert_eq!(errors(&s), Vec::<String>::new());
    let note = format!("load edits: {} names database poses by index only (edit 0: pose 7;", side.display());
    assert!(said(&s, &note) && said(&s, "taken from this database (p = 100, "), "{:?}", s.log);
    let EditKind::Pose(pick) = &s.editing.edits.edits[0].kind else { panic!("a pose edit") };
    assert!(pick.is_from(&db.db.header.payload_sha256) && !pick.is_index_only());
    // saved again, the sidecar keeps the pose itself
    let saved = dir.path().join("new.edits.json");
    run(&mut s, Command::Edit(EditCommand::Save(saved.clone())));
    let text = std::fs::read_to_string(&saved).unwrap();
    assert!(
        text.contains("\"version\": 2")
            && text.contains("\"pose_mm\"")
            && text.contains(&db.db.header.payload_sha256)
    );
}

/// Issue 24 item 4: clicking the other hand on one-hand data wiped the database and the search
/// without a word. It is refused with a message and nothing is cleared.
#[test]
fn the_other_hand_on_one_hand_data_is_refused_and_clears_nothing() {
    let mut s = demo(50);
    assert_eq!(s.ui.side, Side::Left, "the demo is a left hand");
    let (db, rows) = (s.db.clone().unwrap(), s.search.as_ref().unwrap().rows.clone());
    run(&mut s, Command::SetSide(Side::Right));
    assert_eq!(s.ui.side, Side::Left);
    assert!(Arc::ptr_eq(s.db.as_ref().unwrap(), &db), "the database stays");
    assert_eq!(s.search.as_ref().map(|r| r.rows.clone()), Some(rows), "the search stays");
    assert!(s.recon.is_some());
    let msg = "hand: the takes hold no right hand (demo corpus (seed 1) holds only the left hand); the side stays left and nothing was cleared";
    assert!(s.messages.iter().any(|m| m.text == msg), "{:?}", s.messages);
}

/// Issue 24 item 4: a persisted "Left" was shown for ManipNet's right-hand takes. The side shown
/// is the data's, and the left hand is refused for them.
#[test]
fn manipnet_right_hand_takes_open_as_the_right_hand_whatever_side_was_persisted() {
    let Some(dir) = shared_data("bvh/manipnet_hands") else { return };
    let files: Vec<PathBuf> =
        ["cup1", "mug1"].iter().map(|t| dir.join(format!("{t}_rightHand.bvh"))).collect();
    let mut s = session(UiState { side: Side::Left, ..UiState::default() });
    run(&mut s, Command::OpenFiles(files));
    assert_eq!(errors(&s), Vec::<String>::new());
    assert_eq!(s.ui.side, Side::Right, "the takes' hand");
    assert_eq!(s.data.layout(s.ui.side).map(|l| l.side), Some(Side::Right));
    run(&mut s, Command::SetSide(Side::Left));
    assert_eq!(s.ui.side, Side::Right);
    assert!(said(&s, "holds only the right hand); the side stays right"), "{:?}", s.log);
}

/// Issue 24 item 5: after an undo the character view kept the fit of the undone picked set
/// ("fitted to LeftHandThumb1") while the marker views showed the row's set.
#[test]
fn after_an_undo_of_the_picks_the_character_shows_the_rows_fit() {
    let mut s = demo(50);
    let row = s.recon.as_ref().unwrap().set.clone();
    assert_eq!(s.fingers.as_ref().map(|f| f.set.clone()), Some(row.clone()), "the row's fit");
    let pick = s.data.candidates().into_iter().find(|c| !row.contains(c)).unwrap();
    run(&mut s, Command::TogglePick(pick.clone()));
    assert_eq!(s.fingers.as_ref().map(|f| f.set.clone()), Some(vec![pick]), "the picked set's fit");
    run(&mut s, Command::Undo);
    assert!(s.custom.picks.is_empty() && s.custom.result.is_none());
    assert_eq!(s.fingers.as_ref().map(|f| f.set.clone()), Some(row.clone()), "the row's fit again");
    // a cleared pick set, too
    run(&mut s, Command::Redo);
    run(&mut s, Command::ClearPicks);
    assert_eq!(s.fingers.as_ref().map(|f| f.set.clone()), Some(row));
}

fn write_demo_takes(dir: &Path) -> Vec<PathBuf> {
    let d = handover::demo::generate(1);
    let files: Vec<PathBuf> = ["a.trc", "b.trc", "c.trc"].iter().map(|n| dir.join(n)).collect();
    handover::io::trc::write(&d.corpus.select_frames(0..2400).unwrap(), &files[0]).unwrap();
    handover::io::trc::write(&d.corpus.select_frames(2400..4800).unwrap(), &files[1]).unwrap();
    handover::io::trc::write(&d.test.select_frames(0..300).unwrap(), &files[2]).unwrap();
    files
}

/// Issue 24 item 6: a recent file clicked again was appended to the session a second time and
/// wiped the database and the search; a take could not be removed.
#[test]
fn a_recent_file_is_not_added_twice_and_a_take_can_be_removed() {
    let dir = tempfile::tempdir().unwrap();
    let files = write_demo_takes(dir.path());
    let mut s = session(UiState::default());
    run(&mut s, Command::OpenFiles(vec![files[0].clone(), files[2].clone()]));
    assert_eq!(s.data.test.as_ref().map(|t| t.name.as_str()), Some("c.trc"));
    build_and_search(&mut s, 50);
    let db = s.db.clone().unwrap();
    // the recent-files entry of a take already open
    assert_eq!(s.ui.recent.len(), 2);
    let recent = s.ui.recent.clone();
    for p in &recent {
        run(&mut s, Command::OpenFiles(vec![p.clone()]));
    }
    let names = |s: &Session| s.data.corpus.iter().map(|t| t.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&s), ["a.trc"], "not added again");
    assert_eq!(s.data.test.as_ref().map(|t| t.name.as_str()), Some("c.trc"));
    assert!(
        Arc::ptr_eq(s.db.as_ref().unwrap(), &db) && s.search.is_some() && s.recon.is_some(),
        "nothing wiped"
    );
    assert!(said(&s, "a.trc is already in the corpus: not added again"), "{:?}", s.log);
    assert!(said(&s, "c.trc is already the test take: not added again"), "{:?}", s.log);
    // a new take joins the corpus; the database and the search stay, with a note
    run(&mut s, Command::OpenFiles(vec![files[1].clone()]));
    assert_eq!(names(&s), ["a.trc", "b.trc"]);
    assert!(Arc::ptr_eq(s.db.as_ref().unwrap(), &db) && s.search.is_some());
    assert!(said(&s, "they were built without b.trc; Build again to include it"), "{:?}", s.log);
    // and it can be removed again
    run(&mut s, Command::RemoveTake(Some(1)));
    assert_eq!(names(&s), ["a.trc"]);
    assert!(Arc::ptr_eq(s.db.as_ref().unwrap(), &db) && s.search.is_some());
    assert!(said(&s, "removed b.trc from the corpus; the database and the search were built with it"));
    // the test take goes with its search; the database stays
    run(&mut s, Command::RemoveTake(None));
    assert!(s.data.test.is_none() && s.search.is_none() && s.recon.is_none());
    assert!(Arc::ptr_eq(s.db.as_ref().unwrap(), &db));
    assert!(said(&s, "removed the test take c.trc"));
    assert_eq!(errors(&s), Vec::<String>::new());
}

/// Issue 24 item 7: a broken .glb dropped on the app replaced the good character
/// ("character: fake.glb (0 KB)"), and of two bad ones only the last error was shown.
#[test]
fn broken_characters_keep_the_good_one_and_each_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let files = write_demo_takes(dir.path());
    let good = handover::demo::write_assets(&handover::demo::generate(1), dir.path()).unwrap();
    let mut s = session(UiState::default());
    run(&mut s, Command::OpenFiles(vec![files[0].clone(), files[2].clone(), good.clone()]));
    assert!(s.character.is_some(), "the good character is read");
    let (fake, junk) = (dir.path().join("fake.glb"), dir.path().join("junk.glb"));
    // a GLB header and nothing behind it, and a file that is no glTF at all
    std::fs::write(&fake, b"glTF\x02\x00\x00\x00\x0c\x00\x00\x00").unwrap();
    std::fs::write(&junk, b"not a character").unwrap();
    run(&mut s, Command::OpenFiles(vec![fake.clone(), junk.clone()]));
    assert_eq!(s.data.character.as_ref().and_then(|c| c.path.clone()), Some(good));
    assert!(s.character.is_some(), "the view keeps the good character");
    let shown: Vec<&str> =
        s.messages.iter().filter(|m| m.level == Level::Error).map(|m| m.text.as_str()).collect();
    assert_eq!(shown.len(), 2, "{shown:?}");
    assert!(shown[0].starts_with(&format!("cannot open {}: ", fake.display())), "{shown:?}");
    assert!(shown[1].starts_with(&format!("cannot open {}: ", junk.display())), "{shown:?}");
    assert_eq!(s.data.corpus.len(), 1, "the takes stay");
}

/// Builds in the app (p = 50) on `corpus` with `test` as the test take, on `side`, and with
/// `handover build-db --hand` on the same files; the databases must hold the same poses.
fn app_db_is_build_dbs(corpus: &[PathBuf], test: &Path, side: Side) {
    let out = tempfile::tempdir().unwrap();
    let mut ss = session(UiState::default());
    run(&mut ss, Command::OpenFiles(corpus.iter().chain([&test.to_path_buf()]).cloned().collect()));
    run(&mut ss, Command::SetSide(side));
    ss.ui.p = 50;
    run(&mut ss, Command::BuildDb);
    assert_eq!(errors(&ss), Vec::<String>::new());
    let app = ss.db.clone().unwrap();
    let dbf = out.path().join("cli.hodb");
    let hand = if side == Side::Left { "L" } else { "R" };
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_handover"))
        .arg("build-db")
        .arg("--corpus")
        .args(corpus)
        .args(["--hand", hand, "--p", "50", "--out", s(&dbf)])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let cli = crate::common::read_back_db(&dbf);
    let (a, c) = (&app.db.header, &cli.header);
    assert_eq!(a.layout.align, c.layout.align);
    assert_eq!(a.markers, c.markers);
    assert_eq!(a.inertia_mm2, c.inertia_mm2);
    assert_eq!(a.payload_sha256, c.payload_sha256, "the same poses");
    assert_eq!(a.sources, c.sources, "the same files, by their SHA-256");
}

/// Issue 24: the app's database differed from `build-db`'s for the same corpus (inertia 256.5
/// against 268.8 mm²), so app results could not be reproduced on the command line. The app
/// builds by the layout `build-db` finds (its alignment and candidate order, not the file's
/// column order) and records the files as `build-db` does: the same payload hash.
#[test]
fn the_apps_database_is_build_dbs_for_the_same_corpus() {
    let Some(dir) = shared_data("bvh/manipnet_hands") else { return };
    let corpus: Vec<PathBuf> =
        ["cube_med2", "cup1"].iter().map(|t| dir.join(format!("{t}_leftHand.bvh"))).collect();
    app_db_is_build_dbs(&corpus, &dir.join("mug1_leftHand.bvh"), Side::Left);
    let Some(arpeggio) = shared_data("markers/guitar_nokov/Arpeggio.csv") else { return };
    let Some(bend) = shared_data("markers/guitar_nokov/BendDual.csv") else { return };
    app_db_is_build_dbs(&[arpeggio], &bend, Side::Right);
}
