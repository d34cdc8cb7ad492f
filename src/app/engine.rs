//! The app's one doorway to the library: plain functions that jobs run on worker threads. No
//! algorithm and no pipeline step lives here: each function calls the orchestration layer
//! ([`crate::ops`], the same functions the command line calls) and converts its result into
//! the small types the panels show.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::app::commands::Role;
use crate::layout::{HandLayout, Place, Side};
use crate::method::Method;
use crate::method::posedb::{PoseDb, SourceFile};
use crate::ops::character::ExportJob;
use crate::ops::corpus::Corpus;
use crate::ops::database::DbOptions;
use crate::ops::reconstruct::MethodChoice;
use crate::ops::{self, OpsError};
use crate::take::Take;
use crate::work::Work;

/// Errors the app shows (one line each).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    #[error("cancelled")]
    Cancelled,
    #[error("{0}")]
    Failed(String),
    #[error("internal error in {stage}: {message}")]
    Panicked { stage: &'static str, message: String },
}

impl From<crate::work::Cancelled> for EngineError {
    fn from(_: crate::work::Cancelled) -> Self {
        EngineError::Cancelled
    }
}

impl From<OpsError> for EngineError {
    fn from(e: OpsError) -> Self {
        if e.is_cancelled() { EngineError::Cancelled } else { EngineError::Failed(e.to_string()) }
    }
}

impl EngineError {
    /// A library error that is not a cancellation, as the one line the UI shows.
    pub fn failed(e: impl std::fmt::Display) -> EngineError {
        EngineError::Failed(e.to_string())
    }
}

/// A capture take the app holds, with where it came from.
#[derive(Debug, Clone)]
pub struct LoadedTake {
    pub name: String,
    pub take: Arc<Take>,
}

/// A character file (glTF/GLB).
#[derive(Debug, Clone)]
pub struct CharacterFile {
    pub name: String,
    pub path: Option<PathBuf>,
    pub bytes: Arc<Vec<u8>>,
}

/// What one opened file turned out to be.
#[derive(Debug, Clone)]
pub enum Opened {
    Take(LoadedTake),
    Character(CharacterFile),
}

/// The loaded data: corpus takes, the test take, the character, the hand layout.
#[derive(Debug, Clone, Default)]
pub struct Data {
    pub corpus: Vec<LoadedTake>,
    pub test: Option<LoadedTake>,
    pub character: Option<CharacterFile>,
    /// Per marker of the first corpus take: its role (editable in the marker table).
    pub roles: Vec<(String, Role)>,
    /// Where markers sit on the hand (from the recognised layout), for bones and the rig.
    pub places: Vec<(String, Place)>,
    pub preset: Option<String>,
    /// Set when this is the built-in demo.
    pub demo: bool,
}

impl Data {
    /// The files the data was read from (corpus and test takes, the character): what no
    /// export may write over.
    pub fn files(&self) -> Vec<PathBuf> {
        let takes = self.corpus.iter().chain(&self.test).filter_map(|t| t.take.source.clone());
        takes.chain(self.character.as_ref().and_then(|c| c.path.clone())).collect()
    }

    /// The hand layout the roles describe: while they are the recognised layout's, that layout
    /// itself (its alignment order and candidate order, as `handover build-db --hand` finds it,
    /// so the app's database is the command line's); else the first three alignment markers
    /// and every candidate. `None` until there are three alignment markers and one candidate.
    pub fn layout(&self, side: Side) -> Option<HandLayout> {
        let align: Vec<String> =
            self.roles.iter().filter(|(_, r)| *r == Role::Alignment).map(|(n, _)| n.clone()).collect();
        let candidates: Vec<String> =
            self.roles.iter().filter(|(_, r)| *r == Role::Candidate).map(|(n, _)| n.clone()).collect();
        if align.len() < 3 || candidates.is_empty() {
            return None;
        }
        let same = |a: &[String], b: &[String]| a.len() == b.len() && a.iter().all(|x| b.contains(x));
        if let Some(l) = self.recognised_layout(side).filter(|l| l.side == side)
            && same(&l.align, &align)
            && same(&l.candidates, &candidates)
        {
            return Some(l);
        }
        Some(HandLayout {
            side,
            preset: self.preset.clone().unwrap_or_else(|| "explicit".into()),
            align: [align[0].clone(), align[1].clone(), align[2].clone()],
            candidates,
            places: self.places.clone(),
        })
    }

