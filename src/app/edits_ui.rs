//! Editing the result: the frame-range selection (dragged on the range bar under the timeline
//! or on the per-frame error plot), the edits panel (nearest database poses for the range, any
//! pose, hold, per-finger curl and spread; the list with remove and reorder; the sidecar's save
//! and load) and the session side of its commands. Edits are applied to the shown
//! reconstructions through `engine::apply_edits` (which calls `ops`), so the views, the
//! error plots and every export show them.

use std::path::PathBuf;

use egui_plot::{PlotTransform, PlotUi, Polygon};

use crate::app::commands::{Command, Commands};
use crate::app::engine;
use crate::app::session::{JobKind, Session};
use crate::layout::Finger;
use crate::method::edits::{
    Edit, EditKind, Edits, FINGER_NAMES, Limits, PosePick, default_blend, finger_name, hand_sidecar_path,
    sidecar_path,
};

/// How many nearest database poses the panel lists.
pub const NEAREST_K: usize = 8;

/// The editing state of the session (not persisted; the sidecar keeps the edits).
#[derive(Debug, Clone)]
pub struct Editing {
    /// The edits of the test take, applied in order.
    pub edits: Edits,
    /// The selected frames `first..=last` of the test take.
    pub selection: Option<(usize, usize)>,
    /// The blend of the next edit in frames (`None`: about 0.1 s at the take's rate).
    pub blend: Option<usize>,
    /// The pose the "any pose" field names.
    pub pose: usize,
    pub finger: Finger,
    pub curl_deg: f32,
    pub spread_deg: f32,
    /// The sidecar path of the save/load field (empty: beside the test take).
    pub path: String,
    /// An edit shown over the selection but not applied yet, and the shown result with it.
    pub preview: Option<EditKind>,
    pub preview_result: Option<crate::app::engine::Reconstruction>,
}

impl Default for Editing {
    fn default() -> Self {
        Editing {
            edits: Edits::default(),
            selection: None,
            blend: None,
            pose: 0,
            finger: Finger::Index,
            curl_deg: 15.0,
            spread_deg: 0.0,
            path: String::new(),
            preview: None,
            preview_result: None,
        }
    }
}

/// An editing action of the user.
#[derive(Debug, Clone, PartialEq)]
pub enum EditCommand {
    /// Select frames `first..=last` (in either order), or clear the selection.
    Select(Option<(usize, usize)>),
    /// Add an edit of this kind over the selection with the current blend.
    Add(EditKind),
    /// Add a pose edit of pose `index` of the database loaded now (the edit keeps the pose).
    AddPose(usize),
    Remove(usize),
    /// Move edit `from` to place `to`.
    Move {
        from: usize,
        to: usize,
    },
    /// Set the blend of the next edits (frames).
    SetBlend(usize),
    /// Set the blend (frames) of edit `index` of the list.
    SetEditBlend {
        index: usize,
        blend: usize,
    },
    /// Show an edit of this kind over the selection without applying it (`None`: stop).
    Preview(Option<EditKind>),
    Save(PathBuf),
    Load(PathBuf),
}

impl Session {
    /// The blend the next edit gets, in frames.
    pub fn edit_blend(&self) -> usize {
        self.editing.blend.unwrap_or_else(|| default_blend(self.truth().map_or(120.0, |t| t.rate_hz)))
    }

    /// The sidecar path of the save/load field: as typed, else beside the test take (one per
    /// hand where the takes hold both).
    pub fn edits_path(&self) -> PathBuf {
        if !self.editing.path.trim().is_empty() {
            return PathBuf::from(self.editing.path.trim());
        }
        let take = self.data.test.as_ref().and_then(|t| t.take.source.clone());
        // a take of both hands has a sidecar per hand; a take of one hand keeps its one file
        let per_hand = self.named_sides().len() > 1;
        take.map_or_else(
            || PathBuf::from("demo.edits.json"),
            |p| if per_hand { hand_sidecar_path(&p, self.ui.side) } else { sidecar_path(&p) },
        )
    }

    /// What edits are checked against (`None` before a database and a test take).
    pub fn edit_limits(&self) -> Option<Limits> {
        Some(Limits::new(self.truth()?.n_frames(), &self.db.as_ref()?.db))
    }

