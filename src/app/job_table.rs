//! The app's background jobs: one table with at most one job per stage ([`JobKind`]), each
//! giving back an [`Outcome`]; the session applies every outcome through one handler.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::app::character;
use crate::app::commands::DialogRequest;
use crate::app::engine::{self, Data, EngineError, Opened, PoseDatabase, Reconstruction, SearchResult};
use crate::jobs::{Job, Wake};
use crate::work::Work;

/// What an open-files job gives back: each path with what it turned out to be, or why not.
pub type OpenedFiles = Vec<(PathBuf, Result<Opened, EngineError>)>;

/// Wakes the UI: a job's progress, or its result being ready (see [`crate::app::repaint_delay`]).
pub type Repaint = Arc<dyn Fn(Wake) + Send + Sync>;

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

/// The stage a background job belongs to; the table runs at most one job per kind.
///
/// The order is the order in which one poll applies results: upstream stages first, so a
/// result that resets later stages (new data, a new database) drops their stale jobs before
/// their results could be applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JobKind {
    /// A file dialog waiting on the user.
    Dialog,
    Demo,
    Open,
    /// Preparing the character for drawing.
    Character,
    /// Building or loading the pose database.
    Db,
    Save,
    Search,
    /// Reconstructing the selected row's set.
    Recon,
    /// Evaluating the custom (picked) set.
    Custom,
    /// Fitting the character's fingers to the shown reconstruction.
    Fit,
    Sweep,
    Export,
}

impl JobKind {
    /// Every kind, in the order results are applied (`ALL[k as usize] == k`).
    pub const ALL: [JobKind; 12] = [
        JobKind::Dialog,
        JobKind::Demo,
        JobKind::Open,
        JobKind::Character,
        JobKind::Db,
        JobKind::Save,
        JobKind::Search,
        JobKind::Recon,
        JobKind::Custom,
        JobKind::Fit,
        JobKind::Sweep,
        JobKind::Export,
    ];

    /// The kinds whose jobs belong to one hand's work ([`crate::app::hands`]): parked with that
    /// hand while the other is shown, their results applied to it.
    pub const PER_HAND: [JobKind; 5] =
        [JobKind::Db, JobKind::Search, JobKind::Recon, JobKind::Custom, JobKind::Fit];

    /// What the messages call the stage.
    pub fn what(self) -> &'static str {
        match self {
            JobKind::Dialog => "file dialog",
            JobKind::Demo => "demo",
            JobKind::Open => "open",
            JobKind::Character => "character",
            JobKind::Db => "pose database",
            JobKind::Save => "save database",
            JobKind::Search => "marker search",
            JobKind::Recon => "reconstruct",
            JobKind::Custom => "evaluate picked set",
            JobKind::Fit => "fit fingers",
            JobKind::Sweep => "p × m sweep",
            JobKind::Export => "export",
        }
    }
}

/// What a finished job gives back, one variant per kind of result.
pub enum Outcome {
    /// A file dialog's answer to its request.
    Chosen(DialogRequest, crate::app::dialog::DialogAnswer),
    Demo(Data),
    Opened(OpenedFiles),
    Character(character::CharacterModel),
    Db(PoseDatabase),
    /// The database was saved to this path.
    Saved(PathBuf),
    Search(SearchResult),
    /// A reconstruction, of the selected row's set ([`JobKind::Recon`]) or of the picked set
    /// ([`JobKind::Custom`]).
    Recon(Reconstruction),
    Fingers(character::FingerAnimation),
    /// The sweep filled [`Session::sweep`](crate::app::session::Session::sweep) as it went;
    /// how long it took.
    Swept(Duration),
    /// The exported path and the verdict from reading it back.
    Exported(PathBuf, String),
}

struct Running {
    job: Job<Result<Outcome, EngineError>>,
    started: Instant,
}

/// A job taken out of the table while its hand is not shown ([`Jobs::park`]): it keeps
/// running, and its result is polled for and applied to that hand.
pub struct Parked {
    kind: JobKind,
    running: Running,
}

impl Parked {
    pub fn kind(&self) -> JobKind {
        self.kind
    }

    /// The result once, when it is ready (`None` while it runs).
    pub fn poll(&mut self) -> Option<Result<Outcome, EngineError>> {
        self.running.job.poll()
    }

