//! Integration tests: the app's editor habits (issue 13): opening and exporting without a
//! system file dialog, drag and drop, real-time playback, every view's camera (frame, reset,
//! pan, zoom to the cursor, the near limit, sync), ghosts of missing markers and the other
//! hand hidden, the File menu's recent files and the keyboard help.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use glam::Vec3;
use handover::app::App;
use handover::app::commands::{Command, DialogRequest, ExportKind, Role};
use handover::app::engine::{Data, LoadedTake};
use handover::app::session::DialogError;
use handover::app::viewport::{CHARACTER_VIEW, GHOST, MARKER_MM, TRUTH_VIEW, truth_draw};
use handover::take::Take;

use crate::app::{demo_searched, fixture_take, harness, open_fixture, view_rect};

/// Replaces the session's clock by one the test steps (seconds); returns its hand.
pub(crate) fn test_clock(h: &mut Harness<'_, App>) -> Arc<Mutex<f64>> {
    let t = Arc::new(Mutex::new(100.0));
    let read = t.clone();
    h.state_mut().session.clock = Arc::new(move || *read.lock().unwrap());
    t
}

/// A file dropped on the window.
#[derive(Debug)]
struct Dropped(PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

/// The demo searched, its test take given a file beside which the default export goes.
fn demo_in(h: &mut Harness<'_, App>, dir: &Path) {
    demo_searched(h);
    let s = &mut h.state_mut().session;
    let test = s.data.test.as_mut().unwrap();
    let mut t = (*test.take).clone();
    t.source = Some(dir.join("cup1.trc"));
    test.take = Arc::new(t);
    h.run_steps(2);
}

/// Where no system dialog can open, the export says why, opens the in-app browser at the
/// default path beside the take (`<take>_fingers.glb`), and writes a GLB the Khronos validator
/// accepts; "Export now" writes the path field's file (or the default) in one click.
#[test]
fn an_export_without_a_system_dialog_completes_in_the_app() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    demo_in(&mut h, dir.path());
    h.state_mut().session.file_dialog =
        Arc::new(|_| Err(DialogError::Unavailable { why: "no desktop portal (test)".into() }));
    h.get_by_label("Character GLB…").click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let said = "export: the system file dialog cannot open: no desktop portal (test); choose the file in \
                the in-app browser";
    assert!(h.state().session.messages.iter().any(|m| m.text == said), "{:?}", h.state().session.messages);
    assert!(h.get_by_label(said).rect().width() > 0.0, "the reason is shown");
    let glb = dir.path().join("cup1_fingers.glb");
    {
        let b = h.state().session.browser.as_ref().expect("the in-app browser opened");
        assert_eq!(b.request, DialogRequest::Export(ExportKind::CharacterGlb));
        assert_eq!(PathBuf::from(&b.path), glb);
    }
    h.get_by_label("Save").click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    assert!(h.state().session.browser.is_none(), "the browser closes once the path is taken");
    assert!(glb.exists(), "{:?}", h.state().session.messages);
    let size = std::fs::metadata(&glb).unwrap().len();
    let msg = h.state().session.messages.last().unwrap().text.clone();
    assert!(
        msg.starts_with(&format!("exported {} (", glb.display()))
            && msg.contains(" KB)")
            && msg.contains("re-loads OK"),
        "{msg}"
    );
    assert!(msg.contains(&handover::app::session::fmt_size(size)), "{msg} vs {size} bytes");
    if let Some((errors, _, text)) = crate::rig::validate(&glb) {
        assert_eq!(errors, 0, "{text}");
    }

    // one click: the field's path, its kind from the extension
    let trc = dir.path().join("picked.trc");
    h.state_mut().session.export_path = trc.display().to_string();
    h.run_steps(1);
    h.get_by_label("Export now").click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    let (_, back) = handover::io::load(&trc).unwrap();
    assert_eq!(back.n_frames(), h.state().session.truth().unwrap().n_frames());
    // an empty field exports to the default beside the take
    std::fs::remove_file(&glb).unwrap();
    h.state_mut().session.export_path.clear();
    h.run_steps(1);
    h.get_by_label("Export now").click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    assert!(glb.exists(), "{:?}", h.state().session.messages);
    // an extension that exports nothing is refused with the path named
    h.state_mut().session.export_path = dir.path().join("x.obj").display().to_string();
    h.run_steps(1);
    h.get_by_label("Export now").click_accesskit();
    h.run_steps(2);
    let last = h.state().session.messages.last().unwrap().text.clone();
    assert_eq!(
        last,
        format!("export: {} does not end in .glb, .trc or .c3d", dir.path().join("x.obj").display())
    );
}

