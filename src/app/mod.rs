//! The desktop app (eframe/egui + wgpu): the animator's hand-over workbench. Panels push
//! [`commands::Command`]s, applied after the frame by the [`session::Session`]; all work runs
//! in background jobs, so the UI never blocks.

pub mod camera;
pub mod character;
pub mod commands;
pub mod dialog;
pub mod edits_ui;
pub mod engine;
pub mod file_browser;
pub mod hands;
pub mod help;
pub mod job_table;
pub mod menu;
pub mod panels;
pub mod plots;
pub mod session;
pub mod state;
pub mod takes;
pub mod undo;
pub mod view_overlays;
pub mod viewport;

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use commands::{Command, Commands};
use session::Session;
use state::UiState;

/// How often the UI repaints while a job runs and nothing plays (progress bars, cells as they
/// come): a few times a second.
const JOB_REPAINT: Duration = Duration::from_millis(250);
/// The same on a software renderer (lavapipe, llvmpipe): there every frame is drawn on the
/// cores the job runs on (about 0.3 CPU-s a frame at 1280×800 on a 2-core machine), and at 4 Hz
/// the app's p × m sweep took 2.2× the command line's.
const SOFTWARE_JOB_REPAINT: Duration = Duration::from_millis(1000);

/// How long the UI may wait before it redraws for a job's `wake`: a progress report waits for
/// the next job frame (`job_repaint`), a result is taken at once. On lavapipe the job frame is a
/// second apart, and a result that waited for it added up to a second to each stage of search →
/// reconstruct → fit.
pub fn repaint_delay(wake: crate::jobs::Wake, job_repaint: Duration) -> Duration {
    match wake {
        crate::jobs::Wake::Progress => job_repaint,
        crate::jobs::Wake::Done => Duration::ZERO,
    }
}

/// How the app starts.
#[derive(Debug, Clone)]
pub struct AppOptions {
    /// Files to open; the built-in demo when empty and `open_demo` is set.
    pub files: Vec<PathBuf>,
    pub open_demo: bool,
    /// Read and write settings through eframe storage.
    pub persistence: bool,
    /// Build, search and select automatically after the demo opens.
    pub auto_chain: bool,
    /// Show the UI frame time in the top bar (off in tests: it changes every frame).
    pub show_frame_time: bool,
}

impl Default for AppOptions {
    fn default() -> Self {
        AppOptions {
            files: Vec::new(),
            open_demo: true,
            persistence: true,
            auto_chain: true,
            show_frame_time: true,
        }
    }
}

impl AppOptions {
    /// For tests: no persistence, nothing automatic; the test drives every step.
    pub fn test() -> AppOptions {
        AppOptions {
            files: Vec::new(),
            open_demo: false,
            persistence: false,
            auto_chain: false,
            show_frame_time: false,
        }
    }
}

/// UI frame timing (CPU time spent in `ui`, and the interval between frames).
#[derive(Debug, Default, Clone)]
pub struct FrameStats {
    /// Last frames: (time in `ui`, interval since the previous frame, a job was running).
    pub recent: VecDeque<(Duration, Duration, bool)>,
    /// Frames recorded since start.
    pub frames: u64,
    last: Option<Instant>,
}

impl FrameStats {
    const KEEP: usize = 5000;

    fn record(&mut self, start: Instant, spent: Duration, busy: bool) {
        let interval = self.last.map_or(Duration::ZERO, |l| start.duration_since(l));
        self.last = Some(start);
        self.frames += 1;
        if self.recent.len() == Self::KEEP {
            self.recent.pop_front();
        }
        self.recent.push_back((spent, interval, busy));
    }

    /// Mean and max of the time spent in `ui`, ms.
    pub fn ui_ms(&self) -> (f64, f64) {
        let v: Vec<f64> = self.recent.iter().map(|(s, _, _)| s.as_secs_f64() * 1e3).collect();
        if v.is_empty() {
            return (0.0, 0.0);
        }
        (v.iter().sum::<f64>() / v.len() as f64, v.iter().cloned().fold(0.0, f64::max))
    }
}

/// The app.
pub struct App {
    pub session: Session,
    pub commands: Commands,
    /// Whether the 3D renderer is installed (a wgpu backend with our pipelines).
    pub renderer_ok: bool,
    /// Whether it draws the skinned character (storage buffers in vertex shaders).
    pub meshes_ok: bool,
    pub persistence: bool,
    pub show_frame_time: bool,
    pub frame_stats: FrameStats,
    stats_path: Option<PathBuf>,
    /// [`JOB_REPAINT`], or [`SOFTWARE_JOB_REPAINT`] on a software adapter.
    job_repaint: Duration,
}

