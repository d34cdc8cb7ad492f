//! Integration tests: an app that does not move under the cursor and says what it shows:
//! buttons, the export and the ranked table stay put while messages and jobs come and go; the
//! heat map's fixed colour scale, its legend and its clickable cells; the per-marker bars'
//! names; a search and a rebuild that keep what was picked and shown; edits previewed,
//! re-blended and marked in the views; bounded zoom and F from outside the body; the colour
//! bars at 900×600.

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use handover::app::App;
use handover::app::commands::Command;
use handover::app::edits_ui::EditCommand;
use handover::app::engine::SweepCell;
use handover::app::plots::{HEAT_RED_MM, HeatMapLayout, heat_color, per_marker_names};
use handover::app::session::JobKind;
use handover::app::viewport::{SYNTH_VIEW, TRUTH_VIEW};
use handover::method::edits::{EditKind, PosePick};

use crate::app::{build_and_search, click, demo_searched, harness, open_fixture, render, view_rect};

/// Starts a job of `kind` that runs until it is cancelled.
fn run_until_cancelled(h: &mut Harness<'_, App>, kind: JobKind) {
    h.state_mut().session.jobs.start(kind, kind.what(), |w| {
        while !w.cancel.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        Err(handover::app::engine::EngineError::Cancelled)
    });
}

fn cancel(h: &mut Harness<'_, App>, kind: JobKind) {
    h.state_mut().session.jobs.cancel(kind);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
}

fn rect(h: &Harness<'_, App>, label: &str) -> egui::Rect {
    h.get_by_label(label).rect()
}

fn fixture_searched(h: &mut Harness<'_, App>) {
    open_fixture(h);
    build_and_search(h, 50, 2);
    h.run_steps(3);
}

/// Build, the first export button and the ranked table's best row, in points.
fn anchors(h: &Harness<'_, App>) -> Vec<egui::Rect> {
    let best = h.state().session.search.as_ref().expect("a search").rows[0].markers.join(", ");
    vec![rect(h, "Markers TRC…"), rect(h, &best)]
}

/// Item 8 of issue 24: the "rebuild needed" note, a running build (Build turns into Cancel in
/// its place), a running search, messages arriving and being dismissed: none of them moves
/// Build, Run search, the export buttons or the ranked table.
#[test]
fn buttons_export_and_the_table_stay_put_while_notes_messages_and_jobs_come_and_go() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    // the data section folded away, so the export buttons are on screen at 1280×800
    h.state_mut().session.ui.show_data = false;
    fixture_searched(&mut h);
    let (build, search) = (rect(&h, "Build database"), rect(&h, "Run search"));
    let fixed = anchors(&h);
    let screen = h.ctx.content_rect();
    assert!(fixed.iter().all(|r| screen.contains_rect(*r)), "{fixed:?} not all on screen");

    // another p: the note appears on a line of its own that was already there
    h.state_mut().session.ui.p = 500;
    h.run_steps(2);
    assert!(h.query_by_label_contains("rebuild needed").is_some());
    assert_eq!(rect(&h, "Build database"), build, "the rebuild note pushed Build down");
    assert_eq!(anchors(&h), fixed);

    // a running build: Cancel where Build was, the same size
    run_until_cancelled(&mut h, JobKind::Db);
    h.run_steps(3);
    assert!(h.query_by_label("Build database").is_none());
    assert_eq!(rect(&h, "Cancel"), build, "Cancel is not where Build was");
    assert_eq!(anchors(&h), fixed, "a running build moved the export or the table");
    cancel(&mut h, JobKind::Db);
    assert_eq!(rect(&h, "Build database"), build);
    let panel_edge = view_rect(&h, TRUTH_VIEW).min.x;

    // messages come (the cancelled build's, then more) and go
    for i in 0..5 {
        h.state_mut()
            .session
            .info(format!("message {i}: a note long enough to wrap onto a second line of its own"));
    }
    h.run_steps(3);
    assert_eq!(rect(&h, "Build database"), build, "messages moved Build");
    assert_eq!(anchors(&h), fixed, "messages moved the export or the table");
    while !h.state().session.messages.is_empty() {
        // the latest message's ×: the area scrolls to its foot, the earlier ones may be above
        let x = h
            .query_all_by_label("×")
            .map(|n| n.rect())
            .filter(|r| r.max.x < panel_edge)
            .max_by(|a, b| a.min.y.total_cmp(&b.min.y));
        let x = x.expect("a dismiss button");
        let before = h.state().session.messages.len();
        click(&mut h, x.center());
        h.run_steps(2);
        assert_eq!(h.state().session.messages.len(), before - 1, "the click did not dismiss one");
        assert_eq!(anchors(&h), fixed, "dismissing a message moved the export or the table");
        assert_eq!(rect(&h, "Build database"), build);
    }
    assert!(h.query_by_label("no messages").is_some());

    // a running search: Cancel where Run search was; the line under it stays one line
    run_until_cancelled(&mut h, JobKind::Search);
    h.run_steps(3);
    assert_eq!(rect(&h, "Cancel"), search, "Cancel is not where Run search was");
    assert!(h.query_by_label("searching…").is_some());
    assert_eq!(anchors(&h), fixed, "a running search moved the export or the table");
    cancel(&mut h, JobKind::Search);
    assert_eq!(rect(&h, "Run search"), search);
    assert_eq!(anchors(&h), fixed);
}