/// The in-app browser opens files too: typed or picked from the folder listing.
#[test]
fn files_open_through_the_in_app_browser() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.trc");
    handover::io::trc::write(&fixture_take(30), &good).unwrap();
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    h.state_mut().session.file_dialog = Arc::new(|_| Err(DialogError::Unavailable { why: "none".into() }));
    h.state_mut().command(Command::Dialog(DialogRequest::OpenFiles));
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    h.state_mut().session.browser.as_mut().expect("the browser opened").dir = dir.path().to_path_buf();
    h.state_mut().session.browser.as_mut().unwrap().list();
    h.run_steps(1);
    h.get_by_label("good.trc").click_accesskit();
    h.run_steps(1);
    assert_eq!(h.state().session.browser.as_ref().unwrap().path, good.display().to_string());
    h.get_by_label("Open").click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    assert_eq!(h.state().session.data.corpus.len(), 1, "{:?}", h.state().session.messages);
    assert_eq!(h.state().session.data.corpus[0].take.source.as_deref(), Some(good.as_path()));
}

/// Files dropped on the window open even while a text field has the keyboard (they were
/// ignored then).
#[test]
fn dropped_files_open_while_a_text_field_has_the_keyboard() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("dropped.trc");
    handover::io::trc::write(&fixture_take(30), &good).unwrap();
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    h.run_steps(2);
    h.query_all_by_role(egui::accesskit::Role::TextInput).next().expect("the export path field").focus();
    h.run_steps(2);
    assert!(h.ctx.egui_wants_keyboard_input(), "the export path field has the keyboard");
    h.input_mut().dropped_files.push(Arc::new(Dropped(good.clone())));
    h.step();
    h.state_mut().wait_for_jobs();
    h.run_steps(1);
    let s = &h.state().session;
    assert_eq!(s.data.corpus.len(), 1, "{:?}", s.messages);
    assert_eq!(s.data.corpus[0].name, "dropped.trc");
}

/// A slow frame (1/16 s) at 120 Hz skips 7.5 frames a UI frame: playback stays in real time
/// and says it shows 16 of the content's 120 frames a second.
#[test]
fn playback_skips_frames_on_a_slow_frame_and_says_so() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    open_fixture(&mut h);
    let clock = test_clock(&mut h);
    h.state_mut().command(Command::Seek(0));
    h.state_mut().command(Command::TogglePlay);
    h.step();
    for _ in 0..4 {
        *clock.lock().unwrap() += 1.0 / 16.0;
        h.step();
    }
    assert_eq!(h.state().session.timeline.frame, 30, "4 frames of 1/16 s at 120 Hz");
    h.run_steps(1);
    let note = "playing 120 Hz · showing 16 fps";
    assert_eq!(h.state().session.playback_note().as_deref(), Some(note));
    assert!(h.get_by_label(note).rect().width() > 0.0, "the achieved rate is shown");
    // half speed: 60 Hz of content
    h.state_mut().session.ui.speed = 0.5;
    *clock.lock().unwrap() += 0.5;
    h.step();
    assert_eq!(h.state().session.timeline.frame, 60 % 60, "30 more frames: wraps to the start");
    // paused: no note, and the clock no longer moves the frame
    h.state_mut().command(Command::TogglePlay);
    *clock.lock().unwrap() += 10.0;
    h.run_steps(2);
    assert_eq!(h.state().session.playback_note(), None);
    assert_eq!(h.state().session.timeline.frame, 0);
}

fn scroll_at(h: &mut Harness<'_, App>, at: egui::Pos2, notches: usize, down: bool) {
    h.hover_at(at);
    h.run_steps(1);
    for _ in 0..notches {
        h.event(egui::Event::MouseWheel {
            unit: egui::MouseWheelUnit::Line,
            delta: egui::vec2(0.0, if down { -1.0 } else { 1.0 }),
            phase: egui::TouchPhase::Move,
            source: egui::MouseWheelSource::Unknown,
            modifiers: egui::Modifiers::default(),
        });
        h.run_steps(1);
    }
    // egui spreads a wheel notch over a few frames
    h.run_steps(20);
}

pub(crate) fn drag_with(
    h: &mut Harness<'_, App>,
    button: egui::PointerButton,
    from: egui::Pos2,
    by: egui::Vec2,
) {
    let event = |pos, pressed| egui::Event::PointerButton {
        pos,
        button,
        pressed,
        modifiers: egui::Modifiers::default(),
    };
    h.hover_at(from);
    h.run_steps(1);
    h.event(event(from, true));
    h.run_steps(1);
    for i in 1..=6 {
        h.hover_at(from + by * (i as f32 / 6.0));
        h.run_steps(1);
    }
    h.event(event(from + by, false));
    h.run_steps(2);
}

