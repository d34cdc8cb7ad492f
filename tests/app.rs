//! Integration tests: app. egui_kittest drives the real app (eframe `App`) on the software
//! wgpu adapter: opening data, the timeline, picking markers on the 3D hand, import errors,
//! and image snapshots whose 3D views must show the hand.

use std::sync::Arc;

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use glam::Vec3;
use handover::app::commands::{Command, Role};
use handover::app::engine::{Data, LoadedTake};
use handover::app::viewport::{SYNTH_VIEW, TRUTH_VIEW, marker_screen_pos};
use handover::app::{App, AppOptions};
use handover::take::Take;

/// A small procedural hand: 3 wrist markers and 4 fingers × 3 markers curling over time.
fn fixture_take(frames: usize) -> Take {
    let mut names = vec!["WRA".to_string(), "WRB".to_string(), "FA".to_string()];
    for f in ["I", "M", "R", "P"] {
        for j in 1..=3 {
            names.push(format!("{f}{j}"));
        }
    }
    let rows = (0..frames)
        .map(|k| {
            let t = k as f32 / 30.0;
            let mut row = vec![
                Some(Vec3::new(-25.0, 0.0, 0.0)),
                Some(Vec3::new(25.0, 0.0, 0.0)),
                Some(Vec3::new(0.0, 0.0, -60.0)),
            ];
            for (i, _) in ["I", "M", "R", "P"].iter().enumerate() {
                let x = -30.0 + 20.0 * i as f32;
                let curl = 0.6 + 0.5 * (t * 2.0 + i as f32).sin();
                for j in 1..=3 {
                    let a = curl * j as f32 * 0.5;
                    let l = 25.0 * j as f32;
                    row.push(Some(Vec3::new(x, -l * a.sin() * 0.6, 60.0 + l * a.cos())));
                }
            }
            row
        })
        .collect();
    Take::from_mm(names, 120.0, rows).unwrap()
}

fn fixture_data() -> Data {
    let corpus = fixture_take(240);
    let test = fixture_take(60);
    let mut d = Data {
        corpus: vec![LoadedTake { name: "corpus.trc".into(), take: Arc::new(corpus) }],
        test: Some(LoadedTake { name: "test.trc".into(), take: Arc::new(test) }),
        ..Default::default()
    };
    d.assign_roles(handover::layout::Side::Right);
    d
}

/// A rendered frame as raw RGBA rows.
struct Rgba {
    width: u32,
    height: u32,
    raw: Vec<u8>,
}

impl Rgba {
    fn px(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [self.raw[i], self.raw[i + 1], self.raw[i + 2], self.raw[i + 3]]
    }
}

fn render(h: &mut Harness<'_, App>) -> Rgba {
    let img = h.render().expect("render");
    Rgba { width: img.width(), height: img.height(), raw: img.into_raw() }
}

fn harness(w: f32, h: f32) -> Harness<'static, App> {
    Harness::builder()
        .with_size(egui::vec2(w, h))
        .wgpu()
        .build_eframe(|cc| App::with_options(cc, AppOptions::test()))
}

fn open_fixture(h: &mut Harness<'_, App>) {
    let app = h.state_mut();
    app.session.set_data(fixture_data());
    for m in ["WRA", "WRB", "FA"] {
        app.command(Command::SetRole { marker: m.into(), role: Role::Alignment });
    }
    app.session.frame_camera();
    h.run_steps(3);
}

fn click(h: &mut Harness<'_, App>, p: egui::Pos2) {
    // move in from elsewhere and wait, so consecutive clicks are not one double click
    h.hover_at(p + egui::vec2(40.0, 40.0));
    h.run_steps(30);
    h.hover_at(p);
    h.run_steps(1);
    h.drag_at(p);
    h.run_steps(1);
    h.drop_at(p);
    h.run_steps(2);
}

fn view_rect(h: &Harness<'_, App>, id: u64) -> egui::Rect {
    h.state().session.view_rects.iter().find(|(i, _)| *i == id).map(|(_, r)| *r).expect("the view was drawn")
}

