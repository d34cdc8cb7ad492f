//! BVH importer: parses HIERARCHY/MOTION, runs forward kinematics per frame and puts one
//! virtual marker on every joint and every End Site (named `<parent>_end`), in file order.
//!
//! # Conventions
//!
//! * Local transform of a joint = `translate(offset + position channels) * R`, where `R` is the
//!   product of the joint's rotation channels **in the order listed** (`Zrotation Xrotation
//!   Yrotation` gives `Rz * Rx * Ry`), angles in degrees. Any joint may carry position channels;
//!   channels may come in any order and any count from 0 to 6.
//! * Angles are used as given: an Euler wrap at ±180° changes nothing in the positions, and no
//!   step assumes the channels are continuous from frame to frame.
//! * Rotations by exact multiples of 90° use exact sines and cosines, so a hierarchy posed at
//!   right angles gives exact positions.
//! * BVH is Y-up ([`UpAxis::Y`]). BVH has no unit: this reader says [`BVH_UNITS`] =
//!   [`Units::Dm`], checked on the ManipNet hands (wrist to middle fingertip 1.86 units, a
//!   18.6 cm hand). [`crate::io::load_as`] then decides the unit from the hand and body
//!   proportions ([`crate::io::units`]): a BVH in centimetres (Mixamo, CMU conversions) reads as
//!   cm, the ManipNet hands stay dm.
//! * `Frame Time` gives `rate_hz = 1 / frame_time`, snapped to the nearest integer when within a
//!   relative 1e-4 (0.008333334 s gives exactly 120 Hz). A frame time that is not positive, or
//!   gives a rate above [`MAX_RATE_HZ`], is an error on its line.

use std::path::Path;

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::IoError;
use crate::take::{MAX_RATE_HZ, RawTake, Take, Units, UpAxis};

/// The unit this reader declares for BVH files (see the module documentation).
pub const BVH_UNITS: Units = Units::Dm;

/// Suffix of the virtual marker placed on an End Site (`<parent>_end`).
pub const END_SITE_SUFFIX: &str = "_end";

/// Errors of the BVH reader. Line numbers count from 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BvhError {
    #[error("line {line}: expected {expected}, found {got:?}")]
    UnexpectedToken { line: usize, expected: String, got: String },
    #[error("line {line}: unexpected end of file, expected {expected}")]
    UnexpectedEof { line: usize, expected: String },
    #[error("line {line}: expected {expected} channels, found {got}")]
    ChannelCount { line: usize, expected: usize, got: usize },
    #[error(
        "line {line}: unknown channel {name:?} (Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation)"
    )]
    UnknownChannel { line: usize, name: String },
    #[error("line {line}: {count} channels, at most 6 are allowed")]
    TooManyChannels { line: usize, count: usize },
    #[error("line {line}: {text:?} is not a finite number")]
    BadNumber { line: usize, text: String },
    #[error("line {line}: {text:?} is not a frame count (a non-negative integer)")]
    BadFrameCount { line: usize, text: String },
    #[error("line {line}: frame time {frame_time_s} s is not a positive number")]
    BadFrameTime { line: usize, frame_time_s: f64 },
    #[error(
        "line {line}: frame time {frame_time_s} s gives {rate_hz} Hz, above the {max_hz} Hz a take may have"
    )]
    RateTooHigh { line: usize, frame_time_s: f64, rate_hz: f64, max_hz: f64 },
    #[error("the header announces {expected} frames, the file has {got}")]
    FrameCount { expected: usize, got: usize },
    #[error("the hierarchy has no joints")]
    NoJoints,
    #[error("frame {frame}: {joint:?} lies beyond the range of a position (values too large)")]
    OutOfRange { frame: usize, joint: String },
}

/// A rotation or position channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    fn parse(s: &str) -> Option<Channel> {
        Some(match s.to_ascii_lowercase().as_str() {
            "xposition" => Channel::Xposition,
            "yposition" => Channel::Yposition,
            "zposition" => Channel::Zposition,
            "xrotation" => Channel::Xrotation,
            "yrotation" => Channel::Yrotation,
            "zrotation" => Channel::Zrotation,
            _ => return None,
        })
    }
}