/// The heat map colours a best error the same on every sweep (a fixed 0–10 mm scale, drawn as
/// a legend under the map), and clicking a cell takes its p and m.
#[test]
fn the_heat_map_has_a_fixed_scale_with_a_legend_and_a_click_takes_a_cells_p_and_m() {
    for (w, hgt) in [(1280.0, 800.0), (900.0, 600.0)] {
        let Some(mut h) = harness(w, hgt) else { return };
        open_fixture(&mut h);
        let mut at_46 = Vec::new();
        // two sweeps of very different ranges, each holding a 4.6 mm cell
        for other_mm in [9.0, 40.0] {
            *h.state().session.sweep.lock().unwrap() = vec![
                SweepCell { p: 100, m: 3, best_mean_mm: 4.6 },
                SweepCell { p: 500, m: 5, best_mean_mm: other_mm },
                SweepCell { p: 50, m: 1, best_mean_mm: 1.0 },
            ];
            h.run_steps(2);
            let map = HeatMapLayout::last(&h.ctx).expect("the heat map was drawn");
            let cell = map.cells.iter().find(|c| c.p == 100 && c.m == 3).unwrap().rect;
            let img = render(&mut h);
            let px = img.px(cell.min.x as u32 + 3, cell.min.y as u32 + 3);
            at_46.push(px);
        }
        let want = heat_color(4.6).to_array();
        for px in &at_46 {
            for k in 0..3 {
                assert!(px[k].abs_diff(want[k]) <= 3, "4.6 mm drawn {px:?}, the scale's {want:?} at {w}");
            }
        }
        assert_ne!(heat_color(4.6), heat_color(9.0), "the scale tells 4.6 mm from 9 mm");
        assert_eq!(heat_color(HEAT_RED_MM), heat_color(3.0 * HEAT_RED_MM), "red from 10 mm on");

        // the legend: the ramp across the map's width with its labels under it, none touching
        let map = HeatMapLayout::last(&h.ctx).unwrap();
        let bar = map.legend_bar.expect("a colour legend");
        let labels: Vec<&str> = map.legend.iter().map(|(_, t)| t.as_str()).collect();
        assert!(labels.contains(&"0 mm") && labels.contains(&"10+ mm"), "{labels:?} at {w}");
        let column = map.cells.iter().fold(bar, |r, c| r.union(c.rect));
        for (i, (a, ta)) in map.legend.iter().enumerate() {
            assert!(a.min.y >= bar.max.y, "{ta} over the bar at {w}");
            assert!(a.min.x >= column.min.x - 0.5 && a.max.x <= column.max.x + 0.5, "{ta} {a:?} at {w}");
            assert!(map.cells.iter().all(|c| !c.rect.intersects(*a)), "{ta} over a cell at {w}");
            for (b, tb) in map.legend.iter().skip(i + 1) {
                assert!(!a.intersects(*b), "{ta} {a:?} overlaps {tb} {b:?} at {w}");
            }
            for (t, tt) in map.m_ticks.iter() {
                assert!(!a.intersects(*t), "{ta} overlaps the m tick {tt} at {w}");
            }
        }
        let img = render(&mut h);
        let (l, r) = (
            img.px(bar.min.x as u32 + 2, bar.center().y as u32),
            img.px(bar.max.x as u32 - 2, bar.center().y as u32),
        );
        assert!(l[1] > l[0] + 60 && r[0] > r[1] + 60, "green to red: {l:?} … {r:?} at {w}");

        // a click on p = 500, m = 5 takes them, after the frame, and says so
        let cell = map.cells.iter().find(|c| c.p == 500 && c.m == 5).unwrap().rect;
        click(&mut h, cell.center());
        h.run_steps(2);
        let s = &h.state().session;
        assert_eq!((s.ui.p, s.ui.m), (500, 5), "at {w}");
        let said = s.messages.last().map(|m| m.text.clone()).unwrap_or_default();
        assert!(said.contains("p = 500, m = 5") && said.contains("Build database"), "{said}");
    }
}

