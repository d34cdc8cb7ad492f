//! Integration tests: both hands in one app session (issue 23, item 4). On a generated
//! full-body capture with both hands (Vicon FrontWaist10Fingers names, written as TRC files and
//! opened as a user opens them), each hand is built, searched and reconstructed; selecting the
//! other hand keeps each hand's results, a job of the hand not shown still lands on its own
//! hand, and one export writes both hands: one new animation moving both hands' fingers, one
//! marker file holding both.

use std::path::{Path, PathBuf};

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use handover::app::commands::{Command, ExportKind};
use handover::app::edits_ui::EditCommand;
use handover::app::session::{Level, Session};
use handover::app::{App, AppOptions};
use handover::layout::Side;
use handover::method::edits::EditKind;
use handover::method::synth::body::{HandSet, Mark, body_take};

use crate::common::shared_data;
use crate::layouts::{VICON_10, vicon};

/// Corpus and test takes of one two-hand capture (different seeds), and the demo mannequin
/// (both hands), written to `dir`; the file list as `handover A B X.glb` gives it.
fn two_hand_files(dir: &Path, keep: &dyn Fn(Mark) -> bool) -> Vec<PathBuf> {
    let name = |m: Mark| if keep(m) { vicon(m) } else { None };
    let (corpus, _) = body_take(480, 60.0, 11, 0.3, HandSet::WristAndDorsum(&VICON_10), &name);
    let (test, _) = body_take(90, 60.0, 12, 0.3, HandSet::WristAndDorsum(&VICON_10), &name);
    let files = [dir.join("corpus.trc"), dir.join("test.trc"), dir.join("mannequin.glb")];
    handover::io::trc::write(&corpus, &files[0]).unwrap();
    handover::io::trc::write(&test, &files[1]).unwrap();
    let glb = handover::demo::character_glb(&handover::demo::HandSkeleton::left());
    std::fs::write(&files[2], glb).unwrap();
    files.to_vec()
}

fn app_on(files: Vec<PathBuf>) -> Option<Harness<'static, App>> {
    if !crate::app::adapter_available() {
        return None;
    }
    let opts = AppOptions { files, ..AppOptions::test() };
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 900.0))
        .wgpu()
        .build_eframe(|cc| App::with_options(cc, opts));
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    Some(h)
}

fn errors(s: &Session) -> Vec<String> {
    s.log.iter().filter(|m| m.level == Level::Error).map(|m| m.text.clone()).collect()
}

/// Builds (`p` poses) and searches (m = 3: the best set selected and reconstructed) the shown
/// hand.
fn build_and_search(h: &mut Harness<'_, App>, p: usize) {
    h.state_mut().session.ui.p = p;
    h.state_mut().command(Command::BuildDb);
    h.state_mut().wait_for_jobs();
    h.state_mut().session.ui.m = 3;
    h.state_mut().command(Command::RunSearch);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
}

/// Clicks the hand selector's button of `side` ("Left: db p = 40 · set …").
fn click_hand(h: &mut Harness<'_, App>, side: Side) {
    h.run_steps(1);
    let label = format!("{side:?}: {}", h.state().session.hand_status(side));
    h.get_by_label(&label).click();
    h.run_steps(3);
    h.state_mut().wait_for_jobs();
    h.run_steps(1);
}

/// What a hand's results are, to compare before and after the other hand is selected.
#[derive(Debug, PartialEq)]
struct Results {
    side: Side,
    roles: Vec<(String, handover::app::commands::Role)>,
    db_p: usize,
    rows: Vec<Vec<String>>,
    selected_row: Option<usize>,
    set: Vec<String>,
    recon_markers: Vec<String>,
    recon_mean_mm: f64,
    picks: Vec<String>,
    picked_mean_mm: Option<f64>,
    fitted: Option<Vec<String>>,
    edits: usize,
}

fn shown_results(s: &Session) -> Results {
    let recon = s.recon.as_ref().expect("a reconstruction");
    Results {
        side: s.ui.side,
        roles: s.data.roles.clone(),
        db_p: s.db.as_ref().expect("a database").info.p,
        rows: s.search.as_ref().expect("a search").rows.iter().map(|r| r.markers.clone()).collect(),
        selected_row: s.selected_row,
        set: recon.set.clone(),
        recon_markers: recon.synth.markers.clone(),
        recon_mean_mm: recon.mean_mm,
        picks: s.custom.picks.clone(),
        picked_mean_mm: s.custom.result.as_ref().map(|r| r.mean_mm),
        fitted: s.fingers.as_ref().map(|f| f.set.clone()),
        edits: s.editing.edits.edits.len(),
    }
}

