//! The app's working state that is not persisted: loaded data, computed results, background
//! jobs (one per stage; re-running a stage replaces its job, dropping it cancels), the timeline,
//! and the messages shown to the user. Commands from the panels are applied here.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::app::character;
use crate::app::commands::{Command, ExportKind, Role};
use crate::app::engine::{
    self, Data, EngineError, LoadedTake, Opened, PoseDatabase, Reconstruction, SearchResult, SweepCell,
};
use crate::app::state::{P_PRESETS, SortKey, Split, UiState};
use crate::jobs::Job;
use crate::take::Take;
use crate::work::Work;

/// What an open-files job gives back: each path with what it turned out to be, or why not.
pub type OpenedFiles = Vec<(PathBuf, Result<Opened, EngineError>)>;

/// Wakes the UI (the app passes `ctx.request_repaint`).
pub type Repaint = Arc<dyn Fn() + Send + Sync>;

/// Lowers the calling worker thread's scheduling priority (Linux: nice is per thread, and
/// threads it starts, such as rayon's pool on first use, inherit it), so the UI thread keeps
/// its share of the CPU while a job saturates every core.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: setpriority with PRIO_PROCESS and who = 0 changes only the calling thread's
    // nice value; it takes no pointers.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, 10);
    }
}

/// One stage's background job: at most one at a time.
pub struct Stage<T: Send + 'static> {
    job: Option<Job<Result<T, EngineError>>>,
    started: Option<Instant>,
}

impl<T: Send + 'static> Default for Stage<T> {
    fn default() -> Self {
        Stage { job: None, started: None }
    }
}

impl<T: Send + 'static> Stage<T> {
    /// Starts `f` on a worker, replacing (and so cancelling) a running job of this stage.
    pub fn start(
        &mut self,
        name: &'static str,
        repaint: &Repaint,
        f: impl FnOnce(Work<'_>) -> Result<T, EngineError> + Send + 'static,
    ) {
        let r = repaint.clone();
        self.job = Some(Job::spawn(
            name,
            move || r(),
            move |w| {
                lower_priority();
                engine::guarded(name, || f(w))
            },
        ));
        self.started = Some(Instant::now());
    }

    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    pub fn progress(&self) -> f32 {
        self.job.as_ref().map_or(0.0, |j| j.progress())
    }

    pub fn elapsed(&self) -> Option<Duration> {
        self.started.filter(|_| self.job.is_some()).map(|s| s.elapsed())
    }

    pub fn cancel(&mut self) {
        if let Some(j) = &self.job {
            j.cancel();
        }
    }

    /// The result once, when ready.
    pub fn poll(&mut self) -> Option<Result<T, EngineError>> {
        let out = self.job.as_mut()?.poll();
        if out.is_some() {
            self.job = None;
        }
        out
    }

    /// Blocks until the running job (if any) is done (tests).
    pub fn wait(&mut self) -> Option<Result<T, EngineError>> {
        self.job.take().map(|j| j.wait())
    }
}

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
}

/// The timeline over the test take.
#[derive(Debug, Clone, Default)]
pub struct Timeline {
    pub frame: usize,
    pub playing: bool,
    /// Fractional frames carried between UI frames while playing.
    carry: f64,
}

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
    pub selected_row: Option<usize>,
    /// Reconstruction of the selected set.
    pub recon: Option<Reconstruction>,
    pub custom: Custom,
    /// p × m heat map cells filled in so far.
    pub sweep: Arc<Mutex<Vec<SweepCell>>>,
    pub timeline: Timeline,
    pub messages: Vec<Message>,
    /// Last export verdicts (path, text).
    pub exports: Vec<(PathBuf, String)>,
    pub repaint: Repaint,
    /// Where the 3D views were drawn last frame (view id, rect in points), for tests and picking.
    pub view_rects: Vec<(u64, egui::Rect)>,
    /// Build, search and select automatically after the demo opens (first run).
    pub auto_chain: bool,
    pub open_job: Stage<OpenedFiles>,
    pub demo_job: Stage<Data>,
    pub db_job: Stage<PoseDatabase>,
    pub save_job: Stage<PathBuf>,
    pub search_job: Stage<SearchResult>,
    pub recon_job: Stage<Reconstruction>,
    pub custom_job: Stage<Reconstruction>,
    pub sweep_job: Stage<()>,
    pub export_job: Stage<(PathBuf, String)>,
    pub dialog_job: Stage<Option<Command>>,
    /// The character prepared for drawing, and its fitted fingers.
    pub character: Option<Arc<character::CharacterModel>>,
    pub fingers: Option<Arc<character::FingerAnimation>>,
    pub character_job: Stage<character::CharacterModel>,
    pub fit_job: Stage<character::FingerAnimation>,
    /// The character view's own camera (the character is in its own space).
    pub character_camera: crate::render::OrbitCamera,
}

