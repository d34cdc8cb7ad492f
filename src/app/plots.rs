//! The error views: per-frame error with the timeline cursor (click to seek), per-marker error
//! bars, and the p × m heat map that fills in as sweep cells complete.

use egui_plot::{Bar, BarChart, HoverPosition, Line, Plot, VLine};

use crate::app::commands::{Command, Commands};
use crate::app::session::{JobKind, Session};
use crate::app::state::{M_RANGE, P_PRESETS, Split};

/// The selected set's curve and the picked set's.
const SET_COLOR: egui::Color32 = egui::Color32::from_rgb(90, 170, 255);
const PICKED_COLOR: egui::Color32 = egui::Color32::from_rgb(50, 220, 100);

/// The three plots side by side.
pub fn plots_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands) {
    let h = (ui.available_height() - 8.0).max(170.0);
    ui.columns(3, |cols| {
        per_frame_ui(&mut cols[0], s, cmds, h);
        per_marker_ui(&mut cols[1], s, h);
        heat_map_ui(&mut cols[2], s, cmds, h);
    });
}

/// The corpus frame that test frame `f` is, where the test sequence is the last part of the
/// first corpus take; `None` where the test is a take of its own.
pub fn corpus_frame(s: &Session, f: usize) -> Option<usize> {
    if !matches!(s.ui.split, Split::FrameRange { .. }) {
        return None;
    }
    let whole = s.data.corpus.first()?.take.n_frames();
    let test = s.n_frames();
    (test > 0 && test < whole).then(|| whole - test + f)
}

/// The points of a per-frame curve as runs of consecutive finite values: a frame without an
/// error (a marker missing there) breaks the curve instead of being bridged by a straight line.
pub fn per_frame_segments(per_frame_mm: &[f64]) -> Vec<Vec<[f64; 2]>> {
    let mut segments = Vec::new();
    let mut run: Vec<[f64; 2]> = Vec::new();
    for (i, e) in per_frame_mm.iter().enumerate() {
        if e.is_finite() {
            run.push([i as f64, *e]);
        } else if !run.is_empty() {
            segments.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        segments.push(run);
    }
    segments
}

/// Per-frame mean marker error (mm) of the selected and the picked set; click to seek. The
/// legend is a row of its own above the plot, so it never covers the curve.
pub fn per_frame_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands, height: f32) {
    let mut series: Vec<(String, egui::Color32, &[f64])> = Vec::new();
    if let Some(r) = &s.recon {
        series.push((format!("set {}", r.set.join("+")), SET_COLOR, &r.per_frame_mm));
    }
    if let Some(r) = &s.custom.result {
        series.push((format!("picked {}", r.set.join("+")), PICKED_COLOR, &r.per_frame_mm));
    }
    ui.horizontal(|ui| {
        ui.label("error per frame (mm)").on_hover_text(
            "Mean distance over the candidate markers between reconstruction and capture, per test \
             frame; a gap where a marker is missing in the test take",
        );
        for (name, color, _) in &series {
            ui.add(egui::Label::new(egui::RichText::new(format!("— {name}")).color(*color)).truncate());
        }
    });
    let offset = corpus_frame(s, 0);
    let resp = Plot::new("per_frame")
        .height(height - 20.0)
        .allow_scroll(false)
        // a drag selects frames to edit
        .allow_drag(false)
        .x_axis_label("frame")
        .label_formatter(move |pos| {
            let (name, p) = match pos {
                HoverPosition::NearDataPoint { plot_name, position, .. } => (*plot_name, *position),
                HoverPosition::Elsewhere { position } => ("", *position),
            };
            Some(per_frame_readout(name, p.x, p.y, offset))
        })
        .show(ui, |p| {
            crate::app::edits_ui::plot_marks(p, s);
            for (name, color, per_frame) in &series {
                for seg in per_frame_segments(per_frame) {
                    p.line(Line::new(name.clone(), seg).color(*color));
                }
            }
            p.vline(VLine::new("frame", s.timeline.frame as f64));
            if p.response().clicked() { p.pointer_coordinate().map(|c| c.x) } else { None }
        });
    crate::app::edits_ui::plot_select(&resp.response, &resp.transform, s, cmds);
    if let Some(x) = resp.inner
        && x.is_finite()
        && x >= 0.0
    {
        cmds.push(Command::Seek(x.round() as usize));
    }
}

