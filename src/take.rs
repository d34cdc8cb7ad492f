//! The take model every layer speaks: named markers, frames × markers of positions in the
//! project's convention, an explicit missing mask, the rate, where the take came from and the
//! hand ([`Side`]) its file says the markers are of.
//!
//! # Convention (the one place units and axes are converted)
//!
//! Every [`Take`] holds positions in **millimetres**, in a **right-handed, Y-up** world.
//! Importers produce a [`RawTake`] in the file's own units and axes; [`Take::from_raw`] is the
//! only conversion. The table of source up axes:
//!
//! | source up axis ([`UpAxis`]) | project `(x, y, z)` from source `(x, y, z)` | typical sources |
//! |---|---|---|
//! | `Y` | `( x,  y,  z)` | BVH, TRC (OpenSim), Motive CSV |
//! | `Z` | `( x,  z, -y)` | C3D (default), Qualisys TSV, NOKOV CSV |
//! | `X` | `( y,  x, -z)` | rare; some C3D `POINT:X_SCREEN` settings |
//!
//! Each mapping is a proper rotation (determinant +1), so handedness is kept. Units: `mm`, `cm`,
//! `m`, `dm`, `in`, `ft` and a free scale factor ([`Units::Scale`]) for files such as BVH that
//! carry no unit.
//!
//! A take's rate is a positive number of at most [`MAX_RATE_HZ`]: every filter window and fade
//! is given at 120 Hz and scaled to the rate, so a broken header (a BVH `Frame Time:
//! 0.000000001`) must not reach them.
//!
//! Missing samples are never encoded as 0 or NaN inside a validated take: `pos_mm` holds 0 there
//! and `present` is `false`. Algorithms must consult [`Take::is_present`] (or [`Take::frame`]).

use std::ops::Range;
use std::path::PathBuf;

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Which hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Side {
    Left,
    Right,
}

impl std::fmt::Display for Side {
    /// `left` / `right`, as in messages, the `--json` output and the marker files' side field.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Side::Left => "left",
            Side::Right => "right",
        })
    }
}

impl Side {
    /// The side a file states (`left` / `right`, any case, blanks around ignored).
    pub fn parse(s: &str) -> Option<Side> {
        match s.trim().to_ascii_lowercase().as_str() {
            "left" => Some(Side::Left),
            "right" => Some(Side::Right),
            _ => None,
        }
    }
}

/// The highest frame rate a take may have (Hz). Motion capture runs at most a few kHz
/// (high-speed optical systems at reduced resolution, inertial sensors at about 1 kHz), so a
/// higher rate is a broken header; the bound keeps the windows scaled to the rate (filters,
/// fades) to a few thousand samples instead of millions.
pub const MAX_RATE_HZ: f64 = 10_000.0;

/// The largest coordinate a take may hold, in mm from the origin (1 km). Capture volumes span
/// tens of metres, and past 1 km an f32 no longer resolves a tenth of a millimetre, so a larger
/// value is a broken sample (a `1e30` placeholder) and refused. The bound is what keeps every
/// sum of squares finite: a wrist-frame coordinate is then at most `2·sqrt(3)·10⁶` mm, a squared
/// pose distance over M markers at most `M · 5·10¹³` mm², far inside f32 for any M, and the
/// clustering's inertia far inside f64.
pub const MAX_POS_MM: f32 = 1_000_000.0;

/// The vertical axis of a source file, converted once into the project's Y-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum UpAxis {
    X,
    Y,
    Z,
}

impl UpAxis {
    /// Maps a source-space vector into the project's Y-up right-handed space (see module table).
    pub fn to_project(self, v: [f32; 3]) -> [f32; 3] {
        let [x, y, z] = v;
        match self {
            UpAxis::Y => [x, y, z],
            UpAxis::Z => [x, z, -y],
            UpAxis::X => [y, x, -z],
        }
    }
}

/// Length units as read from a file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Units {
    Mm,
    Cm,
    Dm,
    M,
    In,
    Ft,
    /// No unit in the file: multiply by this to get millimetres.
    Scale(f32),
}

