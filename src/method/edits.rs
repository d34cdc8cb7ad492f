//! Edits of a reconstruction: corrections an animator layers over stretches of the result
//! (another database pose, per-finger curl and spread, a held pose), each blended in and out,
//! and the versioned JSON sidecar that keeps them beside the take.
//!
//! Edits work on the reconstruction's output markers (world mm) keyed by frames of the take,
//! through the wrist frame the reconstruction used ([`crate::method::reconstruct::Reconstruction::world_from_wrist`]):
//! they do not depend on the method or the marker set, so the same edits apply again after a
//! rerun with another method or set. Only the reconstructed hand markers change; the alignment
//! markers stay as captured. Edits apply in list order, each over the result of the ones before.
//!
//! # Blend
//!
//! An edit's weight is 1 on its frames `first..=last` and falls off over `blend` frames on
//! either side with a smoothstep (`3t² − 2t³`, `t` from 1 at the range to 0 one frame past the
//! blend), so the frames before `first − blend` and after `last + blend` are untouched (bit for
//! bit) and nothing jumps. Pose and hold edits move every marker linearly towards the target by
//! the weight; finger edits rotate by the weight times their angles.
//!
//! # Pose edits keep the pose
//!
//! A pose edit holds the pose itself ([`PosePick`]: each edited marker's wrist-frame position),
//! with the index it had and the payload SHA-256 of the database it came from, so a rebuild at
//! another p (where "pose 24" is another pose) or another database never changes the hand's
//! shape. A version 1 sidecar named the pose by index only: it still loads, the index is taken
//! from the database it is loaded against, and that is said ([`Edits::adopt_poses`],
//! [`adopted_note`]); an index-only pose is never applied.
//!
//! # Sidecar (`<take stem>.edits.json`)
//!
//! ```json
//! { "version": 2,
//!   "edits": [
//!     { "first": 100, "last": 160, "blend": 12, "kind": "pose", "pose": 17,
//!       "database": "5d41402a…", "markers": ["THUMB_TIP", "INDEX_TIP"],
//!       "pose_mm": [[12.5, -3.0, 80.25], [30.0, 1.5, 95.0]] },
//!     { "first": 300, "last": 340, "blend": 12, "kind": "hold" },
//!     { "first": 500, "last": 520, "blend": 12, "kind": "finger", "finger": "index",
//!       "curl_deg": 15.0, "spread_deg": -5.0 } ] }
//! ```
//!
//! Loading checks every edit against the take and the database ([`Limits`]) and reports every
//! problem at once ([`EditError::Invalid`]), each naming the edit's index.

use std::path::{Path, PathBuf};

use glam::{Affine3A, Quat, Vec3};
use serde::{Deserialize, Serialize};

use super::posedb::PoseDb;
use crate::layout::{Finger, HandLayout, Place};
use crate::take::Take;

/// The sidecar format version this build writes (it reads 1 and 2).
pub const VERSION: u32 = 2;

/// The default blend, in seconds (converted to frames at the take's rate by [`default_blend`]).
pub const DEFAULT_BLEND_S: f64 = 0.1;

/// Largest finger angle offset, degrees.
pub const MAX_ANGLE_DEG: f32 = 180.0;

/// The default blend in frames at `rate_hz` (about 0.1 s, at least one frame).
pub fn default_blend(rate_hz: f64) -> usize {
    ((DEFAULT_BLEND_S * rate_hz).round() as usize).max(1)
}

/// Finger names of the sidecar, thumb first.
pub const FINGER_NAMES: [(&str, Finger); 5] = [
    ("thumb", Finger::Thumb),
    ("index", Finger::Index),
    ("middle", Finger::Middle),
    ("ring", Finger::Ring),
    ("pinky", Finger::Pinky),
];

/// The sidecar name of a finger.
pub fn finger_name(f: Finger) -> &'static str {
    FINGER_NAMES.iter().find(|(_, g)| *g == f).map_or("?", |(n, _)| n)
}

fn parse_finger(name: &str) -> Option<Finger> {
    let n = name.to_ascii_lowercase();
    let n = if n == "little" { "pinky".to_string() } else { n };
    FINGER_NAMES.iter().find(|(s, _)| *s == n).map(|(_, f)| *f)
}

/// A database pose as a pose edit keeps it: the pose itself, and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct PosePick {
    /// Its index in the database it was taken from (a label: the pose below is what applies).
    pub index: usize,
    /// That database's payload SHA-256 ([`crate::method::posedb::PoseDbHeader::payload_sha256`]);
    /// `None` for a version 1 sidecar's index-only pose.
    pub database: Option<String>,
    /// The edited markers (the database's, alignment markers left out) in database order;
    /// empty for an index-only pose.
    pub markers: Vec<String>,
    /// Their positions in the wrist frame, mm, before the hand scale, one per marker.
    pub pose_mm: Vec<[f32; 3]>,
}