impl App {
    /// The app as `handover` opens it: persisted settings, the demo or the given files.
    pub fn new(cc: &eframe::CreationContext<'_>) -> App {
        App::with_options(cc, AppOptions::default())
    }

    pub fn with_options(cc: &eframe::CreationContext<'_>, opts: AppOptions) -> App {
        let restored = if opts.persistence {
            cc.storage.and_then(|s| eframe::get_value::<UiState>(s, UiState::KEY)).map(UiState::sanitized)
        } else {
            None
        };
        let note = restored.as_ref().and_then(UiState::restored_note);
        let ui = restored.unwrap_or_default();
        let support =
            cc.wgpu_render_state.as_ref().map(crate::render::Renderer3d::install).unwrap_or_default();
        let (renderer_ok, meshes_ok) = (support.views, support.meshes);
        let ctx = cc.egui_ctx.clone();
        let software = cc
            .wgpu_render_state
            .as_ref()
            .is_some_and(|rs| rs.adapter.get_info().device_type == wgpu::DeviceType::Cpu);
        let job_repaint = if software { SOFTWARE_JOB_REPAINT } else { JOB_REPAINT };
        // progress reports wake the UI no more often than the frames while a job runs; a result
        // wakes it at once
        let repaint: session::Repaint =
            Arc::new(move |wake| ctx.request_repaint_after(repaint_delay(wake, job_repaint)));
        let mut session = Session::new(ui, repaint);
        if let Some(note) = note {
            session.info(note);
        }
        session.auto_chain = opts.auto_chain && session.ui.auto_build_demo;
        let mut commands = Commands::default();
        if !opts.files.is_empty() {
            commands.push(Command::OpenFiles(opts.files));
        } else if opts.open_demo {
            commands.push(Command::OpenDemo);
        }
        let mut app = App {
            session,
            commands,
            renderer_ok,
            meshes_ok,
            persistence: opts.persistence,
            show_frame_time: opts.show_frame_time,
            frame_stats: FrameStats::default(),
            stats_path: std::env::var_os("HANDOVER_FRAME_STATS").map(PathBuf::from),
            job_repaint,
        };
        app.apply_commands();
        app
    }

    /// Applies the queued commands.
    pub fn apply_commands(&mut self) {
        for c in self.commands.take() {
            self.session.apply(c);
        }
    }

    /// Queues and applies one command at once (tests and the command line).
    pub fn command(&mut self, c: Command) {
        self.session.apply(c);
    }

    /// Waits for every background job and applies the results (tests: deterministic steps).
    pub fn wait_for_jobs(&mut self) {
        self.apply_commands();
        self.session.wait_for_jobs();
    }

