//! Integration tests: app. egui_kittest drives the real app (eframe `App`) on the software
//! wgpu adapter: opening data, the timeline, picking markers on the 3D hand, import errors,
//! and image snapshots whose 3D views must show the hand.

use std::sync::Arc;

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use glam::Vec3;
use handover::app::commands::{Command, DialogRequest, ExportKind, Role};
use handover::app::engine::{Data, LoadedTake};
use handover::app::session::{JobKind, Level};
use handover::app::viewport::{SYNTH_VIEW, TRUTH_VIEW, marker_screen_pos};
use handover::app::{App, AppOptions};
use handover::take::Take;

use crate::common::pin_software_adapter;

/// A small procedural hand: 3 wrist markers and 4 fingers × 3 markers curling over time.
pub(crate) fn fixture_take(frames: usize) -> Take {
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

pub(crate) fn fixture_data() -> Data {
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
pub(crate) struct Rgba {
    pub(crate) width: u32,
    pub(crate) height: u32,
    raw: Vec<u8>,
}

impl Rgba {
    pub(crate) fn px(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [self.raw[i], self.raw[i + 1], self.raw[i + 2], self.raw[i + 3]]
    }
}

pub(crate) fn render(h: &mut Harness<'_, App>) -> Rgba {
    let img = h.render().expect("render");
    Rgba { width: img.width(), height: img.height(), raw: img.into_raw() }
}

/// Polls a future to completion on this thread (wgpu's native adapter request is ready at once).
fn block_on<F: std::future::Future>(f: F) -> F::Output {
    let mut f = std::pin::pin!(f);
    let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
    loop {
        if let std::task::Poll::Ready(v) = f.as_mut().poll(&mut cx) {
            return v;
        }
        std::thread::yield_now();
    }
}

/// Whether wgpu finds an adapter to render on. Without one (a machine with no GPU and no
/// mesa-vulkan-drivers) the app tests skip with a message, except under `CI=true`, where they
/// fail: CI must never pass by skipping the app.
pub(crate) fn adapter_available() -> bool {
    static AVAILABLE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVAILABLE.get_or_init(|| {
        pin_software_adapter();
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let found = block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default())).is_ok();
        if !found {
            let why = "no wgpu adapter to render the app tests on: install mesa-vulkan-drivers (lavapipe)";
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("CI=true and {why}");
            }
            eprintln!("skipping the app tests: {why}");
        }
        found
    })
}

/// The app in a test harness, or `None` (the test skips) where no adapter renders it.
pub(crate) fn harness(w: f32, h: f32) -> Option<Harness<'static, App>> {
    if !adapter_available() {
        return None;
    }
    Some(
        Harness::builder()
            .with_size(egui::vec2(w, h))
            .wgpu()
            .build_eframe(|cc| App::with_options(cc, AppOptions::test())),
    )
}

pub(crate) fn open_fixture(h: &mut Harness<'_, App>) {
    let app = h.state_mut();
    app.session.set_data(fixture_data());
    for m in ["WRA", "WRB", "FA"] {
        app.command(Command::SetRole { marker: m.into(), role: Role::Alignment });
    }
    app.session.frame_camera();
    h.run_steps(3);
}

/// The demo with a p = 50 database and an m = 2 search, every job finished.
pub(crate) fn demo_searched(h: &mut Harness<'_, App>) {
    h.state_mut().command(Command::OpenDemo);
    h.state_mut().wait_for_jobs();
    build_and_search(h, 50, 2);
}

/// Builds a database of `p` poses from the open data, then searches sets of `m` markers.
pub(crate) fn build_and_search(h: &mut Harness<'_, App>, p: usize, m: usize) {
    h.state_mut().session.ui.p = p;
    h.state_mut().command(Command::BuildDb);
    h.state_mut().wait_for_jobs();
    h.state_mut().session.ui.m = m;
    h.state_mut().command(Command::RunSearch);
    h.state_mut().wait_for_jobs();
}