impl PosePick {
    /// Pose `index` of `db`, kept as it is now (`index` must be below `db.p()`).
    pub fn of(db: &PoseDb, index: usize) -> PosePick {
        let align = &db.header.layout.align;
        let (markers, pose_mm) = db
            .markers()
            .iter()
            .zip(db.pose(index))
            .filter(|(n, _)| !align.contains(n))
            .map(|(n, p)| (n.clone(), *p))
            .unzip();
        PosePick { index, database: Some(db.header.payload_sha256.clone()), markers, pose_mm }
    }

    /// A pose named by index only (a version 1 sidecar's): applied only once taken from a
    /// database ([`Edits::adopt_poses`]).
    pub fn index_only(index: usize) -> PosePick {
        PosePick { index, database: None, markers: Vec::new(), pose_mm: Vec::new() }
    }

    pub fn is_index_only(&self) -> bool {
        self.markers.is_empty()
    }

    /// Whether it came from the database whose payload hash is `sha256`.
    pub fn is_from(&self, sha256: &str) -> bool {
        self.database.as_deref() == Some(sha256)
    }

    /// The pose's position of `marker` (wrist frame, mm, unscaled).
    pub fn get(&self, marker: &str) -> Option<Vec3> {
        self.markers.iter().position(|m| m == marker).map(|i| Vec3::from_array(self.pose_mm[i]))
    }
}

/// The first characters of a database hash, for labels.
fn short(sha256: &str) -> &str {
    sha256.get(..8).unwrap_or(sha256)
}

/// What an edit does over its range.
#[derive(Debug, Clone, PartialEq)]
pub enum EditKind {
    /// Replace the hand with a database pose (in the wrist frame), kept in the edit.
    Pose(PosePick),
    /// Keep the pose of the range's first frame (in the wrist frame).
    Hold,
    /// Rotate one finger's markers about its base-joint marker: `curl_deg` about the axis
    /// across the finger (`z × d`, `d` the base-to-tip direction, `z` the wrist frame's plane
    /// normal), `spread_deg` about `z`.
    Finger { finger: Finger, curl_deg: f32, spread_deg: f32 },
}

impl EditKind {
    /// A short label for lists and messages.
    pub fn label(&self) -> String {
        match self {
            EditKind::Pose(p) => match &p.database {
                Some(db) => format!("pose {} (database {})", p.index, short(db)),
                None => format!("pose {} (by index only)", p.index),
            },
            EditKind::Hold => "hold".into(),
            EditKind::Finger { finger, curl_deg, spread_deg } => {
                format!("{} curl {curl_deg:+.0}° spread {spread_deg:+.0}°", finger_name(*finger))
            }
        }
    }
}

/// One correction over frames `first..=last` of the take (0-based), blended in and out over
/// `blend` frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Edit {
    pub first: usize,
    pub last: usize,
    pub blend: usize,
    pub kind: EditKind,
}

impl Edit {
    /// The edit's weight at frame `f` (1 on the range, smoothstep over the blend, else 0).
    pub fn weight(&self, f: usize) -> f32 {
        let outside = if f < self.first {
            self.first - f
        } else if f > self.last {
            f - self.last
        } else {
            return 1.0;
        };
        if outside > self.blend {
            return 0.0;
        }
        let t = (self.blend + 1 - outside) as f32 / (self.blend + 1) as f32;
        t * t * (3.0 - 2.0 * t)
    }

    /// The frames the edit changes (range and blend), clipped to `n` frames.
    pub fn span(&self, n: usize) -> std::ops::Range<usize> {
        self.first.saturating_sub(self.blend).min(n)
            ..(self.last.saturating_add(self.blend).saturating_add(1)).min(n)
    }
}

/// What the edits are checked against.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// Frames of the take.
    pub frames: usize,
    /// Poses of the database.
    pub poses: usize,
    /// Fingers the database's layout has at least two markers of (base and a later joint).
    pub fingers: Vec<Finger>,
    /// The markers a pose edit moves (the database's, alignment markers left out): a kept
    /// pose must hold each of them.
    pub markers: Vec<String>,
}

impl Limits {
    /// The limits of editing a reconstruction of `frames` frames with `db`.
    pub fn new(frames: usize, db: &PoseDb) -> Limits {
        let layout = &db.header.layout;
        let fingers = FINGER_NAMES
            .iter()
            .map(|(_, f)| *f)
            .filter(|&f| finger_markers(layout, db.markers(), f).is_some())
            .collect();
        let align = &layout.align;
        let markers = db.markers().iter().filter(|n| !align.contains(n)).cloned().collect();
        Limits { frames, poses: db.p(), fingers, markers }
    }
}

/// One problem of one edit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("edit {index}: {what}")]
pub struct Problem {
    /// Index of the edit in the list (0-based).
    pub index: usize,
    pub what: String,
}

fn list(problems: &[Problem]) -> String {
    problems.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; ")
}

