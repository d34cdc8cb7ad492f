//! The panels: data, pose database, marker search, export, the timeline and the top bar.
//! Each `*_ui` function draws into a `&mut egui::Ui` and pushes [`Command`]s; none does work.

use crate::app::FrameStats;
use crate::app::commands::{Command, Commands, DialogRequest, ExportKind, Role};
use crate::app::session::{JobKind, Level, Session};
use crate::app::state::{M_RANGE, P_PRESETS, SortKey, Split};
use crate::layout::Side;

/// Tooltips: what the numbers mean.
pub mod tips {
    pub const P: &str = "p: the number of poses in the database. The corpus frames are clustered \
        with k-means into p groups and one captured frame represents each (the paper tries 50, 100, 500, 1000).";
    pub const M: &str = "m: the number of hand markers kept at capture time. Every subset of m \
        candidate markers is ranked by how well it finds the right pose in the database.";
    pub const MEAN: &str = "Mean error: over the test frames, the mean distance (mm) between each \
        reconstructed marker and the captured one, all candidate markers counted.";
    pub const SIGMA: &str = "σ: standard deviation (mm) of the per-frame mean error over the test take.";
    pub const SPREAD: &str = "Spread: mean distance (mm) between the set's markers on the hand; larger \
        sets are less prone to occlusion and marker swaps (the paper's second criterion).";
    pub const KEEP: &str = "Output the set markers exactly as captured wherever they were seen (the \
        offset to the reconstruction is carried smoothly across their gaps). The paper's nn and nn-cone \
        always replace the whole hand by a database pose.";
    pub const SCALE: &str = "Hand-size normalisation: scale the database hand about the wrist to the \
        capture's size (measured on the alignment markers), so a database of one person serves another.";
    pub const INERTIA: &str = "k-means inertia: the sum over corpus frames of the squared distance to \
        their cluster's centre (mm²); lower means the p poses cover the corpus more closely.";
    pub const MISSING: &str = "Missing: the share of frames in which the marker was not captured.";
    pub const ROLE: &str = "Alignment: one of the three wrist markers that remove arm motion. \
        Candidate: a hand marker the search may choose. Ignored: not used.";
}

/// A busy indicator that, unlike `egui::Spinner`, asks for no repaint of its own: egui's spinner
/// requests one every frame, which repaints at full rate for as long as a job runs and takes
/// the CPU from the job on a software renderer. The app's update loop already repaints every
/// 100 ms while a job runs, which turns this arc at that rate.
pub fn busy_ui(ui: &mut egui::Ui) -> egui::Response {
    let size = ui.style().spacing.interact_size.y;
    let (rect, response) = ui.allocate_exact_size(egui::vec2(size, size), egui::Sense::hover());
    if ui.is_rect_visible(rect) {
        let radius = rect.height().min(rect.width()) * 0.5 - 2.0;
        let start = ui.input(|i| i.time) * std::f64::consts::TAU;
        let points: Vec<egui::Pos2> = (0..16)
            .map(|i| {
                let a = start + (i as f64 / 15.0) * 240f64.to_radians();
                rect.center() + radius * egui::vec2(a.cos() as f32, a.sin() as f32)
            })
            .collect();
        let color = ui.visuals().strong_text_color();
        ui.painter().add(egui::Shape::line(points, egui::Stroke::new(3.0, color)));
    }
    response
}

fn fmt_mm(v: f64) -> String {
    if v.is_finite() { format!("{v:.2}") } else { "–".into() }
}

/// Menu, running jobs and frame time.
pub fn top_bar_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands, stats: Option<&FrameStats>) {
    egui::Panel::top("handover_top").show(ui, |ui| {
        // one menu bar holds the menus and the status: a menu bar of its own takes the row
        egui::MenuBar::new().ui(ui, |ui| {
            ui.strong("handover");
            ui.separator();
            crate::app::menu::menus_ui(ui, s, cmds);
            ui.separator();
            if ui.button("Demo").on_hover_text("Open the built-in demo hand").clicked() {
                cmds.push(Command::OpenDemo);
            }
            ui.separator();
            // every kind of job, so nothing runs behind an "idle" (the fit after a selection
            // takes seconds on a large character)
            let running: Vec<&str> =
                JobKind::ALL.into_iter().filter(|&k| s.jobs.running(k)).map(JobKind::what).collect();
            if running.is_empty() {
                ui.label("idle");
            } else {
                busy_ui(ui);
                ui.label(format!("running: {}", running.join(", ")));
            }
            let Some(stats) = stats else { return };
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                let (mean, max) = stats.ui_ms();
                ui.weak(format!("ui {mean:.1} ms (max {max:.1})"))
                    .on_hover_text("CPU time spent building the UI per frame, over the last frames");
            });
        });
    });
}