/// One node of the hierarchy: a `ROOT`/`JOINT`, or an `End Site` (no channels).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Joint name; End Sites are named `<parent>_end`.
    pub name: String,
    /// Index of the parent in [`Skeleton::joints`] (`None` for a root). Parents come first.
    pub parent: Option<usize>,
    /// Offset from the parent, in file units.
    pub offset: [f64; 3],
    /// Channels in file order.
    pub channels: Vec<Channel>,
    /// Whether this node is an End Site.
    pub end_site: bool,
    /// Index of this joint's first channel in a frame's values.
    pub first_channel: usize,
}

/// The parsed hierarchy, nodes in file order (parents before children).
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    pub joints: Vec<Joint>,
}

/// The parsed MOTION section: frame-major channel values.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    pub n_frames: usize,
    pub frame_time_s: f64,
    /// Channels per frame (the sum over joints).
    pub n_channels: usize,
    /// `values[f * n_channels + c]`, degrees for rotations, file units for positions.
    pub values: Vec<f64>,
}

impl Motion {
    /// The channel values of frame `f`.
    pub fn frame(&self, f: usize) -> &[f64] {
        &self.values[f * self.n_channels..(f + 1) * self.n_channels]
    }

    /// `1 / frame_time`, snapped to an integer within a relative 1e-4.
    pub fn rate_hz(&self) -> f64 {
        rate_from_frame_time(self.frame_time_s)
    }
}

/// `1 / frame_time_s`, snapped to the nearest integer when within a relative 1e-4.
pub fn rate_from_frame_time(frame_time_s: f64) -> f64 {
    let r = 1.0 / frame_time_s;
    let n = r.round();
    if n > 0.0 && ((r - n) / n).abs() < 1e-4 { n } else { r }
}

/// A joint's world transform for one frame: `world = translation + rotation * local`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldTransform {
    pub rotation: DMat3,
    pub translation: DVec3,
}

/// `(sin, cos)` of an angle in degrees, exact at multiples of 90°.
fn sin_cos_deg(deg: f64) -> (f64, f64) {
    let q = deg / 90.0;
    if q == q.round() && q.abs() < 1e15 {
        match (q as i64).rem_euclid(4) {
            0 => (0.0, 1.0),
            1 => (1.0, 0.0),
            2 => (0.0, -1.0),
            _ => (-1.0, 0.0),
        }
    } else {
        deg.to_radians().sin_cos()
    }
}

/// Rotation matrix about one axis (0 = X, 1 = Y, 2 = Z) by `deg` degrees.
pub fn axis_rotation(axis: usize, deg: f64) -> DMat3 {
    let (s, c) = sin_cos_deg(deg);
    match axis {
        0 => DMat3::from_cols(DVec3::X, DVec3::new(0.0, c, s), DVec3::new(0.0, -s, c)),
        1 => DMat3::from_cols(DVec3::new(c, 0.0, -s), DVec3::Y, DVec3::new(s, 0.0, c)),
        _ => DMat3::from_cols(DVec3::new(c, s, 0.0), DVec3::new(-s, c, 0.0), DVec3::Z),
    }
}

