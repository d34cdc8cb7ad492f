//! What the 3D views show besides the hands: each view's title, the error colour bar of the
//! error-coloured markers, and, where there is no hand to show, what is missing.

use crate::app::session::Session;
use crate::app::state::Split;
use crate::render::scene::error_color;

/// The overlaid view's title: it names the colours the synthesized markers are drawn in.
pub fn overlay_title(error_colors: bool) -> &'static str {
    if error_colors {
        "ground truth (blue) + synthesized (error colours)"
    } else {
        "ground truth (blue) + synthesized (orange)"
    }
}

/// A label placed at `rect`'s top-left, laid out on its own (it moves nothing around it) and
/// not selectable, so a drag that starts on it still orbits the view.
fn put_label(ui: &mut egui::Ui, rect: egui::Rect, layout: egui::Layout, text: egui::RichText) -> egui::Rect {
    let mut child = ui.new_child(egui::UiBuilder::new().max_rect(rect).layout(layout));
    child.add(egui::Label::new(text).selectable(false).truncate()).rect
}

/// The view's title in its top-left corner (cut with an ellipsis where the view is narrow; the
/// whole title on hover).
pub fn title_ui(ui: &mut egui::Ui, view: egui::Rect, title: &str) {
    let r = egui::Rect::from_min_max(
        view.min + egui::vec2(8.0, 6.0),
        egui::pos2(view.max.x - 8.0, view.min.y + 26.0),
    );
    let text = egui::RichText::new(title).size(14.0).color(egui::Color32::from_gray(220));
    put_label(ui, r, egui::Layout::left_to_right(egui::Align::Min), text);
}

/// Where the test frame `f` is edited: a badge under the view's title naming the edits over it
/// (the range bar under the timeline shows where they lie), so an edited hand is never taken
/// for the reconstruction; nothing on an unedited frame. In the overlaid view it sits below
/// the list of missing markers.
pub fn edited_badge_ui(ui: &mut egui::Ui, view: egui::Rect, s: &Session, f: usize, overlay: bool) {
    let edits = s.edits_at(f);
    if edits.is_empty() {
        return;
    }
    let what: Vec<String> =
        edits.iter().map(|e| format!("{} ({}–{})", e.kind.label(), e.first, e.last)).collect();
    let top = view.min.y + if overlay { 66.0 } else { 26.0 };
    let r =
        egui::Rect::from_min_max(egui::pos2(view.min.x + 8.0, top), egui::pos2(view.max.x - 8.0, top + 20.0));
    let text = egui::RichText::new(format!("edited frame {f}: {}", what.join(", ")))
        .size(12.0)
        .color(egui::Color32::from_rgb(240, 170, 70));
    put_label(ui, r, egui::Layout::left_to_right(egui::Align::Min), text);
}

/// The mouse and key help in the view's bottom-left corner, one line cut with an ellipsis so
/// it leaves `legend_w` points free at the right for the colour bar (at 900×600 the line ran
/// under the bar's labels). Its rect is kept for [`help_line_rect`].
pub fn help_line_ui(ui: &mut egui::Ui, view: egui::Rect, legend_w: Option<f32>) {
    let text = "drag: orbit · right/shift-drag: pan · scroll: zoom at cursor · F: frame · R: reset · ?: keys";
    let room = (view.width() - 16.0 - legend_w.map_or(0.0, |w| w + 24.0)).max(40.0);
    let mut job = egui::text::LayoutJob::simple_singleline(
        text.to_string(),
        egui::FontId::proportional(11.0),
        egui::Color32::from_gray(150),
    );
    job.wrap = egui::text::TextWrapping::truncate_at_width(room);
    let galley = ui.painter().layout_job(job);
    let at = egui::Align2::LEFT_BOTTOM.anchor_size(view.left_bottom() + egui::vec2(8.0, -6.0), galley.size());
    ui.painter_at(view).galley(at.min, galley, egui::Color32::from_gray(150));
    ui.ctx().data_mut(|d| d.insert_temp(help_line_id(), at));
}

fn help_line_id() -> egui::Id {
    egui::Id::unique("handover_view_help_line")
}

/// Where the views' help line was drawn last frame.
pub fn help_line_rect(ctx: &egui::Context) -> Option<egui::Rect> {
    ctx.data(|d| d.get_temp(help_line_id()))
}