/// Errors of edits and their sidecar.
#[derive(Debug, thiserror::Error)]
pub enum EditError {
    #[error("cannot read the edits: {cause}")]
    Read { cause: crate::io::InputError },
    #[error(
        "not an edits sidecar (JSON) at line {line}, column {column}: {cause}: {}",
        crate::names::path(path)
    )]
    Parse { cause: String, line: usize, column: usize, path: PathBuf },
    #[error(
        "edits sidecar version {found}, this build reads versions 1 to {VERSION}: {}",
        crate::names::path(path)
    )]
    Version { found: String, path: PathBuf },
    #[error("{} invalid edit(s): {}: {}", problems.len(), list(problems), crate::names::path(path))]
    Invalid { problems: Vec<Problem>, path: PathBuf },
    #[error("{} invalid edit(s): {}", problems.len(), list(problems))]
    Rejected { problems: Vec<Problem> },
    #[error("{} frames of wrist transforms for a take of {frames} frames", transforms)]
    WristFrames { transforms: usize, frames: usize },
    #[error("cannot write the edits: {cause}")]
    Write { cause: crate::io::IoError },
}

// not `#[from]`, which would make the cause a source too, printed after the message
impl From<crate::io::InputError> for EditError {
    fn from(cause: crate::io::InputError) -> Self {
        EditError::Read { cause }
    }
}

/// The list of edits of a take.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Edits {
    pub edits: Vec<Edit>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    version: u32,
    #[serde(default)]
    edits: Vec<RawEdit>,
}

// Lenient types (signed integers, optional fields) so that validation, not the parser, names
// each out-of-range value with its edit.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEdit {
    first: i64,
    last: i64,
    blend: i64,
    kind: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pose: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    finger: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    curl_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spread_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    database: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    markers: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pose_mm: Option<Vec<[f32; 3]>>,
}

impl RawEdit {
    fn from_edit(e: &Edit) -> RawEdit {
        let mut r = RawEdit {
            first: e.first as i64,
            last: e.last as i64,
            blend: e.blend as i64,
            kind: String::new(),
            pose: None,
            finger: None,
            curl_deg: None,
            spread_deg: None,
            database: None,
            markers: None,
            pose_mm: None,
        };
        match &e.kind {
            EditKind::Pose(p) => {
                r.kind = "pose".into();
                r.pose = Some(p.index as i64);
                r.database = p.database.clone();
                if !p.is_index_only() {
                    r.markers = Some(p.markers.clone());
                    r.pose_mm = Some(p.pose_mm.clone());
                }
            }
            EditKind::Hold => r.kind = "hold".into(),
            &EditKind::Finger { finger, curl_deg, spread_deg } => {
                r.kind = "finger".into();
                r.finger = Some(finger_name(finger).into());
                r.curl_deg = Some(curl_deg as f64);
                r.spread_deg = Some(spread_deg as f64);
            }
        }
        r
    }

    /// The edit, or every problem of it.
    fn to_edit(&self, index: usize, lim: &Limits) -> Result<Edit, Vec<Problem>> {
        let mut p = Vec::new();
        let mut say = |what: String| p.push(Problem { index, what });
        let n = lim.frames as i64;
        if self.first < 0 || self.last < 0 || self.first > self.last || self.last >= n {
            say(format!(
                "frames {}..={} are not a range within the take's {} frames (0..={})",
                self.first,
                self.last,
                n,
                n - 1
            ));
        }
        if self.blend < 0 {
            say(format!("blend {} frames is negative", self.blend));
        } else if self.blend > n {
            say(format!("blend {} frames is longer than the take ({n} frames)", self.blend));
        }
        let angle = |name: &str, v: Option<f64>, say: &mut dyn FnMut(String)| -> f32 {
            let v = v.unwrap_or(0.0);
            if !v.is_finite() || v.abs() > MAX_ANGLE_DEG as f64 {
                say(format!("{name} {v} is not a finite angle within ±{MAX_ANGLE_DEG}°"));
            }
            v as f32
        };
        let kind = match self.kind.as_str() {
            "pose" => match self.pose {
                // by index only (a version 1 sidecar's pose): the index must be the database's
                Some(i)
                    if i >= 0
                        && self.markers.is_none()
                        && self.pose_mm.is_none()
                        && (i as usize) < lim.poses =>
                {
                    Some(EditKind::Pose(PosePick::index_only(i as usize)))
                }
                Some(i) if i < 0 || (self.markers.is_none() && self.pose_mm.is_none()) => {
                    say(format!("pose {i} is not in the database (0..={})", lim.poses as i64 - 1));
                    None
                }
                Some(i) => self.kept_pose(i as usize, lim, &mut say).map(EditKind::Pose),
                None => {
                    say("a pose edit needs \"pose\" (the database pose's index)".into());
                    None
                }
            },
            "hold" => Some(EditKind::Hold),
            "finger" => {
                let finger = match self.finger.as_deref().map(|f| (f, parse_finger(f))) {
                    Some((_, Some(f))) if lim.fingers.contains(&f) => Some(f),
                    Some((name, Some(_))) => {
                        say(format!("finger {name:?} has fewer than two markers in the database's layout"));
                        None
                    }
                    Some((name, None)) => {
                        say(format!(
                            "unknown finger {name:?} (one of {})",
                            FINGER_NAMES.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
                        ));
                        None
                    }
                    None => {
                        say("a finger edit needs \"finger\"".into());
                        None
                    }
                };
                let curl_deg = angle("curl_deg", self.curl_deg, &mut say);
                let spread_deg = angle("spread_deg", self.spread_deg, &mut say);
                finger.map(|finger| EditKind::Finger { finger, curl_deg, spread_deg })
            }
            other => {
                say(format!("unknown kind {other:?} (pose, hold or finger)"));
                None
            }
        };
        match kind {
            Some(kind) if p.is_empty() => Ok(Edit {
                first: self.first as usize,
                last: self.last as usize,
                blend: self.blend as usize,
                kind,
            }),
            _ => Err(p),
        }
    }
}