fn kept_results(s: &Session, side: Side) -> Results {
    let h = s.other_hand(side).expect("the hand not shown keeps its work");
    let recon = h.recon.as_ref().expect("a reconstruction");
    Results {
        side: h.side,
        roles: h.roles.clone(),
        db_p: h.db.as_ref().expect("a database").info.p,
        rows: h.search.as_ref().expect("a search").rows.iter().map(|r| r.markers.clone()).collect(),
        selected_row: h.selected_row,
        set: recon.set.clone(),
        recon_markers: recon.synth.markers.clone(),
        recon_mean_mm: recon.mean_mm,
        picks: h.custom.picks.clone(),
        picked_mean_mm: h.custom.result.as_ref().map(|r| r.mean_mm),
        fitted: h.fingers.as_ref().map(|f| f.set.clone()),
        edits: h.editing.edits.edits.len(),
    }
}

/// The finger bones (`…LeftHandIndex2`, …) a new animation of `glb` has rotation channels on
/// that move (more than 1° over the take), per hand.
fn moving_finger_bones(glb: &Path, name: &str) -> (Vec<String>, Vec<String>) {
    let ch = handover::rig::Character::load(glb).unwrap();
    let a = ch.animations.iter().find(|a| a.name.as_deref() == Some(name)).expect("the new animation");
    let mut left = Vec::new();
    let mut right = Vec::new();
    for c in &a.channels {
        let bone = ch.nodes[c.node].name.clone().unwrap_or_default();
        let q = c.rotations();
        let Some(first) = q.first() else { continue };
        let range_deg = q.iter().map(|r| r.angle_between(*first).to_degrees()).fold(0.0f32, f32::max);
        if range_deg <= 1.0 {
            continue;
        }
        for (side, v) in [("LeftHand", &mut left), ("RightHand", &mut right)] {
            if bone.contains(side) && bone.len() > bone.find(side).unwrap() + side.len() {
                v.push(bone.clone());
            }
        }
    }
    left.sort();
    right.sort();
    (left, right)
}