impl Session {
    pub fn new(ui: UiState, repaint: Repaint) -> Session {
        Session {
            auto_chain: ui.auto_build_demo,
            ui,
            data: Data::default(),
            db: None,
            search: None,
            selected_row: None,
            recon: None,
            custom: Custom::default(),
            sweep: Arc::new(Mutex::new(Vec::new())),
            timeline: Timeline::default(),
            messages: Vec::new(),
            exports: Vec::new(),
            repaint,
            view_rects: Vec::new(),
            open_job: Stage::default(),
            demo_job: Stage::default(),
            db_job: Stage::default(),
            save_job: Stage::default(),
            search_job: Stage::default(),
            recon_job: Stage::default(),
            custom_job: Stage::default(),
            sweep_job: Stage::default(),
            export_job: Stage::default(),
            dialog_job: Stage::default(),
            character: None,
            fingers: None,
            character_job: Stage::default(),
            fit_job: Stage::default(),
            character_camera: crate::render::OrbitCamera { yaw: 0.3, pitch: 0.25, ..Default::default() },
        }
    }

    pub fn info(&mut self, text: impl Into<String>) {
        self.messages.push(Message { level: Level::Info, text: text.into() });
    }

    pub fn error(&mut self, text: impl Into<String>) {
        self.messages.push(Message { level: Level::Error, text: text.into() });
    }

    fn fail(&mut self, what: &str, e: EngineError) {
        if e == EngineError::Cancelled {
            self.info(format!("{what}: cancelled"));
        } else {
            self.error(format!("{what}: {e}"));
        }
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

    pub fn any_job_running(&self) -> bool {
        self.open_job.running()
            || self.demo_job.running()
            || self.db_job.running()
            || self.save_job.running()
            || self.search_job.running()
            || self.recon_job.running()
            || self.custom_job.running()
            || self.sweep_job.running()
            || self.export_job.running()
            || self.character_job.running()
            || self.fit_job.running()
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
            Command::OpenFiles(paths) => self.open_files(paths),
            Command::OpenDemo => {
                self.demo_job.start("demo", &self.repaint, |_| engine::demo(1));
            }
            Command::SetRole { marker, role } => {
                if let Some(r) = self.data.roles.iter_mut().find(|(n, _)| *n == marker) {
                    r.1 = role;
                    self.data.preset = Some("explicit".into());
                    self.invalidate_db();
                }
            }
            Command::SetSide(side) => {
                self.ui.side = self.data.assign_roles(side);
                self.invalidate_db();
            }
            Command::SetTestTake(index) => {
                if let Some(t) = self.data.test.take() {
                    self.data.corpus.push(t);
                }
                if let Some(i) = index.filter(|&i| i < self.data.corpus.len()) {
                    self.data.test = Some(self.data.corpus.remove(i));
                }
                self.invalidate_db();
            }
            Command::BuildDb => self.build_db(),
            Command::CancelDb => self.db_job.cancel(),
            Command::SaveDb(path) => match self.db.clone() {
                Some(db) => self.save_job.start("save database", &self.repaint, move |_| {
                    engine::save_db(&db, &path).map(|_| path)
                }),
                None => self.error("save database: no database built yet"),
            },
            Command::LoadDb(path) => {
                self.db_job.start("load database", &self.repaint, move |_| engine::load_db(&path));
            }
            Command::RunSearch => self.run_search(),
            Command::CancelSearch => self.search_job.cancel(),
            Command::RunSweep => self.run_sweep(),
            Command::CancelSweep => self.sweep_job.cancel(),
            Command::SelectRow(i) => {
                self.selected_row = Some(i);
                self.custom = Custom::default();
                self.custom_job = Stage::default();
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
                    self.custom_job = Stage::default();
                } else {
                    let picks = self.custom.picks.clone();
                    self.start_recon(picks, true);
                }
            }
            Command::ClearPicks => {
                self.custom = Custom::default();
                self.custom_job = Stage::default();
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
            Command::FrameCamera => self.frame_camera(),
            Command::Export { kind, path } => self.export(kind, path),
            Command::DismissMessage(i) => {
                if i < self.messages.len() {
                    self.messages.remove(i);
                }
            }
        }
    }

