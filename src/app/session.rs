//! The app's working state that is not persisted: loaded data, computed results, background
//! jobs (a table of at most one job per stage; re-running a stage replaces its job, dropping it
//! cancels), the timeline, and the messages shown to the user. Commands from the panels are
//! applied here, and every job's result goes through one handler ([`Session::poll_jobs`] in
//! the app, [`Session::wait_for_jobs`] in tests).

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use crate::app::character;
use crate::app::commands::{Command, ExportKind, Role};
pub use crate::app::dialog::{DialogAnswer, DialogError, FileDialog, system_file_dialog};
use crate::app::engine::{
    self, Data, EngineError, LoadedTake, PoseDatabase, Reconstruction, SearchResult, SweepCell,
};
use crate::app::file_browser::FileBrowser;
pub use crate::app::job_table::{JobKind, Jobs, OpenedFiles, Outcome, Repaint};
use crate::app::state::{P_PRESETS, SortKey, Split, UiState};
use crate::take::Take;
use crate::work::Work;

/// How serious a message is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Error,
}

/// A line shown in the message area (import errors, job failures, export verdicts).
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub level: Level,
    pub text: String,
    /// The action an error is about: its next success clears the error.
    pub action: Option<JobKind>,
}

/// A file size for messages: bytes, KB or MB.
pub fn fmt_size(bytes: u64) -> String {
    match bytes {
        b if b < 1024 => format!("{b} bytes"),
        b if b < 1024 * 1024 => format!("{:.1} KB", b as f64 / 1024.0),
        b => format!("{:.1} MB", b as f64 / (1024.0 * 1024.0)),
    }
}

/// How many messages the log keeps (the oldest go first).
pub const LOG_LEN: usize = 1000;

/// The timeline over the test take.
#[derive(Debug, Clone, Default)]
pub struct Timeline {
    pub frame: usize,
    pub playing: bool,
    /// Fractional frames carried between UI frames while playing.
    carry: f64,
    /// The clock reading of the last UI frame while playing.
    last_tick_s: Option<f64>,
    /// Clock readings of the latest UI frames while playing (the achieved frame rate).
    shown_s: std::collections::VecDeque<f64>,
}

/// Seconds on a monotonic clock: what playback advances by. The app reads the system clock;
/// tests step their own, so a slow frame is simulated, not waited for.
pub type Clock = Arc<dyn Fn() -> f64 + Send + Sync>;

/// The system's monotonic clock, in seconds since it was made.
pub fn system_clock() -> Clock {
    let start = std::time::Instant::now();
    Arc::new(move || start.elapsed().as_secs_f64())
}

/// The longest step one UI frame may advance playback by: a stall longer than this (a window
/// drag, a suspended machine) is not played through in one jump.
pub const MAX_STEP_S: f64 = 1.0;
/// How far back the achieved frame rate looks.
const RATE_WINDOW_S: f64 = 1.0;

/// A custom (picked) set and its evaluation, next to the best set of the same size.
#[derive(Debug, Clone, Default)]
pub struct Custom {
    pub picks: Vec<String>,
    pub result: Option<Reconstruction>,
}

/// Everything the app works on that is not persisted.
pub struct Session {
    pub ui: UiState,
    pub data: Data,
    pub db: Option<Arc<PoseDatabase>>,
    pub search: Option<SearchResult>,
    /// The search shown was made on an earlier database (kept, marked, searched again).
    pub search_stale: bool,
    /// Search results received so far: the ranked table starts each new one at its top.
    pub search_serial: u64,
    pub selected_row: Option<usize>,
    /// Reconstruction of the selected set.
    pub recon: Option<Reconstruction>,
    pub custom: Custom,
    /// p × m heat map cells filled in so far.
    pub sweep: Arc<Mutex<Vec<SweepCell>>>,
    pub timeline: Timeline,
    /// The messages shown (each dismissable).
    pub messages: Vec<Message>,
    /// Every message said this session, dismissed ones included (the panel's log).
    pub log: std::collections::VecDeque<Message>,
    /// Last export verdicts (path, text).
    pub exports: Vec<(PathBuf, String)>,
    /// Where the 3D views were drawn last frame (view id, rect in points), for tests and picking.
    pub view_rects: Vec<(u64, egui::Rect)>,
    /// Build, search and select automatically after the demo opens (first run).
    pub auto_chain: bool,
    /// The running background jobs, one per stage at most.
    pub jobs: Jobs,
    /// Answers [`Command::Dialog`]: the system dialog in the app.
    pub file_dialog: FileDialog,
    /// The character prepared for drawing, and its fitted fingers.
    pub character: Option<Arc<character::CharacterModel>>,
    pub fingers: Option<Arc<character::FingerAnimation>>,
    /// The character view's own camera (the character is in its own space).
    pub character_camera: crate::render::OrbitCamera,
    /// The in-app file browser, while open (where the system dialog cannot open, or asked for).
    pub browser: Option<FileBrowser>,
    /// The export path field; empty for the default beside the take ([`Session::default_export_path`]).
    pub export_path: String,
    /// Seconds added to the capture's times in the character export's animation (the export
    /// panel's "time offset"; a data choice, so not persisted).
    pub export_time_offset_s: f64,
    /// What playback advances by ([`system_clock`] in the app).
    pub clock: Clock,
    /// The keyboard and mouse help overlay (`?` or F1).
    pub show_help: bool,
    /// The frame-range selection and the edits of the result ([`crate::app::edits_ui`]).
    pub editing: crate::app::edits_ui::Editing,
    /// Undo/redo of roles, picks, method and edits ([`crate::app::undo`]).
    pub undo: crate::app::undo::UndoStack<crate::app::undo::Snapshot>,
    /// The work of the hands not shown ([`crate::app::hands`]): the fields above from `db` to
    /// `fingers`, and the roles, are the shown hand's (`ui.side`).
    pub other_hands: Vec<crate::app::hands::HandWork>,
    /// Messages said so far (the log drops its oldest).
    pub(crate) said: usize,
}