/// The done-when line: on a two-hand take, both hands are reconstructed, each keeps
/// its results while the other is selected, and one export holds both.
#[test]
fn both_hands_keep_their_results_and_one_export_holds_both() {
    let dir = tempfile::tempdir().unwrap();
    let files = two_hand_files(dir.path(), &|_| true);
    let Some(mut h) = app_on(files) else { return };
    assert_eq!(h.state().session.sides_present(), [Side::Left, Side::Right]);

    // the right hand first (the default side): build, search, the best set reconstructed
    h.state_mut().command(Command::SetSide(Side::Right));
    build_and_search(&mut h, 40);
    let right = shown_results(&h.state().session);
    assert_eq!(right.side, Side::Right);
    assert!(right.set.iter().all(|m| m.starts_with("Actor1:R")), "{:?}", right.set);
    assert!(right.recon_markers.iter().all(|m| m.starts_with("Actor1:R")), "{:?}", right.recon_markers);
    assert!(right.recon_mean_mm.is_finite() && right.recon_mean_mm > 0.0, "{}", right.recon_mean_mm);
    assert!(right.fitted.is_some(), "the character view is fitted to the right hand");
    let right_db = dir.path().join("right.hodb");
    h.state_mut().command(Command::SaveDb(right_db.clone()));
    h.state_mut().wait_for_jobs();
    let status = h.state().session.hand_status(Side::Right);
    assert!(status.starts_with("db p = 40 · set Actor1:R"), "{status}");
    assert!(h.query_by_label("Left: no db").is_some(), "the selector shows the left hand's state");

    // the left hand: its own roles, nothing of the right's; the right's work is kept
    click_hand(&mut h, Side::Left);
    {
        let s = &h.state().session;
        assert_eq!(s.ui.side, Side::Left);
        assert!(s.db.is_none() && s.search.is_none() && s.recon.is_none(), "the left hand starts empty");
        let align: Vec<&str> = s
            .data
            .roles
            .iter()
            .filter(|(_, r)| *r == handover::app::commands::Role::Alignment)
            .map(|(n, _)| n.as_str())
            .collect();
        assert_eq!(align, ["Actor1:LIWR", "Actor1:LOWR", "Actor1:LIHAND"]);
        assert_eq!(kept_results(s, Side::Right), right, "the right hand's results are kept");
        let said = s.messages.iter().any(|m| m.text == "showing the left hand: no db");
        assert!(said, "{:?}", s.messages);
    }
    // a job left running when the hand is switched lands on its own hand
    h.state_mut().session.ui.p = 40;
    h.state_mut().command(Command::BuildDb);
    h.state_mut().command(Command::SetSide(Side::Right));
    h.state_mut().wait_for_jobs();
    {
        let s = &h.state().session;
        assert_eq!(shown_results(s), right, "the left build did not touch the right hand");
        let left = s.other_hand(Side::Left).unwrap();
        assert_eq!(left.db.as_ref().map(|d| d.info.p), Some(40), "the left build landed on the left hand");
        assert!(left.db.as_ref().unwrap().info.markers.iter().all(|m| m.starts_with("Actor1:L")));
        let said = s.log.iter().any(|m| m.text.starts_with("left hand: pose database: p = 40"));
        assert!(said, "the message names the hand: {:?}", s.log);
    }
    click_hand(&mut h, Side::Left);
    h.state_mut().session.ui.m = 3;
    h.state_mut().command(Command::RunSearch);
    h.state_mut().wait_for_jobs();
    // and a picked set of the left hand, beside the best one
    let picks: Vec<String> = h.state().session.search.as_ref().unwrap().rows[1].markers.clone();
    for p in &picks {
        h.state_mut().command(Command::TogglePick(p.clone()));
    }
    h.state_mut().wait_for_jobs();
    // and an edit of the left hand's result, saved to the left hand's own sidecar
    h.state_mut().command(Command::Edit(EditCommand::Select(Some((10, 30)))));
    h.state_mut().command(Command::Edit(EditCommand::Add(EditKind::Hold)));
    h.state_mut().wait_for_jobs();
    let sidecar = h.state().session.edits_path();
    assert_eq!(sidecar, dir.path().join("test.left.edits.json"), "a sidecar per hand on a take of both");
    h.state_mut().command(Command::Edit(EditCommand::Save(sidecar.clone())));
    assert!(sidecar.is_file());
    h.run_steps(2);
    let left = shown_results(&h.state().session);
    assert_eq!(left.edits, 1);
    assert!(left.set.iter().all(|m| m.starts_with("Actor1:L")), "{:?}", left.set);
    assert_eq!(left.picks, picks);
    assert!(left.picked_mean_mm.is_some_and(f64::is_finite), "the picked set is evaluated");
    assert_eq!(left.fitted.as_ref(), Some(&picks), "the character view shows the picked set's fit");

    // the right hand's database, saved, is refused on the left hand: each keeps its own
    h.state_mut().command(Command::LoadDb(right_db.clone()));
    h.state_mut().wait_for_jobs();
    let refused = format!(
        "pose database: the database holds the right hand and the left hand is shown (select Right to \
         load it there): {}",
        right_db.display()
    );
    assert_eq!(errors(&h.state().session), [refused]);
    let said = errors(&h.state().session).len();
    let last = h.state().session.messages.len() - 1;
    h.state_mut().command(Command::DismissMessage(last));
    h.run_steps(2);
    assert_eq!(shown_results(&h.state().session), left, "the left hand's work is untouched");

    // back to the right: both hands' results are as they were, the edit the left's only
    click_hand(&mut h, Side::Right);
    assert_eq!(shown_results(&h.state().session), right);
    assert_eq!(h.state().session.edits_path(), dir.path().join("test.right.edits.json"));
    assert_eq!(kept_results(&h.state().session, Side::Left), left);
    assert_eq!(errors(&h.state().session)[said..], [] as [String; 0]);

    // one export: one new animation moving both hands' fingers
    let glb = dir.path().join("both.glb");
    h.state_mut().command(Command::Export { kind: ExportKind::CharacterGlb, path: glb.clone() });
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    assert_eq!(errors(&h.state().session)[said..], [] as [String; 0]);
    let before = handover::rig::Character::load(&dir.path().join("mannequin.glb")).unwrap().animations.len();
    let after = handover::rig::Character::load(&glb).unwrap().animations.len();
    assert_eq!(after, before + 1, "one new animation");
    let (l, r) = moving_finger_bones(&glb, "fingers");
    assert!(l.len() >= 6 && r.len() >= 6, "moving finger bones: left {l:?}, right {r:?}");
    let (_, verdict) = h.state().session.exports.last().unwrap().clone();
    assert!(verdict.starts_with("the left and right hands in one file: animation \"fingers\""), "{verdict}");
    assert!(verdict.contains(" mm left, ") && verdict.contains(" mm right"), "{verdict}");
    assert!(h.query_all_by_label_contains("the left and right hands in one file").count() > 0, "it is shown");
    if let Some((errors, _, text)) = crate::rig::validate(&glb) {
        assert_eq!(errors, 0, "{text}");
    }

    // the markers: one file holding both hands' reconstructions
    let trc = dir.path().join("both.trc");
    h.state_mut().command(Command::Export { kind: ExportKind::MarkersTrc, path: trc.clone() });
    h.state_mut().wait_for_jobs();
    let (_, back) = handover::io::load(&trc).unwrap();
    let mut want: Vec<String> = left.recon_markers.clone();
    want.extend(right.recon_markers.clone());
    assert_eq!(back.markers, want, "the left hand's markers, then the right's");
    assert_eq!(back.n_frames(), 90);

    // undo steps back over the switch: the left hand again, as it was, nothing rerun
    h.state_mut().command(Command::Undo);
    h.state_mut().wait_for_jobs();
    h.run_steps(1);
    assert_eq!(shown_results(&h.state().session), left);
    assert_eq!(kept_results(&h.state().session, Side::Right), right);
}

