//! Integration tests: the app's layout and read-outs at the window sizes animators use: the
//! p × m heat map and its sweep, the error legend, the ranked table, a layout that does not
//! jump, the plots, the stale database size and a single take without a test.

use std::sync::Arc;

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use handover::app::App;
use handover::app::commands::Command;
use handover::app::engine::{Data, LoadedTake, RankedSet, SearchResult};
use handover::app::plots::{HeatMapLayout, per_frame_readout, per_frame_segments, per_marker_readout};
use handover::app::session::JobKind;
use handover::app::viewport::{SYNTH_VIEW, TRUTH_VIEW};

use crate::app::{build_and_search, demo_searched, fixture_take, harness, open_fixture, render, view_rect};

/// Starts a job of `kind` that runs until it is cancelled (a long build, search or sweep).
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

/// The whole label of the one widget whose label contains `part`.
fn label_containing(h: &Harness<'_, App>, part: &str) -> String {
    let n = h.get_by_label_contains(part);
    // a label's text is its value in AccessKit
    n.accesskit_node().label().or_else(|| n.value()).unwrap_or_default()
}

/// The side panel's right edge: where the 3D views start.
fn side_panel_edge(h: &Harness<'_, App>) -> f32 {
    view_rect(h, TRUTH_VIEW).min.x
}

fn screen(h: &Harness<'_, App>) -> egui::Rect {
    h.ctx.content_rect()
}

/// The fixture with a p = 50 database, an m = 2 search and the best set reconstructed.
fn fixture_searched(h: &mut Harness<'_, App>) {
    open_fixture(h);
    build_and_search(h, 50, 2);
    h.run_steps(3);
}

fn scroll_at(h: &mut Harness<'_, App>, at: egui::Pos2, dy: f32) {
    h.hover_at(at);
    h.run_steps(1);
    h.input_mut().events.push(egui::Event::MouseWheel {
        unit: egui::MouseWheelUnit::Point,
        delta: egui::vec2(0.0, dy),
        phase: egui::TouchPhase::Move,
        source: egui::MouseWheelSource::Unknown,
        modifiers: egui::Modifiers::default(),
    });
    h.run_steps(30);
    // off the table, so no tooltip repeats a row's label
    h.hover_at(egui::pos2(900.0, 60.0));
    h.run_steps(2);
}

#[test]
fn the_sweep_progress_bar_stays_inside_the_window_at_1280x800() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    demo_searched(&mut h);
    // a search beside the sweep: its progress bar used to widen the side panel, which left the
    // plots' columns too narrow for the sweep's title, button and bar in one row
    run_until_cancelled(&mut h, JobKind::Search);
    run_until_cancelled(&mut h, JobKind::Sweep);
    h.run_steps(3);
    let screen = screen(&h);
    // the sweep's bar, right of the side panel (the search's is in it)
    let edge = side_panel_edge(&h);
    let bars: Vec<egui::Rect> = h
        .get_all_by_role(egui::accesskit::Role::ProgressIndicator)
        .map(|n| n.rect())
        .filter(|r| r.min.x >= edge)
        .collect();
    assert_eq!(bars.len(), 1, "{bars:?}");
    let bar = bars[0];
    assert!(bar.width() >= 60.0, "a usable bar: {bar:?}");
    assert!(screen.contains_rect(bar), "the sweep's progress bar {bar:?} leaves the window {screen:?}");
    let cancel_button = rect(&h, "cancel");
    assert!(screen.contains_rect(cancel_button), "{cancel_button:?}");
    // both asked to stop before waiting: waiting for the jobs waits for every one of them
    h.state_mut().session.jobs.cancel(JobKind::Search);
    cancel(&mut h, JobKind::Sweep);
}