    /// The take the 3D views and the search use as ground truth.
    pub fn test_take(&self) -> Option<&LoadedTake> {
        self.test.as_ref()
    }

    /// Names of the candidate markers.
    pub fn candidates(&self) -> Vec<String> {
        self.roles.iter().filter(|(_, r)| *r == Role::Candidate).map(|(n, _)| n.clone()).collect()
    }

    /// The layout recognised in the first take's names for `side` (a ManipNet take whose file
    /// spells out no side is of the hand asked for), else the hand the markers have when they
    /// hold only the other one; `None` when no preset matches.
    fn recognised_layout(&self, side: Side) -> Option<HandLayout> {
        let first = self.corpus.first().or(self.test.as_ref())?;
        let layouts = ops::corpus::named_layouts(&first.take);
        if crate::app::takes::either_hand(&first.take, &layouts) {
            return Some(layouts[0].clone().with_side(side));
        }
        layouts.iter().find(|l| l.side == side).or(layouts.first()).cloned()
    }

    /// Assigns roles from the recognised layout for `side`, or the hand the markers have when
    /// they hold only the other one; returns the side used. Without a recognised layout every
    /// marker is a candidate (pick three alignment markers in the table).
    pub fn assign_roles(&mut self, side: Side) -> Side {
        let Some(first) = self.corpus.first().or(self.test.as_ref()) else {
            self.roles.clear();
            return side;
        };
        let markers = first.take.markers.clone();
        let layout = self.recognised_layout(side);
        let layout = layout.as_ref();
        self.roles = markers
            .iter()
            .map(|m| {
                let role = match layout {
                    Some(l) if l.align.contains(m) => Role::Alignment,
                    Some(l) if l.candidates.contains(m) => Role::Candidate,
                    Some(_) => Role::Ignored,
                    None => Role::Candidate,
                };
                (m.clone(), role)
            })
            .collect();
        if let Some(l) = layout {
            self.places = l.places.clone();
            self.preset = Some(l.preset.clone());
            l.side
        } else {
            self.places.clear();
            self.preset = None;
            side
        }
    }
}

/// Runs `f`, turning a panic inside a library call into an error the UI can show.
pub fn guarded<T>(stage: &'static str, f: impl FnOnce() -> Result<T, EngineError>) -> Result<T, EngineError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let message = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "panic".into());
            Err(EngineError::Panicked { stage, message })
        }
    }
}

fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string())
}

/// Opens one file: a glTF/GLB character by extension (read as the character view reads it, so a
/// broken one is an error here), anything else through the importers.
pub fn open_file(path: &Path) -> Result<Opened, EngineError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext == "glb" || ext == "gltf" {
        let bytes =
            crate::rig::character::read_character(path).map_err(|e| EngineError::Failed(e.to_string()))?;
        let file =
            CharacterFile { name: file_name(path), path: Some(path.to_path_buf()), bytes: Arc::new(bytes) };
        // a file that only opens like a glTF must not replace the character already loaded:
        // it is read as the view reads it before it counts as opened
        guarded("character", || crate::app::character::character_model(&file).map(|_| ()))?;
        return Ok(Opened::Character(file));
    }
    guarded("io::load", || {
        let (_, take) = crate::io::load(path).map_err(|e| EngineError::Failed(e.to_string()))?;
        Ok(Opened::Take(LoadedTake { name: file_name(path), take: Arc::new(take) }))
    })
}