impl Skeleton {
    /// Total channels per frame.
    pub fn n_channels(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// Virtual marker names: every joint and End Site, in file order.
    pub fn marker_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Local transform of joint `j` for a frame's channel values: `(translation, rotation)`,
    /// translation = offset + position channels, rotation = product in channel order.
    pub fn local_transform(&self, j: usize, frame: &[f64]) -> (DVec3, DMat3) {
        let joint = &self.joints[j];
        let mut t = DVec3::from_array(joint.offset);
        let mut r = DMat3::IDENTITY;
        for (k, ch) in joint.channels.iter().enumerate() {
            let v = frame.get(joint.first_channel + k).copied().unwrap_or(0.0);
            match ch {
                Channel::Xposition => t.x += v,
                Channel::Yposition => t.y += v,
                Channel::Zposition => t.z += v,
                Channel::Xrotation => r *= axis_rotation(0, v),
                Channel::Yrotation => r *= axis_rotation(1, v),
                Channel::Zrotation => r *= axis_rotation(2, v),
            }
        }
        (t, r)
    }

    /// World transforms of every node for one frame's channel values (forward kinematics).
    pub fn world_transforms(&self, frame: &[f64]) -> Vec<WorldTransform> {
        let mut out: Vec<WorldTransform> = Vec::with_capacity(self.joints.len());
        for (j, joint) in self.joints.iter().enumerate() {
            let (t, r) = self.local_transform(j, frame);
            let w = match joint.parent.and_then(|p| out.get(p)) {
                Some(p) => {
                    WorldTransform { rotation: p.rotation * r, translation: p.translation + p.rotation * t }
                }
                None => WorldTransform { rotation: r, translation: t },
            };
            out.push(w);
        }
        out
    }

    /// World positions of every node for one frame (file units and axes).
    pub fn positions(&self, frame: &[f64]) -> Vec<DVec3> {
        self.world_transforms(frame).into_iter().map(|w| w.translation).collect()
    }
}

struct Tok<'a> {
    text: &'a str,
    line: usize,
}

struct Lexer<'a> {
    toks: Vec<Tok<'a>>,
    at: usize,
    last_line: usize,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str, first_line: usize) -> Lexer<'a> {
        let mut toks = Vec::new();
        let mut last_line = first_line;
        for (i, line) in text.lines().enumerate() {
            let ln = first_line + i;
            last_line = ln;
            for word in line.split_whitespace() {
                // braces glued to words ("{", "}" usually stand alone)
                let mut rest = word;
                while !rest.is_empty() {
                    match rest.find(['{', '}']) {
                        Some(0) => {
                            toks.push(Tok { text: &rest[..1], line: ln });
                            rest = &rest[1..];
                        }
                        Some(k) => {
                            toks.push(Tok { text: &rest[..k], line: ln });
                            rest = &rest[k..];
                        }
                        None => {
                            toks.push(Tok { text: rest, line: ln });
                            rest = "";
                        }
                    }
                }
            }
        }
        Lexer { toks, at: 0, last_line }
    }

    fn next(&mut self, expected: &str) -> Result<&Tok<'a>, BvhError> {
        match self.toks.get(self.at) {
            Some(t) => {
                self.at += 1;
                Ok(t)
            }
            None => Err(BvhError::UnexpectedEof { line: self.last_line, expected: expected.into() }),
        }
    }

    fn peek(&self) -> Option<&Tok<'a>> {
        self.toks.get(self.at)
    }

    fn expect(&mut self, word: &str) -> Result<usize, BvhError> {
        let t = self.next(&format!("{word:?}"))?;
        if t.text.eq_ignore_ascii_case(word) {
            Ok(t.line)
        } else {
            Err(BvhError::UnexpectedToken {
                line: t.line,
                expected: format!("{word:?}"),
                got: t.text.to_string(),
            })
        }
    }

    fn number(&mut self, what: &str) -> Result<f64, BvhError> {
        let t = self.next(what)?;
        parse_num(t.text, t.line)
    }
}

fn parse_num(text: &str, line: usize) -> Result<f64, BvhError> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(BvhError::BadNumber { line, text: text.to_string() }),
    }
}

/// Parses the HIERARCHY and MOTION sections.
pub fn parse(bytes: &[u8]) -> Result<(Skeleton, Motion), BvhError> {
    let text = super::text::decode(bytes);
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    // Split at the MOTION keyword (a line of its own) so that the motion is read line by line.
    let mut motion_start = None;
    let mut offset = 0usize;
    for (i, line) in text.split_inclusive('\n').enumerate() {
        if line.trim().eq_ignore_ascii_case("MOTION") {
            motion_start = Some((offset, i + 1));
            break;
        }
        offset += line.len();
    }
    let (head, motion_text, motion_line) = match motion_start {
        Some((o, ln)) => (&text[..o], &text[o..], ln),
        None => (text, "", 0),
    };
    let skeleton = parse_hierarchy(head)?;
    if motion_start.is_none() {
        let last = head.lines().count().max(1);
        return Err(BvhError::UnexpectedEof { line: last, expected: "\"MOTION\"".into() });
    }
    let motion = parse_motion(motion_text, motion_line, skeleton.n_channels())?;
    Ok((skeleton, motion))
}