impl RawEdit {
    /// A version 2 pose edit's pose, checked: its markers and positions, one each, finite and
    /// within [`crate::method::posedb::MAX_POSE_MM`], holding every marker the database edits.
    fn kept_pose(&self, index: usize, lim: &Limits, say: &mut dyn FnMut(String)) -> Option<PosePick> {
        let (Some(markers), Some(pose_mm)) = (&self.markers, &self.pose_mm) else {
            say(format!("pose {index} needs both \"markers\" and \"pose_mm\" (the pose itself)"));
            return None;
        };
        let before = lim.markers.len();
        let mut ok = true;
        if markers.len() != pose_mm.len() || markers.is_empty() {
            say(format!("pose {index}: {} markers but {} positions", markers.len(), pose_mm.len()));
            ok = false;
        }
        if let Some(m) = crate::names::first_repeated(markers) {
            say(format!("pose {index}: marker {m:?} is named twice"));
            ok = false;
        }
        let max = crate::method::posedb::MAX_POSE_MM;
        if let Some((m, v)) =
            markers.iter().zip(pose_mm).find(|(_, p)| p.iter().any(|c| !c.is_finite() || c.abs() > max))
        {
            say(format!("pose {index}: marker {m:?} at {v:?} mm is not a finite position within ±{max} mm"));
            ok = false;
        }
        let missing: Vec<&str> =
            lim.markers.iter().filter(|m| !markers.contains(m)).map(String::as_str).collect();
        if !missing.is_empty() {
            say(format!(
                "pose {index} holds no position for {} of the database's {before} edited markers: {}",
                missing.len(),
                missing.join(", ")
            ));
            ok = false;
        }
        ok.then(|| PosePick {
            index,
            database: self.database.clone(),
            markers: markers.clone(),
            pose_mm: pose_mm.clone(),
        })
    }
}

impl Edits {
    pub fn is_empty(&self) -> bool {
        self.edits.is_empty()
    }

    /// Every problem of the edits against `lim` (empty when they all apply); a pose named by
    /// index only is one: it is applied only once taken from a database ([`Edits::adopt_poses`]).
    pub fn problems(&self, lim: &Limits) -> Vec<Problem> {
        let index_only = |(i, e): (usize, &Edit)| match &e.kind {
            EditKind::Pose(p) if p.is_index_only() => vec![Problem {
                index: i,
                what: format!(
                    "pose {} is named by index only (as in an edits sidecar of version 1), without the pose itself: load the sidecar against a database to take the pose from it",
                    p.index
                ),
            }],
            _ => Vec::new(),
        };
        self.edits
            .iter()
            .enumerate()
            .flat_map(|(i, e)| {
                let mut p = RawEdit::from_edit(e).to_edit(i, lim).err().unwrap_or_default();
                p.extend(index_only((i, e)));
                p
            })
            .collect()
    }