/// The built-in demo as app data: corpus and test takes of the procedural hand, and the
/// skinned mannequin as the character.
pub fn demo(seed: u64) -> Result<Data, EngineError> {
    let d = crate::demo::generate(seed);
    Ok(Data {
        corpus: vec![LoadedTake { name: format!("demo corpus (seed {seed})"), take: Arc::new(d.corpus) }],
        test: Some(LoadedTake { name: "demo test".into(), take: Arc::new(d.test) }),
        character: Some(CharacterFile {
            name: crate::demo::CHARACTER_FILE.into(),
            path: None,
            bytes: Arc::new(d.character_glb),
        }),
        demo: true,
        ..Default::default()
    })
}

/// A pose database as the panels see it.
#[derive(Debug, Clone)]
pub struct PoseDbInfo {
    pub p: usize,
    /// k-means inertia, mm².
    pub inertia_mm2: f64,
    pub corpus_frames: usize,
    pub markers: Vec<String>,
    pub converged: bool,
}

/// A built or loaded pose database.
#[derive(Debug, Clone)]
pub struct PoseDatabase {
    pub info: PoseDbInfo,
    pub db: Arc<PoseDb>,
    /// The file it was loaded from (`None`: built in the app).
    pub source: Option<PathBuf>,
}

impl PoseDatabase {
    fn new(db: PoseDb) -> PoseDatabase {
        let h = &db.header;
        let info = PoseDbInfo {
            p: db.p(),
            inertia_mm2: h.inertia_mm2,
            corpus_frames: h.corpus_frames,
            markers: db.markers().to_vec(),
            converged: h.converged,
        };
        PoseDatabase { info, db: Arc::new(db), source: None }
    }
}

/// Identifies a take for the database header: its file and the file's SHA-256, as `build-db`
/// records it; an in-memory take (the demo, a split's part) by its name and a hash of its
/// samples.
fn source_of(t: &LoadedTake) -> SourceFile {
    use sha2::Digest;
    if let Some(file) = t.take.source.as_deref().and_then(|p| SourceFile::hash(p, 0).ok()) {
        return file;
    }
    let mut h = sha2::Sha256::new();
    for (p, ok) in t.take.positions_mm().iter().zip(t.take.present_mask()) {
        for c in p {
            h.update(c.to_le_bytes());
        }
        h.update([*ok as u8]);
    }
    let path = t.take.source.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| t.name.clone());
    SourceFile { path, sha256: h.finalize().iter().map(|b| format!("{b:02x}")).collect(), frames_used: 0 }
}

/// Builds a pose database of `p` poses from the corpus takes (aligned with the roles' layout).
pub fn build_db(data: &Data, side: Side, p: usize, work: Work<'_>) -> Result<PoseDatabase, EngineError> {
    let corpus = corpus(data, side)?;
    Ok(PoseDatabase::new(ops::database::build_db(&corpus, &DbOptions::new(p), work)?))
}

/// What the corpus under the roles' layout serves, before any build: each kept candidate's
/// coverage and the notes on the markers left out (below the coverage threshold, lacking in a
/// file, coincident with another), as a build would report them.
pub fn corpus_coverage(
    data: &Data,
    side: Side,
) -> Result<(Vec<crate::method::coverage::MarkerCoverage>, Vec<String>), EngineError> {
    let c = corpus(data, side)?;
    Ok((c.coverage, c.notes.iter().map(ToString::to_string).collect()))
}

/// The corpus takes aligned with the roles' layout.
fn corpus(data: &Data, side: Side) -> Result<Corpus, EngineError> {
    let layout = data.layout(side).ok_or_else(|| {
        EngineError::Failed("the marker roles need 3 alignment markers and at least one candidate".into())
    })?;
    let takes: Vec<(&Take, SourceFile)> = data.corpus.iter().map(|t| (&*t.take, source_of(t))).collect();
    Ok(Corpus::from_takes(layout, &takes)?)
}