impl Session {
    pub fn new(ui: UiState, repaint: Repaint) -> Session {
        Session {
            auto_chain: ui.auto_build_demo,
            ui,
            data: Data::default(),
            db: None,
            search: None,
            search_stale: false,
            search_serial: 0,
            selected_row: None,
            recon: None,
            custom: Custom::default(),
            sweep: Arc::new(Mutex::new(Vec::new())),
            timeline: Timeline::default(),
            messages: Vec::new(),
            log: Default::default(),
            exports: Vec::new(),
            view_rects: Vec::new(),
            jobs: Jobs::new(repaint),
            file_dialog: Arc::new(system_file_dialog),
            character: None,
            fingers: None,
            character_camera: crate::render::OrbitCamera { yaw: 0.3, pitch: 0.25, ..Default::default() },
            browser: None,
            export_path: String::new(),
            export_time_offset_s: 0.0,
            clock: system_clock(),
            show_help: false,
            editing: Default::default(),
            undo: Default::default(),
            other_hands: Vec::new(),
            said: 0,
        }
    }

    fn say(&mut self, m: Message) {
        if self.log.len() == LOG_LEN {
            self.log.pop_front();
        }
        self.log.push_back(m.clone());
        self.messages.push(m);
        self.said += 1;
    }

    pub fn info(&mut self, text: impl Into<String>) {
        self.say(Message { level: Level::Info, text: text.into(), action: None });
    }

    /// An error about `action`: shown until dismissed or until that action next succeeds.
    pub fn error(&mut self, action: JobKind, text: impl Into<String>) {
        self.say(Message { level: Level::Error, text: text.into(), action: Some(action) });
    }

    fn fail(&mut self, kind: JobKind, e: EngineError) {
        if e == EngineError::Cancelled {
            self.info(format!("{}: cancelled", kind.what()));
        } else {
            self.error(kind, format!("{}: {e}", kind.what()));
        }
    }

    /// A success of `action` clears the errors shown about it (they stay in the log).
    fn succeeded(&mut self, action: JobKind) {
        self.messages.retain(|m| m.level != Level::Error || m.action != Some(action));
    }

    /// The ground-truth take of the views and the search: the test take, or the tail of the
    /// first corpus take under a frame-range split.
    pub fn truth(&self) -> Option<Arc<Take>> {
        self.split().1
    }

    /// Corpus takes and test take after the split.
    pub fn split(&self) -> (Vec<Arc<Take>>, Option<Arc<Take>>) {
        let corpus: Vec<Arc<Take>> = self.data.corpus.iter().map(|t| t.take.clone()).collect();
        let test_fraction = match (self.ui.split, &self.data.test) {
            (Split::ByTake, test) => return (corpus, test.as_ref().map(|t| t.take.clone())),
            (Split::FrameRange { test_fraction }, _) => test_fraction,
        };
        let Some(first) = corpus.first() else { return (corpus, None) };
        let n = first.n_frames();
        if n < 2 {
            return (corpus, None);
        }
        let cut = (((n as f32) * (1.0 - test_fraction)).round() as usize).clamp(1, n - 1);
        match (first.select_frames(0..cut), first.select_frames(cut..n)) {
            (Ok(a), Ok(b)) => {
                let mut c = corpus.clone();
                c[0] = Arc::new(a);
                (c, Some(Arc::new(b)))
            }
            _ => (corpus, None),
        }
    }

