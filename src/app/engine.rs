//! The app's one doorway to the domain layers (demo, io, layout, method, rig): plain functions
//! that jobs run on worker threads. No algorithm lives here; each function calls the library
//! and converts its result into the small types the panels show. A library stage that is not
//! merged into this build yet answers [`EngineError::Unavailable`] (shown in the UI), never a
//! made-up result.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::app::commands::Role;
use crate::layout::{HandLayout, Place, Side};
use crate::take::Take;
use crate::work::Work;

/// Errors the app shows (one line each).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    #[error("{stage} is not available in this build yet")]
    Unavailable { stage: &'static str },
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
    /// The hand layout the roles describe: the first three alignment markers and every
    /// candidate; `None` until there are three alignment markers and one candidate.
    pub fn layout(&self, side: Side) -> Option<HandLayout> {
        let align: Vec<String> =
            self.roles.iter().filter(|(_, r)| *r == Role::Alignment).map(|(n, _)| n.clone()).collect();
        let candidates: Vec<String> =
            self.roles.iter().filter(|(_, r)| *r == Role::Candidate).map(|(n, _)| n.clone()).collect();
        if align.len() < 3 || candidates.is_empty() {
            return None;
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

    /// Assigns roles from the recognised layout for `side` (all candidates otherwise ignored).
    pub fn assign_roles(&mut self, side: Side) {
        let Some(first) = self.corpus.first().or(self.test.as_ref()) else {
            self.roles.clear();
            return;
        };
        let markers = first.take.markers.clone();
        let layouts = crate::layout::detect(&markers);
        let layout = layouts.iter().find(|l| l.side == side).or(layouts.first());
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
        } else {
            self.places.clear();
            self.preset = None;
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

/// Opens one file: a glTF/GLB character by extension, anything else through the importers.
pub fn open_file(path: &Path) -> Result<Opened, EngineError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext == "glb" || ext == "gltf" {
        let bytes = std::fs::read(path)
            .map_err(|e| EngineError::Failed(format!("cannot read {}: {e}", path.display())))?;
        return Ok(Opened::Character(CharacterFile {
            name: file_name(path),
            path: Some(path.to_path_buf()),
            bytes: Arc::new(bytes),
        }));
    }
    guarded("io::load", || {
        let (_, take) = crate::io::load(path).map_err(|e| EngineError::Failed(e.to_string()))?;
        Ok(Opened::Take(LoadedTake { name: file_name(path), take: Arc::new(take) }))
    })
}

/// The built-in demo as app data.
pub fn demo(_seed: u64) -> Result<Data, EngineError> {
    Err(EngineError::Unavailable { stage: "the built-in demo (demo::generate)" })
}

/// A pose database as the panels see it.
#[derive(Debug, Clone)]
pub struct PoseDbInfo {
    pub p: usize,
    /// k-means inertia, mm².
    pub inertia_mm2: f64,
    pub corpus_frames: usize,
    pub markers: Vec<String>,
}

/// A built or loaded pose database.
#[derive(Debug, Clone)]
pub struct PoseDatabase {
    pub info: PoseDbInfo,
}

/// Builds a pose database of `p` poses from the corpus takes.
pub fn build_db(data: &Data, side: Side, p: usize, work: Work<'_>) -> Result<PoseDatabase, EngineError> {
    let _layout = data.layout(side).ok_or_else(|| {
        EngineError::Failed("the marker roles need 3 alignment markers and at least one candidate".into())
    })?;
    let _ = (p, work);
    Err(EngineError::Unavailable { stage: "method::posedb" })
}

/// Saves a database file.
pub fn save_db(_db: &PoseDatabase, _path: &Path) -> Result<(), EngineError> {
    Err(EngineError::Unavailable { stage: "method::posedb (save)" })
}

/// Loads a database file.
pub fn load_db(_path: &Path) -> Result<PoseDatabase, EngineError> {
    Err(EngineError::Unavailable { stage: "method::posedb (load)" })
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
    pub rows: Vec<RankedSet>,
}

/// Ranks every marker subset of size `m` against the test take.
pub fn search(db: &PoseDatabase, test: &Take, m: usize, work: Work<'_>) -> Result<SearchResult, EngineError> {
    let _ = (db, test, m, work);
    Err(EngineError::Unavailable { stage: "method::search" })
}

/// A reconstruction of the test take from one marker set, with its errors.
#[derive(Debug, Clone)]
pub struct Reconstruction {
    pub set: Vec<String>,
    /// Synthesized full-resolution markers (the candidates), world mm, test-take frames.
    pub synth: Arc<Take>,
    /// Mean error over markers per frame, mm (NaN where the frame could not be evaluated).
    pub per_frame_mm: Vec<f64>,
    /// Mean error over frames per candidate marker, mm, in `synth.markers` order.
    pub per_marker_mm: Vec<f64>,
    pub mean_mm: f64,
    pub sigma_mm: f64,
}

/// Reconstructs the test take from `set` and evaluates it against the full markers.
pub fn reconstruct(
    db: &PoseDatabase,
    test: &Take,
    side: Side,
    data: &Data,
    set: &[String],
    work: Work<'_>,
) -> Result<Reconstruction, EngineError> {
    let _ = (db, test, side, data, set, work);
    Err(EngineError::Unavailable { stage: "method::reconstruct" })
}

/// One cell of the p × m heat map: best mean error, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepCell {
    pub p: usize,
    pub m: usize,
    pub best_mean_mm: f64,
}

/// Writes the synthesized markers (TRC or C3D by `kind`).
pub fn export_markers(r: &Reconstruction, path: &Path, c3d: bool) -> Result<String, EngineError> {
    let _ = (r, path, c3d);
    Err(EngineError::Unavailable { stage: if c3d { "io::c3d (write)" } else { "io::text (TRC write)" } })
}

/// Fits the character's fingers to the synthesized markers and writes a GLB.
pub fn export_character(
    character: &CharacterFile,
    r: &Reconstruction,
    path: &Path,
    work: Work<'_>,
) -> Result<String, EngineError> {
    let _ = (character, r, path, work);
    Err(EngineError::Unavailable { stage: "rig::fit / rig::export" })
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
    fn opening_a_missing_character_is_an_error_naming_the_file() {
        let e = open_file(Path::new("/nonexistent/hand.glb")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/hand.glb"), "{e}");
    }
}
