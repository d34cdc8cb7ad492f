//! Integration tests: the app's main job on real files, against the command line (issue 24).
//! The takes are given to the session as the command line gives them (`handover A B C X.glb`:
//! the last take is the test take); the app builds, searches, fits and exports; its database,
//! saved, then drives `handover handover` with the same set and method. The fit residual must
//! be the CLI's and the written GLB byte for byte the CLI's.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use handover::app::commands::{Command, ExportKind};
use handover::app::session::{Level, Session};
use handover::app::state::UiState;
use handover::app::{App, AppOptions};
use handover::layout::Side;
use handover::method::Method;
use handover::ops::reconstruct::MethodChoice;

use crate::common::{s, shared_data};

/// A session as `handover` opens it on `files`, nothing automatic.
fn session_on(files: Vec<PathBuf>) -> Session {
    let ui = UiState { auto_build_demo: false, ..UiState::default() };
    let mut s = Session::new(ui, Arc::new(|_| {}));
    s.apply(Command::OpenFiles(files));
    s.wait_for_jobs();
    s
}

fn errors(s: &Session) -> Vec<String> {
    s.log.iter().filter(|m| m.level == Level::Error).map(|m| m.text.clone()).collect()
}

/// Builds (p = 100), searches (m = 3, the best set selected), fits and exports in the app on
/// `side`, then runs `handover handover` on the saved database with the same set; compares.
fn app_matches_cli(files: Vec<PathBuf>, side: Side) {
    let dir = tempfile::tempdir().unwrap();
    let test_file = files.iter().rev().find(|p| !p.to_string_lossy().ends_with(".glb")).unwrap().clone();
    let character = files.iter().find(|p| p.to_string_lossy().ends_with(".glb")).unwrap().clone();
    let mut ss = session_on(files);
    let test_name = test_file.file_name().unwrap().to_string_lossy().into_owned();
    assert_eq!(
        ss.data.test.as_ref().map(|t| t.name.as_str()),
        Some(test_name.as_str()),
        "the last take tests"
    );
    ss.apply(Command::SetSide(side));
    let method = Method::DEFAULT;
    ss.ui.method = method;
    ss.ui.keep_captured = MethodChoice::new(method).keep_captured;
    ss.ui.scale_hand = false;
    ss.ui.p = 100;
    ss.ui.m = 3;
    ss.apply(Command::BuildDb);
    ss.wait_for_jobs();
    ss.apply(Command::RunSearch);
    ss.wait_for_jobs();
    assert_eq!(errors(&ss), Vec::<String>::new());
    let set = ss.recon.as_ref().expect("the best set is reconstructed").set.clone();
    let app_glb = dir.path().join("app.glb");
    ss.apply(Command::Export { kind: ExportKind::CharacterGlb, path: app_glb.clone() });
    let dbf = dir.path().join("app.posedb");
    ss.apply(Command::SaveDb(dbf.clone()));
    ss.wait_for_jobs();
    assert_eq!(errors(&ss), Vec::<String>::new());
    let view = ss.fingers.as_ref().expect("the character view is fitted");
    assert_eq!(view.set, set);

    let cli_glb = dir.path().join("cli.glb");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["handover", "--db", s(&dbf), "--input", s(&test_file), "--set", &set.join(",")])
        .args(["--method", method.id(), "--character", s(&character), "--out", s(&cli_glb), "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let cli_residual = rep["hands"][0]["residual_mm_mean"].as_f64().unwrap() as f32;
    assert_eq!(view.residual_mm, cli_residual, "the character view's fit residual is the CLI's");
    let (_, verdict) = ss.exports.iter().find(|(p, _)| *p == app_glb).expect("the app exported");
    assert!(
        verdict.contains(&format!("fit residual {cli_residual:.1} mm")),
        "{verdict} against {cli_residual}"
    );
    assert!(read(&app_glb) == read(&cli_glb), "the app's GLB differs from `handover handover`'s");
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Issue 24: on four ManipNet takes the app's fit placed the End Sites merged away as coincident ("layout
/// marker THUMB_IP_FE_end is not in the take"); the app and `handover handover` now fit by
/// the database's layout alike.
#[test]
fn manipnet_takes_fit_and_export_in_the_app_as_on_the_command_line() {
    let Some(dir) = shared_data("bvh/manipnet_hands") else { return };
    let Some(xbot) = shared_data("gltf/threejs_Xbot.glb") else { return };
    let takes = ["cube_med2", "cup1", "cyl_med3", "mug1"].map(|t| dir.join(format!("{t}_leftHand.bvh")));
    let mut files = takes.to_vec();
    files.insert(1, xbot);
    app_matches_cli(files, Side::Left);
}

/// Issue 24: the app's fit of the guitar's right hand placed R-C1, which the corpus's coverage
/// check had left out ("layout marker R-C1 is not in the take").
#[test]
fn a_guitar_hand_fits_and_exports_in_the_app_as_on_the_command_line() {
    let Some(arpeggio) = shared_data("markers/guitar_nokov/Arpeggio.csv") else { return };
    let Some(bend) = shared_data("markers/guitar_nokov/BendDual.csv") else { return };
    let Some(xbot) = shared_data("gltf/threejs_Xbot.glb") else { return };
    app_matches_cli(vec![arpeggio, bend, xbot], Side::Right);
}

/// Issue 24: given five takes on the command line, the app made the second the test take and
/// said nothing. The last one is the test take, and the message log says which is which.
#[test]
fn the_last_take_on_the_command_line_is_the_test_take_and_the_log_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let names = ["cube.trc", "cup1.trc", "mug1.trc", "cyl.trc", "test_take.trc"];
    let files: Vec<PathBuf> = names.iter().map(|n| dir.path().join(n)).collect();
    for (i, f) in files.iter().enumerate() {
        handover::io::trc::write(&crate::app::fixture_take(20 + i), f).unwrap();
    }
    if !crate::app::adapter_available() {
        return;
    }
    let opts = AppOptions { files: files.clone(), ..AppOptions::test() };
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .wgpu()
        .build_eframe(|cc| App::with_options(cc, opts));
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let s = &h.state().session;
    assert_eq!(s.data.test.as_ref().map(|t| t.name.as_str()), Some("test_take.trc"));
    let corpus: Vec<&str> = s.data.corpus.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(corpus, names[..4]);
    assert_eq!(s.truth().map(|t| t.n_frames()), Some(24), "the views and the search use the last take");
    let said = "test take: test_take.trc (the last take opened); corpus: cube.trc, cup1.trc, mug1.trc, cyl.trc (\"use as test\" picks another)";
    assert!(s.log.iter().any(|m| m.level == Level::Info && m.text == said), "{:?}", s.log);
    assert!(h.get_by_label(said).rect().width() > 0.0, "the message is shown");

    // a take opened later joins the corpus, and the log says the test take stays
    let more = dir.path().join("more.trc");
    handover::io::trc::write(&crate::app::fixture_take(30), &more).unwrap();
    h.state_mut().command(Command::OpenFiles(vec![more]));
    h.state_mut().wait_for_jobs();
    let s = &h.state().session;
    assert_eq!(s.data.test.as_ref().map(|t| t.name.as_str()), Some("test_take.trc"));
    assert_eq!(s.data.corpus.last().map(|t| t.name.as_str()), Some("more.trc"));
    let said = "added to the corpus: more.trc; the test take stays test_take.trc";
    assert!(s.log.iter().any(|m| m.text == said), "{:?}", s.log);
}