pub(crate) fn click(h: &mut Harness<'_, App>, p: egui::Pos2) {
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

pub(crate) fn view_rect(h: &Harness<'_, App>, id: u64) -> egui::Rect {
    h.state().session.view_rects.iter().find(|(i, _)| *i == id).map(|(_, r)| *r).expect("the view was drawn")
}

/// Pixels in `rect` (points; the harness runs at 1 pixel per point) that are marker blue.
pub(crate) fn blue_pixels(img: &Rgba, rect: egui::Rect) -> usize {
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
    let Some(h) = harness(800.0, 500.0) else { return };
    assert!(h.state().renderer_ok, "the wgpu 3D pipelines were not built");
    assert!(
        h.state().meshes_ok,
        "the adapter cannot draw the skinned character: install mesa-vulkan-drivers (lavapipe)"
    );
}

#[test]
fn the_ground_truth_view_draws_the_hand() {
    let Some(mut h) = harness(900.0, 560.0) else { return };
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
    let Some(mut h) = harness(900.0, 560.0) else { return };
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
    // space plays; playback advances the frame, space again pauses (the test steps the clock)
    let clock = crate::app_habits::test_clock(&mut h);
    h.state_mut().command(Command::Seek(0));
    h.key_press(egui::Key::Space);
    h.run_steps(1);
    assert!(h.state().session.timeline.playing);
    for _ in 0..10 {
        *clock.lock().unwrap() += 1.0 / 60.0;
        h.run_steps(1);
    }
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
    let Some(mut h) = harness(1100.0, 700.0) else { return };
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
            .find(|c| truth.markers.iter().filter(|m| *m != c).all(|m| at(m).distance(at(c)) > 20.0))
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
    let Some(mut h) = harness(900.0, 560.0) else { return };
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
    let Some(mut h) = harness(900.0, 560.0) else { return };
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
    let Some(mut h) = harness(900.0, 560.0) else { return };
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
    let Some(mut h) = harness(720.0, 450.0) else { return };
    open_fixture(&mut h);
    h.run_steps(2);
    h.snapshot("app_fixture");
}

/// The demo, driven step by step: database, search, selection, picking, scrubbing, export.
#[test]
fn demo_build_search_select_pick_scrub_export() {
    let Some(mut h) = harness(1100.0, 700.0) else { return };
    h.state_mut().command(Command::OpenDemo);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    {
        let s = &h.state().session;
        assert!(s.data.demo);
        assert_eq!(s.data.preset.as_deref(), Some("mixamo"));
        assert_eq!(s.ui.side, handover::layout::Side::Left, "the demo hand is a left hand");
        assert!(s.truth().is_some());
        assert!(s.data.character.is_some());
    }
    assert!(h.get_by_label("(built-in demo)").rect().width() > 0.0);

    h.state_mut().session.ui.p = 50;
    h.state_mut().command(Command::BuildDb);
    assert!(h.state().session.jobs.running(JobKind::Db), "the build runs in a job");
    h.run_steps(1);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let db = h.state().session.db.clone().expect("a database was built");
    assert_eq!(db.info.p, 50);
    assert!(db.info.inertia_mm2 > 0.0);
    assert!(h.get_by_label_contains("corpus frames").rect().width() > 0.0);

    h.state_mut().session.ui.m = 2;
    h.state_mut().command(Command::RunSearch);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let (best, n_rows, second) = {
        let s = &h.state().session;
        let r = s.search.as_ref().expect("search result");
        assert_eq!(r.m, 2);
        let c = s.data.candidates().len();
        assert_eq!(r.rows.len(), c * (c - 1) / 2, "every pair of candidates is ranked");
        assert!(r.rows.windows(2).all(|w| w[0].mean_mm <= w[1].mean_mm), "ranked by mean error");
        (r.rows[0].clone(), r.rows.len(), r.rows[1].clone())
    };
    assert!(n_rows > 10);
    // the best row is selected and reconstructed at once
    {
        let s = &h.state().session;
        assert_eq!(s.selected_row, Some(0));
        let rec = s.recon.as_ref().expect("the best set was reconstructed");
        assert_eq!(rec.set, best.markers);
        assert!(rec.mean_mm.is_finite() && rec.mean_mm > 0.0);
        assert_eq!(rec.synth.n_frames(), s.truth().unwrap().n_frames());
        assert_eq!(s.highlighted(), best.markers);
    }
    let best_label = best.markers.join(", ");
    assert!(h.get_by_label(&best_label).rect().width() > 0.0, "the ranked table lists the best set");

    // selecting another row through the table
    h.get_by_label(&second.markers.join(", ")).click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    assert_eq!(h.state().session.selected_row, Some(1));
    assert_eq!(h.state().session.recon.as_ref().unwrap().set, second.markers);

    // the default keeps the captured set markers; the switch turns that off and reconstructs
    let set_gap = |s: &handover::app::session::Session| {
        let (rec, truth) = (s.recon.as_ref().unwrap(), s.truth().unwrap());
        let mut worst = 0.0f32;
        for n in &rec.set {
            let (i, j) = (truth.marker_index(n).unwrap(), rec.synth.marker_index(n).unwrap());
            for f in 0..truth.n_frames() {
                worst = worst.max(truth.get(f, i).unwrap().distance(rec.synth.get(f, j).unwrap()));
            }
        }
        worst
    };
    assert!(h.state().session.ui.keep_captured);
    let kept = set_gap(&h.state().session);
    assert!(kept < 1e-3, "kept markers differ from the capture by {kept} mm");
    h.get_by_label("keep captured markers").click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    assert!(!h.state().session.ui.keep_captured);
    assert_eq!(h.state().session.recon.as_ref().unwrap().set, second.markers);
    let free = set_gap(&h.state().session);
    assert!(free > 0.1, "without keeping, the set markers are the regression's ({free} mm off)");
    h.get_by_label("keep captured markers").click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);

    // sorting by spread (descending) reorders the table
    h.state_mut().session.ui.sort = handover::app::state::SortKey::Spread;
    h.state_mut().session.ui.sort_descending = true;
    let order = h.state().session.display_rows();
    let rows = &h.state().session.search.as_ref().unwrap().rows;
    assert!(order.windows(2).all(|w| rows[w[0]].spread_mm >= rows[w[1]].spread_mm));
    h.state_mut().session.ui.sort = handover::app::state::SortKey::Rank;
    h.state_mut().session.ui.sort_descending = false;

    // pick a custom set of two markers: evaluated in a job, compared with the best pair
    let picks: Vec<String> = h.state().session.data.candidates().into_iter().rev().take(2).collect();
    for p in &picks {
        h.state_mut().command(Command::TogglePick(p.clone()));
    }
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    {
        let s = &h.state().session;
        let c = s.custom.result.as_ref().expect("the picked set was evaluated");
        assert_eq!(c.set, picks);
        assert!(c.mean_mm + 1e-9 >= best.mean_mm, "no pair beats the search's best pair");
    }
    assert!(h.get_by_label_contains("picked: mean").rect().width() > 0.0);
    assert!(h.get_by_label_contains("best of m = 2").rect().width() > 0.0);

    // scrub the timeline
    h.state_mut().command(Command::Seek(300));
    h.run_steps(2);
    assert_eq!(h.state().session.timeline.frame, 300);
    let img = render(&mut h);
    let truth_rect = view_rect(&h, TRUTH_VIEW);
    assert!(blue_pixels(&img, truth_rect) > 100, "the demo hand is drawn");

    // export the picked set's markers as TRC; the verdict is shown
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("synth.trc");
    h.state_mut().command(Command::Export {
        kind: handover::app::commands::ExportKind::MarkersTrc,
        path: out.clone(),
    });
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    assert!(out.exists());
    let (_, back) = handover::io::load(&out).unwrap();
    assert_eq!(back.n_frames(), h.state().session.truth().unwrap().n_frames());
    assert!(h.query_all_by_label_contains("read back OK").count() >= 1, "the export verdict is shown");

    // fit the demo character's fingers to the picked set's markers and export a GLB
    let glb = dir.path().join("hand.glb");
    h.state_mut().command(Command::Export {
        kind: handover::app::commands::ExportKind::CharacterGlb,
        path: glb.clone(),
    });
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let msgs: Vec<String> = h.state().session.messages.iter().map(|m| m.text.clone()).collect();
    assert!(glb.exists(), "{msgs:?}");
    assert!(msgs.iter().any(|m| m.contains("hand.glb") && m.contains("re-loads OK")), "{msgs:?}");
    let back = handover::rig::Character::load(&glb).unwrap();
    assert!(back.animations.iter().any(|a| a.name.as_deref() == Some("fingers")));
    // the export panel's time offset: the animation's keys start there, and the verdict says so
    assert!(h.query_all_by_label_contains("time offset").count() >= 1, "the offset is shown");
    h.state_mut().session.export_time_offset_s = 1.5;
    let late = dir.path().join("late.glb");
    h.state_mut().command(Command::Export {
        kind: handover::app::commands::ExportKind::CharacterGlb,
        path: late.clone(),
    });
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let msgs: Vec<String> = h.state().session.messages.iter().map(|m| m.text.clone()).collect();
    assert!(
        msgs.iter().any(|m| m.contains("late.glb") && m.contains("time offset 1.500 s, as given")),
        "{msgs:?}"
    );
    let (early, later) =
        (handover::rig::Character::load(&glb).unwrap(), handover::rig::Character::load(&late).unwrap());
    let fingers = |c: &handover::rig::Character| {
        c.animations[c.animation_index("fingers").unwrap()].channels[0].times.clone()
    };
    let (t0, t1) = (fingers(&early), fingers(&later));
    assert_eq!(t0.len(), t1.len());
    assert!(t0.iter().zip(&t1).all(|(a, b)| (b - a - 1.5).abs() < 1e-5), "{:?} vs {:?}", &t0[..3], &t1[..3]);
    h.state_mut().session.export_time_offset_s = 0.0;
    std::fs::remove_file(&late).unwrap();
    assert!(
        std::fs::read_dir(dir.path()).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with('.')),
        "no temporary file left"
    );

    // save and load the database
    let dbf = dir.path().join("demo.posedb");
    h.state_mut().command(Command::SaveDb(dbf.clone()));
    h.state_mut().wait_for_jobs();
    assert!(dbf.exists());
    h.state_mut().command(Command::LoadDb(dbf));
    h.state_mut().wait_for_jobs();
    assert_eq!(h.state().session.db.as_ref().unwrap().info.p, 50);
}