/// Every number lies inside its own cell (so none overlaps another), both axes carry tick
/// labels, and hovering a cell names its p, m and error, at a wide and at a narrow window.
#[test]
fn heat_map_numbers_fit_their_cells_with_axis_ticks_and_a_hover_value() {
    for (w, hgt) in [(1280.0, 800.0), (900.0, 560.0)] {
        let Some(mut h) = harness(w, hgt) else { return };
        open_fixture(&mut h);
        h.state_mut().command(Command::RunSweep);
        h.state_mut().wait_for_jobs();
        h.run_steps(3);
        let cells = h.state().session.sweep.lock().unwrap().clone();
        assert_eq!(cells.len(), 16);
        let map = HeatMapLayout::last(&h.ctx).expect("the heat map was drawn");
        let m_ticks: Vec<&str> = map.m_ticks.iter().map(|(_, t)| t.as_str()).collect();
        assert_eq!(m_ticks, ["1", "2", "3", "4", "5", "6", "7", "8"], "at {w}");
        let p_ticks: Vec<&str> = map.p_ticks.iter().map(|(_, t)| t.as_str()).collect();
        assert_eq!(p_ticks, ["1000", "500", "100", "50"], "top to bottom, at {w}");
        assert!(!map.labels.is_empty(), "no number shown at {w}");
        for (i, (a, ta)) in map.labels.iter().enumerate() {
            let cell = map.cells.iter().find(|c| c.rect.contains_rect(*a));
            let cell = cell.unwrap_or_else(|| panic!("label {ta} {a:?} outside every cell at {w}"));
            assert_eq!(ta, &format!("{:.*}", if ta.contains('.') { 1 } else { 0 }, cell.value_mm));
            for (b, tb) in &map.labels[i + 1..] {
                assert!(!a.intersects(*b), "{ta} {a:?} overlaps {tb} {b:?} at {w}");
            }
        }
        for (r, t) in map.m_ticks.iter().chain(&map.p_ticks) {
            assert!(map.cells.iter().all(|c| !c.rect.intersects(*r)), "tick {t} over a cell at {w}");
        }
        // hover p = 50, m = 2
        let cell = map.cells.iter().find(|c| c.p == 50 && c.m == 2).expect("cell p = 50, m = 2");
        let want = cells.iter().find(|c| c.p == 50 && c.m == 2).unwrap().best_mean_mm;
        h.hover_at(cell.rect.center());
        h.run_steps(8);
        let tip = format!("p = 50, m = 2: {want:.2} mm");
        assert!(h.query_by_label(&tip).is_some(), "no tooltip {tip:?} at {w}");
    }
}

/// With error colours the synthesized views carry a colour bar (green at 0 mm, red at 20 mm)
/// and the overlay's title names the colours used.
#[test]
fn the_error_legend_and_the_overlay_title_describe_the_colours() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    fixture_searched(&mut h);
    assert!(h.state().session.recon.is_some());
    assert!(h.state().session.ui.error_colors);
    let view = view_rect(&h, SYNTH_VIEW);
    let (lo, hi) = (rect(&h, "0 mm"), rect(&h, "20+ mm"));
    assert!(view.contains_rect(lo) && view.contains_rect(hi), "{lo:?} {hi:?} outside {view:?}");
    let img = render(&mut h);
    let y = (lo.min.y - 5.0) as u32;
    let green = img.px(lo.min.x as u32 + 2, y);
    let red = img.px(hi.max.x as u32 - 2, y);
    assert!(green[1] > green[0] + 60, "the bar's 0 mm end is not green: {green:?}");
    assert!(red[0] > red[1] + 60, "the bar's 20 mm end is not red: {red:?}");

    h.state_mut().session.ui.overlay = true;
    h.run_steps(2);
    let title = label_containing(&h, "ground truth (blue) + synthesized");
    assert!(title.contains("error colours") && !title.contains("orange"), "{title}");
    assert!(h.query_by_label("20+ mm").is_some(), "the overlay has the legend too");

    h.state_mut().session.ui.error_colors = false;
    h.run_steps(2);
    let title = label_containing(&h, "ground truth (blue) + synthesized");
    assert!(title.contains("orange"), "{title}");
    assert!(h.query_by_label("20+ mm").is_none(), "no legend without error colours");
}

