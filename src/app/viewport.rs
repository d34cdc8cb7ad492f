//! The 3D views: ground truth and synthesized hand side by side (or overlaid) under one shared
//! orbit/pan/zoom camera, markers picked by clicking (a CPU ray pick against marker positions);
//! missing markers drawn as ghosts, the other hand hidden unless asked for; the character view
//! with its own camera (or synced to the marker views').

use std::sync::Arc;

use glam::{Vec2, Vec3};

use crate::app::camera;
use crate::app::commands::{Command, Commands, Role};
use crate::app::session::{JobKind, Session};
use crate::render::scene::{self, DrawList, bones_from_places, error_color, palette};
use crate::render::{ViewCallback, ViewFrame};
use crate::take::Take;

/// View ids (the renderer keeps one offscreen target per id).
pub const TRUTH_VIEW: u64 = 1;
pub const SYNTH_VIEW: u64 = 2;
pub const CHARACTER_VIEW: u64 = 3;

/// Marker radius in the views, mm.
pub const MARKER_MM: f32 = 6.0;
/// Error (mm) drawn fully red in error colours.
pub const ERROR_RED_MM: f32 = 20.0;

/// Colour of a ghost (a missing marker drawn where it was last seen).
pub const GHOST: [f32; 4] = [0.62, 0.62, 0.66, 1.0];
/// How far (s) a ghost looks back, then ahead, for a sample of its marker.
pub const GHOST_WINDOW_S: f64 = 2.0;

/// Where a marker missing at frame `f` is drawn: its last sample within [`GHOST_WINDOW_S`]
/// before `f`, else its next one after; `None` beyond that (then it is only listed).
pub fn ghost_position(truth: &Take, f: usize, m: usize) -> Option<Vec3> {
    let window = (truth.rate_hz * GHOST_WINDOW_S).ceil() as usize;
    let n = truth.n_frames();
    (1..=window.min(f))
        .find_map(|k| truth.get(f - k, m))
        .or_else(|| (f + 1..n.min(f + 1 + window)).find_map(|g| truth.get(g, m)))
}

/// The drawn markers (not the other hand's unless shown) missing at frame `f`, by name.
pub fn missing_markers(s: &Session, truth: &Take, f: usize) -> Vec<String> {
    let (_, other) = s.hand_markers(truth);
    (0..truth.n_markers())
        .filter(|&m| s.ui.show_other_hand || !other[m])
        .filter(|&m| f < truth.n_frames() && truth.get(f, m).is_none())
        .map(|m| truth.markers[m].clone())
        .collect()
}

/// A hollow sphere: three great circles.
fn wire_sphere(dl: &mut DrawList, c: Vec3, r: f32, color: [f32; 4]) {
    const SEG: usize = 16;
    for axis in 0..3 {
        let at = |k: usize| {
            let a = k as f32 / SEG as f32 * std::f32::consts::TAU;
            let (u, v) = (a.cos() * r, a.sin() * r);
            c + match axis {
                0 => Vec3::new(u, v, 0.0),
                1 => Vec3::new(u, 0.0, v),
                _ => Vec3::new(0.0, u, v),
            }
        };
        for k in 0..SEG {
            dl.line(at(k), at(k + 1), color);
        }
    }
}

/// Draw list of the ground-truth hand at frame `f`: the other hand's markers only when shown,
/// missing markers as ghosts (hollow, grey) where last seen.
pub fn truth_draw(s: &Session, truth: &Take, f: usize, grid_y: f32) -> DrawList {
    let mut dl = DrawList::default();
    let center = Vec3::from_array(s.ui.camera.target_mm);
    dl.grid(center, grid_y, 50.0, 16);
    let (_, other) = s.hand_markers(truth);
    let shown = |m: usize| s.ui.show_other_hand || !other[m];
    let bones: Vec<(usize, usize)> = bones_from_places(&truth.markers, &s.data.places)
        .into_iter()
        .filter(|&(a, b)| shown(a) && shown(b))
        .collect();
    dl.bones(truth, f, &bones, palette::BONE);
    if s.ui.ghosts && f < truth.n_frames() {
        for m in (0..truth.n_markers()).filter(|&m| shown(m) && truth.get(f, m).is_none()) {
            if let Some(p) = ghost_position(truth, f, m) {
                wire_sphere(&mut dl, p, MARKER_MM, GHOST);
            }
        }
    }
    let hl = s.highlighted();
    dl.markers(truth, f, |m| {
        if !shown(m) {
            return None;
        }
        let name = &truth.markers[m];
        if hl.contains(name) {
            return Some((palette::PICKED, MARKER_MM * 1.45));
        }
        match s.role_of(name) {
            Role::Alignment => Some((palette::ALIGN, MARKER_MM * 0.9)),
            Role::Candidate => Some((palette::TRUTH, MARKER_MM)),
            Role::Ignored => Some((palette::IGNORED, MARKER_MM * 0.6)),
        }
    });
    dl
}