/// Saves a database file, never over one of the files the app read (`read`).
pub fn save_db(db: &PoseDatabase, path: &Path, read: &[PathBuf]) -> Result<(), EngineError> {
    crate::io::refuse_outputs(&[path], read).map_err(EngineError::failed)?;
    db.db.save(path).map_err(EngineError::failed)
}

/// Loads a database file for the hand `side`: one that holds the other hand
/// ([`ops::corpus::db_hand`]) is refused, so each hand keeps its own database.
pub fn load_db(path: &Path, side: Side) -> Result<PoseDatabase, EngineError> {
    let db = PoseDb::load(path).map_err(EngineError::failed)?;
    if let Some(held) = ops::corpus::db_hand(&db).filter(|h| *h != side) {
        return Err(EngineError::Failed(format!(
            "the database holds the {held} hand and the {side} hand is shown (select {held:?} to load it \
             there): {}",
            crate::names::path(path)
        )));
    }
    Ok(PoseDatabase { source: Some(path.to_path_buf()), ..PoseDatabase::new(db) })
}

/// One ranked marker set.
#[derive(Debug, Clone, PartialEq)]
pub struct RankedSet {
    pub markers: Vec<String>,
    /// Mean over test frames of the per-marker reconstruction error, mm.
    pub mean_mm: f64,
    /// Standard deviation of that error over frames, mm.
    pub sigma_mm: f64,
    /// Mean pairwise distance between the set's markers on the hand, mm.
    pub spread_mm: f64,
}

/// The ranked sets of one size.
#[derive(Debug, Clone)]
pub struct SearchResult {
    pub m: usize,
    pub p: usize,
    /// Every set, lowest mean error first.
    pub rows: Vec<RankedSet>,
    /// Indices into `rows` of the best sets by error re-ranked by spread, largest first.
    pub by_spread: Vec<usize>,
    /// How many sets were ranked (`rows` holds the best of them).
    pub ranked: u128,
    pub frames_used: usize,
    pub frames_skipped: usize,
}

/// Ranks every marker subset of size `m` against the test take.
pub fn search(db: &PoseDatabase, test: &Take, m: usize, work: Work<'_>) -> Result<SearchResult, EngineError> {
    use crate::method::search as s;
    // the GPU where a hardware one is found and the search is big enough to gain from it, as
    // the command line's `--device auto` (the same ranking as the CPU walk)
    let plan = ops::search::plan(&db.db, test, &[m])?;
    let (auto, min) = (ops::search::Device::Auto, ops::search::AUTO_GPU_MIN_WORK);
    let scorer = ops::search::engine_for(auto, plan.estimate.work, min)?.scorer;
    let r = plan.search(&s::SearchOptions { scorer, ..s::SearchOptions::new(m) }, work)?;
    let row = |x: &s::SubsetScore| RankedSet {
        markers: x.names.clone(),
        mean_mm: x.mean_mm,
        sigma_mm: x.std_mm,
        spread_mm: x.spread_mm,
    };
    let rows: Vec<RankedSet> = r.ranking.iter().map(row).collect();
    let by_spread =
        r.by_spread.iter().filter_map(|b| rows.iter().position(|x| x.markers == b.names)).collect();
    Ok(SearchResult {
        m,
        p: db.info.p,
        rows,
        by_spread,
        ranked: r.subsets,
        frames_used: r.frames_used,
        frames_skipped: r.frames_skipped,
    })
}

/// A reconstruction of the test take from one marker set, with its errors.
#[derive(Debug, Clone)]
pub struct Reconstruction {
    pub set: Vec<String>,
    /// Synthesized full-resolution markers (alignment copied, candidates), world mm.
    pub synth: Arc<Take>,
    /// Mean error over markers per frame, mm (NaN where the frame could not be compared).
    pub per_frame_mm: Vec<f64>,
    /// Mean error over frames per candidate marker, mm.
    pub per_marker_mm: Vec<(String, f64)>,
    pub mean_mm: f64,
    pub sigma_mm: f64,
    /// The reconstruction before the edits (what edits apply to); `None` for a fixture.
    pub base: Option<Arc<crate::method::reconstruct::Reconstruction>>,
    /// [`Reconstruction::per_frame_mm`] before the edits.
    pub per_frame_unedited_mm: Vec<f64>,
    /// Edits applied to [`Reconstruction::synth`].
    pub edits_applied: usize,
}