/// The side panel, resizable. The messages sit at its foot in an area of fixed height, so one
/// that comes or goes moves nothing; the ranked table has a resizable area of its own above
/// them, so it shows many rows at any window size; the tool sections scroll above.
pub fn side_panel_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    egui::Panel::left("handover_side").resizable(true).default_size(360.0).size_range(240.0..=560.0).show(
        ui,
        |ui| {
            // always there and always as tall: a message that comes or goes moves neither the
            // ranked table above it nor any button (a click aimed at one hit another)
            // (a share of a short window, which the messages do not change)
            let h = (ui.available_height() * 0.2).clamp(MESSAGE_AREA_MIN_H, MESSAGE_AREA_H);
            egui::Panel::bottom("side_messages")
                .resizable(false)
                .exact_size(h)
                .show(ui, |ui| messages_ui(ui, s, cmds));
            if s.ui.show_search && s.search.is_some() {
                egui::Panel::bottom("ranked_sets")
                    .resizable(true)
                    .default_size(400.0)
                    .size_range(120.0..=900.0)
                    .show(ui, |ui| ranked_ui(ui, s, cmds));
            }
            egui::ScrollArea::vertical().show(ui, |ui| side_ui(ui, s, cmds));
        },
    );
}

/// Every tool section of the side panel, then the section toggles.
pub fn side_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    if s.ui.show_data {
        egui::CollapsingHeader::new("Data").default_open(true).show(ui, |ui| data_ui(ui, s, cmds));
    }
    if s.ui.show_posedb {
        egui::CollapsingHeader::new("Pose database").default_open(true).show(ui, |ui| posedb_ui(ui, s, cmds));
    }
    if s.ui.show_search {
        egui::CollapsingHeader::new("Marker search").default_open(true).show(ui, |ui| search_ui(ui, s, cmds));
    }
    egui::CollapsingHeader::new("Edits")
        .default_open(true)
        .show(ui, |ui| crate::app::edits_ui::edits_ui(ui, s, cmds));
    if s.ui.show_export {
        egui::CollapsingHeader::new("Export").default_open(true).show(ui, |ui| export_ui(ui, s, cmds));
    }
    ui.separator();
    ui.horizontal_wrapped(|ui| {
        ui.checkbox(&mut s.ui.show_data, "data");
        ui.checkbox(&mut s.ui.show_posedb, "database");
        ui.checkbox(&mut s.ui.show_search, "search");
        ui.checkbox(&mut s.ui.show_export, "export");
        ui.checkbox(&mut s.ui.show_plots, "plots");
    });
}

/// The height (points) of the message area at the side panel's foot, and its least in a short
/// window (a fifth of the panel between the two).
pub const MESSAGE_AREA_H: f32 = 132.0;
pub const MESSAGE_AREA_MIN_H: f32 = 64.0;

/// Import errors, job failures and export verdicts, dismissable; or, switched, the log of
/// every message. Both fill the same fixed area ([`MESSAGE_AREA_H`]) and scroll inside it.
pub fn messages_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands) {
    let id = egui::Id::unique("handover_show_message_log");
    let mut show_log = ui.data(|d| d.get_temp::<bool>(id)).unwrap_or(false);
    ui.horizontal(|ui| {
        let log = format!("message log ({})", s.log.len());
        if ui.toggle_value(&mut show_log, log).on_hover_text("every message of this session").changed() {
            ui.data_mut(|d| d.insert_temp(id, show_log));
        }
        if !show_log && s.messages.is_empty() {
            ui.weak("no messages");
        }
    });
    let area = egui::ScrollArea::vertical().auto_shrink([false, false]).stick_to_bottom(true);
    if show_log {
        // the latest LOG_SHOWN: laying out all of a full log's wrapped lines every frame
        // would cost the UI thread for nothing anyone scrolls back to
        area.id_salt("message_log").show(ui, |ui| {
            for m in s.log.iter().skip(s.log.len().saturating_sub(LOG_SHOWN)) {
                message_label(ui, m);
            }
        });
        return;
    }
    let start = s.messages.len().saturating_sub(6);
    area.id_salt("messages").show(ui, |ui| {
        for (i, m) in s.messages.iter().enumerate().skip(start) {
            // top-aligned so a wrapped message keeps its × on its first line
            ui.horizontal_top(|ui| {
                if ui.small_button("×").on_hover_text("dismiss").clicked() {
                    cmds.push(Command::DismissMessage(i));
                }
                message_label(ui, m);
            });
        }
    });
}