fn parse_hierarchy(head: &str) -> Result<Skeleton, BvhError> {
    let mut lx = Lexer::new(head, 1);
    lx.expect("HIERARCHY")?;
    let mut joints: Vec<Joint> = Vec::new();
    let mut n_channels = 0usize;
    // Stack of open nodes (joints and End Sites).
    let mut stack: Vec<usize> = Vec::new();
    while let Some(t) = lx.peek() {
        let (word, line) = (t.text, t.line);
        if !stack.is_empty() {
            lx.at += 1;
            if word == "}" {
                stack.pop();
                continue;
            }
            let parent = *stack.last().unwrap_or(&0);
            if word.eq_ignore_ascii_case("JOINT") {
                let name = lx.next("a joint name")?.text.to_string();
                let j = open_node(&mut lx, &mut joints, name, Some(parent), false, &mut n_channels)?;
                stack.push(j);
            } else if word.eq_ignore_ascii_case("End") {
                lx.expect("Site")?;
                let name = format!("{}{END_SITE_SUFFIX}", joints[parent].name);
                let j = open_node(&mut lx, &mut joints, name, Some(parent), true, &mut n_channels)?;
                stack.push(j);
            } else {
                return Err(BvhError::UnexpectedToken {
                    line,
                    expected: "\"JOINT\", \"End Site\" or \"}\"".into(),
                    got: word.to_string(),
                });
            }
        } else if word.eq_ignore_ascii_case("ROOT") {
            lx.at += 1;
            let name = lx.next("a root name")?.text.to_string();
            let j = open_node(&mut lx, &mut joints, name, None, false, &mut n_channels)?;
            stack.push(j);
        } else {
            return Err(BvhError::UnexpectedToken {
                line,
                expected: "\"ROOT\" or \"MOTION\"".into(),
                got: word.to_string(),
            });
        }
    }
    if !stack.is_empty() {
        return Err(BvhError::UnexpectedEof { line: lx.last_line, expected: "\"}\"".into() });
    }
    if joints.is_empty() {
        return Err(BvhError::NoJoints);
    }
    Ok(Skeleton { joints })
}

/// Reads `{ OFFSET x y z [CHANNELS n ...]` after a node's name; the node stays open.
fn open_node(
    lx: &mut Lexer<'_>,
    joints: &mut Vec<Joint>,
    name: String,
    parent: Option<usize>,
    end_site: bool,
    n_channels: &mut usize,
) -> Result<usize, BvhError> {
    lx.expect("{")?;
    lx.expect("OFFSET")?;
    let offset = [lx.number("an offset")?, lx.number("an offset")?, lx.number("an offset")?];
    let mut channels = Vec::new();
    if !end_site && lx.peek().is_some_and(|t| t.text.eq_ignore_ascii_case("CHANNELS")) {
        let line = lx.next("CHANNELS")?.line;
        let t = lx.next("a channel count")?;
        let count: usize =
            t.text.parse().map_err(|_| BvhError::BadNumber { line: t.line, text: t.text.to_string() })?;
        if count > 6 {
            return Err(BvhError::TooManyChannels { line, count });
        }
        for got in 0..count {
            let Some(t) = lx.peek() else {
                return Err(BvhError::ChannelCount { line, expected: count, got });
            };
            match Channel::parse(t.text) {
                Some(c) => {
                    channels.push(c);
                    lx.at += 1;
                }
                None if t.line == line => {
                    return Err(BvhError::UnknownChannel { line, name: t.text.to_string() });
                }
                None => return Err(BvhError::ChannelCount { line, expected: count, got }),
            }
        }
        if let Some(t) = lx.peek().filter(|t| t.line == line)
            && Channel::parse(t.text).is_some()
        {
            let extra = lx.toks[lx.at..].iter().take_while(|t| t.line == line).count();
            return Err(BvhError::ChannelCount { line, expected: count, got: count + extra });
        }
    }
    let first_channel = *n_channels;
    *n_channels += channels.len();
    joints.push(Joint { name, parent, offset, channels, end_site, first_channel });
    Ok(joints.len() - 1)
}