impl Units {
    /// Parses the unit strings files use (`mm`, `millimeters`, `m`, `meters`, `cm`, ...).
    pub fn parse(s: &str) -> Option<Units> {
        let t = s.trim().trim_matches('\0').trim().to_ascii_lowercase();
        Some(match t.as_str() {
            "mm" | "millimeter" | "millimeters" | "millimetre" | "millimetres" => Units::Mm,
            "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres" => Units::Cm,
            "dm" | "decimeter" | "decimeters" => Units::Dm,
            "m" | "meter" | "meters" | "metre" | "metres" => Units::M,
            "in" | "inch" | "inches" => Units::In,
            "ft" | "foot" | "feet" => Units::Ft,
            _ => return None,
        })
    }

    /// Millimetres per source unit.
    pub fn mm_per_unit(self) -> f32 {
        match self {
            Units::Mm => 1.0,
            Units::Cm => 10.0,
            Units::Dm => 100.0,
            Units::M => 1000.0,
            Units::In => 25.4,
            Units::Ft => 304.8,
            Units::Scale(s) => s,
        }
    }

    /// A short label for reports (`mm`, `m`, `x10`...).
    pub fn label(self) -> String {
        match self {
            Units::Mm => "mm".into(),
            Units::Cm => "cm".into(),
            Units::Dm => "dm".into(),
            Units::M => "m".into(),
            Units::In => "in".into(),
            Units::Ft => "ft".into(),
            Units::Scale(s) => format!("unitless (x{s} to mm)"),
        }
    }
}

/// How a take's unit was decided: the loader's decision ([`crate::io::units`]), kept with the
/// take so that reports can say it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct UnitsFrom {
    pub how: UnitsHow,
    /// The unit the file declares, or the format's unit when it declares none.
    pub file: Option<Units>,
    /// The proportion measured and its length in mm in the unit decided (`None`: nothing
    /// measurable: no hand or body the names identify).
    pub measure: Option<(Proportion, f32)>,
}

/// Where a take's unit comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnitsHow {
    /// The file declares it (C3D `POINT:UNITS`, TRC `Units`, Motive `Length Units`).
    #[default]
    Declared,
    /// The format's unit: the file declares none (BVH, per-column CSV, Qualisys TSV).
    Format,
    /// Inferred from human proportions (the file declares none, or one they contradict).
    Inferred,
    /// Given by the caller (`--units`, the app).
    Given,
}

/// A human proportion a unit is inferred from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Proportion {
    /// Wrist to middle fingertip.
    Hand,
    /// Top of the head to the foot.
    Body,
}

/// A take as an importer read it: the file's units and axes, non-finite values allowed.
///
/// `pos` is frame-major: sample `(frame f, marker m)` is `pos[f * markers.len() + m]`.
/// `present[i] == false` marks a sample the file flags missing (residual < 0, empty cell...);
/// non-finite coordinates are treated as missing by [`Take::from_raw`] as well.
#[derive(Debug, Clone)]
pub struct RawTake {
    pub format: &'static str,
    pub markers: Vec<String>,
    pub rate_hz: f64,
    pub first_frame: i64,
    pub units: Units,
    pub up: UpAxis,
    pub pos: Vec<[f32; 3]>,
    pub present: Vec<bool>,
    pub source: Option<PathBuf>,
    /// The hand the file states its markers are of (TRC and C3D files written by this program
    /// record it), `None` when it states none.
    pub side: Option<Side>,
}

/// One problem found while validating a [`RawTake`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TakeProblem {
    #[error("marker name {name:?} appears {count} times")]
    DuplicateMarker { name: String, count: usize },
    #[error("a marker has an empty name (column {index})")]
    EmptyMarkerName { index: usize },
    #[error("frame rate {rate_hz} Hz is not a positive number")]
    BadRate { rate_hz: f64 },
    #[error(
        "frame rate {rate_hz} Hz is above the {max_hz} Hz a take may have (motion capture runs at most a few kHz)"
    )]
    RateTooHigh { rate_hz: f64, max_hz: f64 },
    #[error("{got} samples for {frames} frames x {markers} markers")]
    ShapeMismatch { got: usize, frames: usize, markers: usize },
    #[error("the take has no markers")]
    NoMarkers,
    #[error("the take has no frames")]
    NoFrames,
    #[error("unit scale {scale} (to mm) is not a positive number")]
    BadScale { scale: f32 },
    #[error(
        "marker {marker:?} at frame index {frame} is at {} mm, beyond the ±{max_mm} mm a take may hold ({count} such samples)",
        short(*value_mm)
    )]
    OutOfRange { marker: String, frame: usize, value_mm: f64, max_mm: f32, count: usize },
}

