//! The pose database (paper §2.2): k-means over the wrist-aligned frames of the corpus takes
//! (concatenated; frames missing a few candidates imputed, see [`super::gaps`]), p clusters,
//! each represented by the complete captured frame nearest its centre; saved to and loaded
//! from a versioned file.
//!
//! Clustering uses all M candidate markers: squared Euclidean distance on the `3M` vector, i.e.
//! standard k-means (see [`super::kmeans`] for how that relates to the paper's sum of Euclidean
//! distances). The representatives are real poses, never averages.
//!
//! # File format (version 2)
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `HOPOSEDB` |
//! | 4 | format version, u32 little-endian |
//! | 8 | header length `h`, u64 little-endian |
//! | `h` | header: UTF-8 JSON ([`PoseDbHeader`]: layout, marker names, units `mm`, source files with SHA-256, p, seed, inertia, iterations, payload SHA-256) |
//! | `p·M·12` | poses: `p × M × (x, y, z)` f32 little-endian, wrist frame, mm |
//! | 32 | SHA-256 of every byte before it (magic, version, header and poses) |
//!
//! Loading checks the magic, refuses other versions (version 1 had no checksum over its
//! header: rebuild it), checks the checksum, then the header ([`PoseDb::problems`], every
//! problem collected), the payload length, the payload hash and that every value is finite and
//! within [`MAX_POSE_MM`]. Saving makes the same checks first, so every file written reads
//! back, and writes through [`crate::io::write_atomic`].

use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::align::Aligned;
use super::gaps;
use super::kmeans::{self, KMeansError, KMeansOptions};
use crate::layout::HandLayout;
use crate::take::MAX_POS_MM;
use crate::work::{Cancelled, Work};

pub const MAGIC: &[u8; 8] = b"HOPOSEDB";
pub const FORMAT_VERSION: u32 = 2;
/// Bytes of the trailing SHA-256.
const CHECKSUM_BYTES: usize = 32;
/// The largest wrist-frame coordinate a pose may hold (mm). A take's positions are within
/// [`MAX_POS_MM`] of the origin, so a marker is within `2·sqrt(3)·MAX_POS_MM` of the wrist.
pub const MAX_POSE_MM: f32 = 4.0 * MAX_POS_MM;
/// The smallest corpus hand size (mm, `method::handsize`: the mean distance of the primary and
/// plane alignment markers to the origin) a database may record: a newborn's wrist is about
/// 25 mm across. Below it the capture was read in the wrong units, or the header was changed.
pub const MIN_HAND_MM: f32 = 10.0;
/// The largest corpus hand size (mm) a database may record: the longest hand measured is about
/// 320 mm from wrist to fingertip, and the alignment markers sit nearer the wrist than that.
pub const MAX_HAND_MM: f32 = 400.0;

/// A corpus file the database was built from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceFile {
    pub path: String,
    /// SHA-256 of the file's bytes, lowercase hex.
    pub sha256: String,
    /// Frames of this take that entered the clustering (aligned; complete or imputed).
    pub frames_used: usize,
}