/// The per-frame plot's hover text at plot point (`x` frame, `y` mm): the series near the
/// pointer (`""`: none), the test frame and, under a frame-range split (`corpus_offset`, the
/// corpus frame of test frame 0), the corpus frame.
pub fn per_frame_readout(series: &str, x: f64, y_mm: f64, corpus_offset: Option<usize>) -> String {
    let f = x.round().max(0.0) as usize;
    let corpus = corpus_offset.map_or(String::new(), |o| format!(" (corpus frame {})", o + f));
    if series.is_empty() {
        format!("frame {f}{corpus}")
    } else {
        format!("{series}\nframe {f}{corpus}: {y_mm:.2} mm")
    }
}

/// The per-marker bars' hover text at plot point (`row` on the row axis, see
/// [`per_marker_row`]; `mm` along the bars): the bar's marker and its error; `None` off the
/// bars.
pub fn per_marker_readout(names: &[String], row: f64, mm: f64) -> Option<String> {
    let n = names.len();
    if !(row >= -0.5 && row < n as f64 - 0.5) {
        return None;
    }
    // row in [-0.5, n - 0.5): its rounding is a row 0..n (a NaN row was refused above)
    let name = names.get((n - 1).checked_sub(row.round().max(0.0) as usize)?)?;
    Some(format!("{name}: {mm:.2} mm"))
}

/// Mean error per candidate marker (mm); the selected set's markers stand out. The bars lie
/// across, one row per marker, each row named with its marker (not an index), so long names
/// never collide as the labels of upright bars would.
pub fn per_marker_ui(ui: &mut egui::Ui, s: &Session, height: f32) {
    ui.label("error per marker (mm)")
        .on_hover_text("Mean over test frames of each reconstructed marker's error");
    let r = s.custom.result.as_ref().or(s.recon.as_ref());
    let hl = s.highlighted();
    let names: Vec<String> =
        r.map(|r| r.per_marker_mm.iter().map(|(n, _)| n.clone()).collect()).unwrap_or_default();
    let hover_names = names.clone();
    let text_color = ui.visuals().strong_text_color();
    let drawn = Plot::new("per_marker")
        .height(height - 20.0)
        .allow_scroll(false)
        .show_y(false)
        // the rows are named on the bars: the axis's numbers would mean nothing
        .show_axes([true, false])
        .label_formatter(move |pos| match pos {
            HoverPosition::NearDataPoint { position, .. } => {
                per_marker_readout(&hover_names, position.y, position.x)
            }
            HoverPosition::Elsewhere { .. } => None,
        })
        .show(ui, |p| {
            let Some(r) = r else { return Vec::new() };
            let bars: Vec<Bar> = r
                .per_marker_mm
                .iter()
                .enumerate()
                .map(|(i, (name, e))| {
                    let color = if hl.contains(name) {
                        egui::Color32::from_rgb(50, 255, 100)
                    } else {
                        egui::Color32::from_rgb(255, 158, 64)
                    };
                    Bar::new(per_marker_row(names.len(), i), if e.is_finite() { *e } else { 0.0 })
                        .name(name.clone())
                        .fill(color)
                        .width(0.7)
                })
                .collect();
            p.bar_chart(BarChart::new("per marker", bars).horizontal());
            // names as tall as a row allows, down to 6 pt; rows thinner than that name every
            // k-th bar (hovering names each)
            let pitch = p.transform().dpos_dvalue_y().abs() as f32;
            let every = if pitch * 0.9 >= 6.0 { 1 } else { (6.0 / (pitch * 0.9).max(0.1)).ceil() as usize };
            let size = (pitch * 0.9).clamp(6.0, 10.0);
            let mut drawn = Vec::new();
            for (i, name) in names.iter().enumerate().filter(|(i, _)| i % every == 0) {
                let at = egui_plot::PlotPoint::new(0.0, per_marker_row(names.len(), i));
                let text = egui::RichText::new(format!(" {name}")).size(size).color(text_color);
                p.text(egui_plot::Text::new("marker names", at, text).anchor(egui::Align2::LEFT_CENTER));
                drawn.push(name.clone());
            }
            drawn
        });
    ui.ctx().data_mut(|d| d.insert_temp(per_marker_names_id(), drawn.inner));
}