/// Issue 24: clicking Right on left-only data wiped the database. A hand the takes lack cannot
/// be selected (the button is disabled and says why), and asking for it changes nothing.
#[test]
fn a_hand_the_takes_lack_cannot_be_selected() {
    let dir = tempfile::tempdir().unwrap();
    let left_only = |m: Mark| m.hand(true) == Some(Side::Left);
    let Some(mut h) = app_on(two_hand_files(dir.path(), &left_only)) else { return };
    assert_eq!(h.state().session.sides_present(), [Side::Left]);
    assert_eq!(h.state().session.ui.side, Side::Left, "the one hand the takes hold");
    build_and_search(&mut h, 40);
    let before = shown_results(&h.state().session);
    {
        let right = h.get_by_label("Right");
        assert!(right.accesskit_node().is_disabled(), "the Right button is disabled");
        right.hover();
    }
    h.run_steps(30);
    assert!(h.query_by_label("the takes hold no right hand").is_some(), "the tooltip says why");
    h.state_mut().command(Command::SetSide(Side::Right));
    h.run_steps(2);
    let s = &h.state().session;
    assert_eq!(shown_results(s), before, "nothing is wiped");
    assert!(s.other_hands.is_empty());
    let e = errors(s);
    assert!(
        e.len() == 1
            && e[0].starts_with("hand: the takes hold no right hand (")
            && e[0].ends_with("holds only the left hand); the side stays left and nothing was cleared"),
        "{e:?}"
    );
}

/// The guitar's BendDual take, both hands, in the app onto Xbot with a database per hand from
/// Arpeggio (the files as `handover Arpeggio.csv BendDual.csv Xbot.glb` opens them): one export,
/// one new animation that moves every finger of each hand.
#[test]
fn the_guitar_take_exports_both_hands_onto_xbot_as_one_animation() {
    let Some(arpeggio) = shared_data("markers/guitar_nokov/Arpeggio.csv") else { return };
    let Some(bend) = shared_data("markers/guitar_nokov/BendDual.csv") else { return };
    let Some(xbot) = shared_data("gltf/threejs_Xbot.glb") else { return };
    let Some(mut h) = app_on(vec![arpeggio, bend, xbot.clone()]) else { return };
    assert_eq!(h.state().session.sides_present(), [Side::Left, Side::Right]);
    h.state_mut().command(Command::SetSide(Side::Right));
    build_and_search(&mut h, 100);
    click_hand(&mut h, Side::Left);
    build_and_search(&mut h, 100);
    assert_eq!(errors(&h.state().session), Vec::<String>::new());
    let right = kept_results(&h.state().session, Side::Right);
    assert!(right.set.iter().all(|m| m.starts_with("R-")), "{:?}", right.set);
    let left = shown_results(&h.state().session);
    assert!(left.set.iter().all(|m| m.starts_with("L-")), "{:?}", left.set);

    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("BendDual_fingers.glb");
    h.state_mut().command(Command::Export { kind: ExportKind::CharacterGlb, path: glb.clone() });
    h.state_mut().wait_for_jobs();
    assert_eq!(errors(&h.state().session), Vec::<String>::new());
    let before = handover::rig::Character::load(&xbot).unwrap().animations.len();
    assert_eq!(
        handover::rig::Character::load(&glb).unwrap().animations.len(),
        before + 1,
        "one new animation"
    );
    // every finger's base bone moves on both hands (the fit leaves most distal bones of the
    // guitar's hands at a constant rotation: 7 left and 9 right bones move, 2026-12-24)
    let (l, r) = moving_finger_bones(&glb, "fingers");
    for (hand, moving) in [("Left", &l), ("Right", &r)] {
        for f in ["Thumb", "Index", "Middle", "Ring", "Pinky"] {
            let bone = format!("mixamorig:{hand}Hand{f}1");
            assert!(moving.contains(&bone), "{bone} does not move: left {l:?}, right {r:?}");
        }
    }
    let (_, verdict) = h.state().session.exports.last().unwrap().clone();
    assert!(verdict.starts_with("the left and right hands in one file: "), "{verdict}");
    if let Some((errors, _, text)) = crate::rig::validate(&glb) {
        assert_eq!(errors, 0, "{text}");
    }
}