    /// Rows of the search result in display order (sorting and the spread re-rank).
    pub fn display_rows(&self) -> Vec<usize> {
        let Some(s) = &self.search else { return Vec::new() };
        let mut idx: Vec<usize> = (0..s.rows.len()).collect();
        if self.ui.spread_rerank {
            // the paper: the top sets by error, re-ranked by spread (largest first)
            idx = s.by_spread.clone();
        }
        let key = |i: usize| match self.ui.sort {
            SortKey::Rank => i as f64,
            SortKey::Mean => s.rows[i].mean_mm,
            SortKey::Sigma => s.rows[i].sigma_mm,
            SortKey::Spread => s.rows[i].spread_mm,
        };
        if self.ui.sort != SortKey::Rank || self.ui.sort_descending {
            idx.sort_by(|&a, &b| key(a).total_cmp(&key(b)));
            if self.ui.sort_descending {
                idx.reverse();
            }
        }
        idx
    }

    /// The markers highlighted on the 3D hand: the custom picks, else the selected row's set.
    pub fn highlighted(&self) -> Vec<String> {
        if !self.custom.picks.is_empty() {
            return self.custom.picks.clone();
        }
        match (&self.search, self.selected_row) {
            (Some(s), Some(i)) => s.rows.get(i).map(|r| r.markers.clone()).unwrap_or_default(),
            _ => Vec::new(),
        }
    }

    /// Frames in the timeline.
    pub fn n_frames(&self) -> usize {
        self.truth().map_or(0, |t| t.n_frames())
    }

    /// Advances playback by the clock's time since the last UI frame: at the content's rate
    /// (times the speed) however long a frame takes, skipping the frames a slow UI cannot
    /// show. Called once per UI frame.
    pub fn tick(&mut self) {
        if !self.timeline.playing {
            self.timeline.last_tick_s = None;
            self.timeline.shown_s.clear();
            return;
        }
        let now = (self.clock)();
        if self.timeline.last_tick_s.is_some_and(|t| now <= t) {
            // a second pass of one frame (egui may discard and rerun one): nothing to add
            return;
        }
        let dt = self.timeline.last_tick_s.map_or(0.0, |t| (now - t).min(MAX_STEP_S));
        self.timeline.last_tick_s = Some(now);
        let shown = &mut self.timeline.shown_s;
        shown.push_back(now);
        while shown.len() > 2 && now - shown[0] > RATE_WINDOW_S {
            shown.pop_front();
        }
        self.advance(dt);
    }

    /// The rate playback runs at: the content's times the speed, Hz.
    pub fn playback_rate_hz(&self) -> f64 {
        self.truth().map_or(120.0, |t| t.rate_hz) * self.ui.speed as f64
    }

    /// UI frames shown per second while playing, over the last second (`None` before two).
    pub fn achieved_fps(&self) -> Option<f64> {
        let s = &self.timeline.shown_s;
        let span = s.back()? - s.front()?;
        (s.len() >= 2 && span > 0.0).then(|| (s.len() - 1) as f64 / span)
    }

    /// "playing 120 Hz · showing 43 fps" while the UI shows fewer frames than the content has
    /// (playback skips the rest and stays in real time); `None` otherwise.
    pub fn playback_note(&self) -> Option<String> {
        if !self.timeline.playing {
            return None;
        }
        let (rate, fps) = (self.playback_rate_hz(), self.achieved_fps()?);
        (fps < rate * 0.95).then(|| format!("playing {rate:.0} Hz · showing {fps:.0} fps"))
    }

    /// Advances playback by `dt` seconds of wall time.
    pub fn advance(&mut self, dt: f64) {
        let n = self.n_frames();
        if !self.timeline.playing || n == 0 {
            return;
        }
        let rate = self.truth().map_or(120.0, |t| t.rate_hz);
        self.timeline.carry += dt * rate * self.ui.speed as f64;
        let steps = self.timeline.carry.floor();
        self.timeline.carry -= steps;
        let next = self.timeline.frame + steps as usize;
        if next >= n {
            if self.ui.looping {
                self.timeline.frame = next % n;
            } else {
                self.timeline.frame = n - 1;
                self.timeline.playing = false;
            }
        } else {
            self.timeline.frame = next;
        }
    }