/// Adds the synthesized hand at frame `f` (error-coloured against `truth` when asked).
pub fn add_synth(dl: &mut DrawList, s: &Session, synth: &Take, truth: &Take, f: usize) {
    let bones = bones_from_places(&synth.markers, &s.data.places);
    dl.bones(synth, f, &bones, palette::SYNTH);
    let hl = s.highlighted();
    dl.markers(synth, f, |m| {
        let name = &synth.markers[m];
        let r = if hl.contains(name) { MARKER_MM * 1.45 } else { MARKER_MM };
        let color = if s.ui.error_colors {
            let err = truth
                .marker_index(name)
                .and_then(|t| truth.get(f, t))
                .zip(synth.get(f, m))
                .map(|(a, b)| (a - b).length());
            err.map_or(palette::SYNTH, |e| error_color(e, ERROR_RED_MM))
        } else if hl.contains(name) {
            palette::PICKED
        } else {
            palette::SYNTH
        };
        Some((color, r))
    });
}

/// A floor just below the take's lowest sample.
fn grid_height(truth: &Take) -> f32 {
    scene::bounds(truth).map_or(0.0, |(c, r)| c.y - r)
}

/// The compare area: two views (or one overlaid), sharing the camera.
pub fn compare_ui(
    ui: &mut egui::Ui,
    s: &mut Session,
    cmds: &mut Commands,
    renderer_ok: bool,
    meshes_ok: bool,
) {
    s.view_rects.clear();
    let Some(truth) = s.truth() else {
        crate::app::view_overlays::missing_truth_ui(ui, s);
        return;
    };
    view_toolbar_ui(ui, s, cmds);
    let f = s.timeline.frame.min(truth.n_frames().saturating_sub(1));
    let (in_use, _) = s.hand_markers(&truth);
    let hand = camera::marker_bounds(&truth, f, &in_use).or_else(|| scene::frame_bounds(&truth, f));
    if s.ui.follow_hand
        && let Some((c, _)) = hand
    {
        s.ui.camera.target_mm = c.to_array();
    }
    // the eye stays outside the hand (a whole take's size where no frame has it)
    let near_mm = camera::near_limit_mm(hand.or_else(|| scene::bounds(&truth)).map_or(50.0, |(_, r)| r));
    let gy = grid_height(&truth);
    // a previewed edit shows in the synthesized hand until it is applied or discarded
    let preview = s.editing.preview.clone().filter(|_| s.editing.preview_result.is_some());
    let synth = s
        .editing
        .preview_result
        .as_ref()
        .filter(|_| preview.is_some())
        .or(s.custom.result.as_ref())
        .or(s.recon.as_ref())
        .map(|r| r.synth.clone());
    let mut avail = ui.available_rect_before_wrap();
    if s.ui.show_character && s.character.is_some() {
        let full = avail;
        avail.max.y = full.min.y + full.height() * 0.6;
        let char_rect = egui::Rect::from_min_max(egui::pos2(full.min.x, avail.max.y + 4.0), full.max);
        character_ui(ui, s, f, char_rect, renderer_ok, meshes_ok);
        ui.allocate_rect(full, egui::Sense::hover());
    }
    let (rects, overlay) = if s.ui.overlay {
        (vec![avail], true)
    } else {
        let half = avail.width() / 2.0 - 2.0;
        let l = egui::Rect::from_min_size(avail.min, egui::vec2(half, avail.height()));
        let r = egui::Rect::from_min_size(
            egui::pos2(avail.max.x - half, avail.min.y),
            egui::vec2(half, avail.height()),
        );
        (vec![l, r], false)
    };
    ui.allocate_rect(avail, egui::Sense::hover());
    let mut truth_dl = truth_draw(s, &truth, f, gy);
    let mut synth_dl = DrawList::default();
    if let Some(sy) = &synth {
        if overlay {
            add_synth(&mut truth_dl, s, sy, &truth, f);
        } else {
            synth_dl.grid(Vec3::from_array(s.ui.camera.target_mm), gy, 50.0, 16);
            add_synth(&mut synth_dl, s, sy, &truth, f);
        }
    }
    let views: Vec<(u64, egui::Rect, DrawList, String)> = if overlay {
        vec![(
            TRUTH_VIEW,
            rects[0],
            truth_dl,
            crate::app::view_overlays::overlay_title(s.ui.error_colors).into(),
        )]
    } else {
        let label = match (&s.custom.result, &s.recon) {
            _ if let Some(kind) = preview => format!("preview of {} (not applied)", kind.label()),
            (Some(c), _) => format!("synthesized from picked {}", c.set.join(", ")),
            (None, Some(r)) => format!("synthesized from {}", r.set.join(", ")),
            _ if s.jobs.running(JobKind::Recon) || s.jobs.running(JobKind::Custom) => {
                "synthesized: reconstructing…".into()
            }
            _ => "synthesized: select a marker set".into(),
        };
        vec![(TRUTH_VIEW, rects[0], truth_dl, "ground truth".into()), (SYNTH_VIEW, rects[1], synth_dl, label)]
    };
    s.view_rects.retain(|(id, _)| *id == CHARACTER_VIEW);
    s.view_rects.extend(views.iter().map(|(id, r, _, _)| (*id, *r)));
    for (id, rect, dl, label) in views {
        let resp = ui.interact(rect, ui.scope_id().with(("view", id)), egui::Sense::click_and_drag());
        camera_input(ui, &resp, s, near_mm);
        if id == TRUTH_VIEW
            && resp.clicked()
            && let Some(pos) = resp.interact_pointer_pos()
            && let Some(name) = pick_marker(s, &truth, f, rect, pos)
        {
            cmds.push(Command::TogglePick(name));
        }
        let painter = ui.painter_at(rect);
        if renderer_ok {
            let frame = ViewFrame {
                view_id: id,
                draw: Arc::new(dl),
                mesh: None,
                camera: s.ui.camera,
                clear: palette::BACKGROUND,
            };
            painter.add(ViewCallback::paint_callback(rect, frame));
        } else {
            painter.rect_filled(rect, 0.0, egui::Color32::from_gray(28));
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "3D view needs the wgpu renderer",
                egui::FontId::proportional(14.0),
                egui::Color32::GRAY,
            );
        }
        crate::app::view_overlays::title_ui(ui, rect, &label);
        if overlay || id == SYNTH_VIEW {
            crate::app::view_overlays::edited_badge_ui(ui, rect, s, f, overlay);
        }
        let legend = s.ui.error_colors && synth.is_some() && (overlay || id == SYNTH_VIEW);
        let legend_w = legend.then(|| crate::app::view_overlays::error_legend_ui(ui, rect, ERROR_RED_MM));
        if id == TRUTH_VIEW {
            crate::app::view_overlays::help_line_ui(ui, rect, legend_w);
            let missing = missing_markers(s, &truth, f);
            if !missing.is_empty() {
                let how = if s.ui.ghosts { " (hollow grey: where last seen)" } else { "" };
                ui.put(
                    egui::Rect::from_min_size(
                        rect.left_top() + egui::vec2(8.0, 24.0),
                        egui::vec2(rect.width() - 16.0, 40.0),
                    ),
                    egui::Label::new(
                        egui::RichText::new(format!("missing: {}{how}", missing.join(", ")))
                            .color(egui::Color32::from_gray(170))
                            .size(12.0),
                    )
                    .selectable(false)
                    .wrap(),
                );
            }
        }
    }
}