/// The ranked rows visible below the header without scrolling the side panel.
fn visible_rows(h: &Harness<'_, App>) -> (egui::Rect, Vec<usize>) {
    let header = rect(h, "mean mm");
    // the table ends where the next thing below it starts (a message's ×; the speed field's
    // suffix in the timeline is one too) or at the window
    let edge = side_panel_edge(h);
    let below = h
        .query_all_by_label("×")
        .map(|n| n.rect())
        .filter(|r| r.max.x < edge)
        .map(|r| r.min.y)
        .filter(|&y| y > header.max.y)
        .fold(screen(h).max.y, f32::min);
    let s = &h.state().session;
    let rows = &s.search.as_ref().unwrap().rows;
    let visible = (0..rows.len().min(60))
        .filter(|&i| {
            h.query_by_label(&rows[i].markers.join(", "))
                .is_some_and(|n| n.rect().min.y >= header.max.y - 0.5 && n.rect().max.y <= below + 0.5)
        })
        .collect();
    (header, visible)
}

/// At 1280×800 the table shows many rows at once under a header that stays when the rows
/// scroll, and a new search scrolls back to the best row.
#[test]
fn the_ranked_table_shows_many_rows_under_a_sticky_header_and_a_new_search_starts_at_the_top() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    demo_searched(&mut h);
    h.run_steps(3);
    assert_eq!(h.state().session.search.as_ref().unwrap().rows.len(), 153);
    let (header, rows) = visible_rows(&h);
    assert!(rows.len() >= 12, "only {} rows visible at 1280×800: {rows:?}", rows.len());
    assert_eq!(rows[0], 0, "the best row is visible");

    let first = h.state().session.search.as_ref().unwrap().rows[0].markers.join(", ");
    let at = rect(&h, &first).center();
    scroll_at(&mut h, at, -600.0);
    let (header_after, rows_after) = visible_rows(&h);
    assert_eq!(header_after, header, "the header scrolled away");
    assert!(rows_after.first().is_some_and(|&r| r > 5), "the rows did not scroll: {rows_after:?}");

    h.state_mut().command(Command::RunSearch);
    h.state_mut().wait_for_jobs();
    h.run_steps(3);
    let (_, rows_new) = visible_rows(&h);
    assert_eq!(rows_new.first(), Some(&0), "after a new search the best row is off-screen: {rows_new:?}");
}

/// A search result of m = 6 sets with long marker names: every column stays inside the side
/// panel (the set is cut with an ellipsis), the full set shows on hover.
#[test]
fn the_ranked_table_keeps_every_column_in_view_for_long_sets() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    open_fixture(&mut h);
    let names = ["LeftHandIndex1", "LeftHandMiddle2", "LeftHandRing3", "LeftHandPinky2", "LeftHandThumb3"];
    let rows: Vec<RankedSet> = (0..30)
        .map(|i| RankedSet {
            markers: names
                .iter()
                .map(|n| n.to_string())
                .chain([format!("LeftHandIndex{}", i + 10)])
                .collect(),
            mean_mm: 5.0 + i as f64 * 0.1,
            sigma_mm: 1.0,
            spread_mm: 60.0,
        })
        .collect();
    h.state_mut().session.search = Some(SearchResult {
        m: 6,
        p: 50,
        by_spread: (0..rows.len()).collect(),
        rows,
        ranked: 30,
        frames_used: 60,
        frames_skipped: 0,
    });
    h.run_steps(3);
    let edge = side_panel_edge(&h);
    for col in ["mean mm", "σ mm", "spread mm"] {
        let r = rect(&h, col);
        assert!(r.max.x <= edge, "column {col} {r:?} is cut at the panel's edge {edge}");
    }
    let full = h.state().session.search.as_ref().unwrap().rows[0].markers.join(", ");
    let set = rect(&h, &full);
    assert!(set.max.x <= rect(&h, "mean mm").min.x, "the set column runs into the numbers: {set:?}");
    h.hover_at(set.center());
    h.run_steps(8);
    assert_eq!(h.query_all_by_label(&full).count(), 2, "the full set is not shown on hover");
}