    /// Applies one command.
    pub fn apply(&mut self, cmd: Command) {
        match cmd {
            Command::Browse(req) => {
                self.browser = Some(FileBrowser::new(req, self.dialog_start(req), None));
            }
            Command::Dialog(req) => {
                let pick = self.file_dialog.clone();
                self.jobs.start(JobKind::Dialog, "file dialog", move |_| Ok(Outcome::Chosen(req, pick(req))));
            }
            Command::OpenFiles(paths) => self.open_files(paths),
            Command::OpenDemo => {
                self.jobs.start(JobKind::Demo, "demo", |_| engine::demo(1).map(Outcome::Demo));
            }
            Command::SetRole { marker, role } => {
                if let Some(r) = self.data.roles.iter_mut().find(|(n, _)| *n == marker) {
                    r.1 = role;
                    self.data.preset = Some("explicit".into());
                    self.invalidate_db();
                }
            }
            Command::SetSide(side) => self.show_hand(side),
            Command::RemoveTake(index) => self.remove_take(index),
            Command::SetTestTake(index) => {
                if let Some(t) = self.data.test.take() {
                    self.data.corpus.push(t);
                }
                if let Some(i) = index.filter(|&i| i < self.data.corpus.len()) {
                    self.data.test = Some(self.data.corpus.remove(i));
                }
                self.invalidate_db();
                self.invalidate_other_hands();
            }
            Command::BuildDb => self.build_db(),
            Command::CancelDb => self.jobs.cancel(JobKind::Db),
            Command::SaveDb(path) => match self.db.clone() {
                Some(db) => {
                    let read = self.read_files();
                    self.jobs.start(JobKind::Save, "save database", move |_| {
                        engine::save_db(&db, &path, &read).map(|_| Outcome::Saved(path))
                    })
                }
                None => self.error(JobKind::Save, "save database: no database built yet"),
            },
            Command::LoadDb(path) => {
                let side = self.ui.side;
                self.jobs.start(JobKind::Db, "load database", move |_| {
                    engine::load_db(&path, side).map(Outcome::Db)
                });
            }
            Command::RunSearch => self.run_search(),
            Command::CancelSearch => self.jobs.cancel(JobKind::Search),
            Command::RunSweep => self.run_sweep(),
            Command::CancelSweep => self.jobs.cancel(JobKind::Sweep),
            Command::UseSweepCell { p, m } => self.use_sweep_cell(p, m),
            Command::SelectRow(i) => {
                self.selected_row = Some(i);
                self.custom = Custom::default();
                self.jobs.discard(JobKind::Custom);
                if let Some(set) = self.search.as_ref().and_then(|s| s.rows.get(i)).map(|r| r.markers.clone())
                {
                    self.start_recon(set, false);
                }
            }
            Command::TogglePick(name) => {
                if let Some(k) = self.custom.picks.iter().position(|n| *n == name) {
                    self.custom.picks.remove(k);
                } else if self.data.candidates().contains(&name) {
                    self.custom.picks.push(name);
                }
                self.custom.result = None;
                if self.custom.picks.is_empty() {
                    self.jobs.discard(JobKind::Custom);
                    // the row's reconstruction is shown again
                    self.start_fit();
                } else {
                    let picks = self.custom.picks.clone();
                    self.start_recon(picks, true);
                }
            }
            Command::ClearPicks => {
                self.custom = Custom::default();
                self.jobs.discard(JobKind::Custom);
                self.start_fit();
            }
            Command::TogglePlay => {
                self.timeline.playing = !self.timeline.playing && self.n_frames() > 0;
            }
            Command::Step(d) => {
                let n = self.n_frames() as i64;
                if n > 0 {
                    self.timeline.playing = false;
                    let f = self.timeline.frame as i64 + d;
                    self.timeline.frame =
                        if self.ui.looping { f.rem_euclid(n) } else { f.clamp(0, n - 1) } as usize;
                }
            }
            Command::Seek(f) => {
                self.timeline.frame = f.min(self.n_frames().saturating_sub(1));
            }
            Command::FrameCamera => {
                self.ui.follow_hand = true;
                self.frame_camera();
                self.frame_character_camera(false);
            }
            Command::ResetCamera => {
                crate::app::camera::reset_orientation(&mut self.ui.camera);
                self.ui.follow_hand = true;
                self.frame_camera();
                self.frame_character_camera(true);
            }
            Command::ForgetRecent(p) => self.ui.recent.retain(|r| *r != p),
            Command::Export { kind, path } => self.export(kind, path),
            Command::Edit(c) => self.apply_edit(c),
            Command::Undo => self.undo(),
            Command::Redo => self.redo(),
            Command::DismissMessage(i) => {
                if i < self.messages.len() {
                    self.messages.remove(i);
                }
            }
        }
    }