/// Where a point lands in a view's rect, `None` behind the camera.
fn on_screen(cam: &handover::render::OrbitCamera, rect: egui::Rect, p: Vec3) -> Option<egui::Pos2> {
    let ndc = cam.project(p, rect.width() / rect.height())?;
    Some(egui::pos2(
        rect.min.x + (ndc.x + 1.0) * 0.5 * rect.width(),
        rect.min.y + (1.0 - ndc.y) * 0.5 * rect.height(),
    ))
}

/// Six scroll notches in the character view stop outside the hand (the near limit), and F
/// brings back a view whose centre is the hand's mesh (not the hip) with all of it in view.
#[test]
fn six_scroll_notches_then_f_restore_a_view_of_the_hand() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    h.state_mut().command(Command::OpenDemo);
    h.state_mut().wait_for_jobs();
    h.run_steps(3);
    let rect = view_rect(&h, CHARACTER_VIEW);
    let (centre, radius) = {
        let s = &h.state().session;
        let m = s.character.as_ref().expect("the demo character");
        m.hand_bounds(&m.world(s.fingers.as_deref(), s.timeline.frame), s.ui.side).unwrap()
    };
    let framed = h.state().session.character_camera;
    assert!(framed.target().distance(centre) < 1.0, "opens on the hand: {:?} vs {centre}", framed.target());
    // zoom in hard, off-centre
    scroll_at(&mut h, rect.center() + egui::vec2(60.0, 30.0), 6, false);
    scroll_at(&mut h, rect.center() + egui::vec2(60.0, 30.0), 6, false);
    let zoomed = h.state().session.character_camera;
    assert!(zoomed.distance_mm < framed.distance_mm * 0.9, "scrolling zooms: {zoomed:?}");
    assert!(
        zoomed.distance_mm >= radius - 1e-3,
        "the eye went inside the hand: {} < {radius}",
        zoomed.distance_mm
    );
    h.key_press(egui::Key::F);
    h.run_steps(2);
    let back = h.state().session.character_camera;
    assert!(back.target().distance(centre) < 1.0, "{:?} vs {centre}", back.target());
    assert!(
        (back.distance_mm - framed.distance_mm).abs() < 1e-3,
        "{} vs {}",
        back.distance_mm,
        framed.distance_mm
    );
    // points half the hand's radius off its centre are all in view
    for dx in [-1.0, 1.0] {
        for dy in [-1.0, 1.0] {
            let corner = centre + Vec3::new(dx, dy, 0.0) * radius * 0.5;
            let p = on_screen(&back, rect, corner).expect("in front of the camera");
            assert!(rect.contains(p), "{p:?} outside {rect:?}");
        }
    }
    // the marker views zoom at the cursor and stop outside the hand too
    let truth = view_rect(&h, TRUTH_VIEW);
    scroll_at(&mut h, truth.center(), 30, false);
    let s = &h.state().session;
    let t = s.truth().unwrap();
    let (in_use, _) = s.hand_markers(&t);
    let (_, r) = handover::app::camera::marker_bounds(&t, s.timeline.frame, &in_use).unwrap();
    assert!(s.ui.camera.distance_mm >= r - 1e-3, "{} < {r}", s.ui.camera.distance_mm);
}