    fn invalidate_db(&mut self) {
        self.db = None;
        self.db_job = Stage::default();
        self.search = None;
        self.search_job = Stage::default();
        self.selected_row = None;
        self.recon = None;
        self.recon_job = Stage::default();
        self.custom = Custom::default();
        self.custom_job = Stage::default();
    }

    fn open_files(&mut self, paths: Vec<PathBuf>) {
        if paths.is_empty() {
            return;
        }
        self.open_job.start("open files", &self.repaint, move |w| {
            let n = paths.len();
            let mut out = Vec::new();
            for (i, p) in paths.into_iter().enumerate() {
                w.check()?;
                let r = engine::open_file(&p);
                out.push((p, r));
                w.report((i + 1) as f32 / n as f32);
            }
            Ok(out)
        });
    }

    fn build_db(&mut self) {
        let (corpus, _) = self.split();
        if corpus.is_empty() {
            self.error("build database: open corpus takes first");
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
        self.search = None;
        self.search_job = Stage::default();
        self.db_job.start("build database", &self.repaint, move |w| engine::build_db(&data, side, p, w));
    }

    fn run_search(&mut self) {
        let (Some(db), Some(test)) = (self.db.clone(), self.truth()) else {
            self.error("marker search: build or load a pose database and open a test take first");
            return;
        };
        let m = self.ui.m;
        self.search_job.start("marker search", &self.repaint, move |w| engine::search(&db, &test, m, w));
    }

    fn start_recon(&mut self, set: Vec<String>, custom: bool) {
        let (Some(db), Some(test)) = (self.db.clone(), self.truth()) else { return };
        let (method, keep, scale) = (self.ui.method, self.ui.keep_captured, self.ui.scale_hand);
        let f = move |w: Work<'_>| engine::reconstruct(&db, &test, &set, method, keep, scale, w);
        if custom {
            self.custom_job.start("evaluate picked set", &self.repaint, f);
        } else {
            self.recon_job.start("reconstruct", &self.repaint, f);
        }
    }

    fn run_sweep(&mut self) {
        let Some(test) = self.truth() else {
            self.error("p × m sweep: open a test take first");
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
        self.sweep_job.start("p × m sweep", &self.repaint, move |w| {
            let total = (P_PRESETS.len() * (ms.len() + 1)) as f32;
            let mut done = 0.0;
            let mut skipped = Vec::new();
            for p in P_PRESETS {
                w.check()?;
                // a corpus too small for this p skips its row, the other rows still fill in
                let db = match engine::build_db(&data, side, p, Work::new(w.cancel, &|_| {})) {
                    Ok(db) => db,
                    Err(EngineError::Cancelled) => return Err(EngineError::Cancelled),
                    Err(e) => {
                        skipped.push(format!("p = {p}: {e}"));
                        done += (ms.len() + 1) as f32;
                        w.report(done / total);
                        continue;
                    }
                };
                done += 1.0;
                w.report(done / total);
                for &m in &ms {
                    w.check()?;
                    let r = engine::search(&db, &test, m, Work::new(w.cancel, &|_| {}))?;
                    if let Some(best) = r.rows.first() {
                        cells.lock().unwrap_or_else(|e| e.into_inner()).push(SweepCell {
                            p,
                            m,
                            best_mean_mm: best.mean_mm,
                        });
                    }
                    done += 1.0;
                    w.report(done / total);
                }
            }
            if skipped.is_empty() {
                Ok(())
            } else {
                Err(EngineError::Failed(format!("rows skipped: {}", skipped.join("; "))))
            }
        });
    }

    fn export(&mut self, kind: ExportKind, path: PathBuf) {
        let Some(r) = self.custom.result.clone().or_else(|| self.recon.clone()) else {
            self.error("export: select a marker set first (nothing is reconstructed yet)");
            return;
        };
        match kind {
            ExportKind::MarkersTrc | ExportKind::MarkersC3d => {
                let c3d = kind == ExportKind::MarkersC3d;
                self.export_job.start("export markers", &self.repaint, move |_| {
                    engine::export_markers(&r, &path, c3d).map(|v| (path, v))
                });
            }
            ExportKind::CharacterGlb => {
                let Some(ch) = self.data.character.clone() else {
                    self.error("export: open a character (glTF/GLB) first");
                    return;
                };
                let Some(layout) = self.data.layout(self.ui.side) else {
                    self.error("export: the marker roles do not make a hand layout");
                    return;
                };
                self.export_job.start("export character", &self.repaint, move |w| {
                    engine::export_character(&ch, &r, &layout, &path, w).map(|v| (path, v))
                });
            }
        }
    }

    /// Points the shared camera at the current ground-truth frame.
    pub fn frame_camera(&mut self) {
        let Some(t) = self.truth() else { return };
        let f = self.timeline.frame.min(t.n_frames().saturating_sub(1));
        if let Some((c, r)) =
            crate::render::scene::frame_bounds(&t, f).or_else(|| crate::render::scene::bounds(&t))
        {
            self.ui.camera.frame(c, r);
        }
    }

    /// Replaces the data (opened files, the demo, or a test's fixture) and resets the results.
    pub fn set_data(&mut self, data: Data) {
        self.invalidate_db();
        self.data = data;
        self.character = None;
        self.fingers = None;
        self.fit_job = Stage::default();
        match self.data.character.clone() {
            Some(c) => {
                self.character_job.start("character", &self.repaint, move |_| character::character_model(&c))
            }
            None => self.character_job = Stage::default(),
        }
        self.timeline = Timeline::default();
        self.sweep.lock().unwrap_or_else(|e| e.into_inner()).clear();
        self.frame_camera();
    }

    /// Fits the character's fingers to the shown reconstruction (custom set first).
    fn start_fit(&mut self) {
        let (Some(ch), Some(layout)) = (self.data.character.clone(), self.data.layout(self.ui.side)) else {
            return;
        };
        let Some(r) = self.custom.result.clone().or_else(|| self.recon.clone()) else { return };
        self.fit_job
            .start("fit fingers", &self.repaint, move |w| character::fit_fingers(&ch, &r, &layout, w));
    }

    fn on_character(&mut self, r: Result<character::CharacterModel, EngineError>) {
        match r {
            Ok(m) => {
                let world = m.world(None, 0);
                if let Some(&(_, hand)) = m.hands.iter().find(|(s, _)| *s == self.ui.side).or(m.hands.first())
                {
                    let p = world[hand].w_axis.truncate() * 1000.0;
                    self.character_camera.frame(p, 140.0);
                }
                self.character = Some(Arc::new(m));
                self.start_fit();
            }
            Err(e) => self.fail("character", e),
        }
    }

    fn on_fit(&mut self, r: Result<character::FingerAnimation, EngineError>) {
        match r {
            Ok(a) => self.fingers = Some(Arc::new(a)),
            Err(e) => self.fail("fit fingers", e),
        }
    }

    fn on_recon(&mut self, r: Result<Reconstruction, EngineError>, custom: bool) {
        match r {
            Ok(rec) if custom && rec.set != self.custom.picks => {}
            Ok(rec) => {
                if custom {
                    self.custom.result = Some(rec);
                } else {
                    self.recon = Some(rec);
                }
                self.start_fit();
            }
            Err(e) => self.fail(if custom { "evaluate picked set" } else { "reconstruct" }, e),
        }
    }

    /// Takes finished results from the jobs and chains the next stage where it follows.
    pub fn poll_jobs(&mut self) {
        if let Some(r) = self.character_job.poll() {
            self.on_character(r);
        }
        if let Some(r) = self.fit_job.poll() {
            self.on_fit(r);
        }
        if let Some(Ok(Some(c))) = self.dialog_job.poll() {
            self.apply(c);
        }
        if let Some(r) = self.demo_job.poll() {
            self.on_demo(r);
        }
        if let Some(r) = self.open_job.poll() {
            self.on_open(r);
        }
        if let Some(r) = self.db_job.poll() {
            self.on_db(r);
        }
        if let Some(r) = self.save_job.poll() {
            match r {
                Ok(p) => self.info(format!("database saved to {}", p.display())),
                Err(e) => self.fail("save database", e),
            }
        }
        if let Some(r) = self.search_job.poll() {
            self.on_search(r);
        }
        if let Some(r) = self.recon_job.poll() {
            self.on_recon(r, false);
        }
        if let Some(r) = self.custom_job.poll() {
            self.on_recon(r, true);
        }
        if let Some(Err(e)) = self.sweep_job.poll() {
            self.fail("p × m sweep", e);
        }
        if let Some(r) = self.export_job.poll() {
            match r {
                Ok((p, verdict)) => {
                    self.info(format!("exported {}: {verdict}", p.display()));
                    self.exports.push((p, verdict));
                }
                Err(e) => self.fail("export", e),
            }
        }
    }

    /// Waits for every running job and applies its result, until none is left (tests).
    pub fn wait_for_jobs(&mut self) {
        for _ in 0..64 {
            if !self.any_job_running() {
                return;
            }
            macro_rules! settle {
                ($stage:ident, $on:expr) => {
                    if let Some(r) = self.$stage.wait() {
                        #[allow(clippy::redundant_closure_call)]
                        ($on)(self, r);
                    }
                };
            }
            settle!(demo_job, |s: &mut Session, r| s.on_demo(r));
            settle!(open_job, |s: &mut Session, r| s.on_open(r));
            settle!(db_job, |s: &mut Session, r| s.on_db(r));
            settle!(search_job, |s: &mut Session, r| s.on_search(r));
            settle!(character_job, |s: &mut Session, r| s.on_character(r));
            settle!(recon_job, |s: &mut Session, r| s.on_recon(r, false));
            settle!(custom_job, |s: &mut Session, r| s.on_recon(r, true));
            settle!(fit_job, |s: &mut Session, r| s.on_fit(r));
            settle!(sweep_job, |s: &mut Session, r: Result<(), EngineError>| if let Err(e) = r {
                s.fail("p × m sweep", e)
            });
            settle!(save_job, |s: &mut Session, r: Result<PathBuf, EngineError>| match r {
                Ok(p) => s.info(format!("database saved to {}", p.display())),
                Err(e) => s.fail("save database", e),
            });
            settle!(export_job, |s: &mut Session, r: Result<(PathBuf, String), EngineError>| match r {
                Ok((p, verdict)) => {
                    s.info(format!("exported {}: {verdict}", p.display()));
                    s.exports.push((p, verdict));
                }
                Err(e) => s.fail("export", e),
            });
        }
    }

    fn on_demo(&mut self, r: Result<Data, EngineError>) {
        match r {
            Ok(mut d) => {
                self.ui.side = d.assign_roles(self.ui.side);
                self.set_data(d);
                self.info("opened the built-in demo");
                if self.auto_chain {
                    self.ui.p = self.ui.p.min(100);
                    self.build_db();
                }
            }
            Err(e) => {
                self.auto_chain = false;
                self.fail("demo", e)
            }
        }
    }

    fn on_open(&mut self, r: Result<OpenedFiles, EngineError>) {
        let files = match r {
            Ok(f) => f,
            Err(e) => return self.fail("open", e),
        };
        let mut data = if self.data.demo { Data::default() } else { self.data.clone() };
        let mut added = false;
        for (path, r) in files {
            match r {
                Ok(Opened::Take(t)) => {
                    let corpus_markers = data.corpus.first().map(|c| c.take.markers.clone());
                    if data.corpus.is_empty() || data.test.is_some() || corpus_markers.is_none() {
                        data.corpus.push(t);
                    } else {
                        // the second take opened becomes the test take; more go to the corpus
                        data.test = Some(t);
                    }
                    added = true;
                }
                Ok(Opened::Character(c)) => {
                    data.character = Some(c);
                    added = true;
                }
                Err(e) => self.error(format!("cannot open {}: {e}", path.display())),
            }
        }
        if added {
            data.demo = false;
            self.ui.side = data.assign_roles(self.ui.side);
            self.auto_chain = false;
            self.set_data(data);
        }
    }

    fn on_db(&mut self, r: Result<PoseDatabase, EngineError>) {
        match r {
            Ok(db) => {
                self.info(format!(
                    "pose database: p = {} poses from {} frames",
                    db.info.p, db.info.corpus_frames
                ));
                self.db = Some(Arc::new(db));
                if self.auto_chain {
                    self.run_search();
                }
            }
            Err(e) => {
                self.auto_chain = false;
                self.fail("pose database", e)
            }
        }
    }

    fn on_search(&mut self, r: Result<SearchResult, EngineError>) {
        match r {
            Ok(s) => {
                let first = (!s.rows.is_empty()).then_some(0);
                self.search = Some(s);
                self.selected_row = None;
                self.auto_chain = false;
                if let Some(i) = first {
                    self.apply(Command::SelectRow(i));
                }
            }
            Err(e) => {
                self.auto_chain = false;
                self.fail("marker search", e)
            }
        }
    }

    /// Roles of the data's markers (for the table).
    pub fn role_of(&self, marker: &str) -> Role {
        self.data.roles.iter().find(|(n, _)| n == marker).map_or(Role::Ignored, |r| r.1)
    }
}