/// Errors of the take model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TakeError {
    /// Everything wrong with a raw take, collected (not just the first problem).
    #[error("invalid take: {}{}", join_problems(problems), source_suffix(file))]
    Invalid { problems: Vec<TakeProblem>, file: Option<PathBuf> },
    #[error("unknown marker {name:?}; the take has: {}", valid.join(", "))]
    UnknownMarker { name: String, valid: Vec<String> },
    #[error("frame range {start}..{end} is outside the take's {frames} frames")]
    BadRange { start: usize, end: usize, frames: usize },
    /// [`Take::join`]: the parts do not cover the same frames.
    #[error("the takes do not share one timeline: their {what} differ ({first} against {other})")]
    JoinMismatch { what: &'static str, first: String, other: String },
    /// [`Take::join`]: a marker name in two parts.
    #[error("cannot join takes: marker {name:?} is in two of them")]
    JoinRepeated { name: String },
}

/// A coordinate in few digits: `1e30`, `-3.4e38`, `2000000`.
fn short(v: f64) -> String {
    let f = v as f32;
    if f.is_finite() && f.abs() < 1e9 {
        format!("{f}")
    } else if f.is_finite() {
        format!("{f:e}")
    } else {
        // beyond f32 (a finite value in metres, say): the seven digits an f32 would show
        let s = format!("{v:.6e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.')),
            None => s,
        }
    }
}

fn join_problems(p: &[TakeProblem]) -> String {
    p.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; ")
}

fn source_suffix(s: &Option<PathBuf>) -> String {
    match s {
        Some(p) => format!(" in {}", crate::names::path(p)),
        None => String::new(),
    }
}

/// A validated take: millimetres, Y-up right-handed, explicit missing mask.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Take {
    /// Format it was read from (`c3d`, `trc`, `bvh`, ...), or `generated`.
    pub format: String,
    /// Unique marker names in file order.
    pub markers: Vec<String>,
    pub rate_hz: f64,
    /// Frame number of the first frame as the file counts it.
    pub first_frame: i64,
    /// Units as read from the source (positions are already converted to mm).
    pub units_read: Units,
    /// Up axis of the source (positions are already converted to Y-up).
    pub up_read: UpAxis,
    /// How `units_read` was decided.
    #[serde(default)]
    pub units_from: UnitsFrom,
    /// Frame-major positions in mm; 0 where `present` is false.
    pos_mm: Vec<[f32; 3]>,
    present: Vec<bool>,
    pub source: Option<PathBuf>,
    /// What the reader changed to read the file, one line each (a C3D's repeated labels made
    /// unique); `inspect` shows them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// The hand the file states its markers are of ([`RawTake::side`]); a reconstruction's
    /// output records the database's, so the marker files it is written to keep it.
    #[serde(default)]
    pub side: Option<Side>,
}