#[test]
fn a_running_build_can_be_cancelled_and_replaced() {
    let Some(mut h) = harness(900.0, 560.0) else { return };
    h.state_mut().command(Command::OpenDemo);
    h.state_mut().wait_for_jobs();
    h.state_mut().session.ui.p = 1000;
    h.state_mut().command(Command::BuildDb);
    h.state_mut().command(Command::CancelDb);
    h.state_mut().wait_for_jobs();
    let s = &h.state().session;
    assert!(s.db.is_none());
    assert!(s.messages.iter().any(|m| m.text.contains("cancelled")), "{:?}", s.messages);
}

#[test]
fn snapshot_of_the_demo_after_a_search() {
    let Some(mut h) = harness(880.0, 560.0) else { return };
    demo_searched(&mut h);
    h.state_mut().command(Command::Seek(240));
    h.run_steps(3);
    let img = render(&mut h);
    // both views show the hand: blue ground-truth markers left, error-coloured markers right
    let tb = blue_pixels(&img, view_rect(&h, TRUTH_VIEW));
    assert!(tb > 100, "{tb} {:?}", h.state().session.view_rects);
    let synth = view_rect(&h, SYNTH_VIEW);
    let mut coloured = 0;
    for y in synth.min.y as u32..(synth.max.y as u32).min(img.height) {
        for x in synth.min.x as u32..(synth.max.x as u32).min(img.width) {
            let p = img.px(x, y);
            if p[1] > 120 && p[2] < 90 {
                coloured += 1;
            }
        }
    }
    assert!(coloured > 100, "only {coloured} green/yellow/red marker pixels in the synthesized view");
    // the character view: the skinned mesh is drawn (warm grey, lit), fingers fitted in a job
    let s = &h.state().session;
    assert!(s.character.is_some(), "{:?}", s.messages);
    let anim = s.fingers.as_ref().expect("the fingers were fitted");
    assert_eq!(anim.bones.len(), 15);
    assert!(
        h.state().meshes_ok,
        "the adapter cannot draw the skinned character: install mesa-vulkan-drivers"
    );
    let ch = view_rect(&h, handover::app::viewport::CHARACTER_VIEW);
    let mut skin = 0;
    for y in ch.min.y as u32..(ch.max.y as u32).min(img.height) {
        for x in ch.min.x as u32..(ch.max.x as u32).min(img.width) {
            let p = img.px(x, y);
            if p[0] > 70 && p[0] >= p[1] && p[1] >= p[2] && p[0] as i32 - p[2] as i32 > 8 {
                skin += 1;
            }
        }
    }
    assert!(skin > 200, "only {skin} mesh pixels in the character view {ch:?}");
    // pixel assertions rather than an image snapshot: the one snapshot (compare views) covers
    // the look; this test checks that each view draws its content
}