/// How many of the latest messages the log panel lays out.
const LOG_SHOWN: usize = 100;

/// One message, wrapped at the panel's edge (a path or an OS error is never cut off).
fn message_label(ui: &mut egui::Ui, m: &crate::app::session::Message) {
    let text = match m.level {
        Level::Error => egui::RichText::new(&m.text).color(ui.visuals().error_fg_color),
        Level::Info => egui::RichText::new(&m.text),
    };
    ui.add(egui::Label::new(text).wrap());
}

/// The hand selector: each hand with its state ("Left: db p = 100 · set …"); a hand the takes
/// lack cannot be selected. Selecting one shows its work and keeps the other's
/// ([`crate::app::hands`]).
fn hand_selector_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands) {
    let present = s.sides_present();
    ui.horizontal_wrapped(|ui| {
        ui.label("hand:");
        for side in [Side::Left, Side::Right] {
            let ok = present.contains(&side);
            let label = if ok { format!("{side:?}: {}", s.hand_status(side)) } else { format!("{side:?}") };
            let b = ui.add_enabled(ok, egui::Button::selectable(s.ui.side == side, label));
            let b = if ok {
                b.on_hover_text("show this hand's work; the other hand keeps its own")
            } else {
                b.on_disabled_hover_text(format!("the takes hold no {side} hand"))
            };
            if b.clicked() && s.ui.side != side {
                cmds.push(Command::SetSide(side));
            }
        }
        if let Some(p) = &s.data.preset {
            ui.weak(format!("layout: {p}"));
        }
    });
}