    fn shortcuts(&mut self, ctx: &egui::Context) {
        // files dropped on the window open whatever has the keyboard (a path field included)
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|d| d.path().to_path_buf())
                .filter(|p| !p.as_os_str().is_empty())
                .collect()
        });
        if !dropped.is_empty() {
            self.commands.push(Command::OpenFiles(dropped));
        }
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        // every key event counts, key repeats included: on a slow frame several presses of
        // one key arrive together, and `key_pressed` would fold them into one
        let presses: Vec<(egui::Key, bool)> = ctx.input(|i| {
            i.events
                .iter()
                .filter_map(|e| match e {
                    egui::Event::Key { key, pressed: true, modifiers, .. } => Some((*key, modifiers.shift)),
                    _ => None,
                })
                .collect()
        });
        // Ctrl+Z undoes, Ctrl+Shift+Z and Ctrl+Y redo (⌘ on macOS)
        let undo: Vec<Command> = ctx.input(|i| {
            i.events
                .iter()
                .filter_map(|e| match e {
                    egui::Event::Key {
                        key: k @ (egui::Key::Z | egui::Key::Y),
                        pressed: true,
                        modifiers,
                        ..
                    } if modifiers.command => Some(if *k == egui::Key::Y || modifiers.shift {
                        Command::Redo
                    } else {
                        Command::Undo
                    }),
                    _ => None,
                })
                .collect()
        });
        self.commands.extend(undo);
        for (key, shift) in presses {
            // `?` arrives as shift + slash on some keyboards
            let key = if key == egui::Key::Slash && shift { egui::Key::Questionmark } else { key };
            let step = if shift { 10 } else { 1 };
            let command = match key {
                egui::Key::Space => Command::TogglePlay,
                egui::Key::ArrowLeft => Command::Step(-step),
                egui::Key::ArrowRight => Command::Step(step),
                egui::Key::Home => Command::Seek(0),
                egui::Key::End => Command::Seek(usize::MAX),
                egui::Key::F => Command::FrameCamera,
                // Home is the first frame: the view's reset has a key of its own
                egui::Key::R => Command::ResetCamera,
                egui::Key::Questionmark | egui::Key::F1 => {
                    self.session.show_help = !self.session.show_help;
                    continue;
                }
                egui::Key::Escape if self.session.show_help => {
                    self.session.show_help = false;
                    continue;
                }
                _ => continue,
            };
            self.commands.push(command);
        }
    }

    fn write_stats(&self) {
        let Some(path) = &self.stats_path else { return };
        let lines: Vec<String> = self
            .frame_stats
            .recent
            .iter()
            .map(|(s, i, b)| {
                format!("{:.3} {:.3} {}", s.as_secs_f64() * 1e3, i.as_secs_f64() * 1e3, *b as u8)
            })
            .collect();
        let _ = std::fs::write(path, lines.join("\n") + "\n");
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let start = Instant::now();
        let ctx = ui.ctx().clone();
        self.session.poll_jobs();
        // real time from the session's clock, not egui's `stable_dt` (which assumes the frame
        // rate egui predicts, so a slow renderer played slower than real time)
        self.session.tick();
        self.shortcuts(&ctx);

        let stats = self.show_frame_time.then_some(&self.frame_stats);
        panels::top_bar_ui(ui, &mut self.session, &mut self.commands, stats);
        panels::side_panel_ui(ui, &mut self.session, &mut self.commands);
        egui::Panel::bottom("handover_bottom").resizable(true).default_size(250.0).min_size(160.0).show(
            ui,
            |ui| {
                panels::timeline_ui(ui, &mut self.session, &mut self.commands);
                edits_ui::range_bar_ui(ui, &self.session, &mut self.commands);
                if self.session.ui.show_plots {
                    plots::plots_ui(ui, &self.session, &mut self.commands);
                }
            },
        );
        egui::CentralPanel::default().show(ui, |ui| {
            viewport::compare_ui(ui, &mut self.session, &mut self.commands, self.renderer_ok, self.meshes_ok);
        });

        file_browser::browser_window(&ctx, &mut self.session.browser, &mut self.commands);
        help::help_window(&ctx, &mut self.session.show_help);
        self.apply_commands();
        // a drag (a slider, a range) is one undo step, recorded when it ends
        if !ctx.input(|i| i.pointer.any_down()) {
            self.session.record_undo();
        }
        if self.session.timeline.playing {
            ctx.request_repaint();
        } else if self.session.jobs.any_running() {
            // progress bars and spinners: a few frames a second is enough and leaves the cores
            // to the job
            ctx.request_repaint_after(self.job_repaint);
        }
        let busy = self.session.jobs.any_running();
        self.frame_stats.record(start, start.elapsed(), busy);
        if self.stats_path.is_some() && self.frame_stats.frames.is_multiple_of(120) {
            self.write_stats();
        }
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if self.persistence {
            eframe::set_value(storage, UiState::KEY, &self.session.ui);
        }
        self.write_stats();
    }

    fn on_exit(&mut self) {
        self.write_stats();
    }
}

/// Opens the app window on `files`, or on the built-in demo when empty.
pub fn run(files: Vec<PathBuf>) -> anyhow::Result<()> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("handover")
            .with_inner_size([1280.0, 800.0])
            .with_drag_and_drop(true),
        // the 3D views do their own MSAA offscreen; egui's pass stays single-sampled
        multisampling: 0,
        persist_window: true,
        ..Default::default()
    };
    let opts = AppOptions { files, ..AppOptions::default() };
    eframe::run_native("handover", options, Box::new(move |cc| Ok(Box::new(App::with_options(cc, opts)))))
        .map_err(|e| anyhow::anyhow!("cannot open the app window: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::jobs::Wake;

    #[test]
    fn a_result_repaints_at_once_and_progress_waits_for_the_job_frame() {
        assert_eq!(repaint_delay(Wake::Done, SOFTWARE_JOB_REPAINT), Duration::ZERO);
        assert_eq!(repaint_delay(Wake::Progress, SOFTWARE_JOB_REPAINT), SOFTWARE_JOB_REPAINT);
        assert_eq!(repaint_delay(Wake::Progress, JOB_REPAINT), JOB_REPAINT);
    }
}