impl SourceFile {
    /// Hashes the file at `path`.
    pub fn hash(path: &Path, frames_used: usize) -> Result<SourceFile, PoseDbError> {
        let bytes = crate::io::read_input(path, crate::io::input::CAPTURE)?;
        Ok(SourceFile { path: path.display().to_string(), sha256: hex(&Sha256::digest(&bytes)), frames_used })
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Where a pose came from: corpus take index and frame index in that take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PoseOrigin {
    pub take: u32,
    pub frame: u32,
}

/// Everything in the file except the pose payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseDbHeader {
    pub layout: HandLayout,
    /// The M candidate markers, the columns of every pose.
    pub markers: Vec<String>,
    pub units: String,
    pub rate_hz: f64,
    pub sources: Vec<SourceFile>,
    pub p: usize,
    pub seed: u64,
    /// k-means inertia: sum over corpus frames of squared distance to the centre (mm²).
    pub inertia_mm2: f64,
    pub iterations: usize,
    pub converged: bool,
    /// Aligned frames clustered (complete, and with gaps imputed: [`super::gaps`]).
    pub corpus_frames: usize,
    pub cluster_sizes: Vec<u32>,
    pub origins: Vec<PoseOrigin>,
    pub payload_sha256: String,
    /// The corpus hand's size (mm, `method::handsize`): what hand-size normalisation scales
    /// from. Set by whoever builds from the takes; absent when built without one.
    #[serde(default)]
    pub corpus_hand_mm: Option<f32>,
    /// The corpus takes (indices into `sources`) of the other hand, mirrored onto
    /// `layout.side` in the wrist frame (`build-db --mirror`); empty (and absent from the file)
    /// when none was.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mirrored: Vec<usize>,
}

/// The pose database: p captured poses of the M candidate markers in the wrist frame (mm).
#[derive(Debug, Clone)]
pub struct PoseDb {
    pub header: PoseDbHeader,
    /// `p × M` positions, pose-major.
    poses_mm: Vec<[f32; 3]>,
    /// The file it was read from, for the errors about it (`None` when built in memory).
    pub source: Option<PathBuf>,
}

/// Equal header and poses: where a database was read from is not part of what it holds (a
/// saved database reads back equal to the one in memory).
impl PartialEq for PoseDb {
    fn eq(&self, other: &PoseDb) -> bool {
        self.header == other.header && self.poses_mm == other.poses_mm
    }
}

/// One thing wrong with a database's header or poses (the checks of [`PoseDb::problems`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DbProblem {
    #[error("no markers")]
    NoMarkers,
    #[error("a marker has an empty name (column {index})")]
    EmptyMarkerName { index: usize },
    #[error("marker {name:?} appears {count} times")]
    DuplicateMarker { name: String, count: usize },
    #[error("units {units:?}, expected mm")]
    Units { units: String },
    #[error("frame rate {rate_hz} Hz is not a positive number")]
    BadRate { rate_hz: f64 },
    #[error("corpus hand size {hand_mm} mm is not a positive number")]
    BadHandSize { hand_mm: f32 },
    #[error("corpus hand size {hand_mm} mm is not a human hand's ({min_mm} to {max_mm} mm)")]
    HandSizeRange { hand_mm: f32, min_mm: f32, max_mm: f32 },
    #[error("alignment marker {name:?} is named {count} times")]
    RepeatedAlign { name: String, count: usize },
    #[error("the layout names candidate {name:?} {count} times")]
    RepeatedCandidate { name: String, count: usize },
    #[error("alignment marker {name:?} is also a candidate (a pose column)")]
    AlignIsCandidate { name: String },
    #[error("pose column {name:?} is not one of the layout's candidates")]
    NotACandidate { name: String },
    #[error("the layout's candidate {name:?} has no pose column")]
    CandidateWithoutColumn { name: String },
    #[error("pose {pose} comes from take {take}, but the database lists {sources} source files")]
    BadOrigin { pose: usize, take: u32, sources: usize },
    #[error("the source files used {got} frames, the corpus {corpus_frames}")]
    SourceFrames { got: u64, corpus_frames: usize },
    #[error("the database is empty (p = 0)")]
    Empty,
    #[error("{what} has {got} entries for p = {p} poses")]
    Count { what: &'static str, got: usize, p: usize },
    #[error("the clusters hold {got} frames, the corpus {corpus_frames}")]
    ClusterFrames { got: u64, corpus_frames: usize },
    #[error("k-means inertia {inertia_mm2} mm² is not a finite number of at least 0")]
    BadInertia { inertia_mm2: f64 },
    #[error("{got} positions for p = {p} poses of {m} markers")]
    Shape { got: usize, p: usize, m: usize },
    #[error("pose {pose} marker {marker:?} holds {value} mm, not a finite number within ±{max_mm} mm")]
    BadPosition { pose: usize, marker: String, value: f32, max_mm: f32 },
    #[error("mirrored take {index} is not one of the {sources} source files (or is listed twice)")]
    BadMirrored { index: usize, sources: usize },
}

fn join_problems(p: &[DbProblem]) -> String {
    p.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; ")
}

/// Errors of building, saving and loading a pose database.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseDbError {
    #[error("p must be at least 1")]
    ZeroP,
    #[error("p = {p} poses asked for but the corpus has only {frames} aligned frames")]
    TooFewFrames { p: usize, frames: usize },
    #[error("p = {p} poses asked for but the corpus has only {distinct} distinct poses")]
    TooFewDistinct { p: usize, distinct: usize },
    #[error("corpus takes disagree: take {take} has markers {}, the first has {}", got.join(", "), want.join(", "))]
    MarkerMismatch { take: usize, got: Vec<String>, want: Vec<String> },
    #[error("the corpus is empty")]
    EmptyCorpus,
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
    #[error("{message}: {}", crate::names::path(path))]
    Io { path: PathBuf, message: String },
    #[error(transparent)]
    Input(#[from] crate::io::InputError),
    #[error("not a handover pose database (bad magic): {}", crate::names::path(path))]
    BadMagic { path: PathBuf },
    #[error(
        "pose database format version {found} is newer than this program reads ({supported}): {}",
        crate::names::path(path)
    )]
    NewerVersion { found: u32, supported: u32, path: PathBuf },
    #[error(
        "pose database format version {found} is older than this program reads ({supported}); rebuild it with `handover build-db`: {}",
        crate::names::path(path)
    )]
    OlderVersion { found: u32, supported: u32, path: PathBuf },
    #[error("invalid pose database: {}: {}", join_problems(problems), crate::names::path(path))]
    Invalid { problems: Vec<DbProblem>, path: PathBuf },
    #[error("k-means: {cause}")]
    Clustering { cause: KMeansError },
    #[error("corrupt pose database ({reason}): {}", crate::names::path(path))]
    Corrupt { reason: String, path: PathBuf },
}