/// Files, split, hand side and the marker table.
pub fn data_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    ui.horizontal(|ui| {
        if ui
            .button("Open files…")
            .on_hover_text("Corpus takes, a test take, a character (or drop files here)")
            .clicked()
        {
            cmds.push(Command::Dialog(DialogRequest::OpenFiles));
        }
        if s.jobs.running(JobKind::Open) {
            busy_ui(ui);
        }
        if s.data.demo {
            ui.label("(built-in demo)");
        }
    });
    egui::Grid::new("takes").striped(true).show(ui, |ui| {
        ui.strong("take");
        ui.strong("frames");
        ui.strong("markers");
        ui.strong("test");
        ui.label("");
        ui.end_row();
        // every take in name order whatever its role: "use as test" changes a row's button,
        // never which take is under the cursor
        let mut takes: Vec<_> = s
            .data
            .corpus
            .iter()
            .enumerate()
            .map(|(i, t)| (t, Some(i)))
            .chain(s.data.test.iter().map(|t| (t, None)))
            .collect();
        takes.sort_by(|a, b| a.0.name.cmp(&b.0.name));
        for (t, corpus_index) in takes {
            ui.label(&t.name);
            ui.label(format!("{} @ {:.0} Hz", t.take.n_frames(), t.take.rate_hz));
            ui.label(t.take.n_markers().to_string());
            let (label, test) = match corpus_index {
                Some(i) => ("use as test", Some(i)),
                None => ("back to corpus", None),
            };
            if ui.small_button(label).clicked() {
                cmds.push(Command::SetTestTake(test));
            }
            let remove = ui.small_button("×").on_hover_text(format!("remove {} from the session", t.name));
            if remove.clicked() {
                cmds.push(Command::RemoveTake(corpus_index));
            }
            ui.end_row();
        }
    });
    match &s.data.character {
        Some(c) => ui.label(format!("character: {} ({} KB)", c.name, c.bytes.len() / 1024)),
        None => ui.weak("character: none (open a .glb)"),
    };
    ui.horizontal(|ui| {
        ui.label("test sequence:");
        let mut by_take = matches!(s.ui.split, Split::ByTake);
        if ui.radio_value(&mut by_take, true, "separate take").changed()
            | ui.radio_value(&mut by_take, false, "last part of the corpus").changed()
        {
            s.ui.split = if by_take { Split::ByTake } else { Split::FrameRange { test_fraction: 0.2 } };
        }
    });
    if let Split::FrameRange { test_fraction } = &mut s.ui.split {
        ui.add(egui::Slider::new(test_fraction, 0.05..=0.9).text("test share of frames"));
    }
    hand_selector_ui(ui, s, cmds);
    let Some(first) = s.data.corpus.first().or(s.data.test.as_ref()).map(|t| t.take.clone()) else {
        ui.weak("no takes open");
        return;
    };
    // a fixed height: the panel's visible height changes as messages come and go, and the
    // sections below must not move with it
    let markers =
        egui::ScrollArea::vertical().id_salt("markers").max_height(220.0).min_scrolled_height(220.0);
    markers.show(ui, |ui| {
        egui::Grid::new("marker_table").striped(true).num_columns(3).show(ui, |ui| {
            ui.strong("marker");
            ui.strong("missing %").on_hover_text(tips::MISSING);
            ui.strong("role").on_hover_text(tips::ROLE);
            ui.end_row();
            for (m, name) in first.markers.iter().enumerate() {
                ui.label(name);
                ui.label(format!("{:.1}", first.missing_fraction(m) * 100.0));
                let current = s.role_of(name);
                let next = match current {
                    Role::Alignment => Role::Candidate,
                    Role::Candidate => Role::Ignored,
                    Role::Ignored => Role::Alignment,
                };
                let role = if ui.button(format!("{current:?}")).on_hover_text(tips::ROLE).clicked() {
                    next
                } else {
                    current
                };
                if role != current {
                    cmds.push(Command::SetRole { marker: name.clone(), role });
                }
                ui.end_row();
            }
        });
    });
    if s.data.layout(s.ui.side).is_none() {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            "roles need 3 alignment markers and at least 1 candidate",
        );
    }
    coverage_ui(ui, s);
}

/// The corpus's coverage per kept candidate and the notes on the markers left out; computed
/// again only when the corpus takes or the layout change (kept in egui's memory).
fn coverage_ui(ui: &mut egui::Ui, s: &Session) {
    use std::hash::{Hash, Hasher};
    type Report = std::sync::Arc<Result<(Vec<crate::method::coverage::MarkerCoverage>, Vec<String>), String>>;
    let Some(layout) = s.data.layout(s.ui.side).filter(|_| !s.data.corpus.is_empty()) else { return };
    let mut h = std::hash::DefaultHasher::new();
    for t in &s.data.corpus {
        (t.name.as_str(), std::sync::Arc::as_ptr(&t.take) as usize).hash(&mut h);
    }
    format!("{layout:?}").hash(&mut h);
    let (key, id) = (h.finish(), ui.scope_id().with("corpus_coverage"));
    let report = match ui.data(|d| d.get_temp::<(u64, Report)>(id)) {
        Some((k, r)) if k == key => r,
        _ => {
            let r: Report = std::sync::Arc::new(
                crate::app::engine::corpus_coverage(&s.data, s.ui.side).map_err(|e| e.to_string()),
            );
            ui.data_mut(|d| d.insert_temp(id, (key, r.clone())));
            r
        }
    };
    let (coverage, notes) = match &*report {
        Ok(r) => r,
        Err(e) => {
            ui.colored_label(ui.visuals().warn_fg_color, e);
            return;
        }
    };
    egui::CollapsingHeader::new(format!("coverage: {} candidates, {} notes", coverage.len(), notes.len()))
        .id_salt("coverage")
        .default_open(!notes.is_empty())
        .show(ui, |ui| {
            for n in notes {
                ui.colored_label(ui.visuals().warn_fg_color, n);
            }
            egui::Grid::new("coverage_table").striped(true).num_columns(2).show(ui, |ui| {
                ui.strong("candidate");
                ui.strong("coverage %")
                    .on_hover_text("share of the corpus frames with a wrist frame holding it");
                ui.end_row();
                for c in coverage {
                    ui.label(&c.name);
                    ui.label(format!("{:.1}", 100.0 * c.fraction));
                    ui.end_row();
                }
            });
        });
}