#[test]
fn the_sweep_fills_heat_map_cells_and_skips_rows_the_corpus_cannot_fill() {
    let Some(mut h) = harness(900.0, 560.0) else { return };
    open_fixture(&mut h);
    h.state_mut().command(Command::RunSweep);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let s = &h.state().session;
    let cells = s.sweep.lock().unwrap().clone();
    // the fixture corpus has 240 frames: p = 50 and 100 fill m = 1..8, p = 500 and 1000 cannot
    assert_eq!(cells.len(), 16, "{cells:?}");
    assert!(
        cells
            .iter()
            .all(|c| (c.p == 50 || c.p == 100) && (1..=8).contains(&c.m) && c.best_mean_mm.is_finite())
    );
    assert!(
        s.messages.iter().any(|m| m.text.contains("p = 500") && m.text.contains("p = 1000")),
        "{:?}",
        s.messages
    );
    assert!(h.get_by_label("run sweep").rect().width() > 0.0);
}

/// File dialogs are commands like any other: the panels push one, the session shows it and
/// applies the chosen path as the request's command; no path chosen is said so.
#[test]
fn file_dialogs_are_commands_and_an_unanswered_one_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let dbf = dir.path().join("fixture.posedb");
    let Some(mut h) = harness(900.0, 560.0) else { return };
    open_fixture(&mut h);
    let asked = Arc::new(std::sync::Mutex::new(Vec::new()));
    {
        let (asked, dbf) = (asked.clone(), dbf.clone());
        h.state_mut().session.file_dialog = Arc::new(move |req| {
            asked.lock().unwrap().push(req);
            match req {
                DialogRequest::SaveDb | DialogRequest::LoadDb => Ok(Some(vec![dbf.clone()])),
                _ => Ok(None),
            }
        });
    }
    h.state_mut().session.ui.p = 50;
    h.state_mut().command(Command::BuildDb);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);

    // the buttons push the dialog commands; the answers save and load the database
    h.get_by_label("Save…").click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    assert!(dbf.exists(), "{:?}", h.state().session.messages);
    h.state_mut().session.db = None;
    // a frame without the database, so the button is found where it is drawn now
    h.run_steps(1);
    h.get_by_label("Load…").click_accesskit();
    h.run_steps(2);
    h.state_mut().wait_for_jobs();
    assert_eq!(*asked.lock().unwrap(), vec![DialogRequest::SaveDb, DialogRequest::LoadDb]);
    assert_eq!(h.state().session.db.as_ref().expect("loaded through the dialog").info.p, 50);

    let before = h.state().session.messages.len();
    h.state_mut().command(Command::Dialog(DialogRequest::Export(ExportKind::MarkersTrc)));
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let s = &h.state().session;
    assert_eq!(s.messages.len(), before + 1, "{:?}", s.messages);
    let m = s.messages.last().unwrap();
    assert_eq!(m.level, Level::Info);
    assert_eq!(m.text, "export: no file chosen (cancelled, or the system file dialog could not open)");
    assert!(s.exports.is_empty(), "nothing is exported without a path");
    assert!(h.get_by_label(&m.text).rect().width() > 0.0, "the message is shown");
}

