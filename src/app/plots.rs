//! egui_plot views of the errors: per-frame error with the timeline cursor (click to seek),
//! per-marker error bars, and the p × m heat map that fills in as sweep cells complete.

use egui_plot::{Bar, BarChart, Heatmap, Legend, Line, Plot, PlotPoints, VLine};

use crate::app::commands::{Command, Commands};
use crate::app::session::{JobKind, Session};
use crate::app::state::P_PRESETS;

/// The three plots side by side.
pub fn plots_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands) {
    let h = (ui.available_height() - 8.0).max(170.0);
    ui.columns(3, |cols| {
        per_frame_ui(&mut cols[0], s, cmds, h);
        per_marker_ui(&mut cols[1], s, h);
        heat_map_ui(&mut cols[2], s, cmds, h);
    });
}

/// Per-frame mean marker error (mm) of the selected and the picked set; click to seek.
pub fn per_frame_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands, height: f32) {
    ui.label("error per frame (mm)").on_hover_text(
        "Mean distance over the candidate markers between reconstruction and capture, per test frame",
    );
    let resp = Plot::new("per_frame")
        .height(height - 20.0)
        .legend(Legend::default())
        .allow_scroll(false)
        // a drag selects frames to edit
        .allow_drag(false)
        .x_axis_label("frame")
        .show(ui, |p| {
            crate::app::edits_ui::plot_marks(p, s);
            if let Some(r) = &s.recon {
                let pts: PlotPoints = r
                    .per_frame_mm
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| e.is_finite())
                    .map(|(i, e)| [i as f64, *e])
                    .collect();
                p.line(Line::new(format!("set {}", r.set.join("+")), pts));
            }
            if let Some(r) = &s.custom.result {
                let pts: PlotPoints = r
                    .per_frame_mm
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| e.is_finite())
                    .map(|(i, e)| [i as f64, *e])
                    .collect();
                p.line(Line::new("picked", pts));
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

/// Mean error per candidate marker (mm); the selected set's markers stand out.
pub fn per_marker_ui(ui: &mut egui::Ui, s: &Session, height: f32) {
    ui.label("error per marker (mm)")
        .on_hover_text("Mean over test frames of each reconstructed marker's error");
    let r = s.custom.result.as_ref().or(s.recon.as_ref());
    let hl = s.highlighted();
    Plot::new("per_marker").height(height - 20.0).allow_scroll(false).show_x(false).show(ui, |p| {
        if let Some(r) = r {
            let bars: Vec<Bar> = r
                .per_marker_mm
                .iter()
                .enumerate()
                .map(|(i, (name, e))| {
                    let name = name.clone();
                    let color = if hl.contains(&name) {
                        egui::Color32::from_rgb(50, 255, 100)
                    } else {
                        egui::Color32::from_rgb(255, 158, 64)
                    };
                    Bar::new(i as f64, if e.is_finite() { *e } else { 0.0 }).name(name).fill(color).width(0.7)
                })
                .collect();
            p.bar_chart(BarChart::new("per marker", bars));
        }
    });
}

/// Best mean error (mm) for each p (rows) and m (columns); cells appear as the sweep runs.
pub fn heat_map_ui(ui: &mut egui::Ui, s: &Session, cmds: &mut Commands, height: f32) {
    ui.horizontal(|ui| {
        ui.label("best error, p × m (mm)").on_hover_text(
            "Each cell: the mean error of the best set of m markers with a database of p poses",
        );
        if s.jobs.running(JobKind::Sweep) {
            if ui.small_button("cancel").clicked() {
                cmds.push(Command::CancelSweep);
            }
            ui.add(egui::ProgressBar::new(s.jobs.progress(JobKind::Sweep)).desired_width(80.0));
        } else if ui.small_button("run sweep").clicked() {
            cmds.push(Command::RunSweep);
        }
    });
    let cells = s.sweep.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let cols = 8usize;
    let mut values = vec![f64::NAN; P_PRESETS.len() * cols];
    for c in &cells {
        if let Some(row) = P_PRESETS.iter().position(|&p| p == c.p)
            && (1..=cols).contains(&c.m)
        {
            values[row * cols + c.m - 1] = c.best_mean_mm;
        }
    }
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
    Plot::new("heat_map")
        .height(height - 24.0)
        .allow_scroll(false)
        .allow_drag(false)
        .x_axis_label("m")
        .y_axis_label("p")
        // row r is centred on y = r (p = 50 at the bottom), column c on x = m = c + 1
        .y_axis_formatter(|mark, _| {
            let r = mark.value.round();
            if (mark.value - r).abs() < 1e-6 && r >= 0.0 && (r as usize) < P_PRESETS.len() {
                P_PRESETS[r as usize].to_string()
            } else {
                String::new()
            }
        })
        .show(ui, |p| {
            if finite.is_empty() {
                return;
            }
            let (lo, hi) = if hi > lo { (lo, hi) } else { (lo, lo + 1.0) };
            let hm = Heatmap::new(values.clone(), cols)
                .range(lo, hi)
                .custom_mapping(Box::new(move |v| {
                    if !v.is_finite() {
                        return egui::Color32::from_gray(50);
                    }
                    let t = ((v - lo) / (hi - lo)).clamp(0.0, 1.0) as f32;
                    egui::Color32::from_rgb((60.0 + 195.0 * t) as u8, (200.0 - 140.0 * t) as u8, 90)
                }))
                .formatter(Box::new(|v| if v.is_finite() { format!("{v:.1}") } else { "…".into() }))
                .show_labels(true)
                .at(egui_plot::PlotPoint::new(0.5, -0.5))
                .tile_size(1.0, 1.0);
            p.add(hm);
        });
}