/// p, build/cancel with progress, the database's numbers, save/load.
pub fn posedb_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    ui.horizontal(|ui| {
        ui.add(egui::Slider::new(&mut s.ui.p, 10..=2000).logarithmic(true).text("p")).on_hover_text(tips::P);
    });
    let built = s.db.as_ref().map(|db| db.info.p);
    ui.horizontal_wrapped(|ui| {
        for p in P_PRESETS {
            // the preset of the database built stays marked while another p is selected
            let label = if built == Some(p) { format!("{p} (built)") } else { p.to_string() };
            if ui.selectable_label(s.ui.p == p, label).on_hover_text(tips::P).clicked() {
                s.ui.p = p;
            }
        }
    });
    // a line of its own whether or not the note shows, so Build never moves under the cursor
    let stale = built.filter(|&b| b != s.ui.p && !s.jobs.running(JobKind::Db));
    reserved_line_ui(ui, |ui| {
        if let Some(b) = stale {
            let note = format!("built: p = {b}; selected p = {}: rebuild needed", s.ui.p);
            ui.add(egui::Label::new(egui::RichText::new(note).color(ui.visuals().warn_fg_color)).truncate());
        }
    });
    ui.horizontal(|ui| {
        let running = s.jobs.running(JobKind::Db);
        if job_button_ui(ui, running, "Build database").on_hover_text(tips::P).clicked() {
            cmds.push(if running { Command::CancelDb } else { Command::BuildDb });
        }
        if running {
            // as wide as what is left of the row, so it never widens the panel
            let w = ui.available_width().max(20.0);
            ui.add(egui::ProgressBar::new(s.jobs.progress(JobKind::Db)).desired_width(w).show_percentage());
        }
    });
    // two lines with or without a database: what follows stays where it is
    match &s.db {
        Some(db) => {
            ui.label(format!(
                "p = {} poses, {} markers, from {} corpus frames",
                db.info.p,
                db.info.markers.len(),
                db.info.corpus_frames
            ));
            ui.label(format!("inertia {:.3e} mm²", db.info.inertia_mm2)).on_hover_text(tips::INERTIA);
        }
        None => {
            ui.weak("no database yet");
            ui.weak("Build clusters the corpus into p poses");
        }
    }
    ui.horizontal(|ui| {
        if ui.add_enabled(s.db.is_some(), egui::Button::new("Save…")).clicked() {
            cmds.push(Command::Dialog(DialogRequest::SaveDb));
        }
        if ui.button("Load…").clicked() {
            cmds.push(Command::Dialog(DialogRequest::LoadDb));
        }
    });
}

/// The reconstruction method; changing it reconstructs the selected set again.
fn method_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    use crate::method::Method;
    let before = s.ui.method;
    // the names and descriptions come from the method registry (also the CLI's --method help)
    egui::ComboBox::from_label("reconstruction method")
        .selected_text(s.ui.method.id())
        .show_ui(ui, |ui| {
            for m in Method::ALL {
                ui.selectable_value(&mut s.ui.method, m, m.id()).on_hover_text(m.info().summary);
            }
        })
        .response
        .on_hover_text(format!("Reconstruction method: {}", s.ui.method.info().summary));
    let (keep_before, scale_before) = (s.ui.keep_captured, s.ui.scale_hand);
    if s.ui.method.is_paper() {
        // the paper's methods never keep or scale: shown off, the settings are left as they are
        ui.add_enabled_ui(false, |ui| {
            ui.checkbox(&mut false, "keep captured markers").on_disabled_hover_text(tips::KEEP);
            ui.checkbox(&mut false, "scale to the capture's hand").on_disabled_hover_text(tips::SCALE);
        });
    } else {
        ui.checkbox(&mut s.ui.keep_captured, "keep captured markers").on_hover_text(tips::KEEP);
        ui.checkbox(&mut s.ui.scale_hand, "scale to the capture's hand").on_hover_text(tips::SCALE);
    }
    if (s.ui.method != before || s.ui.keep_captured != keep_before || s.ui.scale_hand != scale_before)
        && let Some(i) = s.selected_row
    {
        cmds.push(Command::SelectRow(i));
    }
}