/// Pixels in `rect` (points; the harness runs at 1 pixel per point) that are marker blue.
fn blue_pixels(img: &Rgba, rect: egui::Rect) -> usize {
    let mut n = 0;
    for y in rect.min.y.max(0.0) as u32..(rect.max.y as u32).min(img.height) {
        for x in rect.min.x.max(0.0) as u32..(rect.max.x as u32).min(img.width) {
            let p = img.px(x, y);
            if p[2] > 120 && p[2] as i32 > p[0] as i32 + 50 {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn renderer_is_installed_on_the_software_adapter() {
    let h = harness(800.0, 500.0);
    assert!(h.state().renderer_ok, "the wgpu 3D pipelines were not built");
}

#[test]
fn the_ground_truth_view_draws_the_hand() {
    let mut h = harness(900.0, 560.0);
    open_fixture(&mut h);
    let img = render(&mut h);
    let truth = view_rect(&h, TRUTH_VIEW);
    let synth = view_rect(&h, SYNTH_VIEW);
    let in_truth = blue_pixels(&img, truth);
    assert!(in_truth > 200, "only {in_truth} marker pixels in the ground-truth view {truth:?}");
    // nothing is reconstructed yet: the synthesized view shows no blue truth markers
    assert!(blue_pixels(&img, synth) < 20);
    // the view is not just background: the grid and markers differ from the clear colour
    let bg = [28u8, 31, 36];
    let c = truth.center();
    let differing = (0..200)
        .filter(|i| {
            let x = (c.x - 100.0 + *i as f32) as u32;
            let p = img.px(x, c.y as u32);
            (0..3).any(|k| (p[k] as i32 - bg[k] as i32).abs() > 12)
        })
        .count();
    assert!(differing > 0, "the centre row of the ground-truth view is all background");
}

#[test]
fn timeline_keys_play_step_and_scrub() {
    let mut h = harness(900.0, 560.0);
    open_fixture(&mut h);
    assert_eq!(h.state().session.n_frames(), 60);
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(2);
    assert_eq!(h.state().session.timeline.frame, 1);
    h.key_press_modifiers(egui::Modifiers::SHIFT, egui::Key::ArrowRight);
    h.run_steps(2);
    assert_eq!(h.state().session.timeline.frame, 11);
    h.key_press(egui::Key::ArrowLeft);
    h.run_steps(2);
    assert_eq!(h.state().session.timeline.frame, 10);
    assert!(h.get_by_label("10 / 60  (0.08 s)").rect().width() > 0.0);
    // looping: stepping back from 0 wraps to the last frame
    h.state_mut().command(Command::Seek(0));
    h.key_press(egui::Key::ArrowLeft);
    h.run_steps(2);
    assert_eq!(h.state().session.timeline.frame, 59);
    // space plays; playback advances the frame, space again pauses
    h.state_mut().command(Command::Seek(0));
    h.key_press(egui::Key::Space);
    h.run_steps(1);
    assert!(h.state().session.timeline.playing);
    h.run_steps(10);
    let f = h.state().session.timeline.frame;
    assert!(f > 0, "playback did not advance");
    h.key_press(egui::Key::Space);
    h.run_steps(2);
    assert!(!h.state().session.timeline.playing);
    let f = h.state().session.timeline.frame;
    h.run_steps(5);
    assert_eq!(h.state().session.timeline.frame, f, "paused playback moved");
}

#[test]
fn clicking_a_marker_on_the_hand_picks_it() {
    let mut h = harness(900.0, 560.0);
    open_fixture(&mut h);
    h.run_steps(10);
    // a candidate whose sphere is clear of every other marker on screen
    let name = {
        let s = &h.state().session;
        let truth = s.truth().unwrap();
        let rect = view_rect(&h, TRUTH_VIEW);
        let at = |m: &str| marker_screen_pos(s, &truth, 0, rect, m).unwrap();
        s.data
            .candidates()
            .into_iter()
            .filter(|c| rect.shrink(10.0).contains(at(c)))
            .find(|c| truth.markers.iter().filter(|m| *m != c).all(|m| at(m).distance(at(c)) > 30.0))
            .expect("some candidate is clear of the others")
    };
    click_marker(&mut h, &name);
    assert_eq!(h.state().session.custom.picks, vec![name.clone()]);
    click_marker(&mut h, &name);
    assert!(h.state().session.custom.picks.is_empty(), "a second click removes the pick");
    click_marker(&mut h, &name);
    assert_eq!(h.state().session.custom.picks, vec![name.clone()]);
    assert!(h.get_by_label(&format!("{name} ×")).rect().width() > 0.0, "the picked set lists it");
    // an alignment marker is not a candidate: clicking it picks nothing
    click_marker(&mut h, "WRA");
    assert_eq!(h.state().session.custom.picks, vec![name.clone()]);
}

/// Clicks where `marker` appears in the ground-truth view now.
fn click_marker(h: &mut Harness<'_, App>, marker: &str) {
    let pos = {
        let s = &h.state().session;
        let truth = s.truth().unwrap();
        marker_screen_pos(s, &truth, s.timeline.frame, view_rect(h, TRUTH_VIEW), marker).unwrap()
    };
    click(h, pos);
}

#[test]
fn dragging_orbits_the_shared_camera() {
    let mut h = harness(900.0, 560.0);
    open_fixture(&mut h);
    let rect = view_rect(&h, SYNTH_VIEW);
    let yaw = h.state().session.ui.camera.yaw;
    let a = rect.center();
    h.hover_at(a);
    h.run_steps(1);
    h.drag_at(a);
    h.run_steps(1);
    for i in 1..=5 {
        h.hover_at(a + egui::vec2(12.0 * i as f32, 0.0));
        h.run_steps(1);
    }
    h.drop_at(a + egui::vec2(60.0, 0.0));
    h.run_steps(1);
    let after = h.state().session.ui.camera.yaw;
    assert!(
        (after - yaw).abs() > 0.2,
        "yaw {yaw} -> {after}: dragging the synthesized view moves the one camera"
    );
}

#[test]
fn import_errors_are_shown_not_fatal() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.glb");
    // a character path that does not exist, and a capture file with no known format
    let junk = dir.path().join("junk.xyz");
    std::fs::write(&junk, b"\x00\x01 not a capture").unwrap();
    let mut h = harness(900.0, 560.0);
    h.state_mut().command(Command::OpenFiles(vec![bad.clone(), junk.clone()]));
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let msgs: Vec<String> = h.state().session.messages.iter().map(|m| m.text.clone()).collect();
    assert_eq!(msgs.len(), 2, "{msgs:?}");
    assert!(msgs[0].contains("broken.glb"), "{msgs:?}");
    assert!(msgs[1].contains("junk.xyz"), "{msgs:?}");
    let shown = h.query_all_by_label_contains("cannot open").count();
    assert_eq!(shown, 2, "both errors are shown in the UI");
    assert!(h.state().session.truth().is_none());
}

#[test]
fn marker_roles_are_editable_and_define_the_layout() {
    let mut h = harness(900.0, 560.0);
    open_fixture(&mut h);
    let s = &h.state().session;
    let l = s.data.layout(s.ui.side).unwrap();
    assert_eq!(l.align, ["WRA".to_string(), "WRB".into(), "FA".into()]);
    assert_eq!(l.candidates.len(), 12);
    h.state_mut().command(Command::SetRole { marker: "P3".into(), role: Role::Ignored });
    h.run_steps(2);
    let s = &h.state().session;
    assert_eq!(s.data.layout(s.ui.side).unwrap().candidates.len(), 11);
    assert!(h.get_by_label("marker").rect().width() > 0.0, "the marker table is shown");
}

#[test]
fn snapshot_of_the_compare_views() {
    let mut h = harness(720.0, 450.0);
    open_fixture(&mut h);
    h.run_steps(2);
    h.snapshot("app_fixture");
}