    /// The sidecar's JSON text.
    pub fn to_json(&self) -> String {
        let f = File { version: VERSION, edits: self.edits.iter().map(RawEdit::from_edit).collect() };
        let mut s = serde_json::to_string_pretty(&f).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Parses and checks a sidecar's text (`path` is named in the errors).
    pub fn from_json(text: &str, lim: &Limits, path: &Path) -> Result<Edits, EditError> {
        let parse = |e: serde_json::Error| EditError::Parse {
            line: e.line(),
            column: e.column(),
            cause: e.to_string().split(" at line ").next().unwrap_or_default().to_string(),
            path: path.to_path_buf(),
        };
        let v: serde_json::Value = serde_json::from_str(text).map_err(parse)?;
        match v.get("version").and_then(|n| n.as_u64()) {
            Some(v) if (1..=u64::from(VERSION)).contains(&v) => {}
            _ => {
                let found = v.get("version");
                return Err(EditError::Version {
                    found: found.map_or("missing".into(), |n| n.to_string()),
                    path: path.to_path_buf(),
                });
            }
        }
        let f: File = serde_json::from_str(text).map_err(parse)?;
        let mut edits = Vec::new();
        let mut problems = Vec::new();
        for (i, r) in f.edits.iter().enumerate() {
            match r.to_edit(i, lim) {
                Ok(e) => edits.push(e),
                Err(p) => problems.extend(p),
            }
        }
        if !problems.is_empty() {
            return Err(EditError::Invalid { problems, path: path.to_path_buf() });
        }
        Ok(Edits { edits })
    }

    /// Reads and checks a sidecar: a regular file within [`crate::io::input::EDITS`]'s limit, in
    /// UTF-8 (a byte-order mark is dropped) or UTF-16 with its byte-order mark, as an editor
    /// saves it.
    pub fn load(path: &Path, lim: &Limits) -> Result<Edits, EditError> {
        let bytes = crate::io::read_input(path, crate::io::input::EDITS)?;
        let text = crate::io::text::decode(&bytes);
        Edits::from_json(&text, lim, path)
    }

    /// Takes the index-only poses (a version 1 sidecar's) from `db`, as they are in it now;
    /// returns the edits (their indices) so taken, which [`adopted_note`] tells. An index beyond
    /// `db` stays index-only (and is refused when applied).
    pub fn adopt_poses(&mut self, db: &PoseDb) -> Vec<usize> {
        let mut taken = Vec::new();
        for (i, e) in self.edits.iter_mut().enumerate() {
            if let EditKind::Pose(p) = &mut e.kind
                && p.is_index_only()
                && p.index < db.p()
            {
                *p = PosePick::of(db, p.index);
                taken.push(i);
            }
        }
        taken
    }

    /// Writes the sidecar (atomically: a failed write leaves the old file).
    pub fn save(&self, path: &Path) -> Result<(), EditError> {
        crate::io::write_atomic(path, self.to_json().as_bytes()).map_err(|cause| EditError::Write { cause })
    }
}

/// What is said when [`Edits::adopt_poses`] took index-only poses (edits `taken` of `edits`,
/// read from `path`) from `db`: the sidecar does not say which database they were made with.
pub fn adopted_note(edits: &Edits, taken: &[usize], db: &PoseDb, path: &Path) -> String {
    let list: Vec<String> = taken
        .iter()
        .filter_map(|&i| match &edits.edits.get(i)?.kind {
            EditKind::Pose(p) => Some(format!("edit {i}: pose {}", p.index)),
            _ => None,
        })
        .collect();
    format!(
        "{} names database poses by index only ({}; an edits sidecar of version 1 does not say which database they are of): they were taken from this database (p = {}, {}), check them and save the edits to keep the poses themselves",
        crate::names::path(path),
        list.join(", "),
        db.p(),
        short(&db.header.payload_sha256)
    )
}

/// The sidecar beside a take: `<dir>/<stem>.edits.json`.
pub fn sidecar_path(take: &Path) -> PathBuf {
    let stem = take.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "take".into());
    take.with_file_name(format!("{stem}.edits.json"))
}

/// The sidecar of one hand's edits beside a take that holds both hands:
/// `<dir>/<stem>.<side>.edits.json` (the edits are per hand; a take of one hand keeps
/// [`sidecar_path`]).
pub fn hand_sidecar_path(take: &Path, side: crate::layout::Side) -> PathBuf {
    let stem = take.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "take".into());
    take.with_file_name(format!("{stem}.{side}.edits.json"))
}

/// The markers of `finger` in `markers` (database order) as (index, joint), base joint first
/// (an alignment marker on the finger's base joint is its pivot, never moved); `None` with
/// fewer than two.
fn finger_markers(layout: &HandLayout, markers: &[String], finger: Finger) -> Option<Vec<(usize, u8)>> {
    let mut v: Vec<(usize, u8)> = markers
        .iter()
        .enumerate()
        .filter_map(|(j, n)| match layout.place_of(n) {
            Some(Place::Finger { finger: g, joint }) if g == finger => Some((j, joint)),
            _ => None,
        })
        .collect();
    v.sort_by_key(|&(j, joint)| (joint, j));
    (v.len() >= 2).then_some(v)
}