/// Progress bars do not widen the side panel.
#[test]
fn progress_bars_leave_the_side_panel_width_alone() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    fixture_searched(&mut h);
    let panel = side_panel_edge(&h);
    for kind in [JobKind::Db, JobKind::Search] {
        run_until_cancelled(&mut h, kind);
        h.run_steps(3);
        assert_eq!(side_panel_edge(&h), panel, "the side panel changed width while {kind:?} ran");
        cancel(&mut h, kind);
    }
}

/// New messages (a job's and any other) do not push the side panel's buttons down.
#[test]
fn messages_leave_the_side_panel_buttons_in_place() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    fixture_searched(&mut h);
    let search_button = rect(&h, "Run search");
    run_until_cancelled(&mut h, JobKind::Db);
    cancel(&mut h, JobKind::Db);
    assert!(h.state().session.messages.iter().any(|m| m.text == "pose database: cancelled"));
    assert_eq!(rect(&h, "Run search"), search_button, "the job's message moved the buttons");
    for i in 0..4 {
        h.state_mut().session.info(format!("message {i}: a note that takes a line of its own"));
    }
    h.run_steps(3);
    assert_eq!(rect(&h, "Run search"), search_button, "new messages pushed the buttons down");
}

/// Play/Pause does not rewrap or shift the timeline toolbar.
#[test]
fn play_and_pause_leave_the_timeline_toolbar_in_place() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    fixture_searched(&mut h);
    // the app's clock held still: frames take no time unless the test says so
    let clock = crate::app_habits::test_clock(&mut h);
    // the widgets after the button on its row, and the last one (a rewrap moves it)
    let after = ["<", ">", "loop", "frame hand"];
    let before: Vec<egui::Rect> = after.iter().map(|l| rect(&h, l)).collect();
    h.state_mut().command(Command::TogglePlay);
    h.run_steps(2);
    assert!(h.query_by_label("Pause").is_some());
    assert_eq!(h.state().session.playback_note(), None);
    let playing: Vec<egui::Rect> = after.iter().map(|l| rect(&h, l)).collect();
    assert_eq!(playing, before, "Play → Pause moved the toolbar {after:?}");
    // playback falling behind (16 UI frames a second for 120 Hz) adds its note after them
    for _ in 0..4 {
        *clock.lock().unwrap() += 1.0 / 16.0;
        h.step();
    }
    h.run_steps(1);
    assert!(h.state().session.playback_note().is_some(), "no playback note after slow frames");
    let behind: Vec<egui::Rect> = after.iter().map(|l| rect(&h, l)).collect();
    assert_eq!(behind, before, "the playback note moved the toolbar {after:?}");
    h.state_mut().command(Command::TogglePlay);
    h.run_steps(2);
}

/// The per-frame plot's legend is a row above the plot, never over the curve.
#[test]
fn the_per_frame_legend_sits_above_the_plot() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    fixture_searched(&mut h);
    let title = rect(&h, "error per frame (mm)");
    let entry = h.get_by_label_contains("— set ").rect();
    assert!(
        (entry.center().y - title.center().y).abs() < 4.0,
        "legend {entry:?} not in the title row {title:?}"
    );
}

/// A marker missing in part of the test take breaks the per-frame curve: no line across the gap.
#[test]
fn the_per_frame_curve_breaks_at_missing_frames() {
    let nan = f64::NAN;
    let segs = per_frame_segments(&[1.0, 2.0, nan, nan, nan, 3.0, 4.0, nan, 5.0]);
    assert_eq!(segs, vec![vec![[0.0, 1.0], [1.0, 2.0]], vec![[5.0, 3.0], [6.0, 4.0]], vec![[8.0, 5.0]]]);
    assert!(per_frame_segments(&[nan, nan]).is_empty());
}