impl Take {
    /// The one conversion from a file's raw form: validates (collecting every problem; the rate
    /// must be positive and at most [`MAX_RATE_HZ`]),
    /// converts units to mm and axes to Y-up in place, and flags non-finite samples missing
    /// (a finite value beyond [`MAX_POS_MM`] once in mm is an error naming the first such
    /// sample's marker and frame, [`TakeProblem::OutOfRange`]). Every reader's take passes
    /// here, so no format can hand the clustering a sample whose square overflows.
    pub fn from_raw(raw: RawTake) -> Result<Take, TakeError> {
        let RawTake { format, markers, rate_hz, first_frame, units, up, mut pos, mut present, source, side } =
            raw;
        let mut problems = Vec::new();
        if markers.is_empty() {
            problems.push(TakeProblem::NoMarkers);
        }
        let mut seen: std::collections::HashMap<&str, usize> = Default::default();
        for (i, m) in markers.iter().enumerate() {
            if m.trim().is_empty() {
                problems.push(TakeProblem::EmptyMarkerName { index: i });
            }
            *seen.entry(m.as_str()).or_default() += 1;
        }
        let mut dups: Vec<_> = seen.into_iter().filter(|(_, c)| *c > 1).collect();
        dups.sort();
        for (name, count) in dups {
            problems.push(TakeProblem::DuplicateMarker { name: name.to_string(), count });
        }
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            problems.push(TakeProblem::BadRate { rate_hz });
        } else if rate_hz > MAX_RATE_HZ {
            problems.push(TakeProblem::RateTooHigh { rate_hz, max_hz: MAX_RATE_HZ });
        }
        if let Units::Scale(scale) = units
            && !(scale.is_finite() && scale > 0.0)
        {
            problems.push(TakeProblem::BadScale { scale });
        }
        let n_m = markers.len().max(1);
        let frames = pos.len() / n_m;
        if !markers.is_empty() && (pos.len() % n_m != 0 || present.len() != pos.len()) {
            problems.push(TakeProblem::ShapeMismatch { got: pos.len(), frames, markers: markers.len() });
        }
        if pos.is_empty() {
            problems.push(TakeProblem::NoFrames);
        }
        if !problems.is_empty() {
            return Err(TakeError::Invalid { problems, file: source });
        }
        let k = units.mm_per_unit();
        // (first sample index, its largest coordinate in mm, count) of finite values beyond
        // the bound once in mm
        let mut overflow: Option<(usize, f64, usize)> = None;
        for (i, (p, ok)) in pos.iter_mut().zip(present.iter_mut()).enumerate() {
            if *ok && p.iter().all(|c| c.is_finite()) {
                let q = up.to_project(*p);
                let mm = [q[0] * k, q[1] * k, q[2] * k];
                if !mm.iter().all(|c| c.abs() <= MAX_POS_MM) {
                    // in f64, where a file's finite f32 times the unit cannot overflow
                    let far = q
                        .iter()
                        .map(|&c| c as f64 * k as f64)
                        .fold(0.0, |a: f64, c| if c.abs() > a.abs() { c } else { a });
                    let o = overflow.get_or_insert((i, far, 0));
                    o.2 += 1;
                    *ok = false;
                    *p = [0.0; 3];
                } else {
                    *p = mm;
                }
            } else {
                *ok = false;
                *p = [0.0; 3];
            }
        }
        if let Some((i, value_mm, count)) = overflow {
            let problem = TakeProblem::OutOfRange {
                marker: markers[i % n_m].clone(),
                frame: i / n_m,
                value_mm,
                max_mm: MAX_POS_MM,
                count,
            };
            return Err(TakeError::Invalid { problems: vec![problem], file: source });
        }
        Ok(Take {
            format: format.to_string(),
            markers,
            rate_hz,
            first_frame,
            units_read: units,
            up_read: up,
            units_from: UnitsFrom::default(),
            pos_mm: pos,
            present,
            source,
            notes: Vec::new(),
            side,
        })
    }

    /// The take as if its file had been in `units` instead of `units_read`: every position
    /// rescaled (in f64, so within an f32 step of reading the file in `units`) and checked
    /// against [`MAX_POS_MM`] again, as [`Take::from_raw`] does. The other conversion of a
    /// take's positions, used by the loader once the unit is decided ([`crate::io::units`]).
    pub fn reunit(mut self, units: Units, from: UnitsFrom) -> Result<Take, TakeError> {
        let k = units.mm_per_unit() as f64 / self.units_read.mm_per_unit() as f64;
        if !(k.is_finite() && k > 0.0) {
            let problems = vec![TakeProblem::BadScale { scale: units.mm_per_unit() }];
            return Err(TakeError::Invalid { problems, file: self.source });
        }
        if k != 1.0 {
            let n_m = self.markers.len().max(1);
            let mut overflow: Option<(usize, f64, usize)> = None;
            for (i, p) in self.pos_mm.iter_mut().enumerate() {
                let mm = p.map(|c| c as f64 * k);
                if let Some(far) = mm.iter().copied().find(|c| c.abs() > MAX_POS_MM as f64) {
                    overflow.get_or_insert((i, far, 0)).2 += 1;
                }
                *p = mm.map(|c| c as f32);
            }
            if let Some((i, value_mm, count)) = overflow {
                let problem = TakeProblem::OutOfRange {
                    marker: self.markers[i % n_m].clone(),
                    frame: i / n_m,
                    value_mm,
                    max_mm: MAX_POS_MM,
                    count,
                };
                return Err(TakeError::Invalid { problems: vec![problem], file: self.source });
            }
        }
        self.units_read = units;
        self.units_from = from;
        Ok(self)
    }

    /// Builds a take directly in the project's convention (mm, Y-up). `None` = missing.
    pub fn from_mm(
        markers: Vec<String>,
        rate_hz: f64,
        frames: Vec<Vec<Option<Vec3>>>,
    ) -> Result<Take, TakeError> {
        let n = markers.len();
        let mut pos = Vec::with_capacity(frames.len() * n);
        let mut present = Vec::with_capacity(frames.len() * n);
        let mut bad_shape = None;
        for f in &frames {
            if f.len() != n {
                bad_shape = Some(f.len());
            }
            for p in f {
                match p {
                    Some(v) => {
                        pos.push(v.to_array());
                        present.push(true);
                    }
                    None => {
                        pos.push([0.0; 3]);
                        present.push(false);
                    }
                }
            }
        }
        if let Some(got) = bad_shape {
            return Err(TakeError::Invalid {
                problems: vec![TakeProblem::ShapeMismatch { got, frames: frames.len(), markers: n }],
                file: None,
            });
        }
        Take::from_raw(RawTake {
            format: "generated",
            markers,
            rate_hz,
            first_frame: 1,
            units: Units::Mm,
            up: UpAxis::Y,
            pos,
            present,
            source: None,
            side: None,
        })
    }

    pub fn n_frames(&self) -> usize {
        self.pos_mm.len() / self.markers.len()
    }

    pub fn n_markers(&self) -> usize {
        self.markers.len()
    }

    pub fn duration_s(&self) -> f64 {
        self.n_frames() as f64 / self.rate_hz
    }

    /// Index of a marker by exact name.
    pub fn marker_index(&self, name: &str) -> Option<usize> {
        self.markers.iter().position(|m| m == name)
    }

    /// Indices of several markers; an unknown name is an error listing the valid ones.
    pub fn marker_indices<S: AsRef<str>>(&self, names: &[S]) -> Result<Vec<usize>, TakeError> {
        names
            .iter()
            .map(|n| {
                self.marker_index(n.as_ref()).ok_or_else(|| TakeError::UnknownMarker {
                    name: n.as_ref().to_string(),
                    valid: self.markers.clone(),
                })
            })
            .collect()
    }

    /// Position in mm of marker `m` at frame `f`, or `None` where missing.
    #[inline]
    pub fn get(&self, f: usize, m: usize) -> Option<Vec3> {
        let i = f * self.markers.len() + m;
        if self.present[i] { Some(Vec3::from_array(self.pos_mm[i])) } else { None }
    }

    #[inline]
    pub fn is_present(&self, f: usize, m: usize) -> bool {
        self.present[f * self.markers.len() + m]
    }

    /// Raw rows of one frame: positions (0 where missing) and the mask.
    pub fn frame(&self, f: usize) -> (&[[f32; 3]], &[bool]) {
        let n = self.markers.len();
        (&self.pos_mm[f * n..(f + 1) * n], &self.present[f * n..(f + 1) * n])
    }

    /// All positions, frame-major (0 where missing).
    pub fn positions_mm(&self) -> &[[f32; 3]] {
        &self.pos_mm
    }

    /// The whole missing mask, frame-major (`true` = present).
    pub fn present_mask(&self) -> &[bool] {
        &self.present
    }

    /// Fraction of frames in which marker `m` is missing.
    pub fn missing_fraction(&self, m: usize) -> f64 {
        let n = self.n_frames();
        let missing = (0..n).filter(|&f| !self.is_present(f, m)).count();
        missing as f64 / n as f64
    }

    /// Marks one sample missing (used by occlusion simulations).
    pub fn set_missing(&mut self, f: usize, m: usize) {
        let i = f * self.markers.len() + m;
        self.present[i] = false;
        self.pos_mm[i] = [0.0; 3];
    }

    /// Sets one sample (mm, project axes).
    pub fn set(&mut self, f: usize, m: usize, p: Vec3) {
        let i = f * self.markers.len() + m;
        self.present[i] = p.is_finite();
        self.pos_mm[i] = if p.is_finite() { p.to_array() } else { [0.0; 3] };
    }

    /// A new take with only the named markers, in the order given.
    pub fn select_markers<S: AsRef<str>>(&self, names: &[S]) -> Result<Take, TakeError> {
        let idx = self.marker_indices(names)?;
        let n = self.markers.len();
        let frames = self.n_frames();
        let mut pos = Vec::with_capacity(frames * idx.len());
        let mut present = Vec::with_capacity(frames * idx.len());
        for f in 0..frames {
            for &m in &idx {
                pos.push(self.pos_mm[f * n + m]);
                present.push(self.present[f * n + m]);
            }
        }
        Ok(Take {
            markers: idx.iter().map(|&i| self.markers[i].clone()).collect(),
            pos_mm: pos,
            present,
            ..self.clone_meta()
        })
    }

    /// A new take with frames `range` (0-based indices into this take).
    pub fn select_frames(&self, range: Range<usize>) -> Result<Take, TakeError> {
        let frames = self.n_frames();
        if range.start >= range.end || range.end > frames {
            return Err(TakeError::BadRange { start: range.start, end: range.end, frames });
        }
        let n = self.markers.len();
        Ok(Take {
            first_frame: self.first_frame + range.start as i64,
            pos_mm: self.pos_mm[range.start * n..range.end * n].to_vec(),
            present: self.present[range.start * n..range.end * n].to_vec(),
            markers: self.markers.clone(),
            ..self.clone_meta()
        })
    }

    /// One take holding the markers of `parts`, in order: the reconstructions of each hand of
    /// one capture joined into the take the marker writers and the fit read, so both hands go
    /// into one file and one animation. The parts must cover the same frames (count, rate and
    /// first frame) and share no marker name; the side is kept where every part states the same
    /// one, else none (a file of both hands states no single side).
    pub fn join(parts: &[&Take]) -> Result<Take, TakeError> {
        let Some(first) = parts.first() else {
            return Err(TakeError::Invalid { problems: vec![TakeProblem::NoMarkers], file: None });
        };
        Take::same_frames(parts)?;
        let mut seen = std::collections::HashSet::new();
        for t in parts {
            if let Some(m) = t.markers.iter().find(|m| !seen.insert(m.as_str())) {
                return Err(TakeError::JoinRepeated { name: m.clone() });
            }
        }
        let frames = first.n_frames();
        let n: usize = parts.iter().map(|t| t.n_markers()).sum();
        let mut pos = Vec::with_capacity(frames * n);
        let mut present = Vec::with_capacity(frames * n);
        for f in 0..frames {
            for t in parts {
                let (p, k) = t.frame(f);
                pos.extend_from_slice(p);
                present.extend_from_slice(k);
            }
        }
        let side = first.side.filter(|s| parts.iter().all(|t| t.side == Some(*s)));
        Ok(Take {
            markers: parts.iter().flat_map(|t| t.markers.iter().cloned()).collect(),
            pos_mm: pos,
            present,
            side,
            ..first.clone_meta()
        })
    }

    /// Refuses takes that do not cover the same frames (count, rate and first frame): what
    /// [`Take::join`] needs, and what hands fitted from a file each into one animation need to
    /// share one timeline.
    pub fn same_frames(parts: &[&Take]) -> Result<(), TakeError> {
        let Some(first) = parts.first() else { return Ok(()) };
        for t in parts {
            let checks: [(&'static str, String, String); 3] = [
                ("frame counts", first.n_frames().to_string(), t.n_frames().to_string()),
                ("rates", format!("{} Hz", first.rate_hz), format!("{} Hz", t.rate_hz)),
                ("first frames", first.first_frame.to_string(), t.first_frame.to_string()),
            ];
            if let Some((what, a, b)) = checks.into_iter().find(|(_, a, b)| a != b) {
                return Err(TakeError::JoinMismatch { what, first: a, other: b });
            }
        }
        Ok(())
    }

    fn clone_meta(&self) -> Take {
        Take {
            format: self.format.clone(),
            markers: Vec::new(),
            rate_hz: self.rate_hz,
            first_frame: self.first_frame,
            units_read: self.units_read,
            up_read: self.up_read,
            units_from: self.units_from.clone(),
            pos_mm: Vec::new(),
            present: Vec::new(),
            source: self.source.clone(),
            notes: self.notes.clone(),
            side: self.side,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn join_puts_each_parts_markers_side_by_side_frame_by_frame() {
        let v = |x: f32| Some(Vec3::new(x, 0.0, 0.0));
        let mut a = Take::from_mm(vec!["L1".into()], 60.0, vec![vec![v(1.0)], vec![None]]).unwrap();
        let mut b = Take::from_mm(
            vec!["R1".into(), "R2".into()],
            60.0,
            vec![vec![v(2.0), v(3.0)], vec![v(4.0), None]],
        )
        .unwrap();
        a.side = Some(Side::Left);
        b.side = Some(Side::Right);
        let j = Take::join(&[&a, &b]).unwrap();
        assert_eq!(j.markers, ["L1", "R1", "R2"]);
        assert_eq!(j.get(0, 0), v(1.0));
        assert_eq!(j.get(0, 2), v(3.0));
        assert_eq!(j.get(1, 0), None);
        assert_eq!(j.get(1, 1), v(4.0));
        assert_eq!(j.get(1, 2), None);
        assert_eq!(j.side, None, "two sides: none stated");
        b.side = Some(Side::Left);
        assert_eq!(Take::join(&[&a, &b]).unwrap().side, Some(Side::Left));
        let e = Take::join(&[&a, &a]).unwrap_err();
        assert!(e.to_string().contains("\"L1\" is in two"), "{e}");
        let short = b.select_frames(0..1).unwrap();
        let e = Take::join(&[&a, &short]).unwrap_err();
        assert!(e.to_string().contains("frame counts differ (2 against 1)"), "{e}");
    }

    fn raw(markers: &[&str], pos: Vec<[f32; 3]>) -> RawTake {
        let present = vec![true; pos.len()];
        RawTake {
            format: "test",
            markers: markers.iter().map(|s| s.to_string()).collect(),
            rate_hz: 100.0,
            first_frame: 1,
            units: Units::M,
            up: UpAxis::Z,
            pos,
            present,
            source: None,
            side: None,
        }
    }

    #[test]
    fn converts_units_and_z_up_once() {
        let t = Take::from_raw(raw(&["a"], vec![[1.0, 2.0, 3.0]])).unwrap();
        assert_eq!(t.get(0, 0), Some(Vec3::new(1000.0, 3000.0, -2000.0)));
    }

    #[test]
    fn up_axis_maps_are_rotations() {
        for up in [UpAxis::X, UpAxis::Y, UpAxis::Z] {
            let c = |v| Vec3::from_array(up.to_project(v));
            let (x, y, z) = (c([1., 0., 0.]), c([0., 1., 0.]), c([0., 0., 1.]));
            assert!((x.cross(y).dot(z) - 1.0).abs() < 1e-6, "{up:?} is not a rotation");
        }
        // the source's up axis becomes +Y
        assert_eq!(UpAxis::Z.to_project([0., 0., 1.]), [0., 1., 0.]);
        assert_eq!(UpAxis::X.to_project([1., 0., 0.]), [0., 1., 0.]);
    }

    #[test]
    fn collects_every_problem() {
        let mut r = raw(&["a", "a", ""], vec![[0.0; 3]; 4]);
        r.rate_hz = f64::NAN;
        let Err(TakeError::Invalid { problems, .. }) = Take::from_raw(r) else { panic!() };
        assert!(problems.contains(&TakeProblem::DuplicateMarker { name: "a".into(), count: 2 }));
        assert!(problems.contains(&TakeProblem::EmptyMarkerName { index: 2 }));
        assert!(problems.iter().any(|p| matches!(p, TakeProblem::BadRate { .. })));
        assert!(problems.iter().any(|p| matches!(p, TakeProblem::ShapeMismatch { .. })));
    }

    #[test]
    fn rejects_a_scale_that_is_not_a_positive_number() {
        // a negative scale would mirror the take (flip its handedness), zero would collapse it,
        // NaN would make every sample missing: all are errors, not silently wrong takes
        for s in [0.0, -10.0, f32::NAN, f32::INFINITY] {
            let mut r = raw(&["a"], vec![[1.0, 2.0, 3.0]]);
            r.units = Units::Scale(s);
            let Err(TakeError::Invalid { problems, .. }) = Take::from_raw(r) else { panic!("scale {s}") };
            assert!(problems.iter().any(|p| matches!(p, TakeProblem::BadScale { .. })), "{s}");
        }
        let mut r = raw(&["a"], vec![[1.0, 2.0, 3.0]]);
        r.units = Units::Scale(100.0);
        assert!(Take::from_raw(r).is_ok());
    }

    #[test]
    fn rates_above_the_bound_are_refused_naming_the_file() {
        for rate in [MAX_RATE_HZ * 1.0001, 1e9, f64::MAX] {
            let mut r = raw(&["a"], vec![[1.0, 2.0, 3.0]]);
            r.rate_hz = rate;
            r.source = Some(PathBuf::from("fast.trc"));
            let e = Take::from_raw(r).unwrap_err();
            let TakeError::Invalid { problems, .. } = &e else { panic!("{e:?}") };
            assert_eq!(problems, &vec![TakeProblem::RateTooHigh { rate_hz: rate, max_hz: MAX_RATE_HZ }]);
            let msg = e.to_string();
            assert!(msg.contains("10000 Hz") && msg.ends_with("in fast.trc"), "{msg}");
        }
        // the bound itself is a valid rate, and so is the generated take's path through from_mm
        let mut r = raw(&["a"], vec![[1.0, 2.0, 3.0]]);
        r.rate_hz = MAX_RATE_HZ;
        assert!(Take::from_raw(r).is_ok());
        let e = Take::from_mm(vec!["a".into()], 2e4, vec![vec![Some(Vec3::ZERO)]]).unwrap_err();
        assert!(
            matches!(&e, TakeError::Invalid { problems, .. } if matches!(problems[0], TakeProblem::RateTooHigh { .. }))
        );
    }

    #[test]
    fn values_too_large_in_mm_are_an_error_not_missing() {
        let r = raw(&["a", "b"], vec![[0.0; 3], [1e37, 0.0, 0.0], [0.0; 3], [0.0, 0.0, -1e37]]);
        let Err(TakeError::Invalid { problems, .. }) = Take::from_raw(r) else { panic!() };
        let TakeProblem::OutOfRange { marker, frame, value_mm, max_mm, count } = &problems[0] else {
            panic!("{problems:?}")
        };
        assert_eq!((marker.as_str(), *frame, *max_mm, *count, problems.len()), ("b", 0, MAX_POS_MM, 2, 1));
        // 1e37 m is 1e40 mm: past f32, reported from f64
        assert!((value_mm / 1e40 - 1.0).abs() < 1e-6, "{value_mm}");
        assert!(problems[0].to_string().contains("at 1e40 mm, beyond the ±1000000 mm"), "{}", problems[0]);
    }

    #[test]
    fn finite_values_whose_squares_overflow_are_refused_at_the_bound() {
        // mm: 1e30 is finite, but its square is not (in f32), nor a sum of them
        let mm = |pos: Vec<[f32; 3]>| {
            let mut r = raw(&["a", "b"], pos);
            r.units = Units::Mm;
            r.source = Some(PathBuf::from("dir/t.trc"));
            Take::from_raw(r)
        };
        let ok = mm(vec![[0.0; 3], [MAX_POS_MM, -MAX_POS_MM, 0.0]]).unwrap();
        // (Z-up: source y is the project's -z)
        assert_eq!(ok.get(0, 1), Some(Vec3::new(MAX_POS_MM, 0.0, MAX_POS_MM)));
        for (v, shown) in [(1e30f32, "1e30"), (-3.4e38, "-3.4e38"), (1_000_001.0, "1000001")] {
            let e = mm(vec![[0.0; 3], [1.0; 3], [0.0; 3], [v, 0.0, 0.0]]).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!(
                    "invalid take: marker \"b\" at frame index 1 is at {shown} mm, beyond the ±1000000 mm a take may hold (1 such samples) in dir/t.trc"
                )
            );
        }
    }

    #[test]
    fn nan_becomes_missing_not_a_value() {
        let t = Take::from_raw(raw(&["a", "b"], vec![[f32::NAN, 0., 0.], [1., 1., 1.]])).unwrap();
        assert_eq!(t.get(0, 0), None);
        assert!(t.is_present(0, 1));
        assert_eq!(t.missing_fraction(0), 1.0);
    }

    #[test]
    fn selects_markers_and_frames() {
        let pos = (0..6).map(|i| [i as f32, 0., 0.]).collect();
        let t = Take::from_raw(raw(&["a", "b"], pos)).unwrap();
        let s = t.select_markers(&["b"]).unwrap();
        assert_eq!(s.n_frames(), 3);
        assert_eq!(s.get(2, 0).unwrap().x, 5000.0);
        let r = t.select_frames(1..3).unwrap();
        assert_eq!(r.first_frame, 2);
        assert_eq!(r.get(0, 0).unwrap().x, 2000.0);
        let e = t.select_markers(&["zz"]).unwrap_err().to_string();
        assert!(e.contains("zz") && e.contains("a, b"), "{e}");
        assert!(t.select_frames(2..9).is_err());
    }
}