/// The per-marker bars are named by their markers, in the order of the result's errors.
#[test]
fn the_per_marker_bars_show_marker_names() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    fixture_searched(&mut h);
    let want: Vec<String> =
        h.state().session.recon.as_ref().unwrap().per_marker_mm.iter().map(|(n, _)| n.clone()).collect();
    assert!(want.iter().any(|n| n == "I3"), "{want:?}");
    assert_eq!(per_marker_names(&h.ctx), want);
    // the demo's 19 candidates in a short plot: the names that fit, in order, every k-th
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    demo_searched(&mut h);
    h.run_steps(2);
    let want: Vec<String> =
        h.state().session.recon.as_ref().unwrap().per_marker_mm.iter().map(|(n, _)| n.clone()).collect();
    let drawn = per_marker_names(&h.ctx);
    assert!(drawn.len() >= want.len() / 3, "{drawn:?}");
    let every = want.len().div_ceil(drawn.len());
    let spaced: Vec<String> = want.iter().step_by(every).cloned().collect();
    assert_eq!(drawn, spaced, "not every {every}th name of {want:?}");
}

/// A search keeps the picked set; a rebuild keeps the ranked table (marked stale while the
/// same search runs again on the new database), the picks and their result, and the shown
/// counts of scored and skipped test frames follow the search.
#[test]
fn a_search_and_a_rebuild_keep_the_picked_set_and_the_table() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    fixture_searched(&mut h);
    let r = h.state().session.search.clone().unwrap();
    let counts = format!("{} test frames scored ({} skipped)", r.frames_used, r.frames_skipped);
    assert!(r.frames_used > 0);
    assert!(h.query_by_label_contains(&counts).is_some(), "no {counts:?}");
    assert!(
        h.query_by_label_contains(&format!("{} test frames ({} skipped)", r.frames_used, r.frames_skipped))
            .is_some(),
        "the table's header does not count the frames"
    );

    for m in ["I3", "R2"] {
        h.state_mut().command(Command::TogglePick(m.into()));
    }
    h.state_mut().wait_for_jobs();
    h.state_mut().session.ui.m = 3;
    h.state_mut().command(Command::RunSearch);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let s = &h.state().session;
    assert_eq!(s.search.as_ref().unwrap().m, 3);
    assert_eq!(s.custom.picks, ["I3", "R2"], "the search dropped the picked set");
    assert_eq!(s.custom.result.as_ref().map(|r| r.set.clone()), Some(vec!["I3".into(), "R2".into()]));

    // a stale table shows a note on a line of its own: no row moves
    let best = s.search.as_ref().unwrap().rows[0].markers.join(", ");
    let row = rect(&h, &best);
    h.state_mut().session.search_stale = true;
    h.run_steps(2);
    assert!(h.query_by_label_contains("stale: from the previous database").is_some());
    assert_eq!(rect(&h, &best), row, "the stale note moved the rows");
    h.state_mut().session.search_stale = false;

    h.state_mut().session.ui.p = 60;
    h.state_mut().command(Command::BuildDb);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let s = &h.state().session;
    let search = s.search.as_ref().expect("the rebuild dropped the search");
    assert_eq!((search.p, search.m, s.search_stale), (60, 3, false), "not searched again");
    assert_eq!(s.custom.picks, ["I3", "R2"]);
    let picked = s.custom.result.as_ref().expect("the picked set is evaluated on the new database");
    assert_eq!(picked.set, ["I3", "R2"]);
    assert!(h.query_by_label_contains("stale").is_none());
    assert!(h.query_by_label_contains("p = 60: ").is_some(), "the status line names the new p");
}