/// Motion lines one task of [`parse_motion`] reads.
const MOTION_RUN_LINES: usize = 256;

fn parse_motion(text: &str, first_line: usize, n_channels: usize) -> Result<Motion, BvhError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (first_line + i, l));
    lines.next(); // MOTION
    let mut header = |key: &str| -> Result<(usize, String), BvhError> {
        for (ln, l) in lines.by_ref() {
            let t = l.trim();
            if t.is_empty() {
                continue;
            }
            let lower = t.to_ascii_lowercase();
            if let Some(rest) = lower.strip_prefix(&key.to_ascii_lowercase()) {
                return Ok((ln, t[t.len() - rest.len()..].trim().to_string()));
            }
            return Err(BvhError::UnexpectedToken {
                line: ln,
                expected: format!("{key:?}"),
                got: t.to_string(),
            });
        }
        Err(BvhError::UnexpectedEof { line: first_line, expected: format!("{key:?}") })
    };
    let (ln, frames_text) = header("Frames:")?;
    let n_frames: usize =
        frames_text.parse().map_err(|_| BvhError::BadFrameCount { line: ln, text: frames_text.clone() })?;
    let (ln, ft_text) = header("Frame Time:")?;
    let frame_time_s = parse_num(&ft_text, ln)?;
    if frame_time_s <= 0.0 {
        return Err(BvhError::BadFrameTime { line: ln, frame_time_s });
    }
    // refused here, with its line, rather than later by the take without one
    let rate_hz = rate_from_frame_time(frame_time_s);
    if rate_hz > MAX_RATE_HZ {
        return Err(BvhError::RateTooHigh { line: ln, frame_time_s, rate_hz, max_hz: MAX_RATE_HZ });
    }
    // the numbers are most of a file's reading time: runs of lines in parallel, in order, the
    // first bad line reported
    let rows: Vec<(usize, &str)> = lines.filter(|(_, l)| !l.trim().is_empty()).collect();
    let got_frames = rows.len();
    let runs: Vec<Result<Vec<f64>, BvhError>> = rows
        .par_chunks(MOTION_RUN_LINES)
        .map(|run| {
            let mut values = Vec::with_capacity(run.len() * n_channels);
            for &(ln, l) in run {
                let before = values.len();
                for w in l.split_whitespace() {
                    values.push(parse_num(w, ln)?);
                }
                let got = values.len() - before;
                if got != n_channels {
                    return Err(BvhError::ChannelCount { line: ln, expected: n_channels, got });
                }
            }
            Ok(values)
        })
        .collect();
    let mut values = Vec::with_capacity(got_frames * n_channels);
    for run in runs {
        values.extend(run?);
    }
    if got_frames != n_frames {
        return Err(BvhError::FrameCount { expected: n_frames, got: got_frames });
    }
    Ok(Motion { n_frames, frame_time_s, n_channels, values })
}

/// Reads a BVH file into a raw take of virtual markers (file units, Y-up, format `bvh`).
pub fn from_bytes(bytes: &[u8]) -> Result<RawTake, BvhError> {
    let (skeleton, motion) = parse(bytes)?;
    let raw = to_raw(&skeleton, &motion);
    // finite in the file but not as an f32 position: an error, not a silently missing sample
    let n = skeleton.joints.len();
    if let Some(i) = raw.pos.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(BvhError::OutOfRange { frame: i / n + 1, joint: skeleton.joints[i % n].name.clone() });
    }
    Ok(raw)
}