/// Orbit (drag), pan (right, middle or shift drag) and zoom at the cursor (scroll, stopping at
/// `near_mm` from the target) for one view's camera; returns whether the target moved (a pan,
/// or a zoom towards a point off the centre).
fn orbit_pan_zoom(
    ui: &egui::Ui,
    resp: &egui::Response,
    cam: &mut crate::render::OrbitCamera,
    near_mm: f32,
) -> bool {
    let shift = ui.input(|i| i.modifiers.shift);
    let mut panned = false;
    if resp.dragged_by(egui::PointerButton::Primary) && !shift {
        let d = resp.drag_delta();
        cam.orbit(d.x * 0.01, d.y * 0.01);
    } else if resp.dragged_by(egui::PointerButton::Secondary)
        || resp.dragged_by(egui::PointerButton::Middle)
        || (resp.dragged_by(egui::PointerButton::Primary) && shift)
    {
        let d = resp.drag_delta();
        cam.pan(Vec2::new(d.x, d.y), resp.rect.height());
        panned = d != egui::Vec2::ZERO;
    }
    if resp.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            let rect = resp.rect;
            let at = resp.hover_pos().unwrap_or(rect.center());
            let ndc = Vec2::new(
                (at.x - rect.min.x) / rect.width() * 2.0 - 1.0,
                1.0 - (at.y - rect.min.y) / rect.height() * 2.0,
            );
            let aspect = rect.width() / rect.height().max(1.0);
            let target = cam.target();
            let notch = ui.ctx().options(|o| o.input_options.line_scroll_speed);
            camera::zoom_at(cam, camera::zoom_factor(scroll, notch), ndc, aspect, near_mm);
            // towards a point off the hand's centre: like a pan, the view no longer follows
            panned |= cam.target().distance(target) > 0.5;
        }
    }
    panned
}