    /// Applies one editing command. Any but a preview ends the preview shown (it was made
    /// on the selection and the edits as they were).
    pub fn apply_edit(&mut self, c: EditCommand) {
        if !matches!(c, EditCommand::Preview(_) | EditCommand::SetBlend(_)) {
            self.editing.preview = None;
            self.editing.preview_result = None;
        }
        match c {
            EditCommand::Preview(kind) => {
                self.editing.preview = kind;
                self.update_preview();
            }
            EditCommand::SetEditBlend { index, blend } => {
                let n = self.n_frames();
                if let Some(e) = self.editing.edits.edits.get_mut(index)
                    && e.blend != blend
                {
                    e.blend = blend.min(n);
                    self.reapply_edits();
                }
            }
            EditCommand::Select(sel) => {
                let n = self.n_frames();
                self.editing.selection = sel.filter(|_| n > 0).map(|(a, b)| {
                    let (a, b) = (a.min(b), a.max(b));
                    (a.min(n - 1), b.min(n - 1))
                });
            }
            EditCommand::AddPose(index) => {
                let Some(db) = self.db.clone().filter(|d| index < d.db.p()) else {
                    let p = self.db.as_ref().map_or(0, |d| d.db.p());
                    return self.error(
                        JobKind::Recon,
                        format!("edit: pose {index} is not in the database ({p} poses)"),
                    );
                };
                self.apply_edit(EditCommand::Add(EditKind::Pose(PosePick::of(&db.db, index))));
            }
            EditCommand::Add(kind) => {
                let Some((first, last)) = self.editing.selection else {
                    self.error(
                        JobKind::Recon,
                        "edit: select a frame range first (drag on the range bar or the error plot)",
                    );
                    return;
                };
                let blend = self.edit_blend();
                self.editing.edits.edits.push(Edit { first, last, blend, kind });
                self.reapply_edits();
            }
            EditCommand::Remove(i) => {
                if i < self.editing.edits.edits.len() {
                    self.editing.edits.edits.remove(i);
                    self.reapply_edits();
                }
            }
            EditCommand::Move { from, to } => {
                let n = self.editing.edits.edits.len();
                if from < n && to < n && from != to {
                    let e = self.editing.edits.edits.remove(from);
                    self.editing.edits.edits.insert(to, e);
                    self.reapply_edits();
                }
            }
            EditCommand::SetBlend(b) => {
                self.editing.blend = Some(b);
                self.update_preview();
            }
            EditCommand::Save(path) => {
                if let Err(e) = crate::io::refuse_outputs(&[&path], &self.data.files()) {
                    return self.error(JobKind::Save, format!("save edits: {e}"));
                }
                match self.editing.edits.save(&path) {
                    Ok(()) => self.info(format!(
                        "saved {} edit(s) to {}",
                        self.editing.edits.edits.len(),
                        path.display()
                    )),
                    Err(e) => self.error(JobKind::Save, format!("save edits: {e}")),
                }
            }
            EditCommand::Load(path) => {
                let (Some(db), Some(test)) = (self.db.clone(), self.truth()) else {
                    return self.error(
                        JobKind::Open,
                        "load edits: build or load a pose database and open a test take first",
                    );
                };
                match engine::load_edits(&db, &test, &path) {
                    Ok(loaded) => {
                        let n = loaded.edits.edits.len();
                        self.info(format!("loaded {n} edit(s) from {}", path.display()));
                        for note in loaded.notes {
                            self.info(format!("load edits: {note}"));
                        }
                        self.editing.edits = loaded.edits;
                        self.reapply_edits();
                    }
                    Err(e) => self.error(JobKind::Open, format!("load edits: {e}")),
                }
            }
        }
    }

    /// The shown result with the edit list and the previewed edit over the selection (with
    /// the next edit's blend), in [`Editing::preview_result`]; nothing without a preview.
    pub fn update_preview(&mut self) {
        self.editing.preview_result = None;
        let Some(kind) = self.editing.preview.clone() else { return };
        let Some((first, last)) = self.editing.selection else {
            self.editing.preview = None;
            return;
        };
        let (Some(db), Some(test)) = (self.db.clone(), self.truth()) else { return };
        let Some(r) = self.custom.result.as_ref().or(self.recon.as_ref()) else { return };
        let mut edits = self.editing.edits.clone();
        edits.edits.push(Edit { first, last, blend: self.edit_blend(), kind });
        match engine::apply_edits(&db, &test, r, &edits) {
            Ok(p) => self.editing.preview_result = Some(p),
            Err(e) => {
                self.editing.preview = None;
                self.error(JobKind::Recon, format!("preview: {e}"));
            }
        }
    }