/// m, run/cancel, the ranked table, the spread re-rank, the picked set.
pub fn search_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    ui.add(egui::Slider::new(&mut s.ui.m, M_RANGE).text("m")).on_hover_text(tips::M);
    ui.horizontal(|ui| {
        let running = s.jobs.running(JobKind::Search);
        let enabled = running || s.db.is_some();
        let b = ui.add_enabled_ui(enabled, |ui| job_button_ui(ui, running, "Run search")).inner;
        if b.on_hover_text(tips::M).clicked() {
            cmds.push(if running { Command::CancelSearch } else { Command::RunSearch });
        }
        if running {
            let w = ui.available_width().max(20.0);
            ui.add(
                egui::ProgressBar::new(s.jobs.progress(JobKind::Search)).desired_width(w).show_percentage(),
            );
        }
    });
    ui.checkbox(&mut s.ui.spread_rerank, "spread re-rank").on_hover_text(tips::SPREAD);
    method_ui(ui, s, cmds);
    // one line in every state, so the sections below never move while a search runs
    let status = match &s.search {
        _ if s.jobs.running(JobKind::Search) => "searching…".to_string(),
        Some(r) => frames_scored(r),
        None => "no search yet".to_string(),
    };
    ui.add(egui::Label::new(egui::RichText::new(status).weak()).truncate());
    ui.separator();
    ui.label("Picked set (click markers on the ground-truth hand):");
    if s.custom.picks.is_empty() {
        ui.weak("none");
    } else {
        ui.horizontal_wrapped(|ui| {
            for p in s.custom.picks.clone() {
                if ui.small_button(format!("{p} ×")).clicked() {
                    cmds.push(Command::TogglePick(p));
                }
            }
            if ui.small_button("clear").clicked() {
                cmds.push(Command::ClearPicks);
            }
        });
        match &s.custom.result {
            Some(r) => {
                ui.label(format!("picked: mean {} mm (σ {})", fmt_mm(r.mean_mm), fmt_mm(r.sigma_mm)))
                    .on_hover_text(tips::MEAN);
            }
            None if s.jobs.running(JobKind::Custom) => {
                ui.horizontal(|ui| {
                    busy_ui(ui);
                    ui.label("evaluating…");
                });
            }
            None => {
                ui.weak("not evaluated (build a database first)");
            }
        }
        if let Some(best) =
            s.search.as_ref().filter(|r| r.m == s.custom.picks.len()).and_then(|r| r.rows.first())
        {
            ui.label(format!(
                "best of m = {}: {} mm ({})",
                best.markers.len(),
                fmt_mm(best.mean_mm),
                best.markers.join(", ")
            ));
        }
    }
}

/// The width of a job's start button, which turns into its Cancel button while the job runs:
/// one width for both, so Cancel sits where the button was clicked and nothing beside it moves.
pub const JOB_BUTTON_W: f32 = 120.0;

/// A job's start button (`label`), or its Cancel button in the same place and size while the
/// job runs.
pub fn job_button_ui(ui: &mut egui::Ui, running: bool, label: &str) -> egui::Response {
    let text = if running { "Cancel" } else { label };
    ui.add_sized([JOB_BUTTON_W, ui.spacing().interact_size.y], egui::Button::new(text))
}

/// A row one line tall whatever `add` puts in it (nothing, or one truncated label): a note
/// that comes and goes there moves nothing below it.
pub fn reserved_line_ui(ui: &mut egui::Ui, add: impl FnOnce(&mut egui::Ui)) {
    let h = ui.spacing().interact_size.y;
    let size = egui::vec2(ui.available_width(), h);
    ui.allocate_ui_with_layout(size, egui::Layout::left_to_right(egui::Align::Center), |ui| {
        ui.set_min_size(size);
        add(ui);
    });
}

/// How many test frames a search scored and how many it skipped (as the command line's
/// "1354 test frames (12 skipped)"), and at which p it ran.
pub fn frames_scored(r: &crate::app::engine::SearchResult) -> String {
    format!("m = {}, p = {}: {} test frames scored ({} skipped)", r.m, r.p, r.frames_used, r.frames_skipped)
}

/// Widths (points) of the ranked table's columns #, set, mean, σ, spread in `full`: the numbers
/// keep theirs, the set takes what is left and is cut with an ellipsis (whole on hover).
fn ranked_widths(full: f32, gap: f32) -> [f32; 5] {
    let (rank, mean, sigma, spread) = (34.0, 62.0, 44.0, 74.0);
    let set = (full - rank - mean - sigma - spread - 4.0 * gap).max(60.0);
    [rank, set, mean, sigma, spread]
}