/// Options of [`PoseDb::build`].
#[derive(Debug, Clone, Copy)]
pub struct BuildOptions {
    pub p: usize,
    pub seed: u64,
    pub max_iter: usize,
    pub tol: f64,
}

impl BuildOptions {
    pub fn new(p: usize) -> BuildOptions {
        BuildOptions { p, seed: 1, max_iter: 300, tol: 1e-4 }
    }
}

impl PoseDb {
    /// Clusters the complete frames of the aligned corpus takes (concatenated in order).
    /// `sources[i]` describes `corpus[i]` (its `frames_used` is filled in here).
    pub fn build(
        layout: &HandLayout,
        corpus: &[Aligned],
        mut sources: Vec<SourceFile>,
        opts: &BuildOptions,
        work: Work<'_>,
    ) -> Result<PoseDb, PoseDbError> {
        if opts.p == 0 {
            return Err(PoseDbError::ZeroP);
        }
        let first = corpus.first().ok_or(PoseDbError::EmptyCorpus)?;
        let markers = first.markers.clone();
        for (t, al) in corpus.iter().enumerate() {
            if al.markers != markers {
                return Err(PoseDbError::MarkerMismatch { take: t, got: al.markers.clone(), want: markers });
            }
        }
        // frames with gaps enter imputed; representatives are complete frames (`gaps`)
        let gap_rows = gaps::corpus_rows(corpus);
        for (s, &used) in sources.iter_mut().zip(&gap_rows.per_take) {
            s.frames_used = used;
        }
        let (rows, origin_of_row) = (&gap_rows.rows, &gap_rows.origins);
        let d = markers.len() * 3;
        let n = gap_rows.n();
        if n < opts.p {
            return Err(PoseDbError::TooFewFrames { p: opts.p, frames: n });
        }
        let kopts = KMeansOptions {
            k: opts.p,
            seed: opts.seed,
            max_iter: opts.max_iter,
            tol: opts.tol,
            local_trials: None,
        };
        let res = kmeans::kmeans(rows, d, &kopts, work).map_err(|e| match e {
            KMeansError::Cancelled(c) => PoseDbError::Cancelled(c),
            KMeansError::TooFewDistinct { distinct, .. } => {
                PoseDbError::TooFewDistinct { p: opts.p, distinct }
            }
            KMeansError::TooFewPoints { n, .. } => PoseDbError::TooFewFrames { p: opts.p, frames: n },
            // unreachable for validated takes (their coordinates are bounded), but never a
            // "corrupt database" with no file
            cause => PoseDbError::Clustering { cause },
        })?;
        let reps = gaps::representatives(&gap_rows, &res);
        let mut poses_mm = Vec::with_capacity(opts.p * markers.len());
        for &i in &reps {
            for j in 0..markers.len() {
                let o = i * d + j * 3;
                poses_mm.push([rows[o], rows[o + 1], rows[o + 2]]);
            }
        }
        let mut cluster_sizes = vec![0u32; opts.p];
        for &l in &res.labels {
            cluster_sizes[l as usize] += 1;
        }
        let header = PoseDbHeader {
            layout: layout.clone(),
            markers,
            units: "mm".into(),
            rate_hz: first.rate_hz,
            sources,
            p: opts.p,
            seed: opts.seed,
            inertia_mm2: res.inertia,
            iterations: res.iterations,
            converged: res.converged,
            corpus_frames: n,
            cluster_sizes,
            origins: reps.iter().map(|&i| origin_of_row[i]).collect(),
            payload_sha256: String::new(),
            corpus_hand_mm: None,
            mirrored: Vec::new(),
        };
        Ok(PoseDb::from_parts(header, poses_mm))
    }