    /// The edits whose span (blend included) holds test frame `f`, in list order.
    pub fn edits_at(&self, f: usize) -> Vec<&Edit> {
        let n = self.n_frames();
        self.editing.edits.edits.iter().filter(|e| e.span(n).contains(&f)).collect()
    }

    /// Applies the edit list to the shown reconstructions (both the selected set's and the
    /// picked set's) and refits the character to them.
    pub fn reapply_edits(&mut self) {
        let (Some(db), Some(test)) = (self.db.clone(), self.truth()) else { return };
        let edits = self.editing.edits.clone();
        let mut failed = None;
        for r in [&mut self.recon, &mut self.custom.result].into_iter().flatten() {
            match engine::apply_edits(&db, &test, r, &edits) {
                Ok(e) => *r = e,
                Err(e) => failed = Some(e),
            }
        }
        match failed {
            Some(e) => self.error(JobKind::Recon, format!("edits: {e}")),
            None => self.start_fit(),
        }
        // a preview shown (after an undo, say) is of the list before
        self.update_preview();
    }

    /// [`crate::method::edits::pose_jump_mm`] of database pose `pose` over the selection, on the
    /// shown (edited) result.
    pub fn pose_jump_mm(&self, pose: usize) -> Option<f32> {
        let ((first, last), db) = (self.editing.selection?, self.db.as_ref()?);
        let r = self.custom.result.as_ref().or(self.recon.as_ref())?;
        let base = r.base.as_ref()?;
        Some(crate::method::edits::pose_jump_mm(
            &r.synth,
            &base.world_from_wrist,
            &db.db,
            base.local.scale,
            pose,
            first,
            last,
        ))
    }

    /// The k nearest database poses to the selection's observed (set) markers of the shown
    /// reconstruction, with their mean error (mm), nearest first.
    pub fn nearest_poses(&self, k: usize) -> Vec<(usize, f32)> {
        let (Some((first, last)), Some(db), Some(test)) = (self.editing.selection, &self.db, self.truth())
        else {
            return Vec::new();
        };
        let Some(r) = self.custom.result.as_ref().or(self.recon.as_ref()) else { return Vec::new() };
        let Some(base) = &r.base else { return Vec::new() };
        let observed: Vec<Option<usize>> = db
            .db
            .markers()
            .iter()
            .map(|n| if r.set.contains(n) { test.marker_index(n) } else { None })
            .collect();
        crate::method::edits::nearest_poses(
            &test,
            &base.world_from_wrist,
            &db.db,
            base.local.scale,
            &observed,
            first..=last,
            k,
        )
    }
}