/// The app polls its jobs each frame, tests wait for them: a result is applied by the same
/// handler either way (a cancelled build keeps the previous database and says so).
#[test]
fn a_cancelled_build_is_handled_alike_when_polled_and_when_waited_for() {
    let Some(mut h) = harness(900.0, 560.0) else { return };
    open_fixture(&mut h);
    h.state_mut().session.ui.p = 50;
    h.state_mut().command(Command::BuildDb);
    h.state_mut().wait_for_jobs();
    let first = h.state().session.db.clone().expect("a database was built");
    for polled in [true, false] {
        h.state_mut().session.messages.clear();
        h.state_mut().session.ui.p = 200;
        h.state_mut().command(Command::BuildDb);
        h.state_mut().command(Command::CancelDb);
        if polled {
            let t = std::time::Instant::now();
            while h.state().session.jobs.running(JobKind::Db) {
                assert!(t.elapsed().as_secs() < 60, "the cancelled build never finished");
                std::thread::sleep(std::time::Duration::from_millis(5));
                h.run_steps(1);
            }
        } else {
            h.state_mut().wait_for_jobs();
        }
        let s = &h.state().session;
        assert!(Arc::ptr_eq(s.db.as_ref().expect("the database is kept"), &first), "polled: {polled}");
        let msgs: Vec<&str> = s.messages.iter().map(|m| m.text.as_str()).collect();
        assert_eq!(msgs, ["pose database: cancelled"], "polled: {polled}");
        assert_eq!(s.messages[0].level, Level::Info);
    }
}

/// While a job runs and nothing plays, the app repaints a few times a second (progress, the
/// busy arc), never every frame: on a software renderer each frame takes CPU from the job.
#[test]
fn a_running_job_does_not_repaint_every_frame() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    h.state_mut().command(Command::OpenDemo);
    h.state_mut().wait_for_jobs();
    // the demo's full sweep runs for many seconds in a test build: it is still running below
    h.state_mut().command(Command::RunSweep);
    h.run_steps(3);
    assert!(h.state().session.jobs.any_running());
    assert!(!h.state().session.timeline.playing);
    assert!(!h.ctx.requested_repaint_last_pass(), "repaints every frame: {:?}", h.ctx.repaint_causes());
    h.state_mut().command(Command::CancelSweep);
    h.state_mut().wait_for_jobs();
}

/// Cancelling a database build leaves the earlier database, its search table, the selected
/// row and its reconstruction as they were; a build that completes replaces them.
#[test]
fn a_cancelled_build_keeps_the_search_table() {
    let Some(mut h) = harness(1100.0, 700.0) else { return };
    demo_searched(&mut h);
    h.run_steps(2);
    let before = h.state().session.search.as_ref().expect("a search result").rows[0].clone();
    let set = h.state().session.recon.as_ref().expect("the best set is shown").set.clone();

    h.state_mut().session.ui.p = 1000;
    h.state_mut().command(Command::BuildDb);
    h.run_steps(1);
    h.state_mut().command(Command::CancelDb);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    {
        let s = &h.state().session;
        assert_eq!(s.db.as_ref().unwrap().info.p, 50, "the earlier database is kept");
        let rows = &s.search.as_ref().expect("the search table is kept").rows;
        assert_eq!(rows[0].markers, before.markers);
        assert_eq!(rows[0].mean_mm, before.mean_mm);
        assert_eq!(s.selected_row, Some(0));
        assert_eq!(s.recon.as_ref().unwrap().set, set);
    }
    assert!(h.get_by_label(&before.markers.join(", ")).rect().width() > 0.0, "the table still shows it");

    // a completed build replaces the database; the old table no longer matches it and is
    // searched again on the new one (the same m), its best row shown again
    h.state_mut().session.ui.p = 60;
    h.state_mut().command(Command::BuildDb);
    h.state_mut().wait_for_jobs();
    let s = &h.state().session;
    assert_eq!(s.db.as_ref().unwrap().info.p, 60);
    let search = s.search.as_ref().expect("the search ran again");
    assert_eq!((search.p, search.m, s.search_stale), (60, 2, false));
    assert_eq!(s.selected_row, Some(0));
    assert_eq!(s.recon.as_ref().unwrap().set, search.rows[0].markers);
}

/// Presses that arrive together (a slow frame on a software renderer) and key repeats each
/// step the timeline: ten presses and three repeats in one frame step 13 frames.
#[test]
fn every_arrow_press_in_a_frame_and_every_key_repeat_steps() {
    let Some(mut h) = harness(900.0, 560.0) else { return };
    open_fixture(&mut h);
    h.state_mut().command(Command::Seek(0));
    let key = |key, pressed, repeat, modifiers| egui::Event::Key {
        key,
        pressed,
        repeat,
        modifiers,
        physical_key: None,
    };
    let plain = egui::Modifiers::default();
    // kittest's key_press gives each event a frame of its own; these all land in one frame
    let events = &mut h.input_mut().events;
    for _ in 0..10 {
        events.push(key(egui::Key::ArrowRight, true, false, plain));
        events.push(key(egui::Key::ArrowRight, false, false, plain));
    }
    for _ in 0..3 {
        events.push(key(egui::Key::ArrowRight, true, true, plain));
    }
    events.push(key(egui::Key::ArrowRight, false, false, plain));
    h.step();
    h.run_steps(1);
    assert_eq!(h.state().session.timeline.frame, 13);
    // shift is read from each press: two shifted and one plain press in one frame
    let events = &mut h.input_mut().events;
    for m in [egui::Modifiers::SHIFT, egui::Modifiers::SHIFT, plain] {
        let k = if m.shift { egui::Key::ArrowLeft } else { egui::Key::ArrowRight };
        events.push(key(k, true, false, m));
        events.push(key(k, false, false, m));
    }
    h.step();
    h.run_steps(1);
    assert_eq!(h.state().session.timeline.frame, 60 + 13 - 20 + 1, "wraps when looping");
}