/// After a rebuild the character's fit (what its title names) is the new database's, for the
/// set shown.
#[test]
fn a_rebuild_refits_the_character_and_its_title_follows() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    demo_searched(&mut h);
    h.run_steps(2);
    let old = h.state().session.fingers.clone().expect("the demo's fit");
    h.state_mut().session.ui.p = 80;
    h.state_mut().command(Command::BuildDb);
    h.state_mut().wait_for_jobs();
    h.run_steps(2);
    let s = &h.state().session;
    assert_eq!(s.db.as_ref().unwrap().info.p, 80);
    let new = s.fingers.clone().expect("refitted after the rebuild");
    assert!(!std::sync::Arc::ptr_eq(&old, &new), "the fit is the old database's");
    assert_eq!(new.set, s.recon.as_ref().unwrap().set, "fitted to another set than shown");
}

/// A pose is previewed over the selection before it is applied; applied, its blend is changed
/// in the list; the views name the edits over the current frame.
#[test]
fn a_pose_is_previewed_then_applied_reblended_and_marked_in_the_views() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    demo_searched(&mut h);
    let edit = |h: &mut Harness<'_, App>, c: EditCommand| {
        h.state_mut().command(Command::Edit(c));
        h.state_mut().wait_for_jobs();
        h.run_steps(2);
    };
    edit(&mut h, EditCommand::Select(Some((40, 60))));
    let shown = h.state().session.recon.as_ref().unwrap().synth.clone();
    let pose = EditKind::Pose(PosePick::of(&h.state().session.db.as_ref().unwrap().db, 3));
    edit(&mut h, EditCommand::Preview(Some(pose.clone())));
    {
        let s = &h.state().session;
        assert!(s.editing.edits.is_empty(), "a preview applied the edit");
        let p = s.editing.preview_result.as_ref().expect("a preview");
        let moved = (0..shown.n_markers()).any(|m| {
            let (a, b) = (shown.get(50, m), p.synth.get(50, m));
            a.zip(b).is_some_and(|(a, b)| a.distance(b) > 1.0)
        });
        assert!(moved, "the preview shows the hand as it was");
        assert!(std::sync::Arc::ptr_eq(&s.recon.as_ref().unwrap().synth, &shown), "the result changed");
    }
    let said = format!("preview of {} (not applied)", pose.label());
    assert!(said.starts_with("preview of pose 3 "), "{said}");
    assert!(h.query_by_label(&said).is_some(), "the view does not say so");
    // the panel's apply button pushes this (the edits section is scrolled below the table)
    assert!(h.query_by_label("apply").is_some() && h.query_by_label("discard").is_some());
    edit(&mut h, EditCommand::Add(pose.clone()));
    let s = &h.state().session;
    assert_eq!(s.editing.edits.edits.len(), 1);
    assert_eq!(s.editing.edits.edits[0].kind, pose);
    assert!(s.editing.preview.is_none());
    let blend = s.editing.edits.edits[0].blend;
    assert!(blend > 4, "{blend}");
    // frame 40 - blend/2 is eased in with the default blend, untouched with a blend of 2
    let f = 40 - blend / 2;
    let base = s.recon.as_ref().unwrap().base.as_ref().unwrap().take.clone();
    let eased = s.recon.as_ref().unwrap().synth.clone();
    let off = |a: &handover::take::Take| {
        (0..a.n_markers())
            .filter_map(|m| a.get(f, m).zip(base.get(f, m)))
            .map(|(x, y)| x.distance(y))
            .sum::<f32>()
    };
    assert!(off(&eased) > 0.5, "the default blend does not reach frame {f}");
    edit(&mut h, EditCommand::SetEditBlend { index: 0, blend: 2 });
    let s = &h.state().session;
    assert_eq!(s.editing.edits.edits[0].blend, 2);
    assert!(off(&s.recon.as_ref().unwrap().synth) < 1e-3, "the new blend was not applied");

    // the synthesized view names the edit on its frames only
    h.state_mut().command(Command::Seek(50));
    h.run_steps(2);
    let badge = h.get_by_label_contains(&format!("edited frame 50: {} (40–60)", pose.label())).rect();
    assert!(view_rect(&h, SYNTH_VIEW).contains_rect(badge), "{badge:?}");
    h.state_mut().command(Command::Seek(5));
    h.run_steps(2);
    assert!(h.query_by_label_contains("edited frame").is_none());
}