/// The edits panel.
pub fn edits_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    ui.horizontal(|ui| {
        if ui.add_enabled(s.undo.can_undo(), egui::Button::new("Undo")).on_hover_text("Ctrl+Z").clicked() {
            cmds.push(Command::Undo);
        }
        if ui
            .add_enabled(s.undo.can_redo(), egui::Button::new("Redo"))
            .on_hover_text("Ctrl+Shift+Z")
            .clicked()
        {
            cmds.push(Command::Redo);
        }
    });
    let n = s.n_frames();
    let ready = (s.recon.is_some() || s.custom.result.is_some()) && s.db.is_some();
    if !ready {
        ui.weak("select a marker set to edit its reconstruction");
    }
    ui.horizontal(|ui| match s.editing.selection {
        Some((a, b)) => {
            ui.label(format!("selection: frames {a}–{b}"));
            if ui.small_button("clear").clicked() {
                cmds.push(Command::Edit(EditCommand::Select(None)));
            }
        }
        None => {
            ui.weak("drag on the range bar or the error plot to select frames");
        }
    });
    if let Some((mut a, mut b)) = s.editing.selection {
        ui.horizontal(|ui| {
            let top = n.saturating_sub(1);
            let ca = ui.add(egui::DragValue::new(&mut a).range(0..=top).prefix("from "));
            let cb = ui.add(egui::DragValue::new(&mut b).range(0..=top).prefix("to "));
            if ca.changed() || cb.changed() {
                cmds.push(Command::Edit(EditCommand::Select(Some((a, b)))));
            }
        });
    }
    let mut blend = s.edit_blend();
    if ui
        .add(egui::DragValue::new(&mut blend).range(0..=n.max(1)).suffix(" frames").prefix("blend "))
        .on_hover_text("frames over which each edit eases in and out (default about 0.1 s)")
        .changed()
    {
        cmds.push(Command::Edit(EditCommand::SetBlend(blend)));
    }
    let can_add = ready && s.editing.selection.is_some();
    ui.add_enabled_ui(can_add, |ui| {
        ui.label("nearest database poses to the range's captured markers:");
        for (i, e) in s.nearest_poses(NEAREST_K) {
            let jump = s.pose_jump_mm(i).unwrap_or(f32::NAN);
            let tip = format!(
                "replace the range with this pose; at the range's ends it is up to {jump:.1} mm from the result (what the blend bridges)"
            );
            ui.horizontal(|ui| {
                if let Some(kind) = pose_kind(s, i) {
                    preview_button_ui(ui, s, cmds, kind);
                }
                if ui.button(format!("pose {i}: {e:.2} mm")).on_hover_text(tip).clicked() {
                    cmds.push(Command::Edit(EditCommand::AddPose(i)));
                }
            });
        }
        ui.horizontal(|ui| {
            let p = s.db.as_ref().map_or(1, |d| d.info.p);
            let tip = match s.pose_jump_mm(s.editing.pose) {
                Some(j) => format!("any database pose; at the range's ends this one is up to {j:.1} mm from the result"),
                None => "any database pose".into(),
            };
            ui.add(egui::DragValue::new(&mut s.editing.pose).range(0..=p.saturating_sub(1)).prefix("pose "))
                .on_hover_text(tip);
            if let Some(kind) = pose_kind(s, s.editing.pose) {
                preview_button_ui(ui, s, cmds, kind);
            }
            if ui.button("use pose").clicked() {
                cmds.push(Command::Edit(EditCommand::AddPose(s.editing.pose)));
            }
            if ui.button("hold").on_hover_text("keep the pose of the range's first frame").clicked() {
                cmds.push(Command::Edit(EditCommand::Add(EditKind::Hold)));
            }
        });
        ui.horizontal_wrapped(|ui| {
            egui::ComboBox::from_label("finger").selected_text(finger_name(s.editing.finger)).show_ui(
                ui,
                |ui| {
                    for (name, f) in FINGER_NAMES {
                        ui.selectable_value(&mut s.editing.finger, f, name);
                    }
                },
            );
            ui.add(
                egui::DragValue::new(&mut s.editing.curl_deg).range(-90.0..=90.0).suffix("°").prefix("curl "),
            );
            ui.add(
                egui::DragValue::new(&mut s.editing.spread_deg)
                    .range(-45.0..=45.0)
                    .suffix("°")
                    .prefix("spread "),
            );
            if ui.button("offset finger").clicked() {
                cmds.push(Command::Edit(EditCommand::Add(EditKind::Finger {
                    finger: s.editing.finger,
                    curl_deg: s.editing.curl_deg,
                    spread_deg: s.editing.spread_deg,
                })));
            }
        });
    });
    // one line whether or not a preview shows, so the list and Export below stay in place
    crate::app::panels::reserved_line_ui(ui, |ui| match &s.editing.preview {
        Some(kind) => {
            if ui.small_button("apply").on_hover_text("add the previewed edit to the list").clicked() {
                cmds.push(Command::Edit(EditCommand::Add(kind.clone())));
            }
            if ui.small_button("discard").clicked() {
                cmds.push(Command::Edit(EditCommand::Preview(None)));
            }
            let text = egui::RichText::new(format!("previewing {} (not applied)", kind.label()))
                .color(ui.visuals().warn_fg_color);
            ui.add(egui::Label::new(text).truncate());
        }
        None => {
            ui.add(
                egui::Label::new(
                    egui::RichText::new("preview: a pose's preview button shows it before it is applied")
                        .weak(),
                )
                .truncate(),
            );
        }
    });
    ui.separator();
    let n_frames = n;
    let list = &s.editing.edits.edits;
    if list.is_empty() {
        ui.weak("no edits");
    }
    for (i, e) in list.iter().enumerate() {
        ui.horizontal(|ui| {
            ui.label(format!("{}–{}: {}", e.first, e.last, edit_label(e, s)));
            // the blend of an edit already made, changed in place (applied again at once)
            let mut blend = e.blend;
            let field = egui::DragValue::new(&mut blend).range(0..=n_frames.max(1)).prefix("blend ");
            if ui.add(field).on_hover_text("frames over which this edit eases in and out").changed() {
                cmds.push(Command::Edit(EditCommand::SetEditBlend { index: i, blend }));
            }
            if ui.add_enabled(i > 0, egui::Button::new("up").small()).on_hover_text("apply earlier").clicked()
            {
                cmds.push(Command::Edit(EditCommand::Move { from: i, to: i - 1 }));
            }
            if ui
                .add_enabled(i + 1 < list.len(), egui::Button::new("down").small())
                .on_hover_text("apply later")
                .clicked()
            {
                cmds.push(Command::Edit(EditCommand::Move { from: i, to: i + 1 }));
            }
            if ui.small_button("×").on_hover_text("remove the edit").clicked() {
                cmds.push(Command::Edit(EditCommand::Remove(i)));
            }
        });
    }
    if let Some(r) = s.custom.result.as_ref().or(s.recon.as_ref()).filter(|r| r.edits_applied > 0) {
        let before = mean_finite(&r.per_frame_unedited_mm);
        if before.is_finite() {
            ui.label(format!(
                "error vs ground truth: {before:.2} mm before the edits, {:.2} mm after",
                r.mean_mm
            ));
        }
    }
    ui.horizontal(|ui| {
        let hint = s.edits_path().display().to_string();
        ui.add(egui::TextEdit::singleline(&mut s.editing.path).hint_text(hint).desired_width(180.0));
        if ui.button("Save edits").clicked() {
            cmds.push(Command::Edit(EditCommand::Save(s.edits_path())));
        }
        if ui.button("Load edits").clicked() {
            cmds.push(Command::Edit(EditCommand::Load(s.edits_path())));
        }
    });
}