/// The error numbers of a reconstruction: per frame (NaN where not compared), per marker,
/// mean and σ.
fn error_numbers(
    e: Option<&crate::method::reconstruct::ErrorReport>,
    frames: usize,
) -> (Vec<f64>, Vec<(String, f64)>, f64, f64) {
    match e {
        Some(e) => (
            e.per_frame_mm.iter().map(|v| v.map_or(f64::NAN, f64::from)).collect(),
            e.per_marker_mm.clone(),
            e.mean_mm,
            e.std_mm,
        ),
        None => (vec![f64::NAN; frames], Vec::new(), f64::NAN, f64::NAN),
    }
}

/// `r` with `edits` applied to its unedited reconstruction ([`ops::reconstruct::apply_edits`]),
/// its errors against `test` recomputed; no edits give the unedited result back.
pub fn apply_edits(
    db: &PoseDatabase,
    test: &Take,
    r: &Reconstruction,
    edits: &crate::method::edits::Edits,
) -> Result<Reconstruction, EngineError> {
    let Some(base) = &r.base else { return Ok(r.clone()) };
    let out = if edits.is_empty() {
        base.as_ref().clone()
    } else {
        ops::reconstruct::apply_edits(&db.db, test, base, edits)?
    };
    let (per_frame_mm, per_marker_mm, mean_mm, sigma_mm) = error_numbers(out.error.as_ref(), test.n_frames());
    Ok(Reconstruction {
        synth: Arc::new(out.take),
        per_frame_mm,
        per_marker_mm,
        mean_mm,
        sigma_mm,
        edits_applied: edits.edits.len(),
        ..r.clone()
    })
}

/// Reads an edits sidecar for `test` with `db` ([`ops::reconstruct::load_edits`], as the CLI's
/// `--edits`): the poses of a version 1 sidecar are taken from `db`, with a note.
pub fn load_edits(
    db: &PoseDatabase,
    test: &Take,
    path: &Path,
) -> Result<ops::reconstruct::LoadedEdits, EngineError> {
    Ok(ops::reconstruct::load_edits(path, &db.db, test)?)
}

/// Reconstructs the test take from `set` and evaluates it against the full markers; with
/// `keep_captured` the new methods output the set markers as captured, with `scale_hand` they
/// scale the database hand to the capture's.
pub fn reconstruct(
    db: &PoseDatabase,
    test: &Take,
    set: &[String],
    method: Method,
    keep_captured: bool,
    scale_hand: bool,
    work: Work<'_>,
) -> Result<Reconstruction, EngineError> {
    // the paper's methods stay the paper's: the switches are shown off for them
    let choice = MethodChoice {
        keep_captured: keep_captured && !method.is_paper(),
        scale_hand: scale_hand && !method.is_paper(),
        ..MethodChoice::new(method)
    };
    let out = ops::reconstruct::reconstruct(&db.db, test, set, &choice, work)?;
    let (per_frame_mm, per_marker_mm, mean_mm, sigma_mm) = error_numbers(out.error.as_ref(), test.n_frames());
    Ok(Reconstruction {
        set: set.to_vec(),
        synth: Arc::new(out.take.clone()),
        per_frame_unedited_mm: per_frame_mm.clone(),
        per_frame_mm,
        per_marker_mm,
        mean_mm,
        sigma_mm,
        base: Some(Arc::new(out)),
        edits_applied: 0,
    })
}

pub use crate::ops::search::SweepCell;