/// Right-drag pans the character view (and the marker views); R resets the orientation while
/// Home still goes to the first frame; the sync option turns the character camera with the
/// marker views and only while it is on.
#[test]
fn pan_reset_and_sync_the_cameras() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    h.state_mut().command(Command::OpenDemo);
    h.state_mut().wait_for_jobs();
    h.run_steps(3);
    let ch = view_rect(&h, CHARACTER_VIEW);
    let before = h.state().session.character_camera.target();
    drag_with(&mut h, egui::PointerButton::Secondary, ch.center(), egui::vec2(80.0, 0.0));
    let after = h.state().session.character_camera.target();
    assert!(after.distance(before) > 5.0, "right-drag pans the character view: {before} -> {after}");
    assert!(!h.state().session.ui.follow_hand, "panning stops following");
    let truth = view_rect(&h, TRUTH_VIEW);
    let t0 = h.state().session.ui.camera.target();
    drag_with(&mut h, egui::PointerButton::Middle, truth.center(), egui::vec2(0.0, 60.0));
    assert!(h.state().session.ui.camera.target().distance(t0) > 5.0, "middle-drag pans the marker views");

    // R: the start orientation, framed on the hand, following again; Home: the first frame
    h.state_mut().command(Command::Seek(100));
    drag_with(&mut h, egui::PointerButton::Primary, truth.center(), egui::vec2(90.0, 20.0));
    assert_ne!(h.state().session.ui.camera.yaw, handover::render::OrbitCamera::default().yaw);
    h.key_press(egui::Key::R);
    h.run_steps(2);
    {
        let s = &h.state().session;
        let d = handover::render::OrbitCamera::default();
        assert_eq!((s.ui.camera.yaw, s.ui.camera.pitch), (d.yaw, d.pitch));
        assert!(s.ui.follow_hand);
        assert_eq!(s.timeline.frame, 100, "R does not move the timeline");
    }
    let cam = h.state().session.ui.camera;
    h.key_press(egui::Key::Home);
    h.run_steps(1);
    assert_eq!(h.state().session.timeline.frame, 0, "Home is still the first frame");
    assert_eq!(h.state().session.ui.camera.yaw, cam.yaw, "Home does not touch the camera");

    // sync on: orbiting the marker views turns the character view alike
    h.get_by_label("sync character camera").click_accesskit();
    h.run_steps(2);
    assert!(h.state().session.ui.sync_cameras);
    drag_with(&mut h, egui::PointerButton::Primary, truth.center(), egui::vec2(-70.0, 10.0));
    h.run_steps(2);
    {
        let s = &h.state().session;
        assert_eq!((s.character_camera.yaw, s.character_camera.pitch), (s.ui.camera.yaw, s.ui.camera.pitch));
    }
    // and orbiting the character view turns the marker views
    drag_with(&mut h, egui::PointerButton::Primary, ch.center(), egui::vec2(50.0, 0.0));
    {
        let s = &h.state().session;
        assert_eq!(s.character_camera.yaw, s.ui.camera.yaw);
    }
    // sync off: they part
    h.get_by_label("sync character camera").click_accesskit();
    h.run_steps(2);
    let yaw = h.state().session.character_camera.yaw;
    drag_with(&mut h, egui::PointerButton::Primary, truth.center(), egui::vec2(-70.0, 0.0));
    let s = &h.state().session;
    assert_eq!(s.character_camera.yaw, yaw, "the character camera stays");
    assert_ne!(s.ui.camera.yaw, yaw);
}

/// A two-hand take (guitar names): the right hand 800 mm off, the left one's I-marker gone for
/// frames 20..30.
fn two_hand_data() -> Data {
    let one = fixture_take(60);
    let mut names = Vec::new();
    let fixture_to_guitar = |n: &str| -> String {
        match n {
            "WRA" => "Wan-nei".into(),
            "WRB" => "Wan-wai".into(),
            "FA" => "Wan-1".into(),
            _ => {
                let finger = match &n[..1] {
                    "I" => 'B',
                    "M" => 'C',
                    "R" => 'D',
                    _ => 'E',
                };
                format!("{finger}{}", 4 - n[1..].parse::<u32>().unwrap())
            }
        }
    };
    for side in ["L-", "R-"] {
        names.extend(one.markers.iter().map(|m| format!("{side}{}", fixture_to_guitar(m))));
    }
    let gone = one.marker_index("I1").unwrap();
    let rows: Vec<Vec<Option<Vec3>>> = (0..one.n_frames())
        .map(|f| {
            let mut row: Vec<Option<Vec3>> = (0..one.n_markers())
                .map(|m| if m == gone && (20..30).contains(&f) { None } else { one.get(f, m) })
                .collect();
            row.extend((0..one.n_markers()).map(|m| one.get(f, m).map(|p| p + Vec3::new(800.0, 0.0, 0.0))));
            row
        })
        .collect();
    let take = Arc::new(Take::from_mm(names, 120.0, rows).unwrap());
    let mut d = Data {
        corpus: vec![LoadedTake { name: "corpus.csv".into(), take: take.clone() }],
        test: Some(LoadedTake { name: "test.csv".into(), take }),
        ..Default::default()
    };
    d.assign_roles(handover::layout::Side::Left);
    d
}