/// An edit as the list shows it: a pose of another database than the one loaded says so (it
/// keeps its own pose).
pub fn edit_label(e: &Edit, s: &Session) -> String {
    let other = match (&e.kind, &s.db) {
        (EditKind::Pose(p), Some(db)) => !p.is_from(&db.db.header.payload_sha256),
        _ => false,
    };
    if other { format!("{}, of another database (its pose is kept)", e.kind.label()) } else { e.kind.label() }
}

/// The button that previews `kind` over the selection (pressed again: the preview ends).
fn preview_button_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands, kind: EditKind) {
    let on = s.editing.preview.as_ref() == Some(&kind);
    let tip = format!("preview {} over the selection without applying it", kind.label());
    if ui.selectable_label(on, "preview").on_hover_text(tip).clicked() {
        cmds.push(Command::Edit(EditCommand::Preview((!on).then_some(kind))));
    }
}

/// Pose `i` of the loaded database as the edit that would apply it (`None` past its poses).
fn pose_kind(s: &Session, i: usize) -> Option<EditKind> {
    s.db.as_ref().filter(|d| i < d.db.p()).map(|d| EditKind::Pose(PosePick::of(&d.db, i)))
}

fn mean_finite(v: &[f64]) -> f64 {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if f.is_empty() { f64::NAN } else { f.iter().sum::<f64>() / f.len() as f64 }
}

const SELECTION: egui::Color32 = egui::Color32::from_rgba_premultiplied(40, 90, 160, 110);
const EDITED: egui::Color32 = egui::Color32::from_rgba_premultiplied(170, 100, 20, 110);