    /// Takes a heat map cell's p and m as the selected ones and says what is left to do.
    fn use_sweep_cell(&mut self, p: usize, m: usize) {
        self.ui.p = p.clamp(10, 2000);
        self.ui.m = m.clamp(*crate::app::state::M_RANGE.start(), *crate::app::state::M_RANGE.end());
        let next = match self.db.as_ref().map(|d| d.info.p) {
            Some(b) if b == self.ui.p => "Run search to rank its sets",
            _ => "Build database, then Run search",
        };
        self.info(format!("p = {}, m = {} taken from the heat map: {next}", self.ui.p, self.ui.m));
    }

    pub(crate) fn invalidate_db(&mut self) {
        self.db = None;
        self.jobs.discard(JobKind::Db);
        self.search = None;
        self.search_stale = false;
        self.jobs.discard(JobKind::Search);
        self.selected_row = None;
        self.recon = None;
        self.jobs.discard(JobKind::Recon);
        self.custom = Custom::default();
        self.jobs.discard(JobKind::Custom);
        self.start_fit();
    }

    fn open_files(&mut self, paths: Vec<PathBuf>) {
        if paths.is_empty() {
            return;
        }
        self.jobs.start(JobKind::Open, "open files", move |w| {
            let n = paths.len();
            let mut out = Vec::new();
            for (i, p) in paths.into_iter().enumerate() {
                w.check()?;
                let r = engine::open_file(&p);
                out.push((p, r));
                w.report((i + 1) as f32 / n as f32);
            }
            Ok(Outcome::Opened(out))
        });
    }

    fn build_db(&mut self) {
        let (corpus, _) = self.split();
        if corpus.is_empty() {
            self.error(JobKind::Db, "build database: open corpus takes first");
            return;
        }
        let mut data = self.data.clone();
        // the job sees the corpus after the split
        data.corpus = corpus
            .into_iter()
            .enumerate()
            .map(|(i, t)| LoadedTake { name: format!("corpus {i}"), take: t })
            .collect();
        let (side, p) = (self.ui.side, self.ui.p);
        // the search table and the views stay as they are until the new database arrives
        // (`on_db`): a cancelled or failed build leaves every earlier result intact
        self.jobs.start(JobKind::Db, "build database", move |w| {
            engine::build_db(&data, side, p, w).map(Outcome::Db)
        });
    }

    fn run_search(&mut self) {
        let (Some(db), Some(test)) = (self.db.clone(), self.truth()) else {
            self.error(
                JobKind::Search,
                "marker search: build or load a pose database and open a test take first",
            );
            return;
        };
        let m = self.ui.m;
        self.jobs.start(JobKind::Search, "marker search", move |w| {
            engine::search(&db, &test, m, w).map(Outcome::Search)
        });
    }