/// Forward kinematics of every frame into a raw take of virtual markers.
pub fn to_raw(skeleton: &Skeleton, motion: &Motion) -> RawTake {
    let n = skeleton.joints.len();
    let mut pos = vec![[0.0f32; 3]; motion.n_frames * n];
    // frames are independent: in parallel
    pos.par_chunks_mut(n.max(1)).enumerate().for_each(|(f, out)| {
        for (o, p) in out.iter_mut().zip(skeleton.positions(motion.frame(f))) {
            *o = [p.x as f32, p.y as f32, p.z as f32];
        }
    });
    let present = vec![true; pos.len()];
    RawTake {
        format: "bvh",
        markers: skeleton.marker_names(),
        rate_hz: motion.rate_hz(),
        first_frame: 1,
        units: BVH_UNITS,
        up: UpAxis::Y,
        pos,
        present,
        source: None,
        side: None,
    }
}

/// Loads a BVH file as a take of virtual markers (mm, Y-up).
pub fn load(path: &Path) -> Result<Take, IoError> {
    let bytes = super::read_input(path, super::input::CAPTURE)?;
    let mut raw = from_bytes(&bytes).map_err(|cause| IoError::Bvh { cause, path: path.to_path_buf() })?;
    raw.source = Some(path.to_path_buf());
    Ok(Take::from_raw(raw)?)
}

/// BVH in the format registry.
pub static FORMAT: super::FormatInfo = super::FormatInfo {
    format: super::Format::Bvh,
    id: "bvh",
    label: "BVH",
    extensions: &["bvh"],
    sniff: |p| looks_like(p.bytes),
    load: |path, _| load(path),
};