/// The preset p buttons and the database section say when the built database has another p.
#[test]
fn a_database_of_another_p_is_marked_stale() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    fixture_searched(&mut h);
    assert!(h.query_by_label_contains("rebuild").is_none(), "fresh database marked stale");
    h.state_mut().session.ui.p = 500;
    h.run_steps(2);
    let note = label_containing(&h, "rebuild");
    assert!(note.contains("p = 50") && note.contains("p = 500"), "{note}");
    assert!(h.query_by_label("50 (built)").is_some(), "the built preset is not marked");
}

/// One take without a test: the views say what is missing and offer the corpus's last part;
/// once chosen, the timeline names the corpus frame of each test frame.
#[test]
fn a_single_take_offers_its_last_part_as_test_and_names_corpus_frames() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    let mut d = Data {
        corpus: vec![LoadedTake { name: "only.trc".into(), take: Arc::new(fixture_take(240)) }],
        ..Default::default()
    };
    d.assign_roles(handover::layout::Side::Right);
    h.state_mut().session.set_data(d);
    h.run_steps(3);
    assert!(h.query_by_label_contains("Open the demo").is_none(), "asks to open files with a take open");
    let hint = label_containing(&h, "no test sequence");
    assert!(hint.contains("only.trc"), "{hint}");
    h.get_by_label_contains("use the last part of the corpus as test").click();
    h.run_steps(3);
    let truth = h.state().session.truth().expect("a test sequence");
    assert_eq!(truth.n_frames(), 48);
    h.state_mut().command(Command::Seek(5));
    h.run_steps(2);
    assert!(h.query_by_label_contains("corpus frame 197").is_some(), "test frame 5 is corpus frame 192 + 5");
}

/// "use as test" and "back to corpus" change the row's button, not the order of the rows.
#[test]
fn use_as_test_leaves_the_take_rows_in_place() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    let take = |name: &str, n| LoadedTake { name: name.into(), take: Arc::new(fixture_take(n)) };
    let mut d = Data {
        corpus: vec![take("a.trc", 120), take("b.trc", 90)],
        test: Some(take("c.trc", 60)),
        ..Default::default()
    };
    d.assign_roles(handover::layout::Side::Right);
    h.state_mut().session.set_data(d);
    h.run_steps(3);
    let before: Vec<egui::Rect> = ["a.trc", "b.trc", "c.trc"].iter().map(|n| rect(&h, n)).collect();
    let use_a =
        h.get_all_by_label("use as test").min_by(|x, y| x.rect().min.y.total_cmp(&y.rect().min.y)).unwrap();
    assert!((use_a.rect().center().y - before[0].center().y).abs() < 4.0, "the first row is a.trc");
    use_a.click();
    h.run_steps(3);
    assert_eq!(h.state().session.data.test.as_ref().unwrap().name, "a.trc");
    let after: Vec<egui::Rect> = ["a.trc", "b.trc", "c.trc"].iter().map(|n| rect(&h, n)).collect();
    assert_eq!(after, before, "the rows moved under the cursor");
}

/// Writes the README's screenshot at 1280×800: the demo as the app opens it (p = 100, m = 3, the
/// best set shown), the p × m sweep run to its end, the error legend. Ignored: the demo's
/// whole sweep takes minutes in a test build. `HANDOVER_SCREENSHOT=/tmp/shot.ppm cargo test
/// --test tests readme_screenshot -- --ignored`, then
/// `convert /tmp/shot.ppm -colors 256 png:assets/screenshot.png`.
#[test]
#[ignore = "minutes: the demo's whole p × m sweep"]
fn readme_screenshot() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    h.state_mut().command(Command::OpenDemo);
    h.state_mut().wait_for_jobs();
    build_and_search(&mut h, 100, 3);
    let sweep = std::env::var("HANDOVER_SCREENSHOT_SWEEP").map_or(true, |v| v != "0");
    if sweep {
        h.state_mut().command(Command::RunSweep);
        h.state_mut().wait_for_jobs();
    }
    h.state_mut().command(Command::Seek(240));
    h.run_steps(5);
    assert!(h.query_by_label("20+ mm").is_some(), "the error legend is shown");
    let map = HeatMapLayout::last(&h.ctx).expect("the heat map was drawn");
    let filled = map.cells.iter().filter(|c| c.value_mm.is_finite()).count();
    assert!(!sweep || filled == 32, "{filled} of 32 heat map cells filled: {:?}", h.state().session.messages);
    let img = h.render().expect("render");
    if let Some(path) = std::env::var_os("HANDOVER_SCREENSHOT") {
        let (w, hgt) = (img.width(), img.height());
        let mut ppm = format!("P6\n{w} {hgt}\n255\n").into_bytes();
        ppm.extend(img.into_raw().chunks(4).flat_map(|p| [p[0], p[1], p[2]]));
        std::fs::write(path, ppm).unwrap();
    }
}