/// The error colour bar in the view's bottom-right corner: the colours the synthesized
/// markers take from 0 mm (green) to `red_mm` and beyond (red). Returns the width (points)
/// it takes from the view's right edge. The middle label is left out where the bar is too
/// narrow for it between the end labels.
pub fn error_legend_ui(ui: &mut egui::Ui, view: egui::Rect, red_mm: f32) -> f32 {
    let (w, h) = (160.0_f32.min(view.width() * 0.4), 10.0);
    let bar = egui::Rect::from_min_size(view.right_bottom() + egui::vec2(-12.0 - w, -34.0), egui::vec2(w, h));
    let painter = ui.painter_at(view);
    painter.rect_filled(
        bar.expand2(egui::vec2(8.0, 20.0)).translate(egui::vec2(0.0, 6.0)),
        4.0,
        egui::Color32::from_black_alpha(140),
    );
    let n = 24;
    let mut mesh = egui::Mesh::default();
    for i in 0..=n {
        let t = i as f32 / n as f32;
        let [r, g, b, _] = error_color(t * red_mm, red_mm);
        let c = egui::Color32::from_rgb((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8);
        let x = bar.min.x + t * bar.width();
        mesh.colored_vertex(egui::pos2(x, bar.min.y), c);
        mesh.colored_vertex(egui::pos2(x, bar.max.y), c);
        if i > 0 {
            let k = 2 * i as u32;
            mesh.add_triangle(k - 2, k - 1, k);
            mesh.add_triangle(k - 1, k, k + 1);
        }
    }
    painter.add(mesh);
    let caption = egui::Rect::from_min_max(bar.min - egui::vec2(0.0, 16.0), egui::pos2(bar.max.x, bar.min.y));
    let small = |t: &str| egui::RichText::new(t).size(11.0).color(egui::Color32::from_gray(210));
    put_label(ui, caption, egui::Layout::left_to_right(egui::Align::Min), small("marker error"));
    let ticks =
        egui::Rect::from_min_max(egui::pos2(bar.min.x, bar.max.y + 1.0), bar.max + egui::vec2(0.0, 16.0));
    let lo = put_label(ui, ticks, egui::Layout::left_to_right(egui::Align::Min), small("0 mm"));
    let hi = put_label(
        ui,
        ticks,
        egui::Layout::right_to_left(egui::Align::Min),
        small(&format!("{red_mm:.0}+ mm")),
    );
    let mid = format!("{:.0}", red_mm / 2.0);
    let mid_w = ui
        .painter()
        .layout_no_wrap(mid.clone(), egui::FontId::proportional(11.0), egui::Color32::WHITE)
        .size()
        .x;
    let (c, half) = (ticks.center().x, mid_w / 2.0 + 4.0);
    if c - half > lo.max.x && c + half < hi.min.x {
        put_label(ui, ticks, egui::Layout::top_down(egui::Align::Center), small(&mid));
    }
    w + 12.0
}

/// Where there is no ground truth to draw: the open prompt without data; with takes open but
/// no test sequence, what is missing and the one-click way to test on the corpus's last part.
pub fn missing_truth_ui(ui: &mut egui::Ui, s: &mut Session) {
    ui.vertical_centered(|ui| {
        ui.add_space(ui.available_height() / 3.0);
        if s.data.corpus.is_empty() {
            ui.label("Open the demo or capture files (drop them here) to see the hand.");
            return;
        }
        let names: Vec<&str> = s.data.corpus.iter().map(|t| t.name.as_str()).collect();
        let too_short = s.data.corpus[0].take.n_frames() < 2;
        ui.label(format!(
            "no test sequence: {} {} the corpus only. Open a test take, choose \"use as test\" on a take, \
             or test on the last part of the corpus.",
            names.join(", "),
            if names.len() == 1 { "is" } else { "are" }
        ));
        let offer = !too_short && matches!(s.ui.split, Split::ByTake);
        if ui.add_enabled(offer, egui::Button::new("use the last part of the corpus as test")).clicked() {
            s.ui.split = Split::FrameRange { test_fraction: 0.2 };
        }
        if too_short {
            ui.weak(format!("{} has fewer than 2 frames to split", names[0]));
        }
    });
}