/// The ranked table: a header that stays while the rows scroll, every row reachable, a new
/// search shown from its best row.
pub fn ranked_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    let Some(res) = &s.search else { return };
    ui.add(
        egui::Label::new(format!(
            "{} sets of m = {} ranked, best {} kept (p = {}); {} test frames ({} skipped)",
            res.ranked,
            res.m,
            res.rows.len(),
            res.p,
            res.frames_used,
            res.frames_skipped
        ))
        .truncate(),
    );
    // the line is there whether or not the note is, so the rows never move under the cursor
    reserved_line_ui(ui, |ui| {
        if s.search_stale {
            let note = if s.jobs.running(JobKind::Search) {
                "stale: from the previous database; searching again…"
            } else {
                "stale: from the previous database (Run search to rank on this one)"
            };
            ui.add(egui::Label::new(egui::RichText::new(note).color(ui.visuals().warn_fg_color)).truncate());
        }
    });
    let order = s.display_rows();
    let rows = &res.rows;
    let row_h = ui.spacing().interact_size.y;
    let w = ranked_widths(ui.available_width(), ui.spacing().item_spacing.x);
    let ui_state = &mut s.ui;
    ui.horizontal(|ui| {
        let mut sort = |ui: &mut egui::Ui, width: f32, key: SortKey, label: &str, tip: &str| {
            let arrow =
                if ui_state.sort == key { if ui_state.sort_descending { " v" } else { " ^" } } else { "" };
            let b = egui::Button::new(egui::RichText::new(format!("{label}{arrow}")).strong()).frame(false);
            if ui.add_sized([width, row_h], b).on_hover_text(tip).clicked() {
                if ui_state.sort == key {
                    ui_state.sort_descending = !ui_state.sort_descending;
                } else {
                    ui_state.sort = key;
                    ui_state.sort_descending = false;
                }
            }
        };
        sort(ui, w[0], SortKey::Rank, "#", "rank by mean error");
        ui.add_sized([w[1], row_h], egui::Label::new(egui::RichText::new("set").strong()));
        sort(ui, w[2], SortKey::Mean, "mean mm", tips::MEAN);
        sort(ui, w[3], SortKey::Sigma, "σ mm", tips::SIGMA);
        sort(ui, w[4], SortKey::Spread, "spread mm", tips::SPREAD);
    });
    let selected_row = if s.custom.picks.is_empty() { s.selected_row } else { None };
    // a scroll state per search result: a new search starts at its best row
    egui::ScrollArea::vertical().id_salt(("ranked", s.search_serial)).auto_shrink([false, false]).show_rows(
        ui,
        row_h,
        order.len(),
        |ui, range| {
            for k in range {
                let i = order[k];
                let r = &rows[i];
                let selected = selected_row == Some(i);
                if k % 2 == 1 {
                    let stripe =
                        egui::Rect::from_min_size(ui.cursor().min, egui::vec2(ui.available_width(), row_h));
                    ui.painter().rect_filled(stripe, 0.0, ui.visuals().faint_bg_color);
                }
                ui.horizontal(|ui| {
                    let set = r.markers.join(", ");
                    let a =
                        ui.add_sized([w[0], row_h], egui::Button::selectable(selected, format!("{}", i + 1)));
                    let b = ui
                        .add_sized([w[1], row_h], egui::Button::selectable(selected, set.as_str()).truncate())
                        .on_hover_text(&set);
                    if a.clicked() || b.clicked() {
                        cmds.push(Command::SelectRow(i));
                    }
                    ui.add_sized([w[2], row_h], egui::Label::new(fmt_mm(r.mean_mm)));
                    ui.add_sized([w[3], row_h], egui::Label::new(fmt_mm(r.sigma_mm)));
                    ui.add_sized([w[4], row_h], egui::Label::new(fmt_mm(r.spread_mm)));
                });
            }
        },
    );
}