/// Whether a file's first bytes look like BVH (`HIERARCHY` after optional BOM and whitespace).
pub fn looks_like(prefix: &[u8]) -> bool {
    if prefix.starts_with(b"\xFF\xFE") || prefix.starts_with(b"\xFE\xFF") {
        let text = super::text::decode(prefix);
        return looks_like(text.as_bytes());
    }
    let p = prefix.strip_prefix(b"\xef\xbb\xbf").unwrap_or(prefix);
    let start = p.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(p.len());
    let p = &p[start..];
    p.len() >= 9 && p[..9].eq_ignore_ascii_case(b"HIERARCHY")
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const CHAIN: &str = "HIERARCHY
ROOT root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT a
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 2 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.008333334
0 0 0 0 0 0 0 0 0
10 20 30 90 0 0 0 90 0
";

    #[test]
    fn chain_forward_kinematics_exact() {
        let raw = from_bytes(CHAIN.as_bytes()).unwrap();
        assert_eq!(raw.markers, ["root", "a", "a_end"]);
        assert_eq!(raw.rate_hz, 120.0);
        assert_eq!(raw.units, Units::Dm);
        // rest pose
        assert_eq!(&raw.pos[..3], &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]]);
        // frame 2: root at (10,20,30) turned 90° about Z: local +X -> +Y.
        // a: root + Rz90*(1,0,0) = (10,21,30); a turns 90° about X (after root's Z):
        // end = a + Rz90*Rx90*(0,2,0) = a + Rz90*(0,0,2) = a + (0,0,2).
        assert_eq!(&raw.pos[3..], &[[10.0, 20.0, 30.0], [10.0, 21.0, 30.0], [10.0, 21.0, 32.0]]);
    }

    #[test]
    fn channel_order_is_respected() {
        // Yrotation then Xrotation = Ry * Rx; applied to (0,0,1): Rx90 -> (0,-1,0); Ry90 keeps it.
        let src = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 2 Yrotation Xrotation\nEnd Site\n{\nOFFSET 0 0 1\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n90 90\n";
        let raw = from_bytes(src.as_bytes()).unwrap();
        assert_eq!(raw.pos[1], [0.0, -1.0, 0.0]);
        // the other order: Rx * Ry * (0,0,1): Ry90 -> (1,0,0); Rx keeps it.
        let src = src.replace("Yrotation Xrotation", "Xrotation Yrotation");
        let raw = from_bytes(src.as_bytes()).unwrap();
        assert_eq!(raw.pos[1], [1.0, 0.0, 0.0]);
        assert_eq!(raw.rate_hz, 100.0);
    }

    #[test]
    fn wrapped_angles_give_the_same_positions() {
        let a = from_bytes(CHAIN.as_bytes()).unwrap();
        let wrapped = CHAIN.replace("10 20 30 90 0 0 0 90 0", "10 20 30 -270 0 0 360 450 -720");
        let b = from_bytes(wrapped.as_bytes()).unwrap();
        assert_eq!(a.pos, b.pos);
    }

    #[test]
    fn errors_carry_lines() {
        let bad = CHAIN.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrotation");
        let e = from_bytes(bad.as_bytes()).unwrap_err();
        assert_eq!(e, BvhError::ChannelCount { line: 9, expected: 3, got: 2 });
        let bad = CHAIN.replace("OFFSET 1 0 0", "OFFSET 1 zero 0");
        assert_eq!(
            from_bytes(bad.as_bytes()).unwrap_err(),
            BvhError::BadNumber { line: 8, text: "zero".into() }
        );
        let bad = CHAIN.replace("0 0 0 0 0 0 0 0 0", "0 0 0 0 0 0 0 0");
        assert_eq!(
            from_bytes(bad.as_bytes()).unwrap_err(),
            BvhError::ChannelCount { line: 19, expected: 9, got: 8 }
        );
        let bad = CHAIN.replace("Frames: 2", "Frames: 3");
        assert_eq!(from_bytes(bad.as_bytes()).unwrap_err(), BvhError::FrameCount { expected: 3, got: 2 });
        let bad = CHAIN.replace("JOINT a", "JIONT a");
        let e = from_bytes(bad.as_bytes()).unwrap_err();
        assert!(matches!(e, BvhError::UnexpectedToken { line: 6, .. }), "{e:?}");
        assert!(e.to_string().contains("JIONT"), "{e}");
        let bad = CHAIN.replace("Frame Time: 0.008333334", "Frame Time: 0");
        assert!(matches!(from_bytes(bad.as_bytes()).unwrap_err(), BvhError::BadFrameTime { line: 18, .. }));
        let bad = CHAIN.replace("Frame Time: 0.008333334", "Frame Time: -0.01");
        assert!(matches!(from_bytes(bad.as_bytes()).unwrap_err(), BvhError::BadFrameTime { line: 18, .. }));
        // a nanosecond frame time would ask every window scaled to the rate for a billion samples
        let bad = CHAIN.replace("Frame Time: 0.008333334", "Frame Time: 0.000000001");
        let e = from_bytes(bad.as_bytes()).unwrap_err();
        assert!(matches!(e, BvhError::RateTooHigh { line: 18, rate_hz, .. } if rate_hz == 1e9), "{e:?}");
        assert!(e.to_string().starts_with("line 18: frame time 0.000000001 s gives 1000000000 Hz"), "{e}");
        let ok = CHAIN.replace("Frame Time: 0.008333334", "Frame Time: 0.0001");
        assert_eq!(from_bytes(ok.as_bytes()).unwrap().rate_hz, MAX_RATE_HZ);
        let bad = CHAIN.replace("Xrotation Yrotation\n    End", "Xrotation Wrotation\n    End");
        assert_eq!(
            from_bytes(bad.as_bytes()).unwrap_err(),
            BvhError::UnknownChannel { line: 9, name: "Wrotation".into() }
        );
        let bad = CHAIN.replace("10 20 30", "10 nan 30");
        assert!(matches!(from_bytes(bad.as_bytes()).unwrap_err(), BvhError::BadNumber { line: 20, .. }));
        let e = from_bytes(&CHAIN.as_bytes()[..22]).unwrap_err();
        assert!(matches!(e, BvhError::UnexpectedEof { .. }), "{e:?}");
    }

    #[test]
    fn a_long_motion_is_read_in_order_and_its_first_bad_line_reported() {
        // frames in several of the parallel runs: every frame's values where they belong
        let n = 3 * MOTION_RUN_LINES + 7;
        let head = CHAIN.split("Frames:").next().unwrap();
        let frame = |f: usize| format!("{f} 0 0 0 0 0 0 0 0\n");
        let text = |frames: &[String]| {
            format!("{head}Frames: {}\nFrame Time: 0.008333334\n{}", frames.len(), frames.concat())
        };
        let mut frames: Vec<String> = (0..n).map(frame).collect();
        let raw = from_bytes(text(&frames).as_bytes()).unwrap();
        let per = raw.markers.len();
        assert_eq!(raw.pos.len(), n * per);
        assert!((0..n).all(|f| raw.pos[f * per][0] == f as f32), "root x = the frame number");
        // a bad number in the third run and a short line in the second: the earlier line
        let first = head.lines().count() + 3;
        frames[2 * MOTION_RUN_LINES + 5] = "1 0 0 x 0 0 0 0 0\n".into();
        frames[MOTION_RUN_LINES + 9] = "1 0 0 0 0 0 0 0\n".into();
        assert_eq!(
            from_bytes(text(&frames).as_bytes()).unwrap_err(),
            BvhError::ChannelCount { line: first + MOTION_RUN_LINES + 9, expected: 9, got: 8 }
        );
    }

    #[test]
    fn positions_beyond_f32_are_an_error() {
        let huge = CHAIN.replace("10 20 30 90 0 0 0 90 0", "10 1e300 30 90 0 0 0 90 0");
        assert_eq!(
            from_bytes(huge.as_bytes()).unwrap_err(),
            BvhError::OutOfRange { frame: 2, joint: "root".into() }
        );
    }

    #[test]
    fn rate_snapping() {
        assert_eq!(rate_from_frame_time(0.008333), 120.0);
        assert_eq!(rate_from_frame_time(0.0333333), 30.0);
        assert_eq!(rate_from_frame_time(0.01), 100.0);
        assert!((rate_from_frame_time(0.007) - 142.857).abs() < 1e-3);
    }

    #[test]
    fn sniffing() {
        assert!(looks_like(b"\xef\xbb\xbf  \r\nHIERARCHY\nROOT"));
        assert!(looks_like(b"hierarchy"));
        assert!(!looks_like(b"HIERARCH"));
        assert!(!looks_like(b"PathFileType\t4"));
    }

    /// A chain of `n` joints along +X with lengths `len[i]`, each turning 90° about Z.
    fn chain_src(lens: &[u8]) -> String {
        let mut s = String::from("HIERARCHY\n");
        for (i, l) in lens.iter().enumerate() {
            let kw = if i == 0 { "ROOT" } else { "JOINT" };
            s += &format!("{kw} j{i}\n{{\nOFFSET {l} 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n");
        }
        s += "End Site\n{\nOFFSET 1 0 0\n}\n";
        for _ in lens {
            s += "}\n";
        }
        s += "MOTION\nFrames: 1\nFrame Time: 0.02\n";
        s += &vec!["0 0 90"; lens.len()].join(" ");
        s + "\n"
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = from_bytes(&bytes);
            let _ = looks_like(&bytes);
        }

        #[test]
        fn mutated_files_never_panic(cut in 0usize..CHAIN.len(), junk in "[ {}a-zA-Z0-9.\n-]{0,12}") {
            let mut s = CHAIN[..cut].to_string();
            s += &junk;
            s += &CHAIN[cut..];
            let _ = from_bytes(s.as_bytes());
        }

        #[test]
        fn generated_chain_spirals_exactly(lens in proptest::collection::vec(1u8..10, 1..8)) {
            let raw = from_bytes(chain_src(&lens).as_bytes()).unwrap();
            prop_assert_eq!(raw.markers.len(), lens.len() + 1);
            prop_assert_eq!(raw.rate_hz, 50.0);
            // joint i sits at the sum of offsets turned by i·90° (each joint turns its children);
            // the root's own offset is not rotated.
            let dirs = [[1.0f32, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
            let mut p = [0.0f32, 0.0];
            let mut all: Vec<f32> = lens.iter().map(|&l| l as f32).collect();
            all.push(1.0);
            for (i, l) in all.iter().enumerate() {
                let d = dirs[i % 4];
                p = [p[0] + d[0] * l, p[1] + d[1] * l];
                prop_assert_eq!(raw.pos[i], [p[0], p[1], 0.0]);
            }
        }
    }
}