/// Where bar `i` of `n` lies on the per-marker plot's row axis: the first marker at the top.
pub fn per_marker_row(n: usize, i: usize) -> f64 {
    (n - 1 - i.min(n.saturating_sub(1))) as f64
}

fn per_marker_names_id() -> egui::Id {
    egui::Id::unique("handover_per_marker_names")
}

/// The marker names the per-marker bars were labelled with in the last frame, top to bottom
/// (every one where the rows are 7 points or more apart).
pub fn per_marker_names(ctx: &egui::Context) -> Vec<String> {
    ctx.data(|d| d.get_temp(per_marker_names_id())).unwrap_or_default()
}

/// One drawn heat map cell: where, which p and m, and its best mean error (NaN: not computed).
#[derive(Debug, Clone)]
pub struct HeatCell {
    pub rect: egui::Rect,
    pub p: usize,
    pub m: usize,
    pub value_mm: f64,
}

/// What the heat map drew last frame: its cells, the numbers written in them and the tick
/// labels of both axes, each with its rect (points). Kept in egui's memory for the hover
/// read-out and the tests.
#[derive(Debug, Clone, Default)]
pub struct HeatMapLayout {
    pub cells: Vec<HeatCell>,
    pub labels: Vec<(egui::Rect, String)>,
    /// m = 1..8, left to right.
    pub m_ticks: Vec<(egui::Rect, String)>,
    /// p, top to bottom (largest at the top).
    pub p_ticks: Vec<(egui::Rect, String)>,
    /// The colour legend's bar and its labels (0 mm, the middle, [`HEAT_RED_MM`]+ mm).
    pub legend_bar: Option<egui::Rect>,
    pub legend: Vec<(egui::Rect, String)>,
}

impl HeatMapLayout {
    fn id() -> egui::Id {
        egui::Id::unique("handover_heat_map_layout")
    }

    /// The layout of the heat map drawn in the last frame.
    pub fn last(ctx: &egui::Context) -> Option<HeatMapLayout> {
        ctx.data(|d| d.get_temp(Self::id()))
    }
}

/// The error (mm) the heat map draws fully red. A fixed scale, not the sweep's own range: a
/// colour means the same error on every corpus (4.6 mm is the same yellow-green everywhere).
pub const HEAT_RED_MM: f64 = 10.0;