/// Export of the fitted character and the synthesized markers.
pub fn export_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    let ready = s.recon.is_some() || s.custom.result.is_some();
    if !ready {
        ui.weak("select a marker set to export its reconstruction");
    }
    ui.horizontal_wrapped(|ui| {
        if ui.add_enabled(ready && s.data.character.is_some(), egui::Button::new("Character GLB…")).clicked()
        {
            cmds.push(Command::Dialog(DialogRequest::Export(ExportKind::CharacterGlb)));
        }
        if ui.add_enabled(ready, egui::Button::new("Markers TRC…")).clicked() {
            cmds.push(Command::Dialog(DialogRequest::Export(ExportKind::MarkersTrc)));
        }
        if ui.add_enabled(ready, egui::Button::new("Markers C3D…")).clicked() {
            cmds.push(Command::Dialog(DialogRequest::Export(ExportKind::MarkersC3d)));
        }
    });
    ui.horizontal(|ui| {
        ui.label("time offset");
        ui.add(
            egui::DragValue::new(&mut s.export_time_offset_s).range(0.0..=86_400.0).speed(0.01).suffix(" s"),
        )
        .on_hover_text(
            "Seconds added to the capture's times in the character's finger animation: where \
                 the capture's first frame falls on the character's time line (0: at its start).",
        );
    });
    if s.jobs.running(JobKind::Export) {
        ui.horizontal(|ui| {
            busy_ui(ui);
            ui.label("exporting…");
        });
    }
    crate::app::file_browser::export_path_ui(ui, s, cmds, ready);
    for (p, verdict) in s.exports.iter().rev().take(4) {
        ui.label(format!("{}: {verdict}", p.display()));
    }
}

/// Play/pause, stepping, speed, loop, scrubbing, view toggles.
pub fn timeline_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    let n = s.n_frames();
    // fixed widths where the text changes (Play/Pause, the frame counter), so nothing after
    // them moves or rewraps while playing
    let h = ui.spacing().interact_size.y;
    ui.horizontal_wrapped(|ui| {
        let label = if s.timeline.playing { "Pause" } else { "Play" };
        if ui.add_sized([56.0, h], egui::Button::new(label)).on_hover_text("space").clicked() {
            cmds.push(Command::TogglePlay);
        }
        if ui.button("<").on_hover_text("previous frame (←, shift: 10)").clicked() {
            cmds.push(Command::Step(-1));
        }
        if ui.button(">").on_hover_text("next frame (→, shift: 10)").clicked() {
            cmds.push(Command::Step(1));
        }
        let mut f = s.timeline.frame;
        let slider = ui.add_enabled(n > 0, egui::Slider::new(&mut f, 0..=n.saturating_sub(1)).text("frame"));
        if slider.changed() {
            cmds.push(Command::Seek(f));
        }
        let rate = s.truth().map_or(120.0, |t| t.rate_hz);
        let f = s.timeline.frame;
        let corpus =
            crate::app::plots::corpus_frame(s, f).map_or(String::new(), |c| format!(" · corpus frame {c}"));
        ui.add_sized(
            [240.0, h],
            egui::Label::new(format!("{f} / {n}  ({:.2} s){corpus}", f as f64 / rate)).truncate(),
        )
        .on_hover_text("test frame / frames (time); under a frame-range split, the corpus take's frame");
        ui.add(egui::DragValue::new(&mut s.ui.speed).range(0.05..=8.0).speed(0.05).suffix("×"))
            .on_hover_text("playback speed");
        ui.checkbox(&mut s.ui.looping, "loop");
        ui.separator();
        ui.checkbox(&mut s.ui.overlay, "overlay")
            .on_hover_text("draw the synthesized hand over the ground truth");
        ui.checkbox(&mut s.ui.error_colors, "error colours")
            .on_hover_text("colour synthesized markers from green (0 mm) to red (20 mm and more)");
        ui.checkbox(&mut s.ui.show_character, "character")
            .on_hover_text("show the character with the fitted fingers");
        ui.checkbox(&mut s.ui.follow_hand, "follow")
            .on_hover_text("keep the hand in the middle of the views");
        if ui.button("frame hand").on_hover_text("F").clicked() {
            cmds.push(Command::FrameCamera);
        }
        // last on the toolbar: appearing when playback falls behind, it moves nothing
        if let Some(note) = s.playback_note() {
            ui.colored_label(ui.visuals().warn_fg_color, note).on_hover_text(
                "the UI shows fewer frames than the take has: playback skips frames to stay in real time",
            );
        }
    });
}