/// F seen from the body's side turns the character view to look from outside the body at the
/// hand; from outside it keeps the orientation.
#[test]
fn f_frames_the_characters_hand_from_outside_the_body() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    h.state_mut().command(Command::OpenDemo);
    h.state_mut().wait_for_jobs();
    h.run_steps(3);
    let (centre, body) = {
        let s = &h.state().session;
        let m = s.character.as_ref().expect("the demo character");
        let world = m.world(s.fingers.as_deref(), s.timeline.frame);
        (m.hand_bounds(&world, s.ui.side).unwrap().0, m.body_center(&world))
    };
    let outside = h.state().session.character_camera;
    assert!(!handover::app::camera::looks_from_the_body(&outside, centre, body));
    h.state_mut().session.character_camera.yaw = outside.yaw + std::f32::consts::PI;
    assert!(handover::app::camera::looks_from_the_body(&h.state().session.character_camera, centre, body));
    h.key_press(egui::Key::F);
    h.run_steps(2);
    let cam = h.state().session.character_camera;
    assert!(!handover::app::camera::looks_from_the_body(&cam, centre, body), "F left the body in the way");
    assert!(cam.target().distance(centre) < 1.0, "{:?} vs {centre}", cam.target());
    // from outside, F keeps the orientation the user turned to
    h.state_mut().session.character_camera.yaw = outside.yaw + 0.2;
    h.key_press(egui::Key::F);
    h.run_steps(2);
    assert!((h.state().session.character_camera.yaw - (outside.yaw + 0.2)).abs() < 1e-5);
}

/// At 900×600 the error colour bar's labels and caption do not overlap, side by side and
/// overlaid.
#[test]
fn the_colour_bar_labels_do_not_overlap_at_900x600() {
    let Some(mut h) = harness(900.0, 600.0) else { return };
    fixture_searched(&mut h);
    for overlay in [false, true] {
        h.state_mut().session.ui.overlay = overlay;
        h.run_steps(2);
        let view = view_rect(&h, if overlay { TRUTH_VIEW } else { SYNTH_VIEW });
        let labels: Vec<(String, egui::Rect)> = ["marker error", "0 mm", "10", "20+ mm"]
            .into_iter()
            .filter_map(|t| {
                let r = h.query_all_by_label(t).map(|n| n.rect()).find(|r| view.intersects(*r));
                r.map(|r| (t.to_string(), r))
            })
            .collect();
        let names: Vec<&str> = labels.iter().map(|(t, _)| t.as_str()).collect();
        assert!(names.contains(&"0 mm") && names.contains(&"20+ mm"), "{names:?}");
        for (i, (ta, a)) in labels.iter().enumerate() {
            assert!(view.contains_rect(*a), "{ta} {a:?} outside {view:?}");
            for (tb, b) in &labels[i + 1..] {
                assert!(!a.intersects(*b), "{ta} {a:?} overlaps {tb} {b:?} (overlay {overlay})");
            }
        }
        let help = handover::app::view_overlays::help_line_rect(&h.ctx);
        if let Some(help) = help.filter(|r| view.intersects(*r)) {
            for (t, r) in &labels {
                assert!(
                    !help.intersects(*r),
                    "{t} {r:?} overlaps the help line {help:?} (overlay {overlay})"
                );
            }
        }
    }
}