/// Every running job is named in the top bar, the character's finger fit included.
#[test]
fn the_top_bar_names_every_running_job() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    open_fixture(&mut h);
    h.run_steps(2);
    assert!(h.get_by_label("idle").rect().width() > 0.0);
    // a job that runs until it is cancelled stands in for a long fit
    h.state_mut().session.jobs.start(JobKind::Fit, "fit fingers", |w| {
        while !w.cancel.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        Err(handover::app::engine::EngineError::Cancelled)
    });
    h.run_steps(2);
    assert!(h.get_by_label("running: fit fingers").rect().width() > 0.0);
    h.state_mut().session.jobs.cancel(JobKind::Fit);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    assert!(h.get_by_label("idle").rect().width() > 0.0);
}

/// A long error wraps inside the side panel instead of running off its edge; it stays until
/// the action that failed succeeds, and the log keeps it after that.
#[test]
fn messages_wrap_clear_when_the_action_succeeds_and_stay_in_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("a_capture_file_with_a_long_name_that_does_not_exist_anywhere.trc");
    let good = dir.path().join("good.trc");
    handover::io::trc::write(&fixture_take(30), &good).unwrap();
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    h.state_mut().command(Command::OpenFiles(vec![missing.clone()]));
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let text = h.state().session.messages[0].text.clone();
    assert!(text.contains("does_not_exist_anywhere.trc") && text.contains("os error 2"), "{text}");
    let r = h.get_by_label(&text).rect();
    assert!(r.max.x <= 560.0, "the message runs past the side panel: {r:?}");
    assert!(r.height() > 20.0, "a long message wraps onto several lines: {r:?}");

    h.state_mut().command(Command::OpenFiles(vec![good]));
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let s = &h.state().session;
    assert!(s.messages.iter().all(|m| m.level != Level::Error), "{:?}", s.messages);
    assert!(s.log.iter().any(|m| m.text == text), "the log keeps the cleared error");
    assert!(h.get_by_label_contains("message log (").rect().width() > 0.0);
}

#[test]
fn the_data_panel_shows_coverage_per_marker_and_the_markers_left_out() {
    let Some(mut h) = harness(1000.0, 1200.0) else { return };
    // P3 present in one frame of ten: below the coverage threshold
    let mut corpus = fixture_take(240);
    let p3 = corpus.marker_index("P3").unwrap();
    for f in (0..240).filter(|f| f % 10 != 0) {
        corpus.set_missing(f, p3);
    }
    let mut d = Data {
        corpus: vec![LoadedTake { name: "gappy.trc".into(), take: Arc::new(corpus) }],
        ..Default::default()
    };
    d.assign_roles(handover::layout::Side::Right);
    h.state_mut().session.set_data(d);
    for m in ["WRA", "WRB", "FA"] {
        h.state_mut().command(Command::SetRole { marker: m.into(), role: Role::Alignment });
    }
    h.run_steps(3);
    // the note names the marker, its coverage and the file; the table lists the 11 kept
    h.get_by_label_contains("P3 left out: coverage 10.0%");
    h.get_by_label_contains("gappy.trc 10.0%");
    h.get_by_label("coverage: 11 candidates, 1 notes");
    assert_eq!(h.query_all_by_label("100.0").count(), 11);
    // a role change recomputes it: with P3 ignored nothing is left out
    h.state_mut().command(Command::SetRole { marker: "P3".into(), role: Role::Ignored });
    h.run_steps(3);
    assert!(h.query_by_label_contains("P3 left out").is_none());
    h.get_by_label("coverage: 11 candidates, 0 notes");
}

/// The largest frame-to-frame move of any hand marker over frames `range` (mm).
fn max_step(t: &handover::take::Take, cols: &[usize], range: std::ops::Range<usize>) -> f32 {
    let mut m = 0.0f32;
    for f in range.start.max(1)..range.end {
        for &c in cols {
            m = m.max(t.get(f, c).unwrap().distance(t.get(f - 1, c).unwrap()));
        }
    }
    m
}

/// Rotation keys of the "fingers" animation at times within `t0..=t1` (s), every channel.
fn finger_keys(glb: &std::path::Path, t0: f32, t1: f32) -> Vec<f32> {
    let ch = handover::rig::Character::load(glb).unwrap();
    let a =
        ch.animations.iter().find(|a| a.name.as_deref() == Some("fingers")).expect("the fingers animation");
    let mut v = Vec::new();
    for c in &a.channels {
        let w = c.values.len() / c.times.len().max(1);
        for (k, t) in c.times.iter().enumerate() {
            if (t0..=t1).contains(t) {
                v.extend_from_slice(&c.values[k * w..(k + 1) * w]);
            }
        }
    }
    v
}