/// A strip under the timeline with the edited ranges and the selection; drag to select.
pub fn range_bar_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands) {
    let n = s.n_frames();
    let (rect, resp) =
        ui.allocate_exact_size(egui::vec2(ui.available_width(), 14.0), egui::Sense::click_and_drag());
    resp.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Slider, true, "edit range bar"));
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, ui.visuals().extreme_bg_color);
    if n == 0 {
        return;
    }
    let x_of = |f: f32| rect.left() + rect.width() * f / n as f32;
    let span = |a: usize, b: usize| {
        egui::Rect::from_x_y_ranges(x_of(a as f32)..=x_of(b as f32 + 1.0), rect.y_range())
    };
    for e in &s.editing.edits.edits {
        let r = e.span(n);
        painter.rect_filled(span(r.start, r.end.saturating_sub(1)), 0.0, EDITED.gamma_multiply(0.5));
        painter.rect_filled(span(e.first, e.last), 0.0, EDITED);
    }
    if let Some((a, b)) = s.editing.selection {
        painter.rect_filled(span(a, b), 0.0, SELECTION);
    }
    let cx = x_of(s.timeline.frame as f32 + 0.5);
    painter.vline(cx, rect.y_range(), (1.5, ui.visuals().strong_text_color()));
    let frame_at =
        |x: f32| (((x - rect.left()) / rect.width() * n as f32).floor().max(0.0) as usize).min(n - 1);
    let id = resp.id.with("drag_from");
    // from where the press began: a drag starts only once the pointer has moved
    if resp.drag_started()
        && let Some(p) = ui.input(|i| i.pointer.press_origin()).or(resp.interact_pointer_pos())
    {
        ui.ctx().data_mut(|d| d.insert_temp(id, frame_at(p.x)));
    }
    if resp.dragged()
        && let (Some(p), Some(from)) =
            (resp.interact_pointer_pos(), ui.ctx().data(|d| d.get_temp::<usize>(id)))
    {
        cmds.push(Command::Edit(EditCommand::Select(Some((from, frame_at(p.x))))));
    }
    if resp.clicked()
        && let Some(p) = resp.interact_pointer_pos()
    {
        cmds.push(Command::Seek(frame_at(p.x)));
    }
}

/// The edited ranges, the selection and the error before the edits, on the per-frame plot.
pub fn plot_marks(p: &mut PlotUi<'_>, s: &Session) {
    // as tall as the curves, so the bands do not stretch the plot's range
    let top = [&s.recon, &s.custom.result]
        .into_iter()
        .flatten()
        .flat_map(|r| r.per_frame_mm.iter().chain(&r.per_frame_unedited_mm))
        .copied()
        .filter(|e| e.is_finite())
        .fold(1.0f64, f64::max);
    let band = |a: f64, b: f64| vec![[a, 0.0], [b, 0.0], [b, top], [a, top]];
    for e in &s.editing.edits.edits {
        p.polygon(
            Polygon::new("edited", band(e.first as f64 - 0.5, e.last as f64 + 0.5))
                .fill_color(EDITED.gamma_multiply(0.3)),
        );
    }
    if let Some((a, b)) = s.editing.selection {
        p.polygon(
            Polygon::new("selection", band(a as f64 - 0.5, b as f64 + 0.5))
                .fill_color(SELECTION.gamma_multiply(0.4)),
        );
    }
    if let Some(r) = s.custom.result.as_ref().or(s.recon.as_ref()).filter(|r| r.edits_applied > 0) {
        let pts: egui_plot::PlotPoints = r
            .per_frame_unedited_mm
            .iter()
            .enumerate()
            .filter(|(_, e)| e.is_finite())
            .map(|(i, e)| [i as f64, *e])
            .collect();
        p.line(egui_plot::Line::new("before edits", pts).style(egui_plot::LineStyle::dashed_loose()));
    }
}

/// Dragging on the per-frame plot selects frames (the plot itself does not pan on drag).
pub fn plot_select(resp: &egui::Response, transform: &PlotTransform, s: &Session, cmds: &mut Commands) {
    let n = s.n_frames();
    if n == 0 {
        return;
    }
    let frame_at =
        |p: egui::Pos2| transform.value_from_position(p).x.round().clamp(0.0, (n - 1) as f64) as usize;
    let id = resp.id.with("select_from");
    if resp.drag_started()
        && let Some(p) = resp.ctx.input(|i| i.pointer.press_origin()).or(resp.interact_pointer_pos())
    {
        resp.ctx.data_mut(|d| d.insert_temp(id, frame_at(p)));
    }
    if resp.dragged()
        && let (Some(p), Some(from)) =
            (resp.interact_pointer_pos(), resp.ctx.data(|d| d.get_temp::<usize>(id)))
    {
        cmds.push(Command::Edit(EditCommand::Select(Some((from, frame_at(p))))));
    }
}