/// The heat map's colour for a best mean error (mm): green at 0 through yellow to red at
/// [`HEAT_RED_MM`] and beyond (the ramp of the 3D views' error colours); grey where not
/// computed.
pub fn heat_color(v_mm: f64) -> egui::Color32 {
    if !v_mm.is_finite() {
        return egui::Color32::from_gray(50);
    }
    let [r, g, b, _] = crate::render::scene::error_color(v_mm as f32, HEAT_RED_MM as f32);
    egui::Color32::from_rgb((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// The number written in a cell of `cell` size: one decimal where it fits, else none, at the
/// largest font from 14 pt down to 8 pt that fits; `None` where nothing fits (hover shows it).
fn cell_label(ui: &egui::Ui, v: f64, cell: egui::Vec2) -> Option<std::sync::Arc<egui::Galley>> {
    let largest = (cell.y * 0.55).min(14.0);
    let sizes: Vec<f32> = (0..7).map(|i| largest - i as f32).filter(|&s| s >= 8.0).collect();
    for decimals in [1, 0] {
        for &size in &sizes {
            let g = ui.painter().layout_no_wrap(
                format!("{v:.decimals$}"),
                egui::FontId::proportional(size),
                egui::Color32::BLACK,
            );
            if g.size().x <= cell.x - 4.0 && g.size().y <= cell.y - 2.0 {
                return Some(g);
            }
        }
    }
    None
}

/// Best mean error (mm) for each p (rows) and m (columns); cells appear as the sweep runs.
/// Each number is sized to its cell (or left out where none fits); hovering a cell names it.
pub fn heat_map_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands, height: f32) {
    ui.add(egui::Label::new("best error, p × m (mm)").truncate())
        .on_hover_text("Each cell: the mean error of the best set of m markers with a database of p poses");
    // the controls get a row of their own, so the bar never runs past the column's edge
    ui.horizontal(|ui| {
        if s.jobs.running(JobKind::Sweep) {
            if ui.small_button("cancel").clicked() {
                cmds.push(Command::CancelSweep);
            }
            let w = ui.available_width().max(20.0);
            ui.add(
                egui::ProgressBar::new(s.jobs.progress(JobKind::Sweep)).desired_width(w).show_percentage(),
            );
        } else if ui.small_button("run sweep").clicked() {
            cmds.push(Command::RunSweep);
        }
    });
    let cells = s.sweep.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let cols = *M_RANGE.end();
    let value =
        |p: usize, m: usize| cells.iter().find(|c| c.p == p && c.m == m).map_or(f64::NAN, |c| c.best_mean_mm);

    let size = egui::vec2(ui.available_width(), (height - 48.0).max(60.0));
    let (rect, resp) = ui.allocate_exact_size(size, egui::Sense::click());
    let tick_font = egui::FontId::proportional(11.0);
    let tick = |t: String| ui.painter().layout_no_wrap(t, tick_font.clone(), ui.visuals().text_color());
    let p_galleys: Vec<_> = P_PRESETS.iter().rev().map(|p| tick(p.to_string())).collect();
    let m_galleys: Vec<_> = (1..=cols).map(|m| tick(m.to_string())).collect();
    let corner = tick("p \\ m".into());
    let left = p_galleys.iter().map(|g| g.size().x).fold(corner.size().x, f32::max) + 6.0;
    // the m ticks, then the colour legend: a bar with its labels under it
    let (legend_h, bar_h) = (corner.size().y + 10.0, 6.0);
    let bottom = corner.size().y + 4.0 + legend_h;
    let grid = egui::Rect::from_min_max(rect.min + egui::vec2(left, 0.0), rect.max - egui::vec2(0.0, bottom));
    let cell_size = egui::vec2(grid.width() / cols as f32, grid.height() / P_PRESETS.len() as f32);
    let mut layout = HeatMapLayout::default();
    let painter = ui.painter_at(rect);
    for (row, p) in P_PRESETS.iter().rev().enumerate() {
        let y = grid.min.y + row as f32 * cell_size.y;
        for m in 1..=cols {
            let min = egui::pos2(grid.min.x + (m - 1) as f32 * cell_size.x, y);
            let r = egui::Rect::from_min_size(min, cell_size).shrink(1.0);
            let v = value(*p, m);
            painter.rect_filled(r, 2.0, heat_color(v));
            if v.is_finite()
                && let Some(g) = cell_label(ui, v, r.size())
            {
                let at = egui::Align2::CENTER_CENTER.anchor_size(r.center(), g.size());
                layout.labels.push((at, g.text().to_string()));
                painter.galley(at.min, g, egui::Color32::BLACK);
            }
            layout.cells.push(HeatCell { rect: r, p: *p, m, value_mm: v });
        }
        let g = p_galleys[row].clone();
        let at = egui::Align2::RIGHT_CENTER
            .anchor_size(egui::pos2(grid.min.x - 4.0, y + cell_size.y / 2.0), g.size());
        layout.p_ticks.push((at, g.text().to_string()));
        painter.galley(at.min, g, ui.visuals().text_color());
    }
    for (i, g) in m_galleys.into_iter().enumerate() {
        let x = grid.min.x + (i as f32 + 0.5) * cell_size.x;
        let at = egui::Align2::CENTER_TOP.anchor_size(egui::pos2(x, grid.max.y + 2.0), g.size());
        layout.m_ticks.push((at, g.text().to_string()));
        painter.galley(at.min, g, ui.visuals().text_color());
    }
    let at =
        egui::Align2::RIGHT_TOP.anchor_size(egui::pos2(grid.min.x - 4.0, grid.max.y + 2.0), corner.size());
    painter.galley(at.min, corner, ui.visuals().weak_text_color());
    heat_legend(ui, &painter, grid, rect.max.y - legend_h + 2.0, bar_h, &mut layout);

    let at_pointer = |pos: Option<egui::Pos2>| {
        pos.and_then(|pos| layout.cells.iter().find(|c| c.rect.contains(pos)).cloned())
    };
    let hovered = at_pointer(resp.hover_pos());
    // a click takes the cell's p and m (applied after the frame, as every command)
    if resp.clicked()
        && let Some(c) = at_pointer(resp.interact_pointer_pos())
    {
        cmds.push(Command::UseSweepCell { p: c.p, m: c.m });
    }
    ui.ctx().data_mut(|d| d.insert_temp(HeatMapLayout::id(), layout));
    if let Some(c) = hovered {
        resp.on_hover_ui_at_pointer(|ui| {
            if c.value_mm.is_finite() {
                ui.label(format!("p = {}, m = {}: {:.2} mm", c.p, c.m, c.value_mm));
            } else {
                ui.label(format!("p = {}, m = {}: not computed (run sweep)", c.p, c.m));
            }
            ui.weak("click: use this p and m");
        });
    }
}

/// The heat map's colour legend under the grid, from `top`: the fixed scale's ramp across the
/// grid's width, "0 mm" under its left end, the middle under its centre and "10+ mm" under its
/// right end; the middle label is left out where it would touch another.
fn heat_legend(
    ui: &egui::Ui,
    painter: &egui::Painter,
    grid: egui::Rect,
    top: f32,
    bar_h: f32,
    layout: &mut HeatMapLayout,
) {
    let bar = egui::Rect::from_min_size(egui::pos2(grid.min.x, top), egui::vec2(grid.width(), bar_h));
    let n = 24;
    let mut mesh = egui::Mesh::default();
    for i in 0..=n {
        let t = i as f32 / n as f32;
        let c = heat_color(t as f64 * HEAT_RED_MM);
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
    layout.legend_bar = Some(bar);
    let font = egui::FontId::proportional(10.0);
    let color = ui.visuals().text_color();
    let y = bar.max.y + 1.0;
    let labels = [
        (egui::Align2::LEFT_TOP, bar.min.x, "0 mm".to_string()),
        (egui::Align2::RIGHT_TOP, bar.max.x, format!("{HEAT_RED_MM:.0}+ mm")),
        (egui::Align2::CENTER_TOP, bar.center().x, format!("{:.0}", HEAT_RED_MM / 2.0)),
    ];
    for (align, x, text) in labels {
        let g = painter.layout_no_wrap(text, font.clone(), color);
        let at = align.anchor_size(egui::pos2(x, y), g.size());
        if layout.legend.iter().any(|(r, _)| r.expand(2.0).intersects(at)) {
            continue;
        }
        layout.legend.push((at, g.text().to_string()));
        painter.galley(at.min, g, color);
    }
}