    /// A database from its parts (the payload hash is recomputed).
    pub fn from_parts(mut header: PoseDbHeader, poses_mm: Vec<[f32; 3]>) -> PoseDb {
        header.p = poses_mm.len() / header.markers.len().max(1);
        header.payload_sha256 = hex(&Sha256::digest(payload_bytes(&poses_mm)));
        PoseDb { header, poses_mm, source: None }
    }

    pub fn p(&self) -> usize {
        self.header.p
    }

    /// M, the candidate markers.
    pub fn n_markers(&self) -> usize {
        self.header.markers.len()
    }

    pub fn markers(&self) -> &[String] {
        &self.header.markers
    }

    /// Pose `i`: M positions (wrist frame, mm).
    pub fn pose(&self, i: usize) -> &[[f32; 3]] {
        let m = self.n_markers();
        &self.poses_mm[i * m..(i + 1) * m]
    }

    #[inline]
    pub fn get(&self, pose: usize, marker: usize) -> Vec3 {
        Vec3::from_array(self.poses_mm[pose * self.n_markers() + marker])
    }

    /// All poses, pose-major `p × M`.
    pub fn poses_mm(&self) -> &[[f32; 3]] {
        &self.poses_mm
    }

    /// Indices of marker names in the database; an unknown name lists the valid ones.
    pub fn marker_indices<S: AsRef<str>>(&self, names: &[S]) -> Result<Vec<usize>, crate::take::TakeError> {
        names
            .iter()
            .map(|n| {
                self.header.markers.iter().position(|m| m == n.as_ref()).ok_or_else(|| {
                    crate::take::TakeError::UnknownMarker {
                        name: n.as_ref().to_string(),
                        valid: self.header.markers.clone(),
                    }
                })
            })
            .collect()
    }

    /// Everything wrong with the header and the poses: empty, repeated or no marker names, units
    /// other than mm, a rate that is not a positive number, a hand size outside
    /// [`MIN_HAND_MM`]..=[`MAX_HAND_MM`], alignment markers repeated or among the pose columns,
    /// columns that are not the layout's candidates, counts that disagree with p or with each
    /// other, a non-finite inertia, positions that are not finite or beyond [`MAX_POSE_MM`].
    /// Saving and loading both refuse a database with any.
    pub fn problems(&self) -> Vec<DbProblem> {
        let mut v = header_problems(&self.header);
        v.extend(self.pose_problems());
        v
    }

    /// The poses' part of [`PoseDb::problems`]: their count against p × markers, and positions
    /// not finite or beyond [`MAX_POSE_MM`].
    fn pose_problems(&self) -> Vec<DbProblem> {
        let mut v = Vec::new();
        let (p, m) = (self.header.p, self.header.markers.len());
        if self.poses_mm.len() != p * m {
            v.push(DbProblem::Shape { got: self.poses_mm.len(), p, m });
        } else if let Some(i) = self.poses_mm.iter().position(|x| !x.iter().all(|c| c.abs() <= MAX_POSE_MM)) {
            let c = self.poses_mm[i];
            let value = c.into_iter().find(|c| !c.is_finite() || c.abs() > MAX_POSE_MM).unwrap_or(c[0]);
            v.push(DbProblem::BadPosition {
                pose: i / m,
                marker: self.header.markers[i % m].clone(),
                value,
                max_mm: MAX_POSE_MM,
            });
        }
        v
    }

    /// The file's bytes (see the module doc), whatever [`PoseDb::problems`] says.
    pub fn to_bytes(&self) -> Vec<u8> {
        let header = serde_json::to_vec(&self.header).expect("a header serialises");
        let mut buf = Vec::with_capacity(20 + header.len() + self.poses_mm.len() * 12 + CHECKSUM_BYTES);
        buf.extend_from_slice(MAGIC);
        buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        buf.extend_from_slice(&(header.len() as u64).to_le_bytes());
        buf.extend_from_slice(&header);
        buf.extend_from_slice(&payload_bytes(&self.poses_mm));
        let sum = Sha256::digest(&buf);
        buf.extend_from_slice(&sum);
        buf
    }

    /// Writes the database ([`crate::io::write_atomic`]); refuses one that would not load back
    /// ([`PoseDb::problems`]), writing nothing.
    pub fn save(&self, path: &Path) -> Result<(), PoseDbError> {
        let problems = self.problems();
        if !problems.is_empty() {
            return Err(PoseDbError::Invalid { problems, path: path.to_path_buf() });
        }
        crate::io::write_atomic(path, &self.to_bytes()).map_err(|e| match e {
            crate::io::IoError::Write { cause, .. } => {
                PoseDbError::Io { path: path.to_path_buf(), message: format!("cannot write: {cause}") }
            }
            e => PoseDbError::Io { path: path.to_path_buf(), message: e.to_string() },
        })
    }