/// The p × m heat map: a database per p from the corpus takes, every m searched on `test`;
/// each cell is pushed to `cells` as soon as it is known. Rows the corpus is too small for are
/// skipped and named in the error (the other rows still fill in).
pub fn sweep(
    data: &Data,
    side: Side,
    test: &Take,
    ps: &[usize],
    ms: &[usize],
    cells: &std::sync::Mutex<Vec<SweepCell>>,
    work: Work<'_>,
) -> Result<(), EngineError> {
    let corpus = corpus(data, side)?;
    let push = |c: SweepCell| cells.lock().unwrap_or_else(|e| e.into_inner()).push(c);
    let scorer = ops::search::engine(ops::search::Device::Auto)?.scorer;
    let r = ops::search::sweep(&corpus, test, ps, ms, &push, scorer, work)?;
    if r.skipped.is_empty() {
        return Ok(());
    }
    let rows: Vec<String> = r.skipped.iter().map(|(p, e)| format!("p = {p}: {e}")).collect();
    Err(EngineError::Failed(format!("rows skipped: {}", rows.join("; "))))
}

/// One hand's result in an export: its shown reconstruction and its database (`None`: a
/// fixture's, exportable as markers only).
#[derive(Debug, Clone)]
pub struct HandResult {
    pub side: Side,
    pub recon: Reconstruction,
    pub db: Option<Arc<PoseDatabase>>,
}

/// The hands' synthesized markers in one take, in the order given ([`Take::join`]): what one
/// export writes, so both hands go into one marker file and one animation.
pub fn join_hands(hands: &[HandResult]) -> Result<Arc<Take>, EngineError> {
    if let [one] = hands {
        return Ok(one.recon.synth.clone());
    }
    let parts: Vec<&Take> = hands.iter().map(|h| &*h.recon.synth).collect();
    let Some(first) = parts.first() else {
        return Err(EngineError::Failed("export: no hand has a result".into()));
    };
    let joined = ops::reconstruct::join_hands(&parts, first).map_err(|e| {
        let sides: Vec<String> = hands.iter().map(|h| h.side.to_string()).collect();
        EngineError::Failed(format!("cannot join the {} hands into one take: {e}", sides.join(" and ")))
    })?;
    Ok(Arc::new(joined))
}

/// Writes the synthesized markers of `take` (TRC or C3D by `c3d`), never over one of the files
/// the app read (`read`), reads the file back and reports.
pub fn export_markers(take: &Take, path: &Path, c3d: bool, read: &[PathBuf]) -> Result<String, EngineError> {
    crate::io::refuse_outputs(&[path], read).map_err(EngineError::failed)?;
    let written = if c3d { crate::io::c3d::write(take, path) } else { crate::io::trc::write(take, path) };
    written.map_err(EngineError::failed)?;
    let (_, back) =
        crate::io::load(path).map_err(|e| EngineError::Failed(format!("written but not readable: {e}")))?;
    if back.n_frames() != take.n_frames() || back.markers != take.markers {
        return Err(EngineError::Failed(format!(
            "written but read back as {} frames x {} markers (expected {} x {}): {}",
            back.n_frames(),
            back.n_markers(),
            take.n_frames(),
            take.n_markers(),
            crate::names::path(path)
        )));
    }
    Ok(format!("{} frames x {} markers, read back OK", back.n_frames(), back.n_markers()))
}

/// The layout the fit and the export of a reconstruction from `db` place its markers by: the
/// database's on `side`, prepared as `handover handover --hand` prepares it
/// ([`ops::character::fit_layout`]), never the roles' (which name markers the corpus left out).
pub fn fit_layout(db: &PoseDatabase, side: Side) -> Result<HandLayout, EngineError> {
    Ok(ops::character::fit_layout(&db.db, Some(side))?)
}