#[test]
fn edit_a_range_of_the_demo_undo_it_and_export_the_edit() {
    use handover::app::edits_ui::EditCommand;
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    // p = 500: a database dense enough to hold a pose near the result at both ends of the range
    // (the 12-frame blend bridges that distance; p = 50 has none within 70 mm)
    h.state_mut().command(Command::OpenDemo);
    h.state_mut().wait_for_jobs();
    build_and_search(&mut h, 500, 2);
    h.run_steps(3);
    let base = h.state().session.recon.clone().expect("the best set is reconstructed");
    let n = base.synth.n_frames();
    let align = h.state().session.db.as_ref().unwrap().db.header.layout.align.clone();
    let cols: Vec<usize> =
        (0..base.synth.n_markers()).filter(|&c| !align.contains(&base.synth.markers[c])).collect();
    let dir = tempfile::tempdir().unwrap();
    let plain_glb = dir.path().join("plain.glb");
    h.state_mut().command(Command::Export { kind: ExportKind::CharacterGlb, path: plain_glb.clone() });
    h.state_mut().wait_for_jobs();
    h.run_steps(2);

    // drag frames 100..=160 on the range bar under the timeline
    let bar = h.get_by_label("edit range bar").rect();
    let x = |f: usize| bar.left() + bar.width() * (f as f32 + 0.5) / n as f32;
    let y = bar.center().y;
    h.hover_at(egui::pos2(x(100), y));
    h.run_steps(2);
    h.drag_at(egui::pos2(x(100), y));
    h.run_steps(1);
    for f in [110, 130, 150, 160] {
        h.hover_at(egui::pos2(x(f), y));
        h.run_steps(1);
    }
    h.drop_at(egui::pos2(x(160), y));
    h.run_steps(3);
    assert_eq!(h.state().session.editing.selection, Some((100, 160)), "the drag selects the range");

    // a 12-frame blend, the nearest database pose from the panel's list
    h.state_mut().command(Command::Edit(EditCommand::SetBlend(12)));
    h.run_steps(2);
    let near = h.state().session.nearest_poses(handover::app::edits_ui::NEAREST_K);
    assert!(near.len() >= 2 && near.windows(2).all(|w| w[0].1 <= w[1].1), "{near:?}");
    // another database pose: of all of them, the one the blend has the least to bridge to
    let p = h.state().session.db.as_ref().unwrap().info.p;
    let jump = |h: &Harness<'_, App>, i: usize| h.state().session.pose_jump_mm(i).unwrap();
    let pose = (0..p).min_by(|&a, &b| jump(&h, a).total_cmp(&jump(&h, b))).unwrap();
    h.state_mut().session.editing.pose = pose;
    h.run_steps(1);
    h.get_by_label("use pose").click_accesskit();
    h.run_steps(3);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let s = &h.state().session;
    assert_eq!(s.editing.edits.edits.len(), 1);
    let e = s.editing.edits.edits[0].clone();
    assert_eq!((e.first, e.last, e.blend), (100, 160, 12));
    let ed = s.recon.clone().unwrap();
    assert_eq!(ed.edits_applied, 1);
    for f in 0..n {
        for c in 0..ed.synth.n_markers() {
            let same = ed.synth.get(f, c).map(|v| v.to_array().map(f32::to_bits))
                == base.synth.get(f, c).map(|v| v.to_array().map(f32::to_bits));
            if !(88..=172).contains(&f) {
                assert!(
                    same,
                    "frame {f} marker {} changed outside the edit and its blend",
                    ed.synth.markers[c]
                );
            }
        }
        if (100..=160).contains(&f) {
            assert!(cols.iter().any(|&c| ed.synth.get(f, c) != base.synth.get(f, c)), "frame {f} unchanged");
        }
    }
    let largest = max_step(&base.synth, &cols, 0..n);
    let (bin, bout) = (max_step(&ed.synth, &cols, 88..101), max_step(&ed.synth, &cols, 160..174));
    assert!(
        bin <= largest && bout <= largest,
        "blend steps {bin} / {bout} mm, unedited largest {largest} mm"
    );
    assert!(ed.per_frame_mm[130] != base.per_frame_mm[130], "the error plot shows the edited error");
    assert_eq!(ed.per_frame_unedited_mm[130].to_bits(), base.per_frame_mm[130].to_bits());

    // the docs' picture of the Edits panel (only when asked for)
    if let Some(shot) = std::env::var_os("HANDOVER_EDITS_SHOT") {
        {
            let ui = &mut h.state_mut().session.ui;
            (ui.show_data, ui.show_posedb, ui.show_search) = (false, false, false);
        }
        h.state_mut().command(Command::Seek(130));
        h.run_steps(4);
        h.render().unwrap().save(shot).unwrap();
        let ui = &mut h.state_mut().session.ui;
        (ui.show_data, ui.show_posedb, ui.show_search) = (true, true, true);
        h.run_steps(2);
    }

    // the GLB with the edit: valid, and its keys in the range differ from the unedited export
    let glb = dir.path().join("edited.glb");
    h.state_mut().command(Command::Export { kind: ExportKind::CharacterGlb, path: glb.clone() });
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let msgs: Vec<String> = h.state().session.messages.iter().map(|m| m.text.clone()).collect();
    // the validator's verdict only where it is installed (`rig::validator` skips with a note,
    // and fails under CI=true, where it must be)
    let validated = crate::rig::validator().is_some();
    assert!(
        msgs.iter()
            .any(|m| m.contains("edited.glb") && (!validated || m.contains("glTF validator: 0 errors"))),
        "{msgs:?}"
    );
    let rate = h.state().session.truth().unwrap().rate_hz as f32;
    let (k0, k1) =
        (finger_keys(&plain_glb, 100.0 / rate, 160.0 / rate), finger_keys(&glb, 100.0 / rate, 160.0 / rate));
    assert_eq!(k0.len(), k1.len());
    assert!(!k0.is_empty() && k0 != k1, "the finger keys in the range changed");
    // (the keys outside the range move a little too: the fit calibrates the rigid markers'
    // attachments over the whole take)

    // the app's exported markers are the CLI's with the saved sidecar
    let side = dir.path().join("test.edits.json");
    h.state_mut().command(Command::Edit(EditCommand::Save(side.clone())));
    let app_c3d = dir.path().join("app.c3d");
    h.state_mut().command(Command::Export { kind: ExportKind::MarkersC3d, path: app_c3d.clone() });
    let dbf = dir.path().join("demo.hodb");
    h.state_mut().command(Command::SaveDb(dbf.clone()));
    h.state_mut().wait_for_jobs();
    let input = dir.path().join("test.c3d");
    handover::io::c3d::write(&h.state().session.truth().unwrap(), &input).unwrap();
    let cli_c3d = dir.path().join("cli.c3d");
    let method = h.state().session.ui.method.id();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["reconstruct", "--method", method, "--set", &ed.set.join(",")])
        .arg("--db")
        .arg(&dbf)
        .arg("--input")
        .arg(&input)
        .arg("--edits")
        .arg(&side)
        .arg("--out")
        .arg(&cli_c3d)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (a, b) = (handover::io::load(&app_c3d).unwrap().1, handover::io::load(&cli_c3d).unwrap().1);
    assert_eq!(a.markers, b.markers);
    let mut worst = 0.0f32;
    for f in 0..n {
        for c in 0..a.n_markers() {
            if let (Some(p), Some(q)) = (a.get(f, c), b.get(f, c)) {
                worst = worst.max(p.distance(q));
            }
        }
    }
    assert!(worst < 1e-4, "the app's and the CLI's edited markers differ by {worst} mm");

    // Ctrl+Z undoes the edit: the original result is back, bit for bit
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run_steps(3);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let s = &h.state().session;
    assert!(s.editing.edits.is_empty(), "the edit is undone");
    let back = s.recon.as_ref().unwrap();
    assert_eq!(back.edits_applied, 0);
    for f in 0..n {
        for c in 0..back.synth.n_markers() {
            assert_eq!(back.synth.get(f, c), base.synth.get(f, c), "frame {f} marker {c} after undo");
        }
    }
    // and Ctrl+Shift+Z redoes it
    h.key_press_modifiers(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::Z);
    h.run_steps(3);
    assert_eq!(h.state().session.editing.edits.edits.len(), 1);
    assert_eq!(h.state().session.recon.as_ref().unwrap().synth.get(130, cols[0]), ed.synth.get(130, cols[0]));
    // another set: the edits are frames of the take and apply again to the new result, whose
    // range is the same pose in the same wrist frames
    h.state_mut().command(Command::SelectRow(1));
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let other = h.state().session.recon.clone().unwrap();
    assert_ne!(other.set, ed.set);
    assert_eq!(other.edits_applied, 1);
    for f in 100..=160 {
        for &c in &cols {
            assert_eq!(other.synth.get(f, c), ed.synth.get(f, c), "frame {f} marker {c} with the other set");
        }
    }
}

