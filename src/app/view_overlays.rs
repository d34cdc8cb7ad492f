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

/// The error colour bar in the view's bottom-right corner: the colours the synthesized
/// markers take from 0 mm (green) to `red_mm` and beyond (red).
pub fn error_legend_ui(ui: &mut egui::Ui, view: egui::Rect, red_mm: f32) {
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
    put_label(ui, ticks, egui::Layout::left_to_right(egui::Align::Min), small("0 mm"));
    put_label(ui, ticks, egui::Layout::top_down(egui::Align::Center), small(&format!("{:.0}", red_mm / 2.0)));
    put_label(ui, ticks, egui::Layout::right_to_left(egui::Align::Min), small(&format!("{red_mm:.0}+ mm")));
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