fn camera_input(ui: &egui::Ui, resp: &egui::Response, s: &mut Session, near_mm: f32) {
    if orbit_pan_zoom(ui, resp, &mut s.ui.camera, near_mm) {
        s.ui.follow_hand = false;
    }
}

/// The views' camera buttons and display toggles, above the views.
fn view_toolbar_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    ui.horizontal_wrapped(|ui| {
        if ui.button("frame hand (F)").on_hover_text("centre every view on the hand in use").clicked() {
            cmds.push(Command::FrameCamera);
        }
        if ui
            .button("reset view (R)")
            .on_hover_text("every view's camera back to its start, framed on the hand")
            .clicked()
        {
            cmds.push(Command::ResetCamera);
        }
        ui.checkbox(&mut s.ui.sync_cameras, "sync character camera")
            .on_hover_text("the character view turns and zooms with the marker views");
        ui.checkbox(&mut s.ui.show_other_hand, "other hand")
            .on_hover_text("draw the other hand's markers too (hidden: they clutter the hand in use)");
        ui.checkbox(&mut s.ui.ghosts, "ghosts")
            .on_hover_text("draw missing markers hollow and grey where they were last seen");
    });
}

/// The character view: the skinned mesh posed with the fitted fingers at frame `f`.
fn character_ui(
    ui: &mut egui::Ui,
    s: &mut Session,
    f: usize,
    rect: egui::Rect,
    renderer_ok: bool,
    meshes_ok: bool,
) {
    let Some(model) = s.character.clone() else { return };
    let anim = s.fingers.clone();
    // the other hand's fitted fingers too: the character shows both hands' results
    let others: Vec<_> = s.other_hands.iter().filter_map(|h| h.fingers.clone()).collect();
    let mut all: Vec<&crate::app::character::FingerAnimation> = anim.as_deref().into_iter().collect();
    all.extend(others.iter().map(|a| &**a));
    let world = model.world_of(&all, f);
    let to_mm = glam::Mat4::from_scale(Vec3::splat(1000.0));
    let hand = model.hand_bounds(&world, s.ui.side);
    if s.ui.follow_hand
        && let Some((c, _)) = hand
    {
        s.character_camera.target_mm = c.to_array();
    }
    let near_mm = camera::near_limit_mm(hand.map_or(100.0, |(_, r)| r));
    let resp = ui.interact(rect, ui.scope_id().with("character_view"), egui::Sense::click_and_drag());
    let before = s.character_camera;
    if orbit_pan_zoom(ui, &resp, &mut s.character_camera, near_mm) {
        s.ui.follow_hand = false;
    }
    if s.ui.sync_cameras {
        // one orientation and zoom for all views: a move here turns the marker views too
        let (c, m) = (&mut s.character_camera, &mut s.ui.camera);
        if *c != before {
            (m.yaw, m.pitch, m.distance_mm) = (c.yaw, c.pitch, c.distance_mm);
        } else {
            (c.yaw, c.pitch) = (m.yaw, m.pitch);
            c.distance_mm = m.distance_mm.max(near_mm);
        }
    }
    s.view_rects.push((CHARACTER_VIEW, rect));
    let painter = ui.painter_at(rect);
    if renderer_ok && meshes_ok {
        let mut dl = DrawList::default();
        dl.grid(Vec3::from_array(s.character_camera.target_mm), 0.0, 100.0, 20);
        let mesh = crate::render::MeshFrame {
            mesh_id: Arc::as_ptr(&model.mesh) as usize as u64,
            mesh: model.mesh.clone(),
            joints: model.joint_matrices(&world).into_iter().map(|m| to_mm * m).collect(),
            model: glam::Mat4::IDENTITY,
            color: [0.78, 0.74, 0.70, 1.0],
        };
        let frame = ViewFrame {
            view_id: CHARACTER_VIEW,
            draw: Arc::new(dl),
            mesh: Some(mesh),
            camera: s.character_camera,
            clear: palette::BACKGROUND,
        };
        painter.add(ViewCallback::paint_callback(rect, frame));
    }
    let label = match (&anim, s.jobs.running(JobKind::Fit)) {
        _ if !renderer_ok => "character: no 3D renderer on this graphics adapter (see the log); the finger \
            fit and the export still work"
            .into(),
        _ if !meshes_ok => {
            "character: this graphics adapter cannot draw the skinned mesh (no storage buffers in \
             vertex shaders); the finger fit and the export still work"
                .into()
        }
        (Some(a), _) => {
            let warnings: String = a.warnings.iter().map(|w| format!("\nwarning: {w}")).collect();
            let also: String = s
                .other_hands
                .iter()
                .filter(|h| h.fingers.is_some())
                .map(|h| format!(" · the {} hand's too", h.side))
                .collect();
            format!(
                "character: fingers fitted to {} (residual {:.1} mm){also}{warnings}",
                a.set.join(", "),
                a.residual_mm
            )
        }
        (None, true) => "character: fitting fingers…".into(),
        (None, false) => "character (rest pose)".into(),
    };
    painter.text(
        rect.left_top() + egui::vec2(8.0, 6.0),
        egui::Align2::LEFT_TOP,
        label,
        egui::FontId::proportional(14.0),
        egui::Color32::from_gray(220),
    );
}