/// The reconstruction `take` (world mm, alignment markers and database markers) with `edits`
/// applied. `world_from_wrist` is the reconstruction's wrist transform per frame, `scale` the
/// hand scale it applied to the database poses. Refuses edits that do not fit the take or the
/// database with every problem.
pub fn apply(
    take: &Take,
    world_from_wrist: &[Affine3A],
    db: &PoseDb,
    scale: f32,
    edits: &Edits,
) -> Result<Take, EditError> {
    let n = take.n_frames();
    if world_from_wrist.len() != n {
        return Err(EditError::WristFrames { transforms: world_from_wrist.len(), frames: n });
    }
    let problems = edits.problems(&Limits::new(n, db));
    if !problems.is_empty() {
        return Err(EditError::Rejected { problems });
    }
    let layout = &db.header.layout;
    // database marker j → its column in the take (the alignment markers are not edited)
    let cols: Vec<Option<usize>> = db
        .markers()
        .iter()
        .map(|name| if layout.align.contains(name) { None } else { take.marker_index(name) })
        .collect();
    let mut out = take.clone();
    for e in &edits.edits {
        let span = e.span(n);
        match &e.kind {
            EditKind::Pose(pick) => {
                // the pose kept in the edit, whatever database is loaded now
                let target: Vec<Option<Vec3>> =
                    db.markers().iter().map(|name| pick.get(name).map(|p| p * scale)).collect();
                blend_to(&mut out, e, span, &cols, world_from_wrist, &target);
            }
            EditKind::Hold => {
                let inv = world_from_wrist[e.first].inverse();
                let held: Vec<Option<Vec3>> = cols
                    .iter()
                    .map(|c| c.and_then(|c| out.get(e.first, c)).map(|p| inv.transform_point3(p)))
                    .collect();
                blend_to(&mut out, e, span, &cols, world_from_wrist, &held);
            }
            &EditKind::Finger { finger, curl_deg, spread_deg } => {
                let Some(members) = finger_markers(layout, db.markers(), finger) else { continue };
                // take columns, joints, and whether the marker is an alignment marker (kept)
                let cols_f: Vec<(usize, u8, bool)> = members
                    .iter()
                    .filter_map(|&(j, joint)| {
                        let name = &db.markers()[j];
                        take.marker_index(name).map(|c| (c, joint, layout.align.contains(name)))
                    })
                    .collect();
                if cols_f.len() < 2 {
                    continue;
                }
                for f in span {
                    let w = e.weight(f);
                    let world = world_from_wrist[f];
                    let inv = world.inverse();
                    let local: Vec<Option<Vec3>> = cols_f
                        .iter()
                        .map(|&(c, _, _)| out.get(f, c).map(|p| inv.transform_point3(p)))
                        .collect();
                    let (Some(base), Some(tip)) = (local[0], *local.last().unwrap_or(&None)) else {
                        continue;
                    };
                    let z = Vec3::Z;
                    let d = (tip - base).normalize_or_zero();
                    let across = z.cross(d).normalize_or_zero();
                    if across == Vec3::ZERO {
                        continue;
                    }
                    let rot = Quat::from_axis_angle(z, (spread_deg * w).to_radians())
                        * Quat::from_axis_angle(across, (curl_deg * w).to_radians());
                    let base_joint = cols_f[0].1;
                    for (k, &(c, joint, align)) in cols_f.iter().enumerate() {
                        let Some(p) = local[k] else { continue };
                        if joint == base_joint || align {
                            continue;
                        }
                        out.set(f, c, world.transform_point3(base + rot * (p - base)));
                    }
                }
            }
        }
    }
    Ok(out)
}

/// Moves every edited marker of the frames `span` towards `target` (wrist frame, database
/// marker order; `None` leaves the marker) by the edit's weight.
fn blend_to(
    out: &mut Take,
    e: &Edit,
    span: std::ops::Range<usize>,
    cols: &[Option<usize>],
    world_from_wrist: &[Affine3A],
    target: &[Option<Vec3>],
) {
    for f in span {
        let w = e.weight(f);
        if w <= 0.0 {
            continue;
        }
        for (j, c) in cols.iter().enumerate() {
            let (Some(c), Some(t)) = (*c, target[j]) else { continue };
            let goal = world_from_wrist[f].transform_point3(t);
            let p = match out.get(f, c) {
                Some(cur) if w < 1.0 => cur + (goal - cur) * w,
                _ => goal,
            };
            out.set(f, c, p);
        }
    }
}

/// The `k` database poses nearest to the observed markers of the frames `range`: for each
/// pose, the mean over the frames and the observed markers (`observed`, take columns of the
/// database markers, `None` where not observed) of the distance between the pose (in the
/// frame's wrist frame) and the observation; sorted by that error (mm), nearest first.
pub fn nearest_poses(
    take: &Take,
    world_from_wrist: &[Affine3A],
    db: &PoseDb,
    scale: f32,
    observed: &[Option<usize>],
    range: std::ops::RangeInclusive<usize>,
    k: usize,
) -> Vec<(usize, f32)> {
    let n = take.n_frames().min(world_from_wrist.len());
    let first = *range.start();
    let last = (*range.end()).min(n.saturating_sub(1));
    // local observations once per frame
    let mut obs: Vec<(usize, Vec3)> = Vec::new();
    for f in first..=last {
        if f >= n {
            break;
        }
        let inv = world_from_wrist[f].inverse();
        for (j, c) in observed.iter().enumerate() {
            if let Some(p) = c.and_then(|c| take.get(f, c)) {
                obs.push((j, inv.transform_point3(p)));
            }
        }
    }
    if obs.is_empty() {
        return Vec::new();
    }
    let mut scored: Vec<(usize, f32)> = (0..db.p())
        .map(|i| {
            let pose = db.pose(i);
            let s: f32 = obs.iter().map(|(j, p)| (Vec3::from_array(pose[*j]) * scale).distance(*p)).sum();
            (i, s / obs.len() as f32)
        })
        .collect();
    scored.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    scored.truncate(k);
    scored
}