    pub(crate) fn start_recon(&mut self, set: Vec<String>, custom: bool) {
        let (Some(db), Some(test)) = (self.db.clone(), self.truth()) else { return };
        let (method, keep, scale) = (self.ui.method, self.ui.keep_captured, self.ui.scale_hand);
        let f = move |w: Work<'_>| {
            engine::reconstruct(&db, &test, &set, method, keep, scale, w).map(Outcome::Recon)
        };
        if custom {
            self.jobs.start(JobKind::Custom, "evaluate picked set", f);
        } else {
            self.jobs.start(JobKind::Recon, "reconstruct", f);
        }
    }

    fn run_sweep(&mut self) {
        let Some(test) = self.truth() else {
            self.error(JobKind::Sweep, "p × m sweep: open a test take first");
            return;
        };
        let (corpus, _) = self.split();
        let mut data = self.data.clone();
        data.corpus = corpus
            .into_iter()
            .enumerate()
            .map(|(i, t)| LoadedTake { name: format!("corpus {i}"), take: t })
            .collect();
        let cells = self.sweep.clone();
        cells.lock().unwrap_or_else(|e| e.into_inner()).clear();
        let side = self.ui.side;
        let ms: Vec<usize> = (1..=data.candidates().len().min(8)).collect();
        self.jobs.start(JobKind::Sweep, "p × m sweep", move |w| {
            let t0 = std::time::Instant::now();
            engine::sweep(&data, side, &test, &P_PRESETS, &ms, &cells, w)
                .map(|_| Outcome::Swept(t0.elapsed()))
        });
    }

    /// Every file the session read (takes, character, loaded database): no save or export may
    /// write over one of them.
    fn read_files(&self) -> Vec<PathBuf> {
        let mut v = self.data.files();
        v.extend(self.db.as_ref().and_then(|d| d.source.clone()));
        v.extend(self.other_hands.iter().filter_map(|h| h.db.as_ref().and_then(|d| d.source.clone())));
        v
    }

    /// Exports every hand's result into one file ([`Session::export_hands`]): the markers of
    /// both hands in one TRC/C3D, or one animation on the character that moves both.
    fn export(&mut self, kind: ExportKind, path: PathBuf) {
        let (hands, missing) = self.export_hands();
        if hands.is_empty() {
            self.error(JobKind::Export, "export: select a marker set first (nothing is reconstructed yet)");
            return;
        }
        let read = self.read_files();
        // a hand the takes hold but that has no result yet is said, not silently left out
        let note: String =
            missing.iter().map(|s| format!("; the {s} hand is not in it (nothing reconstructed)")).collect();
        let lead = match hands.as_slice() {
            [a, b] => format!("the {} and {} hands in one file: ", a.side, b.side),
            _ => String::new(),
        };
        let said = move |v: String| format!("{lead}{v}{note}");
        match kind {
            ExportKind::MarkersTrc | ExportKind::MarkersC3d => {
                let c3d = kind == ExportKind::MarkersC3d;
                self.jobs.start(JobKind::Export, "export markers", move |_| {
                    let take = engine::join_hands(&hands)?;
                    engine::export_markers(&take, &path, c3d, &read).map(|v| Outcome::Exported(path, said(v)))
                });
            }
            ExportKind::CharacterGlb => {
                let Some(ch) = self.data.character.clone() else {
                    self.error(JobKind::Export, "export: open a character (glTF/GLB) first");
                    return;
                };
                if let Some(h) = hands.iter().find(|h| h.db.is_none()) {
                    let side = h.side;
                    self.error(
                        JobKind::Export,
                        format!("export: build or load the {side} hand's pose database first"),
                    );
                    return;
                }
                let offset_s = self.export_time_offset_s;
                self.jobs.start(JobKind::Export, "export character", move |w| {
                    let take = engine::join_hands(&hands)?;
                    let layouts = hands
                        .iter()
                        .filter_map(|h| h.db.as_ref().map(|db| engine::fit_layout(db, h.side)))
                        .collect::<Result<Vec<_>, _>>()?;
                    engine::export_character(&ch, &take, &layouts, &path, &read, offset_s, w)
                        .map(|v| Outcome::Exported(path, said(v)))
                });
            }
        }
    }

    /// The markers of the hand in use and of the other hand, per marker of the ground truth
    /// ([`crate::app::camera::hand_markers`]).
    pub fn hand_markers(&self, truth: &Take) -> (Vec<bool>, Vec<bool>) {
        crate::app::camera::hand_markers(truth, &self.data.roles, self.ui.side)
    }

    /// Points the shared camera at the hand in use at the current ground-truth frame (the
    /// other hand and markers off the hand left out).
    pub fn frame_camera(&mut self) {
        let Some(t) = self.truth() else { return };
        let f = self.timeline.frame.min(t.n_frames().saturating_sub(1));
        let (in_use, _) = self.hand_markers(&t);
        if let Some((c, r)) = crate::app::camera::marker_bounds(&t, f, &in_use)
            .or_else(|| crate::render::scene::frame_bounds(&t, f))
            .or_else(|| crate::render::scene::bounds(&t))
        {
            crate::app::camera::frame(&mut self.ui.camera, c, r);
        }
    }

    /// Points the character camera at its hand's mesh (not the bone's origin); `reset` also
    /// turns it to look from the front and from outside the body, as does a view from the
    /// body's side (where the torso or a thigh would hide the hand).
    pub fn frame_character_camera(&mut self, reset: bool) {
        let Some(m) = self.character.clone() else { return };
        let world = m.world(self.fingers.as_deref(), self.timeline.frame);
        let Some((c, r)) = m.hand_bounds(&world, self.ui.side) else { return };
        let body = m.body_center(&world);
        let cam = &mut self.character_camera;
        if reset || crate::app::camera::looks_from_the_body(cam, c, body) {
            cam.yaw = crate::app::camera::outside_yaw(c, body);
        }
        if reset {
            cam.pitch = 0.25;
        }
        crate::app::camera::frame(cam, c, r);
    }

    /// The default export file: `<take><suffix>` beside the test take (its folder and stem),
    /// in the working folder for the demo.
    pub fn default_export_path(&self, kind: ExportKind) -> PathBuf {
        let source = self.data.test.as_ref().or(self.data.corpus.first()).and_then(|t| t.take.source.clone());
        let (dir, stem) = match &source {
            Some(p) => (
                p.parent().map(std::path::Path::to_path_buf).unwrap_or_default(),
                p.file_stem().map_or("take".into(), |s| s.to_string_lossy().into_owned()),
            ),
            None => (std::env::current_dir().unwrap_or_default(), "demo".to_string()),
        };
        dir.join(format!("{stem}{}", kind.default_suffix()))
    }

    /// Where the in-app browser starts for `req`: the default export file, or the take's folder.
    fn dialog_start(&self, req: crate::app::commands::DialogRequest) -> PathBuf {
        use crate::app::commands::DialogRequest;
        let glb = self.default_export_path(ExportKind::CharacterGlb);
        let dir = glb.parent().map(std::path::Path::to_path_buf).unwrap_or_default();
        match req {
            DialogRequest::Export(kind) => self.default_export_path(kind),
            DialogRequest::SaveDb => dir.join("hand.posedb"),
            DialogRequest::OpenFiles | DialogRequest::LoadDb => dir,
        }
    }

    /// What the export path field exports when empty: the character when one is open, else
    /// the markers.
    pub fn default_export_kind(&self) -> ExportKind {
        if self.data.character.is_some() { ExportKind::CharacterGlb } else { ExportKind::MarkersTrc }
    }

    /// The export path field's path (the default when it is empty) and what it exports, from
    /// its extension.
    pub fn export_target(&self) -> Result<(ExportKind, PathBuf), String> {
        let p = if self.export_path.trim().is_empty() {
            self.default_export_path(self.default_export_kind())
        } else {
            PathBuf::from(self.export_path.trim())
        };
        match ExportKind::for_path(&p) {
            Some(k) => Ok((k, p)),
            None => Err(format!("export: {} does not end in .glb, .trc or .c3d", crate::names::path(&p))),
        }
    }

    /// Replaces the data (opened files, the demo, or a test's fixture) and resets the results.
    pub fn set_data(&mut self, data: Data) {
        self.invalidate_db();
        self.drop_other_hands();
        self.data = data;
        self.load_character();
        self.timeline = Timeline::default();
        // edits are frames of the test take they were made on
        self.editing = Default::default();
        self.sweep.lock().unwrap_or_else(|e| e.into_inner()).clear();
        self.frame_camera();
    }

    /// Fits the character's fingers to the shown reconstruction (custom set first).
    pub(crate) fn start_fit(&mut self) {
        let shown = self.custom.result.clone().or_else(|| self.recon.clone());
        // the character view never names a set other than the one shown (issue 24: after an
        // undo it kept the picked set's fit while the marker views showed the row's)
        if self.fingers.as_ref().is_some_and(|f| shown.as_ref().is_none_or(|r| r.set != f.set)) {
            self.fingers = None;
        }
        let (Some(ch), Some(db)) = (self.data.character.clone(), self.db.clone()) else { return };
        let Some(r) = shown else {
            self.jobs.discard(JobKind::Fit);
            return;
        };
        let side = self.ui.side;
        self.jobs.start(JobKind::Fit, "fit fingers", move |w| {
            let layout = engine::fit_layout(&db, side)?;
            character::fit_fingers(&ch, &r, &layout, w).map(Outcome::Fingers)
        });
    }

    /// Takes the finished jobs' results and applies them (chaining the next stage where it
    /// follows).
    pub fn poll_jobs(&mut self) {
        for kind in JobKind::ALL {
            if let Some(r) = self.jobs.poll(kind) {
                self.on_result(kind, r);
            }
        }
        self.poll_other_hands(false);
    }

    /// Waits for every job, file dialogs included (tests answer them through
    /// [`Session::file_dialog`]), and applies its result, until none is left (tests).
    pub fn wait_for_jobs(&mut self) {
        for _ in 0..64 {
            if self.jobs.is_empty() && !self.other_hands_busy() {
                return;
            }
            for kind in JobKind::ALL {
                if let Some(r) = self.jobs.wait(kind) {
                    self.on_result(kind, r);
                }
            }
            self.poll_other_hands(true);
        }
    }

    /// Applies the result of a finished job of `kind`: the one handler of each stage's result.
    pub(crate) fn on_result(&mut self, kind: JobKind, r: Result<Outcome, EngineError>) {
        let out = match r {
            Ok(out) => {
                self.succeeded(kind);
                out
            }
            Err(e) => {
                // a failed step ends the first run's demo → build → search → select chain
                if matches!(kind, JobKind::Demo | JobKind::Db | JobKind::Search) {
                    self.auto_chain = false;
                }
                return self.fail(kind, e);
            }
        };
        match out {
            Outcome::Chosen(req, Err(e)) => {
                // say why, and answer the request in the app instead
                self.info(format!("{}: {e}; choose the file in the in-app browser", req.what()));
                self.browser = Some(FileBrowser::new(req, self.dialog_start(req), Some(e.to_string())));
            }
            Outcome::Chosen(req, Ok(paths)) => match paths.and_then(|p| req.command(p)) {
                Some(c) => self.apply(c),
                // rfd answers None both when the user cancels and when no dialog could open
                None => self.info(format!(
                    "{}: no file chosen (cancelled, or the system file dialog could not open)",
                    req.what()
                )),
            },
            Outcome::Demo(d) => self.on_demo(d),
            Outcome::Opened(files) => self.on_open(files),
            Outcome::Character(m) => self.on_character(m),
            Outcome::Db(db) => self.on_db(db),
            Outcome::Saved(p) => self.info(format!("database saved to {}", p.display())),
            Outcome::Search(s) => self.on_search(s),
            Outcome::Recon(rec) => self.on_recon(rec, kind == JobKind::Custom),
            Outcome::Fingers(a) => self.on_fingers(a),
            // the cells are already in `self.sweep`
            Outcome::Swept(t) => self.info(format!("p × m sweep finished in {:.1} s", t.as_secs_f64())),
            Outcome::Exported(p, verdict) => {
                let size = std::fs::metadata(&p)
                    .map_or_else(|e| format!("size unknown: {e}"), |m| fmt_size(m.len()));
                self.info(format!("exported {} ({size}): {verdict}", p.display()));
                self.exports.push((p, verdict));
            }
        }
    }

    /// A fit of a set no longer shown is dropped (its refit is already running).
    fn on_fingers(&mut self, a: character::FingerAnimation) {
        let shown = self.custom.result.as_ref().or(self.recon.as_ref());
        if shown.is_some_and(|r| r.set == a.set) {
            self.fingers = Some(Arc::new(a));
        }
    }

    fn on_character(&mut self, m: character::CharacterModel) {
        self.character = Some(Arc::new(m));
        self.frame_character_camera(true);
        self.start_fit();
    }

    fn on_recon(&mut self, rec: Reconstruction, custom: bool) {
        if custom {
            // a result for picks that have changed since is stale
            if rec.set != self.custom.picks {
                return;
            }
            self.custom.result = Some(rec);
        } else {
            self.recon = Some(rec);
        }
        if self.editing.edits.is_empty() {
            self.start_fit();
        } else {
            // the edits are the test take's: they apply again to the new result
            self.reapply_edits();
        }
        // a preview shown is of the result before this one
        self.update_preview();
    }

    fn on_demo(&mut self, mut d: Data) {
        self.ui.side = d.assign_roles(self.ui.side);
        self.set_data(d);
        self.info("opened the built-in demo");
        if self.auto_chain {
            self.ui.p = self.ui.p.min(100);
            self.build_db();
        }
    }

    fn on_open(&mut self, files: OpenedFiles) {
        self.on_opened(files);
    }

    fn on_db(&mut self, db: PoseDatabase) {
        self.info(format!("pose database: p = {} poses from {} frames", db.info.p, db.info.corpus_frames));
        self.db = Some(Arc::new(db));
        // results of the previous database no longer match it: the ranked table stays, marked
        // stale, while the same search runs again on the new one; the reconstructions and the
        // character's fit are dropped (a title naming the old fit would be stale) and come
        // back with the new search's best row or the picked set
        let searched = self.search.is_some();
        self.search_stale = searched;
        self.jobs.discard(JobKind::Search);
        self.selected_row = None;
        self.recon = None;
        self.jobs.discard(JobKind::Recon);
        self.custom.result = None;
        // nothing of the new database is shown yet: neither is a fit of the old one
        self.start_fit();
        if !self.custom.picks.is_empty() {
            let picks = self.custom.picks.clone();
            self.start_recon(picks, true);
        }
        if self.auto_chain || searched {
            self.run_search();
        }
    }

    fn on_search(&mut self, s: SearchResult) {
        let first = (!s.rows.is_empty()).then_some(0);
        self.search = Some(s);
        self.search_stale = false;
        self.search_serial += 1;
        self.selected_row = None;
        self.auto_chain = false;
        // a picked set whose markers are all still candidates stays the shown result (selecting
        // the best row would drop it); otherwise the best row is shown
        let candidates = self.data.candidates();
        let picks = &self.custom.picks;
        if !picks.is_empty() && picks.iter().all(|p| candidates.contains(p)) {
            return;
        }
        if let Some(i) = first {
            self.apply(Command::SelectRow(i));
        }
    }

    /// Roles of the data's markers (for the table).
    pub fn role_of(&self, marker: &str) -> Role {
        self.data.roles.iter().find(|(n, _)| n == marker).map_or(Role::Ignored, |r| r.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_job_kind_has_its_own_slot() {
        // the table indexes its slots by `kind as usize`
        for (i, &k) in JobKind::ALL.iter().enumerate() {
            assert_eq!(k as usize, i, "{k:?}");
        }
    }
}
