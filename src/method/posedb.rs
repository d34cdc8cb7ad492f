//! The pose database (paper §2.2): k-means over the wrist-aligned frames of the corpus takes
//! (concatenated; frames missing a few candidates imputed, see [`super::gaps`]), p clusters,
//! each represented by the complete captured frame nearest its centre; saved to and loaded
//! from a versioned file.
//!
//! Clustering uses all M candidate markers: squared Euclidean distance on the `3M` vector, i.e.
//! standard k-means (see [`super::kmeans`] for how that relates to the paper's sum of Euclidean
//! distances). The representatives are real poses, never averages.
//!
//! # File format (version 1)
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `HOPOSEDB` |
//! | 4 | format version, u32 little-endian |
//! | 8 | header length `h`, u64 little-endian |
//! | `h` | header: UTF-8 JSON ([`PoseDbHeader`]: layout, marker names, units `mm`, source files with SHA-256, p, seed, inertia, iterations, payload SHA-256) |
//! | `p·M·12` | poses: `p × M × (x, y, z)` f32 little-endian, wrist frame, mm |
//!
//! Loading checks the magic, refuses newer versions, checks the header, the payload length,
//! the payload hash and that every value is finite. Saving writes a temporary file beside the
//! target and renames it.

use std::io::Write;
use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::align::Aligned;
use super::gaps;
use super::kmeans::{self, KMeansError, KMeansOptions};
use crate::layout::HandLayout;
use crate::work::{Cancelled, Work};

pub const MAGIC: &[u8; 8] = b"HOPOSEDB";
pub const FORMAT_VERSION: u32 = 1;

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
        let bytes = std::fs::read(path)
            .map_err(|e| PoseDbError::Io { path: path.to_path_buf(), message: e.to_string() })?;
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
    /// The corpus hand's size (mm, `beyond::handsize`): what hand-size normalisation scales
    /// from. Set by whoever builds from the takes; absent in files written before it.
    #[serde(default)]
    pub corpus_hand_mm: Option<f32>,
}

/// The pose database: p captured poses of the M candidate markers in the wrist frame (mm).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseDb {
    pub header: PoseDbHeader,
    /// `p × M` positions, pose-major.
    poses_mm: Vec<[f32; 3]>,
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
    #[error("{message}: {}", path.display())]
    Io { path: PathBuf, message: String },
    #[error("not a handover pose database (bad magic): {}", path.display())]
    BadMagic { path: PathBuf },
    #[error("pose database format version {found} is newer than this program reads ({supported}): {}", path.display())]
    NewerVersion { found: u32, supported: u32, path: PathBuf },
    #[error("corrupt pose database ({reason}): {}", path.display())]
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
            other => PoseDbError::Corrupt { reason: other.to_string(), path: PathBuf::new() },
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
        };
        Ok(PoseDb::from_parts(header, poses_mm))
    }

    /// A database from its parts (the payload hash is recomputed).
    pub fn from_parts(mut header: PoseDbHeader, poses_mm: Vec<[f32; 3]>) -> PoseDb {
        header.p = poses_mm.len() / header.markers.len().max(1);
        header.payload_sha256 = hex(&Sha256::digest(payload_bytes(&poses_mm)));
        PoseDb { header, poses_mm }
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

    /// Writes the database (temporary file beside `path`, then rename).
    pub fn save(&self, path: &Path) -> Result<(), PoseDbError> {
        let io = |e: std::io::Error| PoseDbError::Io { path: path.to_path_buf(), message: e.to_string() };
        let header = serde_json::to_vec(&self.header)
            .map_err(|e| PoseDbError::Io { path: path.to_path_buf(), message: e.to_string() })?;
        let mut buf = Vec::with_capacity(20 + header.len() + self.poses_mm.len() * 12);
        buf.extend_from_slice(MAGIC);
        buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        buf.extend_from_slice(&(header.len() as u64).to_le_bytes());
        buf.extend_from_slice(&header);
        buf.extend_from_slice(&payload_bytes(&self.poses_mm));
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_else(|| "db".into());
        let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
        let res = (|| {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(&buf)?;
            f.sync_all()?;
            std::fs::rename(&tmp, path)
        })();
        if res.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        res.map_err(io)
    }

    /// Reads and checks a database file.
    pub fn load(path: &Path) -> Result<PoseDb, PoseDbError> {
        let bytes = std::fs::read(path)
            .map_err(|e| PoseDbError::Io { path: path.to_path_buf(), message: e.to_string() })?;
        PoseDb::from_bytes(&bytes, path)
    }

    /// Parses a database from bytes (`path` is only used in errors).
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<PoseDb, PoseDbError> {
        let corrupt = |reason: String| PoseDbError::Corrupt { reason, path: path.to_path_buf() };
        if bytes.len() < 8 || &bytes[..8] != MAGIC {
            return Err(PoseDbError::BadMagic { path: path.to_path_buf() });
        }
        if bytes.len() < 20 {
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
        let hlen = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
        let hend =
            20u64.checked_add(hlen).filter(|&e| e <= bytes.len() as u64).ok_or_else(|| {
                corrupt(format!("header of {hlen} bytes does not fit in {} bytes", bytes.len()))
            })? as usize;
        let header: PoseDbHeader =
            serde_json::from_slice(&bytes[20..hend]).map_err(|e| corrupt(format!("header: {e}")))?;
        let m = header.markers.len();
        if m == 0 {
            return Err(corrupt("no markers".into()));
        }
        if header.p == 0 {
            return Err(corrupt("the database is empty (p = 0)".into()));
        }
        if header.units != "mm" {
            return Err(corrupt(format!("units {:?}, expected mm", header.units)));
        }
        let want = header.p.checked_mul(m * 12).ok_or_else(|| corrupt("p too large".into()))?;
        let payload = &bytes[hend..];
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
        if header.origins.len() != header.p || header.cluster_sizes.len() != header.p {
            return Err(corrupt("origins or cluster sizes do not match p".into()));
        }
        let mut poses_mm = Vec::with_capacity(header.p * m);
        for c in payload.chunks_exact(12) {
            let v = [0, 4, 8].map(|o| f32::from_le_bytes(c[o..o + 4].try_into().unwrap()));
            if !v.iter().all(|x| x.is_finite()) {
                return Err(corrupt(format!("non-finite value in pose {}", poses_mm.len() / m)));
            }
            poses_mm.push(v);
        }
        Ok(PoseDb { header, poses_mm })
    }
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
        // newer version
        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&2u32.to_le_bytes());
        let e = PoseDb::from_bytes(&b, p).unwrap_err();
        assert!(matches!(e, PoseDbError::NewerVersion { found: 2, .. }), "{e}");
        assert!(e.to_string().contains("newer"));
        // flipped payload byte
        let mut b = bytes.clone();
        let last = b.len() - 3;
        b[last] ^= 0x40;
        assert!(PoseDb::from_bytes(&b, p).unwrap_err().to_string().contains("hash"));
        // truncated
        let e = PoseDb::from_bytes(&bytes[..bytes.len() - 12], p).unwrap_err();
        assert!(matches!(e, PoseDbError::Corrupt { .. }), "{e}");
        assert!(PoseDb::from_bytes(&bytes[..30], p).is_err());
        // no temp file left behind
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