/// How far database pose `pose` is from the result `take` where a pose edit over
/// `first..=last` starts and ends: the largest distance of an edited marker between the pose (in
/// the frame's wrist frame) and the result at frames `first` and `last` (mm). What the blend has
/// to bridge, so a small one blends in without a jump.
pub fn pose_jump_mm(
    take: &Take,
    world_from_wrist: &[Affine3A],
    db: &PoseDb,
    scale: f32,
    pose: usize,
    first: usize,
    last: usize,
) -> f32 {
    let align = &db.header.layout.align;
    let mut worst = 0.0f32;
    for f in [first, last] {
        let (Some(w), true) = (world_from_wrist.get(f), pose < db.p()) else { continue };
        for (j, name) in db.markers().iter().enumerate() {
            if align.contains(name) {
                continue;
            }
            if let Some(p) = take.marker_index(name).and_then(|c| take.get(f, c)) {
                let goal = w.transform_point3(Vec3::from_array(db.pose(pose)[j]) * scale);
                worst = worst.max(goal.distance(p));
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim() -> Limits {
        Limits {
            frames: 200,
            poses: 10,
            fingers: vec![Finger::Index, Finger::Thumb],
            markers: vec!["I1".into(), "T1".into()],
        }
    }

    fn pick(index: usize) -> PosePick {
        PosePick {
            index,
            database: Some("0123456789abcdef".into()),
            markers: vec!["T1".into(), "I1".into(), "X".into()],
            pose_mm: vec![[1.5, -2.25, 80.0], [0.1, 0.2, 0.3], [1e-7, 3.0e4, -5.0]],
        }
    }

    #[test]
    fn a_hand_sidecar_names_its_hand_beside_the_take() {
        let take = Path::new("/caps/BendDual.csv");
        assert_eq!(sidecar_path(take), Path::new("/caps/BendDual.edits.json"));
        let left = hand_sidecar_path(take, crate::layout::Side::Left);
        assert_eq!(left, Path::new("/caps/BendDual.left.edits.json"));
        let right = hand_sidecar_path(take, crate::layout::Side::Right);
        assert_eq!(right, Path::new("/caps/BendDual.right.edits.json"));
    }

    #[test]
    fn the_sidecar_round_trips() {
        let e = Edits {
            edits: vec![
                Edit { first: 100, last: 160, blend: 12, kind: EditKind::Pose(pick(7)) },
                Edit { first: 0, last: 5, blend: 0, kind: EditKind::Hold },
                Edit {
                    first: 20,
                    last: 30,
                    blend: 3,
                    kind: EditKind::Finger { finger: Finger::Index, curl_deg: 12.5, spread_deg: -4.0 },
                },
            ],
        };
        let text = e.to_json();
        assert!(text.contains("\"version\": 2") && text.contains("\"kind\": \"finger\""), "{text}");
        assert!(
            text.contains("\"database\": \"0123456789abcdef\"") && text.contains("\"pose_mm\""),
            "{text}"
        );
        let back = Edits::from_json(&text, &lim(), Path::new("t.edits.json")).unwrap();
        assert_eq!(back, e, "the pose itself, bit for bit");
        assert_eq!(e.edits[0].kind.label(), "pose 7 (database 01234567)");
    }

    /// Issue 24: a pose edit kept only an index, so after a rebuild at another p "pose 24" was
    /// another pose. A version 1 sidecar still loads, index-only; such a pose is never applied
    /// until taken from a database, and a kept pose must hold every marker the database edits.
    #[test]
    fn a_version_1_pose_is_index_only_and_a_kept_pose_must_hold_every_edited_marker() {
        let v1 =
            r#"{"version": 1, "edits": [{"first": 1, "last": 5, "blend": 1, "kind": "pose", "pose": 3}]}"#;
        let e = Edits::from_json(v1, &lim(), Path::new("old.edits.json")).unwrap();
        assert_eq!(e.edits[0].kind, EditKind::Pose(PosePick::index_only(3)));
        assert_eq!(e.edits[0].kind.label(), "pose 3 (by index only)");
        let p = e.problems(&lim());
        assert_eq!(p.len(), 1, "{p:?}");
        assert!(p[0].to_string().starts_with("edit 0: pose 3 is named by index only"), "{}", p[0]);
        // version 1 still checks the index against the database it is loaded with
        let far = v1.replace("\"pose\": 3", "\"pose\": 12");
        let e = Edits::from_json(&far, &lim(), Path::new("old.edits.json")).unwrap_err();
        assert!(e.to_string().contains("pose 12 is not in the database (0..=9)"), "{e}");
        // a version 2 pose lacking a marker of the database, or with a bad position
        let mut short = pick(2);
        short.markers.remove(0);
        short.pose_mm.remove(0);
        short.pose_mm[1] = [f32::INFINITY, 0.0, 0.0];
        let e = Edits { edits: vec![Edit { first: 1, last: 2, blend: 0, kind: EditKind::Pose(short) }] };
        let p: Vec<String> = e.problems(&lim()).iter().map(|p| p.to_string()).collect();
        assert_eq!(p.len(), 2, "{p:?}");
        assert!(p[0].starts_with("edit 0: pose 2: marker \"X\" at [inf, 0.0, 0.0] mm"), "{p:?}");
        assert_eq!(p[1], "edit 0: pose 2 holds no position for 1 of the database's 2 edited markers: T1");
    }

    #[test]
    fn every_problem_of_a_sidecar_is_named_with_its_edit_and_the_file() {
        let text = r#"{"version": 1, "edits": [
            {"first": 100, "last": 260, "blend": 12, "kind": "pose", "pose": 3},
            {"first": 10, "last": 20, "blend": -2, "kind": "pose", "pose": 10},
            {"first": 10, "last": 20, "blend": 900, "kind": "finger", "finger": "toe", "curl_deg": 5},
            {"first": 10, "last": 20, "blend": 2, "kind": "finger", "finger": "ring"},
            {"first": 10, "last": 20, "blend": 2, "kind": "wiggle"}
        ]}"#;
        let e = Edits::from_json(text, &lim(), Path::new("/x/take.edits.json")).unwrap_err();
        let EditError::Invalid { problems, .. } = &e else { panic!("{e}") };
        let idx: Vec<usize> = problems.iter().map(|p| p.index).collect();
        assert_eq!(idx, vec![0, 1, 1, 2, 2, 3, 4], "{e}");
        let s = e.to_string();
        assert!(s.starts_with("7 invalid edit(s): edit 0: frames 100..=260"), "{s}");
        for part in [
            "blend -2 frames is negative",
            "pose 10 is not in the database (0..=9)",
            "blend 900 frames is longer",
            "unknown finger \"toe\"",
            "finger \"ring\" has fewer than two markers",
            "unknown kind \"wiggle\"",
        ] {
            assert!(s.contains(part), "{part}: {s}");
        }
        assert!(s.ends_with("/x/take.edits.json"), "{s}");
        // a NaN angle (reachable from the app, JSON has no NaN)
        let nan = Edits {
            edits: vec![Edit {
                first: 1,
                last: 2,
                blend: 1,
                kind: EditKind::Finger { finger: Finger::Index, curl_deg: f32::NAN, spread_deg: 0.0 },
            }],
        };
        let p = nan.problems(&lim());
        assert_eq!(p.len(), 1);
        assert!(p[0].to_string().starts_with("edit 0: curl_deg NaN is not a finite angle"), "{}", p[0]);
    }

    #[test]
    fn a_corrupt_or_other_version_sidecar_is_one_error() {
        let p = Path::new("c.edits.json");
        let e = Edits::from_json("{\"version\": 1, \"edits\": [ {\"first\": 1,", &lim(), p).unwrap_err();
        assert!(matches!(e, EditError::Parse { line: 1, .. }), "{e}");
        assert!(e.to_string().starts_with("not an edits sidecar (JSON) at line 1, column"), "{e}");
        assert!(e.to_string().ends_with("c.edits.json"), "{e}");
        let e = Edits::from_json("{\"version\": 3, \"edits\": []}", &lim(), p).unwrap_err();
        assert_eq!(e.to_string(), "edits sidecar version 3, this build reads versions 1 to 2: c.edits.json");
        let e = Edits::from_json("{\"version\": 1, \"edits\": [{\"first\": 1, \"last\": 2, \"blend\": 1, \"kind\": \"hold\", \"colour\": 3}]}", &lim(), p).unwrap_err();
        assert!(e.to_string().contains("unknown field `colour`"), "{e}");
        let e = Edits::load(Path::new("/nonexistent/a.edits.json"), &lim()).unwrap_err();
        assert!(
            e.to_string().starts_with("cannot read the edits: ")
                && e.to_string().ends_with("/nonexistent/a.edits.json"),
            "{e}"
        );
    }

    #[test]
    fn the_weight_is_one_on_the_range_and_eases_to_zero_past_the_blend() {
        let e = Edit { first: 100, last: 160, blend: 12, kind: EditKind::Hold };
        assert_eq!(e.weight(87), 0.0);
        assert_eq!(e.weight(174), 0.0);
        assert!(e.weight(88) > 0.0 && e.weight(88) < 0.02);
        assert_eq!((e.weight(100), e.weight(130), e.weight(160)), (1.0, 1.0, 1.0));
        for f in 88..100 {
            assert!(e.weight(f) < e.weight(f + 1), "rising at {f}");
            assert!((e.weight(f) - e.weight(260 - f)).abs() < 1e-6, "symmetric at {f}");
        }
        assert_eq!(e.span(1000), 88..173);
        assert_eq!(e.span(120), 88..120);
        assert_eq!(sidecar_path(Path::new("/a/b/take.bvh")), Path::new("/a/b/take.edits.json"));
    }
}