/// The plots' hover read-outs: the series, the test frame (rounded to the nearest), the corpus
/// frame under a frame-range split, and the error; a bar's marker by its row.
#[test]
fn the_plots_hover_read_outs_name_the_frame_the_corpus_frame_and_the_error() {
    assert_eq!(per_frame_readout("set A+B", 11.6, 3.404, None), "set A+B\nframe 12: 3.40 mm");
    assert_eq!(
        per_frame_readout("set A+B", 11.4, 3.404, Some(960)),
        "set A+B\nframe 11 (corpus frame 971): 3.40 mm"
    );
    assert_eq!(per_frame_readout("", -3.0, 1.0, Some(960)), "frame 0 (corpus frame 960)");
    let names: Vec<String> = ["THUMB_TIP", "INDEX_TIP", "RING_TIP"].map(String::from).to_vec();
    // the bars lie across, the first marker in the top row
    assert_eq!(per_marker_readout(&names, 1.2, 7.0).as_deref(), Some("INDEX_TIP: 7.00 mm"));
    assert_eq!(per_marker_readout(&names, 2.4, 0.5).as_deref(), Some("THUMB_TIP: 0.50 mm"));
    assert_eq!(per_marker_readout(&names, 0.0, 1.5).as_deref(), Some("RING_TIP: 1.50 mm"));
    assert_eq!(per_marker_readout(&names, 3.0, 1.0), None, "above the first bar");
    assert_eq!(per_marker_readout(&names, -1.0, 1.0), None, "below the last bar");
}

/// The side panel's edge can be dragged: the views start further right, and no further than the
/// panel's widest (560 points).
#[test]
fn the_side_panel_is_resized_by_dragging_its_edge() {
    let Some(mut h) = harness(1280.0, 800.0) else { return };
    fixture_searched(&mut h);
    let before = side_panel_edge(&h);
    let drag = |h: &mut Harness<'_, App>, from: egui::Pos2, by: f32| {
        crate::app_habits::drag_with(h, egui::PointerButton::Primary, from, egui::vec2(by, 0.0));
    };
    // the panel's outer edge: where, left of the views, the pointer turns into a resize cursor
    let edge = |h: &mut Harness<'_, App>| {
        let views = side_panel_edge(h);
        let x = (0..60).map(|i| views - i as f32).find(|&x| {
            h.hover_at(egui::pos2(x, 400.0));
            h.run_steps(1);
            let icon = h.output().platform_output.cursor_icon;
            matches!(
                icon,
                egui::CursorIcon::ResizeHorizontal
                    | egui::CursorIcon::ResizeColumn
                    | egui::CursorIcon::ResizeEast
                    | egui::CursorIcon::ResizeWest
            )
        });
        x.expect("no resize cursor within 60 points left of the views")
    };
    let e0 = edge(&mut h);
    drag(&mut h, egui::pos2(e0, 400.0), 120.0);
    let (e1, wider) = (edge(&mut h), side_panel_edge(&h));
    assert!((e1 - e0 - 120.0).abs() < 6.0, "edge {e0} dragged 120 points went to {e1}");
    assert!((wider - before - 120.0).abs() < 6.0, "the views moved from {before} to {wider}");
    drag(&mut h, egui::pos2(e1, 400.0), 600.0);
    let e2 = edge(&mut h);
    assert!(e2 <= 561.0 + 16.0 && e2 > e1, "the side panel past its widest (560 points): edge at {e2}");
}