    /// Reads and checks a database file: a regular file within [`crate::io::input::DATABASE`]'s
    /// limit whose magic is checked before the rest is read.
    pub fn load(path: &Path) -> Result<PoseDb, PoseDbError> {
        let mut input = crate::io::Input::open(path, crate::io::input::DATABASE)?;
        if input.head(MAGIC.len())? != MAGIC {
            return Err(PoseDbError::BadMagic { path: path.to_path_buf() });
        }
        PoseDb::from_bytes(&input.read_all()?, path)
    }

    /// Parses a database from bytes (`path` is named in errors and kept as its source).
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<PoseDb, PoseDbError> {
        let corrupt = |reason: String| PoseDbError::Corrupt { reason, path: path.to_path_buf() };
        if bytes.len() < 8 || &bytes[..8] != MAGIC {
            return Err(PoseDbError::BadMagic { path: path.to_path_buf() });
        }
        if bytes.len() < 12 {
            return Err(corrupt("truncated header".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version > FORMAT_VERSION {
            return Err(PoseDbError::NewerVersion {
                found: version,
                supported: FORMAT_VERSION,
                path: path.into(),
            });
        }
        if version == 0 {
            return Err(corrupt("version 0".into()));
        }
        if version < FORMAT_VERSION {
            return Err(PoseDbError::OlderVersion {
                found: version,
                supported: FORMAT_VERSION,
                path: path.into(),
            });
        }
        if bytes.len() < 20 + CHECKSUM_BYTES {
            return Err(corrupt(format!("truncated: {} bytes", bytes.len())));
        }
        let (body, sum) = bytes.split_at(bytes.len() - CHECKSUM_BYTES);
        if Sha256::digest(body).as_slice() != sum {
            return Err(corrupt("checksum mismatch: the file was changed or cut short".into()));
        }
        let hlen = u64::from_le_bytes(body[12..20].try_into().unwrap());
        let hend =
            20u64.checked_add(hlen).filter(|&e| e <= body.len() as u64).ok_or_else(|| {
                corrupt(format!("header of {hlen} bytes does not fit in {} bytes", body.len()))
            })? as usize;
        let header: PoseDbHeader =
            serde_json::from_slice(&body[20..hend]).map_err(|e| corrupt(format!("header: {e}")))?;
        let invalid = |problems| PoseDbError::Invalid { problems, path: path.to_path_buf() };
        let problems = header_problems(&header);
        if !problems.is_empty() {
            return Err(invalid(problems));
        }
        let m = header.markers.len();
        let want = header.p.checked_mul(m * 12).ok_or_else(|| corrupt("p too large".into()))?;
        let payload = &body[hend..];
        if payload.len() != want {
            return Err(corrupt(format!(
                "payload is {} bytes, {} poses × {m} markers need {want}",
                payload.len(),
                header.p
            )));
        }
        if hex(&Sha256::digest(payload)) != header.payload_sha256 {
            return Err(corrupt("payload hash mismatch".into()));
        }
        let poses_mm = payload
            .chunks_exact(12)
            .map(|c| [0, 4, 8].map(|o| f32::from_le_bytes(c[o..o + 4].try_into().unwrap())))
            .collect();
        let db = PoseDb { header, poses_mm, source: Some(path.to_path_buf()) };
        // the header was checked above, before its counts sized anything
        let problems = db.pose_problems();
        if !problems.is_empty() {
            return Err(invalid(problems));
        }
        Ok(db)
    }
}

/// The header's checks of [`PoseDb::problems`].
fn header_problems(h: &PoseDbHeader) -> Vec<DbProblem> {
    let mut v = Vec::new();
    if h.markers.is_empty() {
        v.push(DbProblem::NoMarkers);
    }
    let mut seen: std::collections::BTreeMap<&str, usize> = Default::default();
    for (i, m) in h.markers.iter().enumerate() {
        if m.trim().is_empty() {
            v.push(DbProblem::EmptyMarkerName { index: i });
        }
        *seen.entry(m.as_str()).or_default() += 1;
    }
    for (name, count) in seen.into_iter().filter(|(_, c)| *c > 1) {
        v.push(DbProblem::DuplicateMarker { name: name.to_string(), count });
    }
    if h.units != "mm" {
        v.push(DbProblem::Units { units: h.units.clone() });
    }
    if !(h.rate_hz.is_finite() && h.rate_hz > 0.0) {
        v.push(DbProblem::BadRate { rate_hz: h.rate_hz });
    }
    if let Some(hand_mm) = h.corpus_hand_mm {
        if !(hand_mm.is_finite() && hand_mm > 0.0) {
            v.push(DbProblem::BadHandSize { hand_mm });
        } else if !(MIN_HAND_MM..=MAX_HAND_MM).contains(&hand_mm) {
            v.push(DbProblem::HandSizeRange { hand_mm, min_mm: MIN_HAND_MM, max_mm: MAX_HAND_MM });
        }
    }
    v.extend(layout_problems(h));
    if h.p == 0 {
        v.push(DbProblem::Empty);
    }
    for (what, got) in [("origins", h.origins.len()), ("cluster sizes", h.cluster_sizes.len())] {
        if got != h.p {
            v.push(DbProblem::Count { what, got, p: h.p });
        }
    }
    let clustered: u64 = h.cluster_sizes.iter().map(|&c| c as u64).sum();
    if clustered != h.corpus_frames as u64 {
        v.push(DbProblem::ClusterFrames { got: clustered, corpus_frames: h.corpus_frames });
    }
    if !(h.inertia_mm2.is_finite() && h.inertia_mm2 >= 0.0) {
        v.push(DbProblem::BadInertia { inertia_mm2: h.inertia_mm2 });
    }
    for (k, &index) in h.mirrored.iter().enumerate() {
        if index >= h.sources.len() || h.mirrored[..k].contains(&index) {
            v.push(DbProblem::BadMirrored { index, sources: h.sources.len() });
        }
    }
    v.extend(source_problems(h));
    v
}

/// The layout against the pose columns: three distinct alignment markers, none of them a
/// column (an alignment marker is the wrist frame, all but fixed in it: as a candidate it
/// collapses the search onto the wrist), and the columns exactly the layout's candidates, each
/// named once.
fn layout_problems(h: &PoseDbHeader) -> Vec<DbProblem> {
    let mut v = Vec::new();
    let align = &h.layout.align;
    for (k, name) in align.iter().enumerate() {
        let count = align.iter().filter(|a| *a == name).count();
        if count > 1 && !align[..k].contains(name) {
            v.push(DbProblem::RepeatedAlign { name: name.clone(), count });
        }
    }
    for name in align.iter().enumerate().filter(|(k, a)| !align[..*k].contains(a)).map(|(_, a)| a) {
        if h.markers.contains(name) {
            v.push(DbProblem::AlignIsCandidate { name: name.clone() });
        }
    }
    for name in h.markers.iter().filter(|m| !align.contains(m)) {
        if !h.layout.candidates.contains(name) {
            v.push(DbProblem::NotACandidate { name: name.clone() });
        }
    }
    let cands = &h.layout.candidates;
    for (k, name) in cands.iter().enumerate().filter(|(k, c)| !align.contains(c) && !cands[..*k].contains(c))
    {
        if !h.markers.contains(name) {
            v.push(DbProblem::CandidateWithoutColumn { name: name.clone() });
        }
        let count = cands[k..].iter().filter(|c| *c == name).count();
        if count > 1 {
            v.push(DbProblem::RepeatedCandidate { name: name.clone(), count });
        }
    }
    v
}

/// The poses' origins and the frames used against the source files, when the database lists
/// them (one built from takes in memory lists none).
fn source_problems(h: &PoseDbHeader) -> Vec<DbProblem> {
    let mut v = Vec::new();
    if h.sources.is_empty() {
        return v;
    }
    let sources = h.sources.len();
    if let Some((pose, o)) = h.origins.iter().enumerate().find(|(_, o)| o.take as usize >= sources) {
        v.push(DbProblem::BadOrigin { pose, take: o.take, sources });
    }
    let used: u64 = h.sources.iter().map(|s| s.frames_used as u64).sum();
    if used != h.corpus_frames as u64 {
        v.push(DbProblem::SourceFrames { got: used, corpus_frames: h.corpus_frames });
    }
    v
}

fn payload_bytes(poses: &[[f32; 3]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(poses.len() * 12);
    for p in poses {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::layout::{Place, Side};
    use crate::method::align::align_take;
    use crate::method::synth;

    pub(crate) fn layout_of(take: &crate::take::Take) -> HandLayout {
        let (align, cands) = synth::names(take);
        HandLayout {
            side: Side::Left,
            preset: "explicit".into(),
            align: align.clone(),
            candidates: cands.clone(),
            places: align.iter().chain(&cands).map(|n| (n.clone(), Place::Other)).collect(),
        }
    }

    pub(crate) fn small_db(p: usize, frames: usize, seed: u64) -> (crate::take::Take, PoseDb) {
        let take = synth::hand_take(frames, seed, &synth::SynthOptions::default());
        let (align, cands) = synth::names(&take);
        let al = align_take(&take, &align, &cands).unwrap();
        let db =
            PoseDb::build(&layout_of(&take), &[al], vec![], &BuildOptions::new(p), Work::none()).unwrap();
        (take, db)
    }

    #[test]
    fn build_gives_real_frames_and_deterministic_db() {
        let take = synth::hand_take(600, 3, &synth::SynthOptions::default());
        let (align, cands) = synth::names(&take);
        let al = align_take(&take, &align, &cands).unwrap();
        let db = PoseDb::build(
            &layout_of(&take),
            std::slice::from_ref(&al),
            vec![],
            &BuildOptions::new(20),
            Work::none(),
        )
        .unwrap();
        assert_eq!(db.p(), 20);
        assert_eq!(db.header.cluster_sizes.iter().sum::<u32>() as usize, 600);
        // every pose is a captured frame
        for (i, o) in db.header.origins.iter().enumerate() {
            let (frame, _) = al.frame(o.frame as usize);
            assert_eq!(db.pose(i), frame);
        }
        let again = PoseDb::build(
            &layout_of(&take),
            std::slice::from_ref(&al),
            vec![],
            &BuildOptions::new(20),
            Work::none(),
        )
        .unwrap();
        assert_eq!(db, again);
        // more poses, lower inertia
        let big = PoseDb::build(
            &layout_of(&take),
            std::slice::from_ref(&al),
            vec![],
            &BuildOptions::new(80),
            Work::none(),
        )
        .unwrap();
        assert!(big.header.inertia_mm2 < db.header.inertia_mm2);
        let e = PoseDb::build(&layout_of(&take), &[al], vec![], &BuildOptions::new(601), Work::none());
        assert_eq!(e.unwrap_err(), PoseDbError::TooFewFrames { p: 601, frames: 600 });
    }

    #[test]
    fn concatenates_takes_and_skips_incomplete_frames() {
        let a = synth::hand_take(100, 1, &synth::SynthOptions::default());
        let mut b = synth::hand_take(50, 2, &synth::SynthOptions::default());
        b.set_missing(10, 5);
        let (align, cands) = synth::names(&a);
        let al = [align_take(&a, &align, &cands).unwrap(), align_take(&b, &align, &cands).unwrap()];
        let src = vec![
            SourceFile { path: "a".into(), sha256: String::new(), frames_used: 0 },
            SourceFile { path: "b".into(), sha256: String::new(), frames_used: 0 },
        ];
        let db = PoseDb::build(&layout_of(&a), &al, src, &BuildOptions::new(10), Work::none()).unwrap();
        // frame 10 of b lacks one marker: it is clustered (imputed) but represents no pose
        assert_eq!(db.header.corpus_frames, 150);
        assert_eq!(db.header.sources[1].frames_used, 50);
        assert!(!db.header.origins.iter().any(|o| o.take == 1 && o.frame == 10));
    }

    #[test]
    fn save_load_round_trip_and_refuses_bad_files() {
        let (_, db) = small_db(12, 200, 4);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.hodb");
        db.save(&path).unwrap();
        assert_eq!(PoseDb::load(&path).unwrap(), db);
        let bytes = std::fs::read(&path).unwrap();
        let p = Path::new("x.hodb");
        // wrong magic
        let mut b = bytes.clone();
        b[0] = b'X';
        assert!(matches!(PoseDb::from_bytes(&b, p), Err(PoseDbError::BadMagic { .. })));
        // newer and older versions
        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&3u32.to_le_bytes());
        let e = PoseDb::from_bytes(&b, p).unwrap_err();
        assert!(matches!(e, PoseDbError::NewerVersion { found: 3, .. }), "{e}");
        assert!(e.to_string().contains("newer"));
        b[8..12].copy_from_slice(&1u32.to_le_bytes());
        let e = PoseDb::from_bytes(&b, p).unwrap_err();
        assert!(matches!(e, PoseDbError::OlderVersion { found: 1, supported: 2, .. }), "{e}");
        // a flipped byte anywhere: in the poses, in the header, in the checksum itself
        for at in [bytes.len() - 40, 30, bytes.len() - 3] {
            let mut b = bytes.clone();
            b[at] ^= 0x40;
            let e = PoseDb::from_bytes(&b, p).unwrap_err().to_string();
            assert_eq!(
                e,
                "corrupt pose database (checksum mismatch: the file was changed or cut short): x.hodb"
            );
        }
        // truncated
        let e = PoseDb::from_bytes(&bytes[..bytes.len() - 12], p).unwrap_err();
        assert!(matches!(e, PoseDbError::Corrupt { .. }), "{e}");
        assert!(PoseDb::from_bytes(&bytes[..30], p).is_err());
        // no temp file left behind
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn the_mirrored_takes_are_recorded_checked_and_absent_when_none() {
        let (take, db) = small_db(6, 100, 2);
        let p = Path::new("dir/x.hodb");
        // none mirrored: the header has no such field, so the bytes are what they were
        let json = serde_json::to_string(&db.header).unwrap();
        assert!(!json.contains("mirrored"), "{json}");
        // recorded and read back, under the checksum
        let (align, cands) = synth::names(&take);
        let al = align_take(&take, &align, &cands).unwrap();
        let src = |s: &str| SourceFile { path: s.into(), sha256: String::new(), frames_used: 0 };
        let mut two = PoseDb::build(
            &layout_of(&take),
            &[al.clone(), al.mirrored()],
            vec![src("a.trc"), src("b.trc")],
            &BuildOptions::new(6),
            Work::none(),
        )
        .unwrap();
        two.header.mirrored = vec![1];
        let back = PoseDb::from_bytes(&two.to_bytes(), p).unwrap();
        assert_eq!(back.header.mirrored, [1]);
        // an index that is no source, or one listed twice
        two.header.mirrored = vec![1, 1, 2];
        let e = PoseDb::from_bytes(&two.to_bytes(), p).unwrap_err().to_string();
        assert_eq!(
            e,
            "invalid pose database: mirrored take 1 is not one of the 2 source files (or is listed twice); \
             mirrored take 2 is not one of the 2 source files (or is listed twice): dir/x.hodb"
        );
    }

    #[test]
    fn a_checksummed_but_wrong_header_is_refused_with_every_problem() {
        let (_, db) = small_db(6, 100, 2);
        let p = Path::new("dir/x.hodb");
        let mut h = db.header.clone();
        h.markers[2] = h.markers[0].clone();
        h.rate_hz = 0.0;
        h.corpus_hand_mm = Some(-1.0);
        h.units = "m".into();
        h.cluster_sizes.pop();
        h.inertia_mm2 = -1.0;
        let bad = PoseDb::from_parts(h, db.poses_mm().to_vec());
        let problems = bad.problems();
        let want = format!(
            "invalid pose database: marker {:?} appears 2 times; units \"m\", expected mm; frame rate 0 Hz is not a positive number; \
             corpus hand size -1 mm is not a positive number; the layout's candidate {:?} has no pose column; \
             cluster sizes has 5 entries for p = 6 poses; \
             the clusters hold {} frames, the corpus 100; k-means inertia -1 mm² is not a finite number of at least 0: dir/x.hodb",
            db.markers()[0],
            db.markers()[2],
            100 - db.header.cluster_sizes[5]
        );
        assert_eq!(PoseDbError::Invalid { problems, path: p.into() }.to_string(), want);
        // the same on load, behind a valid checksum
        assert_eq!(PoseDb::from_bytes(&bad.to_bytes(), p).unwrap_err().to_string(), want);
        // NaN and infinity, which JSON cannot even hold (they would be written as null)
        let mut h = db.header.clone();
        h.rate_hz = f64::NAN;
        h.inertia_mm2 = f64::INFINITY;
        let problems = PoseDb::from_parts(h, db.poses_mm().to_vec()).problems();
        assert!(
            matches!(
                problems.as_slice(),
                [DbProblem::BadRate { rate_hz }, DbProblem::BadInertia { inertia_mm2 }]
                    if rate_hz.is_nan() && *inertia_mm2 == f64::INFINITY
            ),
            "{problems:?}"
        );
        // positions: what a validated take cannot hold
        let mut poses = db.poses_mm().to_vec();
        poses[db.n_markers() + 1][2] = 1e30;
        let bad = PoseDb::from_parts(db.header.clone(), poses);
        let e = PoseDb::from_bytes(&bad.to_bytes(), p).unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "invalid pose database: pose 1 marker {:?} holds 1000000000000000000000000000000 mm, not a finite number within ±4000000 mm: dir/x.hodb",
                db.markers()[1]
            )
        );
        let e = bad.save(&std::env::temp_dir().join("never-written.hodb")).unwrap_err();
        assert!(matches!(e, PoseDbError::Invalid { .. }), "{e}");
    }
}