/// The candidate marker under `pos` in the view `rect`, if any.
pub fn pick_marker(s: &Session, truth: &Take, f: usize, rect: egui::Rect, pos: egui::Pos2) -> Option<String> {
    let ndc = Vec2::new(
        (pos.x - rect.min.x) / rect.width() * 2.0 - 1.0,
        1.0 - (pos.y - rect.min.y) / rect.height() * 2.0,
    );
    let aspect = rect.width() / rect.height().max(1.0);
    let (o, d) = s.ui.camera.ray(ndc, aspect);
    let candidates = s.data.candidates();
    let pts: Vec<(usize, Vec3)> = (0..truth.n_markers())
        .filter(|&m| candidates.contains(&truth.markers[m]))
        .filter_map(|m| truth.get(f, m).map(|p| (m, p)))
        .collect();
    scene::pick(&pts, o, d, MARKER_MM * 1.6).map(|m| truth.markers[m].clone())
}

/// Where a marker of the ground truth appears on screen (tests click there).
pub fn marker_screen_pos(
    s: &Session,
    truth: &Take,
    f: usize,
    rect: egui::Rect,
    marker: &str,
) -> Option<egui::Pos2> {
    let m = truth.marker_index(marker)?;
    let p = truth.get(f, m)?;
    let aspect = rect.width() / rect.height().max(1.0);
    let ndc = s.ui.camera.project(p, aspect)?;
    Some(egui::pos2(
        rect.min.x + (ndc.x + 1.0) * 0.5 * rect.width(),
        rect.min.y + (1.0 - ndc.y) * 0.5 * rect.height(),
    ))
}