#[test]
fn undo_restores_the_picked_set_and_the_method() {
    let Some(mut h) = harness(1100.0, 700.0) else { return };
    demo_searched(&mut h);
    h.run_steps(3);
    let method0 = h.state().session.ui.method;
    let picks: Vec<String> = h.state().session.data.candidates().into_iter().take(2).collect();
    for p in &picks {
        h.state_mut().command(Command::TogglePick(p.clone()));
        h.state_mut().wait_for_jobs();
        h.run_steps(2);
    }
    assert_eq!(h.state().session.custom.picks, picks);
    // another method through the selector's state, as the combo box sets it
    let other = handover::method::Method::ALL.into_iter().find(|m| *m != method0).unwrap();
    h.state_mut().session.ui.method = other;
    h.state_mut().command(Command::SelectRow(0));
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let picked_result =
        |h: &Harness<'_, App>| h.state().session.custom.result.as_ref().map(|r| r.set.clone());
    // SelectRow drops the picks: undo brings back the method and the picks
    h.state_mut().command(Command::Undo);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    assert_eq!(h.state().session.ui.method, method0, "undo restores the method");
    assert_eq!(h.state().session.custom.picks, picks);
    assert_eq!(picked_result(&h), Some(picks.clone()), "the picked set is evaluated again");
    h.state_mut().command(Command::Undo);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    assert_eq!(h.state().session.custom.picks, picks[..1].to_vec(), "one pick undone");
    h.state_mut().command(Command::Redo);
    h.state_mut().command(Command::Redo);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    assert_eq!(h.state().session.ui.method, other, "redo goes forward again");
    // a role change is undone too
    let m = h.state().session.data.candidates()[0].clone();
    h.state_mut().command(Command::SetRole { marker: m.clone(), role: Role::Ignored });
    h.run_steps(2);
    assert_eq!(h.state().session.role_of(&m), Role::Ignored);
    h.get_by_label("Undo").click_accesskit();
    h.run_steps(3);
    assert_eq!(h.state().session.role_of(&m), Role::Candidate, "the Undo button undoes the role change");
}