/// A missing marker is drawn hollow and grey where it was last seen and listed over the view;
/// the other hand's markers are hidden until asked for, and F frames only the hand in use.
#[test]
fn ghosts_for_missing_markers_and_the_other_hand_hidden() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    h.state_mut().session.ui.side = handover::layout::Side::Left;
    h.state_mut().session.set_data(two_hand_data());
    assert_eq!(h.state().session.role_of("L-Wan-1"), Role::Alignment, "the guitar layout was found");
    h.state_mut().command(Command::Seek(25));
    h.state_mut().command(Command::FrameCamera);
    h.run_steps(3);
    let s = &h.state().session;
    let t = s.truth().unwrap();
    let gone = t.marker_index("L-B3").unwrap();
    assert!(t.get(25, gone).is_none());
    let last = t.get(19, gone).unwrap();
    let dl = truth_draw(s, &t, 25, 0.0);
    assert!(
        dl.spheres.iter().all(|sp| Vec3::from_array(sp.center_mm).distance(last) > 1.0),
        "no solid sphere there"
    );
    let ring: Vec<_> = dl
        .lines
        .iter()
        .filter(|v| v.color == GHOST && (Vec3::from_array(v.pos_mm).distance(last) - MARKER_MM).abs() < 1e-3)
        .collect();
    assert_eq!(ring.len(), 3 * 16 * 2, "a wire sphere of three circles around the last-seen place");
    assert!(h.get_by_label_contains("missing: L-B3").rect().width() > 0.0, "the gap is listed");
    // the other hand (x + 800 mm) is not drawn, and the camera frames the left hand only
    assert!(dl.spheres.iter().all(|sp| sp.center_mm[0] < 400.0), "the right hand is drawn");
    assert!(s.ui.camera.target_mm[0] < 100.0, "F framed the other hand too: {:?}", s.ui.camera.target_mm);
    h.get_by_label("other hand").click_accesskit();
    h.run_steps(2);
    let s = &h.state().session;
    let dl = truth_draw(s, &s.truth().unwrap(), 25, 0.0);
    assert_eq!(dl.spheres.iter().filter(|sp| sp.center_mm[0] > 400.0).count(), 15, "shown when asked");
}

/// Opened files are remembered newest first; one since deleted is marked missing in the File
/// menu and can be forgotten; the help overlay lists the keys, F1 opens it.
#[test]
fn recent_files_in_the_file_menu_and_the_keyboard_help() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("first.trc"), dir.path().join("second.trc"));
    handover::io::trc::write(&fixture_take(30), &a).unwrap();
    handover::io::trc::write(&fixture_take(30), &b).unwrap();
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    for p in [&a, &b] {
        h.state_mut().command(Command::OpenFiles(vec![p.clone()]));
        h.state_mut().wait_for_jobs();
    }
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap();
    assert_eq!(h.state().session.ui.recent, vec![canon(&b), canon(&a)]);
    let a_canon = canon(&a);
    std::fs::remove_file(&a).unwrap();
    h.run_steps(1);
    assert_eq!(h.query_all_by_label("second.trc").count(), 1, "the data panel's take table");
    h.get_by_label("File").click();
    h.run_steps(2);
    assert_eq!(h.query_all_by_label("second.trc").count(), 2, "and the menu's recent file");
    let missing = h.get_by_label("first.trc (missing)");
    assert!(missing.accesskit_node().is_disabled(), "a missing file cannot be opened");
    // the × on the missing entry's row forgets it
    let row_y = missing.rect().center().y;
    let forget = h
        .get_all_by_label("×")
        .min_by(|a, b| (a.rect().center().y - row_y).abs().total_cmp(&(b.rect().center().y - row_y).abs()))
        .unwrap();
    assert!((forget.rect().center().y - row_y).abs() < 4.0);
    forget.click();
    h.run_steps(2);
    assert_eq!(h.state().session.ui.recent, vec![canon(&b)]);
    assert!(!h.state().session.ui.recent.contains(&a_canon));

    // the keyboard help
    h.key_press(egui::Key::Escape);
    h.run_steps(2);
    h.key_press(egui::Key::F1);
    h.run_steps(2);
    assert!(h.state().session.show_help);
    for (key, what) in handover::app::help::KEYS {
        assert!(h.get_by_label(key).rect().width() > 0.0, "{key}");
        assert!(h.get_by_label(what).rect().width() > 0.0, "{what}");
    }
    h.key_press(egui::Key::F1);
    h.run_steps(2);
    assert!(!h.state().session.show_help);
    // the View menu names each item's key
    h.get_by_label("View").click();
    h.run_steps(2);
    assert!(h.query_all_by_label_contains("Reset view").count() >= 1, "the View menu is open");
    assert_eq!(handover::app::help::key_for("reset"), "R", "the reset key beside its item");
    assert_eq!(handover::app::help::key_for("frame every view"), "F");
}