/// Fits the character's fingers to the synthesized markers of `take` (each hand placed by its
/// layout in `layouts`) and writes a glTF/GLB with one finger animation moving every hand
/// ([`ops::character::fit_and_export`]: the written file is read back and validated), never
/// over one of the files the app read (`read`); its keys at the capture's times plus
/// `time_offset_s` (0: the capture's first frame at 0 s).
pub fn export_character(
    character: &CharacterFile,
    take: &Take,
    layouts: &[HandLayout],
    path: &Path,
    read: &[PathBuf],
    time_offset_s: f64,
    work: Work<'_>,
) -> Result<String, EngineError> {
    // the exporter copies the input asset: an in-memory character (the demo) goes to a
    // temporary file beside the output first
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let tmp = dir.join(format!(".handover-character-{}.glb", std::process::id()));
    let input = character.path.clone().unwrap_or_else(|| tmp.clone());
    let job = ExportJob {
        read: read.to_vec(),
        time_offset_s: (time_offset_s != 0.0).then_some(time_offset_s),
        ..ExportJob::new(input, path.to_path_buf())
    };
    // before the in-memory character is written out: a refused export leaves nothing behind
    job.check_outputs()?;
    if character.path.is_none() {
        std::fs::write(&tmp, character.bytes.as_slice())
            .map_err(|e| EngineError::Failed(format!("cannot write {}: {e}", crate::names::path(&tmp))))?;
    }
    let result = ops::character::fit_and_export(take, layouts, &job, work);
    if character.path.is_none() {
        let _ = std::fs::remove_file(&tmp);
    }
    let (rep, _) = result?;
    let verdict = match &rep.validator {
        Some(v) => format!(
            "; glTF validator: {} errors, {} warnings",
            v.get("errors").and_then(|x| x.as_u64()).unwrap_or(0),
            v.get("warnings").and_then(|x| x.as_u64()).unwrap_or(0)
        ),
        None => format!("; glTF validator: {}", ops::character::validator_missing()),
    };
    let residual = match rep.hands.as_slice() {
        [one] => format!("{:.1} mm", one.residual_mm_mean),
        hands => {
            let each: Vec<String> =
                hands.iter().map(|h| format!("{:.1} mm {}", h.residual_mm_mean, h.side)).collect();
            each.join(", ")
        }
    };
    let warnings: String =
        rep.hands.iter().flat_map(|h| &h.alignment_warnings).map(|w| format!("; warning: {w}")).collect();
    let timing: String = rep.timing_lines().iter().map(|l| format!("; {l}")).collect();
    let e = &rep.export;
    Ok(format!(
        "animation {:?}: {} channels, {} keys, fit residual {residual}, re-loads OK{verdict}{warnings}{timing}",
        e.animation, e.channels, e.keys
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn take(names: &[&str]) -> LoadedTake {
        let frames = vec![names.iter().map(|_| Some(glam::Vec3::ONE)).collect()];
        let t = Take::from_mm(names.iter().map(|s| s.to_string()).collect(), 120.0, frames).unwrap();
        LoadedTake { name: "t".into(), take: Arc::new(t) }
    }

    #[test]
    fn layout_needs_three_alignment_markers_and_a_candidate() {
        let mut d = Data { corpus: vec![take(&["a", "b", "c", "d", "e"])], ..Default::default() };
        d.roles = vec![
            ("a".into(), Role::Alignment),
            ("b".into(), Role::Alignment),
            ("c".into(), Role::Candidate),
            ("d".into(), Role::Ignored),
            ("e".into(), Role::Candidate),
        ];
        assert!(d.layout(Side::Right).is_none());
        d.roles[3].1 = Role::Alignment;
        let l = d.layout(Side::Left).unwrap();
        assert_eq!(l.align, ["a".to_string(), "b".into(), "d".into()]);
        assert_eq!(l.candidates, vec!["c".to_string(), "e".into()]);
        assert_eq!(l.side, Side::Left);
        assert_eq!(d.candidates(), l.candidates);
    }

    #[test]
    fn a_panicking_library_call_becomes_an_error() {
        let r: Result<(), _> = guarded("stage x", || panic!("boom"));
        assert_eq!(r, Err(EngineError::Panicked { stage: "stage x", message: "boom".into() }));
    }

    #[test]
    #[cfg(unix)] // hard links and symlinks
    fn saves_and_exports_never_write_over_a_file_the_app_read() {
        let dir = tempfile::tempdir().unwrap();
        let d = crate::demo::generate(1);
        let test_path = dir.path().join("test.trc");
        crate::io::trc::write(&d.test.select_frames(0..30).unwrap(), &test_path).unwrap();
        let char_path = crate::demo::write_assets(&d, dir.path()).unwrap();
        let hard = dir.path().join("hard.trc");
        std::fs::hard_link(&test_path, &hard).unwrap();
        let soft = dir.path().join("soft.glb");
        std::os::unix::fs::symlink(&char_path, &soft).unwrap();
        let opened = |p: &Path| match open_file(p).unwrap() {
            Opened::Take(t) => t,
            Opened::Character(_) => panic!("a take"),
        };
        let Opened::Character(ch) = open_file(&char_path).unwrap() else { panic!("a character") };
        let mut data = Data {
            corpus: vec![LoadedTake {
                take: Arc::new(d.corpus.select_frames(0..300).unwrap()),
                name: "corpus".into(),
            }],
            test: Some(opened(&test_path)),
            character: Some(ch.clone()),
            ..Default::default()
        };
        let side = data.assign_roles(Side::Left);
        let layout = data.layout(side).unwrap();
        assert_eq!(data.files(), vec![test_path.clone(), char_path.clone()]);
        let db = build_db(&data, side, 8, Work::none()).unwrap();
        let db_path = dir.path().join("hand.hodb");
        save_db(&db, &db_path, &data.files()).unwrap();
        let loaded = load_db(&db_path, side).unwrap();
        assert_eq!(loaded.source.as_deref(), Some(db_path.as_path()));
        let mut read = data.files();
        read.push(db_path.clone());
        let test = data.test.as_ref().unwrap().take.clone();
        let r = Reconstruction {
            set: Vec::new(),
            synth: test,
            per_frame_mm: Vec::new(),
            per_marker_mm: Vec::new(),
            mean_mm: 0.0,
            sigma_mm: 0.0,
            base: None,
            per_frame_unedited_mm: Vec::new(),
            edits_applied: 0,
        };
        let before: Vec<Vec<u8>> =
            [&test_path, &char_path, &db_path].iter().map(|p| std::fs::read(p).unwrap()).collect();
        let names = |d: &Path| {
            let mut v: Vec<_> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name()).collect();
            v.sort();
            v
        };
        let listing = names(dir.path());
        let refused = |e: EngineError, input: &Path| {
            let e = e.to_string();
            assert!(e.starts_with("refusing to write ") && e.ends_with(&input.display().to_string()), "{e}");
        };
        refused(save_db(&loaded, &db_path, &read).unwrap_err(), &db_path);
        refused(save_db(&db, &hard, &read).unwrap_err(), &test_path);
        refused(export_markers(&r.synth, &test_path, false, &read).unwrap_err(), &test_path);
        refused(export_markers(&r.synth, &hard, false, &read).unwrap_err(), &test_path);
        let layouts = std::slice::from_ref(&layout);
        refused(
            export_character(&ch, &r.synth, layouts, &soft, &read, 0.0, Work::none()).unwrap_err(),
            &char_path,
        );
        // the in-memory demo character too, before its temporary copy is written
        let demo_ch = CharacterFile { path: None, ..ch };
        refused(
            export_character(&demo_ch, &r.synth, layouts, &char_path, &read, 0.0, Work::none()).unwrap_err(),
            &char_path,
        );
        let after: Vec<Vec<u8>> =
            [&test_path, &char_path, &db_path].iter().map(|p| std::fs::read(p).unwrap()).collect();
        assert!(before == after, "an input changed");
        assert_eq!(names(dir.path()), listing, "a file was added");
    }

    #[test]
    fn opening_a_missing_character_is_an_error_naming_the_file() {
        let e = open_file(Path::new("/nonexistent/hand.glb")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/hand.glb"), "{e}");
    }
}