    /// Blocks until the job is done (tests).
    pub fn wait(self) -> Result<Outcome, EngineError> {
        self.running.job.wait()
    }
}

/// The background jobs, at most one per [`JobKind`]. Starting a kind replaces its running job;
/// a replaced or discarded job is dropped, which cancels it, and its result is never applied.
pub struct Jobs {
    slots: [Option<Running>; JobKind::ALL.len()],
    repaint: Repaint,
    /// `HANDOVER_JOB_TIMES` is set: each applied result prints its job's wall time, from the
    /// start to the frame that takes the result (how the app's timings in docs/benchmarks.md
    /// are read from a real window).
    print_times: bool,
}

impl Jobs {
    /// No jobs; each job's progress reports call `repaint`.
    pub fn new(repaint: Repaint) -> Jobs {
        let print_times = std::env::var_os("HANDOVER_JOB_TIMES").is_some();
        Jobs { slots: std::array::from_fn(|_| None), repaint, print_times }
    }

    /// Starts `f` on a worker as the job of `kind`, replacing (and so cancelling) a running one.
    pub fn start(
        &mut self,
        kind: JobKind,
        name: &'static str,
        f: impl FnOnce(Work<'_>) -> Result<Outcome, EngineError> + Send + 'static,
    ) {
        let r = self.repaint.clone();
        let print_times = self.print_times;
        let job = Job::spawn(
            name,
            move |wake| r(wake),
            move |w| {
                lower_priority();
                let t = Instant::now();
                let out = engine::guarded(name, || f(w));
                if print_times {
                    eprintln!("job {name}: ran {:.3} s on its worker", t.elapsed().as_secs_f64());
                }
                out
            },
        );
        self.slots[kind as usize] = Some(Running { job, started: Instant::now() });
    }

    pub fn running(&self, kind: JobKind) -> bool {
        self.slots[kind as usize].is_some()
    }

    /// Fraction done of the job of `kind`, 0 when none runs.
    pub fn progress(&self, kind: JobKind) -> f32 {
        self.slots[kind as usize].as_ref().map_or(0.0, |r| r.job.progress())
    }

    /// How long the job of `kind` has been running.
    pub fn elapsed(&self, kind: JobKind) -> Option<Duration> {
        self.slots[kind as usize].as_ref().map(|r| r.started.elapsed())
    }

    /// Asks the job of `kind` to stop; its result (usually "cancelled") is still applied.
    pub fn cancel(&self, kind: JobKind) {
        if let Some(r) = &self.slots[kind as usize] {
            r.job.cancel();
        }
    }

    /// Drops the job of `kind`, cancelling it; its result is never applied.
    pub fn discard(&mut self, kind: JobKind) {
        self.slots[kind as usize] = None;
    }

    /// Whether a job is computing. A file dialog is left out: it waits on the user, with no
    /// progress to redraw for.
    pub fn any_running(&self) -> bool {
        JobKind::ALL.iter().any(|&k| k != JobKind::Dialog && self.running(k))
    }

    pub fn is_empty(&self) -> bool {
        self.slots.iter().all(Option::is_none)
    }

    /// Takes the job of `kind` out of the table, still running ([`Parked`]).
    pub fn park(&mut self, kind: JobKind) -> Option<Parked> {
        self.slots[kind as usize].take().map(|running| Parked { kind, running })
    }

    /// Puts a parked job back in the table, replacing (and so cancelling) one of its kind.
    pub fn unpark(&mut self, p: Parked) {
        self.slots[p.kind as usize] = Some(p.running);
    }

    /// The result of the job of `kind` once, when it is ready.
    pub fn poll(&mut self, kind: JobKind) -> Option<Result<Outcome, EngineError>> {
        let slot = &mut self.slots[kind as usize];
        let out = slot.as_mut()?.job.poll();
        if out.is_some()
            && let Some(r) = slot.take()
            && self.print_times
        {
            eprintln!("job {}: {:.3} s", kind.what(), r.started.elapsed().as_secs_f64());
        }
        out
    }

    /// Blocks until the job of `kind` (if any) is done.
    pub fn wait(&mut self, kind: JobKind) -> Option<Result<Outcome, EngineError>> {
        self.slots[kind as usize].take().map(|r| r.job.wait())
    }
}
