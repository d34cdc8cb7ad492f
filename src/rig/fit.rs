//! Fitting a character's fingers to hand markers (inverse kinematics in the hand bone's frame).
//!
//! 1. **Attachments.** Each marker the layout places on the hand is attached to one bone at a
//!    local offset: joint 0 (MCP knuckle / thumb CMC) at the head of the finger's first bone,
//!    joint 1 and 2 at the heads of the second and third bones, joint 3 (tip) at the third bone's
//!    tip, `Wrist` at the hand bone's origin, `Dorsum` at the centroid of the four finger MCP
//!    heads. A rig without tip bones gets the tip by extending the last bone along the previous
//!    segment's rest direction by [`TIP_FACTOR`] × the previous segment's length.
//! 2. **Calibration.** The *rigid* markers (wrist, dorsum, joint 0) are fitted per frame with a
//!    similarity transform (Umeyama) onto their attachment points in the hand bone's rest frame;
//!    the scale is the median over frames, then each frame gets a rigid fit at that scale. With
//!    [`FitOptions::calibrate_rigid`] the rigid markers' offsets are then replaced by their mean
//!    hand-frame positions over the take (generalised Procrustes, re-anchored onto the default
//!    attachments) and the frames re-aligned. Finger markers keep their default attachments.
//! 3. **IK.** Per frame and per finger chain, Levenberg–Marquardt (numeric central-difference
//!    Jacobian, box limits) solves the joint angles that bring the attached points onto the
//!    markers, warm-started from the previous frame. By default ([`Objective::Directions`]) it
//!    matches the *directions* of the chords between consecutive markers of the finger (from
//!    the knuckle), so a rig whose fingers are shorter or longer than the captured hand gets
//!    the captured joint angles instead of fingers stretched to reach the markers (a chord
//!    that spans a joint, e.g. middle joint → tip in a guitar layout, also matches its length,
//!    scaled into the rig's proportions by `span_scale` so a long skin-and-nail chord does
//!    not pin the joint straight);
//!    [`Objective::Positions`] matches positions. Joints: MCP 2 DOF (flexion, limited
//!    abduction), PIP/DIP 1 DOF hinges about the rest-pose flexion axis; thumb CMC 2 DOF
//!    (a third, axial DOF is not observable from joint markers and made the fit ambiguous),
//!    thumb MCP 2 DOF, thumb IP 1 DOF. Where the DIP angle is unobserved (no tip marker)
//!    or a finger has fewer than two of its PIP / DIP / tip markers, a soft coupling
//!    `DIP = 2/3 PIP` ([`FitOptions::coupling_mm_per_rad`]) resolves the chain, and where a
//!    finger (not the thumb) has no marker beyond its PIP in a frame, a second one of the same
//!    weight, `PIP = MCP flexion`, lets the PIP follow the knuckle instead of holding its first
//!    angle (the guitar takes' missing fingertips). Finger markers
//!    that coincide with a lower joint's marker (median distance < [`COINCIDE_MM`], e.g.
//!    ManipNet's zero-length End Sites) are not used ([`HandFit::dropped`]). Flexion is positive towards the palm and limited (see
//!    [`limits`]), so fingers never bend backwards. Chains are solved in parallel.
//!
//! The palm side comes from the rest pose: `f` = wrist → middle MCP, `r` = pinky MCP → index
//! MCP (towards the thumb); the dorsal normal is `f × r` for a right hand and `r × f` for a left
//! hand. A bone's flexion axis is `d × volar` (`d` its rest direction); for the thumb the volar
//! direction is tilted half-way towards the ulnar side (`volar - r`, normalised).

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::{DMat3, DMat4, DQuat, DVec3, Quat};
use rayon::prelude::*;
use serde::Serialize;

use super::RigError;
use super::character::Character;
use super::linalg::Similarity;
pub use super::linalg::umeyama;
use super::naming::{FINGERS, HandBones, finger_key};
use crate::geom::solve_spd;
use crate::layout::{Finger, HandLayout, Place, Side};
use crate::take::Take;
use crate::work::Work;

/// Tip of a rig without tip bones: last segment length = this × the previous segment's.
pub const TIP_FACTOR: f64 = 0.8;

/// Errors of the fit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("the {side:?} layout places no marker on the hand's bones")]
    NoAttachableMarkers { side: Side },
    #[error("need at least 3 rigid hand markers (wrist, dorsum, knuckles) to align the hand, the layout has: {}", found.join(", "))]
    TooFewRigidMarkers { found: Vec<String> },
    #[error("no frame has 3 rigid hand markers present (wrist, dorsum, knuckles)")]
    NoAlignableFrame,
    #[error(
        "no frame's rigid hand markers (wrist, dorsum, knuckles) map onto the character's hand at a positive scale"
    )]
    NoScale,
    #[error("layout marker {name:?} is not in the take")]
    MissingMarker { name: String },
    #[error("the take has no frames")]
    EmptyTake,
}

/// A finger marker whose median distance to a lower joint's marker of the same finger is
/// below this (mm) is not used: it carries no information about the joint between them.
pub const COINCIDE_MM: f64 = 2.0;

/// Rigid rest points of a hand that lie within this of each other (character units, metres for
/// most) are one point: a real hand's wrist and knuckles are centimetres apart.
const DEGENERATE_SPREAD: f64 = 1e-9;

fn median_distance_mm(take: &Take, a: usize, b: usize) -> Option<f64> {
    let mut d: Vec<f64> = (0..take.n_frames())
        .filter_map(|f| Some((take.get(f, a)? - take.get(f, b)?).length() as f64))
        .collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

/// A frame whose rigid (alignment) markers' best-shaped triangle has a smallest height below
/// this (mm) gets a warning ([`HandFit::alignment_warnings`]): the hand's rotation about the
/// line the markers lie on is then set by their noise.
///
/// Chosen by measurement (`the_alignment_error_grows_as_its_markers_line_up` in
/// tests/trust_rig.rs): aligning a wrist–knuckle–knuckle triangle of 90 mm base whose markers
/// carry ±0.5 mm of noise moves a point 80 mm out (a fingertip) by 0.64 mm at a height of
/// 60 mm (a real hand's; the synth hand's is 54 mm), 1.4 mm at 20 mm, 2.6 mm at 10 mm, then
/// about 26 mm divided by the height (5.1 mm at 5, 26 mm at 1): below 10 mm the alignment alone
/// errs by more than a clean fit's residual, and doubles with every halving.
pub const ALIGN_MIN_HEIGHT_MM: f64 = 10.0;

/// How a frame's alignment markers fail to fix the hand's orientation.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Degeneracy {
    /// Two of them closer than [`COINCIDE_MM`] (the smallest distance over the range).
    Coincident { a: String, b: String, distance_mm: f64 },
    /// On one line, within [`ALIGN_MIN_HEIGHT_MM`] (the smallest height over the range).
    Collinear { height_mm: f64 },
}

/// Consecutive frames (take frame indices from 0, both ends included) whose alignment markers
/// are degenerate in the same way.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlignmentWarning {
    pub first_frame: usize,
    pub last_frame: usize,
    /// The rigid markers present in those frames.
    pub markers: Vec<String>,
    #[serde(flatten)]
    pub problem: Degeneracy,
}

impl std::fmt::Display for AlignmentWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.first_frame == self.last_frame {
            write!(f, "frame {}: ", self.first_frame)?;
        } else {
            write!(f, "frames {}-{}: ", self.first_frame, self.last_frame)?;
        }
        match &self.problem {
            Degeneracy::Coincident { a, b, distance_mm } => write!(
                f,
                "alignment markers {a} and {b} coincide ({distance_mm:.1} mm apart), so {} do not fix the hand's rotation",
                self.markers.join(", ")
            ),
            Degeneracy::Collinear { height_mm } => write!(
                f,
                "alignment markers {} are nearly collinear (height {height_mm:.1} mm)",
                self.markers.join(", ")
            ),
        }
    }
}

/// The smallest height of the triangle `a b c`: twice its area over its longest side.
fn min_height(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let longest = (b - a).length().max((c - b).length()).max((a - c).length());
    if longest > 0.0 { (b - a).cross(c - a).length() / longest } else { 0.0 }
}

/// What is wrong with one frame's alignment markers: two of them (by take index) coincide
/// at a distance, or all lie within a height of one line.
enum FrameFault {
    Coincident(usize, usize, f64),
    Collinear(f64),
}

/// The fault of one frame's present alignment markers `pts` (`(marker, position)`): `None`
/// where fewer than 3 are present (a held frame) or some triangle of them is at least
/// [`ALIGN_MIN_HEIGHT_MM`] high.
fn frame_fault(pts: &[(usize, DVec3)]) -> Option<FrameFault> {
    let mut best: Option<(f64, [usize; 3])> = None;
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            for k in j + 1..pts.len() {
                let h = min_height(pts[i].1, pts[j].1, pts[k].1);
                if best.is_none_or(|(b, _)| h > b) {
                    best = Some((h, [i, j, k]));
                }
            }
        }
    }
    let (height_mm, [i, j, k]) = best?;
    if height_mm >= ALIGN_MIN_HEIGHT_MM {
        return None;
    }
    let dist = |(a, b): (usize, usize)| (pts[a].1 - pts[b].1).length();
    let (a, b) = [(i, j), (j, k), (i, k)].into_iter().min_by(|x, y| dist(*x).total_cmp(&dist(*y)))?;
    let d = dist((a, b));
    Some(if d < COINCIDE_MM {
        FrameFault::Coincident(pts[a].0, pts[b].0, d)
    } else {
        FrameFault::Collinear(height_mm)
    })
}

/// The frame ranges of `take` where the alignment markers `markers` (take index and name) are
/// coincident or collinear ([`ALIGN_MIN_HEIGHT_MM`]): consecutive frames with the same markers
/// present and the same fault (the same pair for coincident ones) are one range, holding its
/// worst height or distance.
pub fn alignment_warnings(take: &Take, markers: &[(usize, String)]) -> Vec<AlignmentWarning> {
    let name = |m: usize| markers.iter().find(|(i, _)| *i == m).map(|(_, n)| n.clone()).unwrap_or_default();
    let mut out: Vec<AlignmentWarning> = Vec::new();
    let mut open = false;
    for f in 0..take.n_frames() {
        let pts: Vec<(usize, DVec3)> =
            markers.iter().filter_map(|(m, _)| Some((*m, take.get(f, *m)?.as_dvec3()))).collect();
        let Some(fault) = frame_fault(&pts) else {
            open = false;
            continue;
        };
        let present: Vec<String> = pts.iter().map(|(m, _)| name(*m)).collect();
        let last = out.last_mut().filter(|w| open && w.markers == present);
        let extended = match (last, &fault) {
            (Some(w), FrameFault::Collinear(g)) => match &mut w.problem {
                Degeneracy::Collinear { height_mm } => {
                    *height_mm = height_mm.min(*g);
                    w.last_frame = f;
                    true
                }
                _ => false,
            },
            (Some(w), FrameFault::Coincident(a, b, e)) => match &mut w.problem {
                Degeneracy::Coincident { a: na, b: nb, distance_mm }
                    if *na == name(*a) && *nb == name(*b) =>
                {
                    *distance_mm = distance_mm.min(*e);
                    w.last_frame = f;
                    true
                }
                _ => false,
            },
            (None, _) => false,
        };
        if !extended {
            let problem = match fault {
                FrameFault::Coincident(a, b, d) => {
                    Degeneracy::Coincident { a: name(a), b: name(b), distance_mm: d }
                }
                FrameFault::Collinear(h) => Degeneracy::Collinear { height_mm: h },
            };
            out.push(AlignmentWarning { first_frame: f, last_frame: f, markers: present, problem });
        }
        open = true;
    }
    out
}

/// Whether to mirror the capture before fitting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mirror {
    /// Mirror when [`capture_chirality`] is below `-MIRROR_MARGIN_MM`.
    #[default]
    Auto,
    Never,
    Always,
}

/// How far (mm, mean) the fingers must curl to the back of the hand before `Mirror::Auto`
/// mirrors the capture.
pub const MIRROR_MARGIN_MM: f64 = 5.0;

/// Which way the captured fingers curl, for the layout's side: the mean over frames and the
/// four fingers of `(distal marker − MCP marker) · volar` in mm, where volar is built from the
/// wrist, the index, middle and pinky MCP markers exactly as the rig's palm side (module docs).
/// Real hands curl towards the palm (positive). A negative value means the capture has the
/// other hand's chirality: a left-handed source (Unity exports, such as ManipNet's BVH) or a
/// mislabelled side. `None` when the layout lacks the markers.
pub fn capture_chirality(take: &Take, layout: &HandLayout) -> Option<f64> {
    let find =
        |pl: Place| layout.places.iter().find(|(_, p)| *p == pl).and_then(|(n, _)| take.marker_index(n));
    let wrist = find(Place::Wrist)?;
    let mcp = |f: Finger| find(Place::Finger { finger: f, joint: 0 });
    let (idx, mid, pinky) = (mcp(Finger::Index)?, mcp(Finger::Middle)?, mcp(Finger::Pinky)?);
    let fingers: Vec<(usize, usize)> = [Finger::Index, Finger::Middle, Finger::Ring, Finger::Pinky]
        .iter()
        .filter_map(|&f| {
            let base = mcp(f)?;
            let distal = (1..=3).rev().find_map(|j| find(Place::Finger { finger: f, joint: j }))?;
            Some((base, distal))
        })
        .collect();
    if fingers.is_empty() {
        return None;
    }
    let (mut sum, mut n) = (0.0f64, 0usize);
    for f in 0..take.n_frames() {
        let (Some(w), Some(i), Some(m), Some(p)) =
            (take.get(f, wrist), take.get(f, idx), take.get(f, mid), take.get(f, pinky))
        else {
            continue;
        };
        let cross = (m - w).cross(i - p).normalize_or_zero();
        let volar = if layout.side == Side::Right { -cross } else { cross };
        for &(b, d) in &fingers {
            if let (Some(b), Some(d)) = (take.get(f, b), take.get(f, d)) {
                sum += (d - b).dot(volar) as f64;
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// Options of [`fit_hand`].
#[derive(Debug, Clone)]
pub struct FitOptions {
    /// Replace the rigid markers' default offsets by their mean positions (see module docs).
    pub calibrate_rigid: bool,
    /// Levenberg–Marquardt iterations per frame and chain.
    pub max_iters: usize,
    /// Weight (mm per radian) pulling the angles towards the previous frame; keeps
    /// under-determined chains (few markers) steady.
    pub smooth_mm_per_rad: f64,
    /// Weight (mm per radian) of the `DIP = 2/3 PIP` coupling, used only in frames where the
    /// DIP angle is not observed (no tip marker) or the finger has fewer than two of its PIP,
    /// DIP and tip markers.
    pub coupling_mm_per_rad: f64,
    pub mirror: Mirror,
    pub objective: Objective,
}

/// What the IK matches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Objective {
    /// The directions of the chords between consecutive markers of a finger (knuckle → PIP →
    /// DIP → tip), weighted by the rig's chord lengths: joint angles carry over between hands
    /// of different proportions (retargeting).
    #[default]
    Directions,
    /// The marker positions themselves (exact when the rig has the capture's proportions).
    Positions,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            calibrate_rigid: true,
            max_iters: 40,
            smooth_mm_per_rad: 0.5,
            coupling_mm_per_rad: 5.0,
            mirror: Mirror::Auto,
            objective: Objective::Directions,
        }
    }
}

/// One marker attached to a bone.
#[derive(Debug, Clone, Serialize)]
pub struct Attachment {
    pub marker: String,
    #[serde(skip)]
    pub marker_index: usize,
    pub place: Place,
    /// Node the marker rides on.
    pub bone: usize,
    /// Offset in that node's local frame (file units).
    pub offset: [f64; 3],
    /// Rigid with the hand bone (used for alignment).
    pub rigid: bool,
}

/// The fitted finger motion of one hand.
#[derive(Debug, Clone)]
pub struct HandFit {
    pub side: Side,
    pub rate_hz: f64,
    /// The 15 chain bones (node indices, thumb first, proximal first).
    pub bones: Vec<usize>,
    /// `rotations[b][f]`: local rotation of `bones[b]` at frame `f` (normalised, sign-continuous).
    pub rotations: Vec<Vec<Quat>>,
    /// RMS distance (mm, capture scale) of the attached markers per frame; `None` where no
    /// attached marker is present.
    pub residual_mm: Vec<Option<f32>>,
    /// Rig units (hand-bone frame) per capture millimetre.
    pub scale_rig_per_mm: f64,
    pub attachments: Vec<Attachment>,
    /// Frames aligned with a held (previous) wrist frame because < 3 rigid markers were present.
    pub held_frames: usize,
    /// Mean distance (mm, capture scale) of each attached marker to its attachment point, in
    /// the order of `attachments`.
    pub marker_residual_mm: Vec<f32>,
    /// The capture was mirrored (x → −x) before fitting because its fingers curl towards the
    /// back of the hand for the requested side (see [`capture_chirality`]).
    pub mirrored: bool,
    /// [`capture_chirality`] of the take as given (mm), when the layout allows it.
    pub chirality_mm: Option<f64>,
    /// Markers not used because they coincide with another: `(marker, coincides with)`.
    pub dropped: Vec<(String, String)>,
    /// Frame ranges whose alignment (rigid) markers are coincident or collinear
    /// ([`alignment_warnings`]); the fit aligns them all the same.
    pub alignment_warnings: Vec<AlignmentWarning>,
}

impl HandFit {
    pub fn n_frames(&self) -> usize {
        self.residual_mm.len()
    }

    /// Mean and maximum of the per-frame residuals (mm).
    pub fn residual_stats(&self) -> (f32, f32) {
        let v: Vec<f32> = self.residual_mm.iter().flatten().copied().collect();
        if v.is_empty() {
            return (f32::NAN, f32::NAN);
        }
        (v.iter().sum::<f32>() / v.len() as f32, v.iter().copied().fold(0.0, f32::max))
    }
}

/// One degree of freedom of a joint: an axis in the joint's rest frame and limits (radians).
#[derive(Debug, Clone, Copy)]
struct Dof {
    axis: DVec3,
    lo: f64,
    hi: f64,
}

/// A finger chain prepared for IK (all in the hand bone's frame).
#[derive(Debug, Clone)]
struct Chain {
    /// Rest transform hand-frame ← parent of bone 0.
    base: DMat4,
    /// Per bone: rest translation, rotation, scale.
    t: [DVec3; 3],
    r: [DQuat; 3],
    s: [DVec3; 3],
    /// DOFs per joint (applied `rest * Π Q(axis_k, θ_k)`, first DOF leftmost).
    dofs: [Vec<Dof>; 3],
    /// Tip in bone 2's frame.
    tip: DVec3,
}

impl Chain {
    fn n_dof(&self) -> usize {
        self.dofs.iter().map(|d| d.len()).sum()
    }

    fn deltas(&self, theta: &[f64]) -> [DQuat; 3] {
        let mut out = [DQuat::IDENTITY; 3];
        let mut k = 0;
        for (j, d) in self.dofs.iter().enumerate() {
            let mut q = DQuat::IDENTITY;
            for dof in d {
                q *= DQuat::from_axis_angle(dof.axis, theta[k]);
                k += 1;
            }
            out[j] = q;
        }
        out
    }

    /// Bone frames (hand-frame) for the given angles.
    fn frames(&self, theta: &[f64]) -> [DMat4; 3] {
        let d = self.deltas(theta);
        let mut m = self.base;
        let mut out = [DMat4::IDENTITY; 3];
        for j in 0..3 {
            m *= DMat4::from_scale_rotation_translation(self.s[j], self.r[j] * d[j], self.t[j]);
            out[j] = m;
        }
        out
    }

    /// Local rotations for the given angles.
    fn rotations(&self, theta: &[f64]) -> [DQuat; 3] {
        let d = self.deltas(theta);
        [0, 1, 2].map(|j| (self.r[j] * d[j]).normalize())
    }
}

/// Anatomical limits in degrees per `(finger is thumb, joint)`: one `(lo, hi)` per DOF in the
/// order flexion, abduction, twist.
pub fn limits(thumb: bool, joint: usize) -> &'static [(f64, f64)] {
    match (thumb, joint) {
        (false, 0) => &[(-20.0, 95.0), (-25.0, 25.0)],
        (false, 1) => &[(-5.0, 115.0)],
        (false, _) => &[(-10.0, 90.0)],
        (true, 0) => &[(-45.0, 70.0), (-45.0, 60.0)],
        (true, 1) => &[(-15.0, 90.0), (-20.0, 20.0)],
        (true, _) => &[(-15.0, 90.0)],
    }
}

/// The hand's rest geometry in the hand bone's frame.
struct HandGeom {
    /// Head of each finger's bones and tip, `[finger][0..4]`.
    points: [[DVec3; 4]; 5],
    volar: DVec3,
    radial: DVec3,
}

fn dmat(m: glam::Mat4) -> DMat4 {
    m.as_dmat4()
}

fn prepare(ch: &Character, hand: &HandBones) -> (Vec<Chain>, HandGeom) {
    let mut points = [[DVec3::ZERO; 4]; 5];
    let mut chains = Vec::new();
    // Geometry first: heads and tips at rest.
    let mut tips_local = [DVec3::ZERO; 5];
    for (fi, f) in FINGERS.iter().enumerate() {
        let fb = hand.finger(*f);
        let m: Vec<DMat4> = fb.bones.iter().map(|&b| dmat(ch.rest_relative(hand.hand, b))).collect();
        for j in 0..3 {
            points[fi][j] = m[j].w_axis.truncate();
        }
        let tip_local = match fb.tip {
            Some(t) if ch.nodes[t].parent == Some(fb.bones[2]) => ch.nodes[t].rest.translation.as_dvec3(),
            Some(t) => (m[2].inverse() * dmat(ch.rest_relative(hand.hand, t))).w_axis.truncate(),
            None => {
                // Extend along the previous segment's direction, expressed in bone 2's frame.
                let prev = points[fi][2] - points[fi][1];
                m[2].inverse().transform_vector3(prev) * TIP_FACTOR
            }
        };
        tips_local[fi] = tip_local;
        points[fi][3] = m[2].transform_point3(tip_local);
    }
    let wrist = DVec3::ZERO;
    let fwd = (points[2][0] - wrist).normalize_or_zero();
    let radial = (points[1][0] - points[4][0]).normalize_or_zero();
    let cross = fwd.cross(radial).normalize_or_zero();
    let dorsal = if hand.side == Side::Right { cross } else { -cross };
    let volar = -dorsal;

    for (fi, f) in FINGERS.iter().enumerate() {
        let fb = hand.finger(*f);
        let thumb = *f == Finger::Thumb;
        let parent0 = ch.nodes[fb.bones[0]].parent.unwrap_or(hand.hand);
        let base =
            if parent0 == hand.hand { DMat4::IDENTITY } else { dmat(ch.rest_relative(hand.hand, parent0)) };
        let mut t = [DVec3::ZERO; 3];
        let mut r = [DQuat::IDENTITY; 3];
        let mut s = [DVec3::ONE; 3];
        for j in 0..3 {
            let rest = ch.nodes[fb.bones[j]].rest;
            t[j] = rest.translation.as_dvec3();
            r[j] = rest.rotation.as_dquat().normalize();
            s[j] = rest.scale.as_dvec3();
        }
        let v = if thumb { (volar - radial).normalize_or_zero() } else { volar };
        let mut dofs: [Vec<Dof>; 3] = Default::default();
        let mut frame = base;
        for j in 0..3 {
            // The frame the joint's delta rotation acts in: parent * T * R_rest (before scale).
            let pre = frame * DMat4::from_rotation_translation(r[j], t[j]);
            let d = (points[fi][j + 1] - points[fi][j]).normalize_or_zero();
            let flex = d.cross(v).normalize_or_zero();
            let abd = d.cross(flex).normalize_or_zero();
            let inv = DMat3::from_mat4(pre).inverse();
            let local = |a: DVec3| (inv * a).normalize_or_zero();
            let axes = [local(flex), local(abd), local(d)];
            for (k, (lo, hi)) in limits(thumb, j).iter().enumerate() {
                dofs[j].push(Dof { axis: axes[k], lo: lo.to_radians(), hi: hi.to_radians() });
            }
            frame *= DMat4::from_scale_rotation_translation(s[j], r[j], t[j]);
        }
        chains.push(Chain { base, t, r, s, dofs, tip: tips_local[fi] });
    }
    (chains, HandGeom { points, volar, radial })
}

/// `(bone node, offset in its frame, rigid, (finger index, segment) for finger markers)`.
type DefaultAttachment = (usize, DVec3, bool, Option<(usize, usize)>);

/// Per chain: local rotations per frame and the attached points per frame.
type ChainResult = Result<(Vec<[DQuat; 3]>, Vec<Vec<DVec3>>), crate::work::Cancelled>;

/// Default attachment of a place.
fn default_attachment(
    hand: &HandBones,
    chains: &[Chain],
    geom: &HandGeom,
    place: Place,
) -> Option<DefaultAttachment> {
    match place {
        Place::Wrist => Some((hand.hand, DVec3::ZERO, true, None)),
        Place::Dorsum => {
            let c = (1..5).map(|f| geom.points[f][0]).sum::<DVec3>() / 4.0;
            Some((hand.hand, c, true, None))
        }
        Place::Finger { finger, joint } => {
            let fi = FINGERS.iter().position(|f| *f == finger)?;
            let fb = hand.finger(finger);
            let _ = (geom.volar, geom.radial);
            match joint {
                0 => Some((fb.bones[0], DVec3::ZERO, true, None)),
                1 | 2 => Some((fb.bones[joint as usize], DVec3::ZERO, false, Some((fi, joint as usize)))),
                3 => Some((fb.bones[2], chains[fi].tip, false, Some((fi, 3)))),
                _ => None,
            }
        }
        Place::Other => None,
    }
}

/// A target on a chain: segment (1, 2 = bone head; 3 = tip) and hand-frame position.
#[derive(Clone)]
struct Target {
    seg: usize,
    pos: DVec3,
}

fn chain_points(c: &Chain, theta: &[f64], targets: &[Target], out: &mut Vec<DVec3>) {
    let m = c.frames(theta);
    out.clear();
    for t in targets {
        out.push(match t.seg {
            0 => m[0].w_axis.truncate(),
            1 => m[1].w_axis.truncate(),
            2 => m[2].w_axis.truncate(),
            _ => m[2].transform_point3(c.tip),
        });
    }
}

/// The factor a chord across a joint (a guitar layout's PIP → tip, over the DIP) is scaled by
/// before its length is matched: the rig's finger is shorter or longer than the captured one,
/// and the markers sit on the skin, so matched raw such a chord is longer than the rig's
/// straight finger and pins the joint straight. The factor maps the captured hand onto the
/// rig's by the proximal chord (knuckle → PIP marker, rigid: one phalanx), median over the
/// take, but never so long that the take's 98th percentile of the chord exceeds the rig's
/// straight (rest) chord: then the most extended frames are straight and the rest bend. 1
/// where the finger has no chord across a joint.
fn span_scale(c: &Chain, frames: impl Iterator<Item = Vec<Target>>) -> f64 {
    let rest = vec![0.0; c.n_dof()];
    let mut buf = Vec::new();
    let (mut spans, mut proximal, mut rig_span, mut rig_proximal) = (Vec::new(), Vec::new(), None, None);
    for targets in frames {
        for w in targets.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            let captured = (b.pos - a.pos).length();
            if b.seg - a.seg > 1 && a.seg >= 1 {
                spans.push(captured);
                if rig_span.is_none() {
                    chain_points(c, &rest, w, &mut buf);
                    rig_span = Some((buf[1] - buf[0]).length());
                }
            } else if a.seg == 0 && b.seg == 1 {
                proximal.push(captured);
                if rig_proximal.is_none() {
                    chain_points(c, &rest, w, &mut buf);
                    rig_proximal = Some((buf[1] - buf[0]).length());
                }
            }
        }
    }
    let (Some(rig_span), true) = (rig_span, spans.len() >= 3) else { return 1.0 };
    let quantile = |v: &mut Vec<f64>, q: f64| {
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q).round() as usize]
    };
    let longest = quantile(&mut spans, 0.98);
    if !(longest > 0.0) {
        return 1.0;
    }
    let cap = rig_span / longest;
    let by_proximal = match rig_proximal {
        Some(rig) if proximal.len() >= 3 => {
            let m = quantile(&mut proximal, 0.5);
            if m > 0.0 { rig / m } else { cap }
        }
        _ => cap,
    };
    by_proximal.min(cap).clamp(0.25, 4.0)
}

/// Residual vector: marker terms, then smoothing terms.
fn residuals(
    c: &Chain,
    theta: &[f64],
    prev: &[f64],
    targets: &[Target],
    w: Weights,
    buf: &mut Vec<DVec3>,
) -> Vec<f64> {
    chain_points(c, theta, targets, buf);
    let mut r = Vec::with_capacity(targets.len() * 3 + theta.len() + 1);
    if w.directions {
        // Chords between consecutive attached points (targets are sorted by segment; the
        // first starts at the knuckle marker, else at the rig's knuckle).
        let head0 = c.frames(theta)[0].w_axis.truncate();
        let mut pm = head0;
        let mut pt = if targets.first().is_some_and(|t| t.seg == 0) { targets[0].pos } else { head0 };
        let mut prev_seg = 0;
        for (p, t) in buf.iter().zip(targets) {
            if t.seg == 0 {
                continue;
            }
            let dm = *p - pm;
            let chord = t.pos - pt;
            let dt = chord.normalize_or_zero();
            if dt == DVec3::ZERO {
                continue;
            }
            let d = dm - dm.length() * dt;
            r.extend_from_slice(&[d.x, d.y, d.z]);
            if t.seg - prev_seg > 1 {
                // A chord across a joint: its length depends on the joint, so match it too,
                // in the rig's proportions where it is the chord `span_scale` measured (from
                // the PIP on; one from the knuckle holds the rigid proximal phalanx too).
                let scale = if prev_seg >= 1 { w.span_scale } else { 1.0 };
                r.push(dm.length() - chord.length() * scale);
            }
            pm = *p;
            pt = t.pos;
            prev_seg = t.seg;
        }
    } else {
        for (p, t) in buf.iter().zip(targets) {
            if t.seg == 0 {
                continue;
            }
            let d = *p - t.pos;
            r.extend_from_slice(&[d.x, d.y, d.z]);
        }
    }
    for (a, b) in theta.iter().zip(prev) {
        r.push(w.smooth * (a - b));
    }
    if w.coupling > 0.0 {
        // First DOF of joints 1 and 2 are the PIP and DIP flexions.
        let pip = c.dofs[0].len();
        let dip = pip + c.dofs[1].len();
        r.push(w.coupling * (theta[dip] - theta[pip] * (2.0 / 3.0)));
    }
    if w.synergy > 0.0 {
        // The first DOF of the knuckle is its flexion: a finger's PIP flexes with its MCP.
        r.push(w.synergy * (theta[c.dofs[0].len()] - theta[0]));
    }
    r
}

/// Weights of the prior terms (rig units per radian).
#[derive(Debug, Clone, Copy)]
struct Weights {
    smooth: f64,
    coupling: f64,
    /// Weight of the `PIP = MCP flexion` synergy, for a finger with no marker beyond its PIP
    /// in the frame (0: off).
    synergy: f64,
    /// What a chord across a joint is scaled by before its length is matched ([`span_scale`]).
    span_scale: f64,
    directions: bool,
}

/// Levenberg–Marquardt with box limits (projected steps).
fn solve_chain(c: &Chain, theta: &mut [f64], targets: &[Target], w: Weights, iters: usize) -> f64 {
    let n = theta.len();
    let lo: Vec<f64> = c.dofs.iter().flatten().map(|d| d.lo).collect();
    let hi: Vec<f64> = c.dofs.iter().flatten().map(|d| d.hi).collect();
    for k in 0..n {
        theta[k] = theta[k].clamp(lo[k], hi[k]);
    }
    let prev = theta.to_vec();
    let mut buf = Vec::new();
    let mut r = residuals(c, theta, &prev, targets, w, &mut buf);
    let mut cost: f64 = r.iter().map(|v| v * v).sum();
    let mut lambda = 1e-3;
    let h = 1e-6;
    let m = r.len();
    let mut jac = vec![0.0; m * n];
    for _ in 0..iters {
        let mut tp = theta.to_vec();
        for k in 0..n {
            let x = theta[k];
            tp[k] = x + h;
            let rp = residuals(c, &tp, &prev, targets, w, &mut buf);
            tp[k] = x - h;
            let rm = residuals(c, &tp, &prev, targets, w, &mut buf);
            tp[k] = x;
            for i in 0..m {
                jac[i * n + k] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        let mut jtj = vec![0.0; n * n];
        let mut g = vec![0.0; n];
        for i in 0..m {
            for a in 0..n {
                let ja = jac[i * n + a];
                g[a] += ja * r[i];
                for b in 0..n {
                    jtj[a * n + b] += ja * jac[i * n + b];
                }
            }
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj.clone();
            for k in 0..n {
                a[k * n + k] += lambda * (jtj[k * n + k] + 1e-9);
            }
            let mut step: Vec<f64> = g.iter().map(|v| -v).collect();
            if !solve_spd(&mut a, &mut step, n) {
                lambda *= 10.0;
                continue;
            }
            let cand: Vec<f64> = (0..n).map(|k| (theta[k] + step[k]).clamp(lo[k], hi[k])).collect();
            let rc = residuals(c, &cand, &prev, targets, w, &mut buf);
            let cc: f64 = rc.iter().map(|v| v * v).sum();
            if cc < cost {
                let moved: f64 =
                    cand.iter().zip(theta.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                theta.copy_from_slice(&cand);
                r = rc;
                cost = cc;
                lambda = (lambda * 0.3).max(1e-9);
                improved = moved > 1e-9;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    // Marker part of the cost (without the pull towards the start).
    let priors = usize::from(w.coupling > 0.0) + usize::from(w.synergy > 0.0);
    let marker_terms = r.len() - theta.len() - priors;
    r[..marker_terms].iter().map(|v| v * v).sum::<f64>()
        + r[r.len() - priors..].iter().map(|v| v * v).sum::<f64>()
}

/// Fits one hand of `ch` to the markers of `take` placed by `layout`.
pub fn fit_hand(
    ch: &Character,
    take: &Take,
    layout: &HandLayout,
    opts: &FitOptions,
    work: Work,
) -> Result<HandFit, RigError> {
    let side = layout.side;
    let hand = ch.hand(side).ok_or_else(|| RigError::NoHand {
        side,
        found: ch.hands.iter().map(|h| format!("{:?}", h.side)).collect(),
        path: ch.source.clone(),
    })?;
    let frames = take.n_frames();
    if frames == 0 {
        return Err(FitError::EmptyTake.into());
    }
    let (chains, geom) = prepare(ch, hand);
    let chirality = capture_chirality(take, layout);
    let mirrored = match opts.mirror {
        Mirror::Never => false,
        Mirror::Always => true,
        Mirror::Auto => chirality.is_some_and(|c| c < -MIRROR_MARGIN_MM),
    };
    let mirrored_take;
    let take = if mirrored {
        let mut t = take.clone();
        for f in 0..t.n_frames() {
            for m in 0..t.n_markers() {
                if let Some(p) = t.get(f, m) {
                    t.set(f, m, glam::Vec3::new(-p.x, p.y, p.z));
                }
            }
        }
        mirrored_take = t;
        &mirrored_take
    } else {
        take
    };

    // Attachments.
    let mut atts = Vec::new();
    let mut chain_of = Vec::new(); // (finger index, segment) for finger markers
    for (name, place) in &layout.places {
        let Some((bone, offset, rigid, seg)) = default_attachment(hand, &chains, &geom, *place) else {
            continue;
        };
        let marker_index =
            take.marker_index(name).ok_or_else(|| FitError::MissingMarker { name: name.clone() })?;
        atts.push(Attachment {
            marker: name.clone(),
            marker_index,
            place: *place,
            bone,
            offset: offset.to_array(),
            rigid,
        });
        chain_of.push(seg);
    }
    // Drop finger markers that sit on a lower joint's marker (ManipNet's End Sites have zero
    // offset: the "tip" is the DIP joint).
    let mut dropped = Vec::new();
    let mut k = 0;
    while k < atts.len() {
        let coincides = match atts[k].place {
            Place::Finger { finger, joint } if joint >= 1 => atts.iter().find(|b| {
                matches!(b.place, Place::Finger { finger: f2, joint: j2 } if f2 == finger && j2 < joint)
                    && median_distance_mm(take, atts[k].marker_index, b.marker_index)
                        .is_some_and(|d| d < COINCIDE_MM)
            }),
            _ => None,
        };
        if let Some(b) = coincides {
            dropped.push((atts[k].marker.clone(), b.marker.clone()));
            atts.remove(k);
            chain_of.remove(k);
        } else {
            k += 1;
        }
    }
    if atts.is_empty() {
        return Err(FitError::NoAttachableMarkers { side }.into());
    }
    let rigid: Vec<usize> = (0..atts.len()).filter(|&i| atts[i].rigid).collect();
    if rigid.len() < 3 {
        return Err(FitError::TooFewRigidMarkers {
            found: rigid.iter().map(|&i| atts[i].marker.clone()).collect(),
        }
        .into());
    }
    // Hand-frame rest positions of the rigid attachment points.
    let rigid_point = |a: &Attachment| -> DVec3 {
        dmat(ch.rest_relative(hand.hand, a.bone)).transform_point3(DVec3::from_array(a.offset))
    };
    let mut model: Vec<DVec3> = rigid.iter().map(|&i| rigid_point(&atts[i])).collect();
    // rigid points all at one place (every first finger bone at the hand bone's origin) fix no
    // orientation, and no scale maps the markers onto them
    let spread = model.iter().map(|p| p.distance(model[0])).fold(0.0, f64::max);
    if !(spread > DEGENERATE_SPREAD) {
        let name = |n: usize| ch.nodes[n].name.clone().unwrap_or_else(|| format!("node {n}"));
        return Err(RigError::DegenerateHand {
            side,
            hand: name(hand.hand),
            bones: FINGERS.iter().map(|f| name(hand.finger(*f).bones[0])).collect(),
            path: ch.source.clone(),
        });
    }
    let default_model = model.clone();

    let rigid_markers: Vec<usize> = rigid.iter().map(|&i| atts[i].marker_index).collect();
    let named: Vec<(usize, String)> =
        rigid.iter().map(|&i| (atts[i].marker_index, atts[i].marker.clone())).collect();
    let alignment_warnings = alignment_warnings(take, &named);
    let align_all = |model: &[DVec3], scale: Option<f64>| -> (Vec<Option<Similarity>>, usize) {
        let mut out = Vec::with_capacity(frames);
        let mut ok = 0;
        for f in 0..frames {
            let mut src = Vec::new();
            let mut dst = Vec::new();
            for (k, &mi) in rigid_markers.iter().enumerate() {
                if let Some(p) = take.get(f, mi) {
                    src.push(p.as_dvec3());
                    dst.push(model[k]);
                }
            }
            let a = umeyama(&src, &dst, scale);
            ok += a.is_some() as usize;
            out.push(a);
        }
        (out, ok)
    };
    let (first, ok) = align_all(&model, None);
    if ok == 0 {
        return Err(FitError::NoAlignableFrame.into());
    }
    let mut scales: Vec<f64> =
        first.iter().flatten().map(|a| a.0).filter(|s| s.is_finite() && *s > 0.0).collect();
    if scales.is_empty() {
        return Err(FitError::NoScale.into());
    }
    scales.sort_by(f64::total_cmp);
    let mut scale = scales[scales.len() / 2];
    let (mut aligns, _) = align_all(&model, Some(scale));
    work.check()?;

    if opts.calibrate_rigid {
        // Mean hand-frame position of each rigid marker, re-anchored on the defaults.
        let mut sum = vec![DVec3::ZERO; rigid.len()];
        let mut cnt = vec![0usize; rigid.len()];
        for (f, a) in aligns.iter().enumerate() {
            let Some((s, r, t)) = a else { continue };
            for (k, &i) in rigid.iter().enumerate() {
                if let Some(p) = take.get(f, atts[i].marker_index) {
                    sum[k] += *s * (*r * p.as_dvec3()) + *t;
                    cnt[k] += 1;
                }
            }
        }
        let mean: Vec<DVec3> =
            (0..rigid.len()).map(|k| if cnt[k] > 0 { sum[k] / cnt[k] as f64 } else { model[k] }).collect();
        if let Some((s2, r2, t2)) = umeyama(&mean, &default_model, None) {
            model = mean.iter().map(|p| s2 * (r2 * *p) + t2).collect();
            scale *= s2;
            for (k, &i) in rigid.iter().enumerate() {
                let bone_from_hand = dmat(ch.rest_relative(hand.hand, atts[i].bone)).inverse();
                atts[i].offset = bone_from_hand.transform_point3(model[k]).to_array();
            }
            aligns = align_all(&model, Some(scale)).0;
        }
    }
    // Hold the nearest previous alignment where a frame could not be aligned.
    let first_ok = aligns.iter().position(|a| a.is_some()).ok_or(FitError::NoAlignableFrame)?;
    let mut held = 0;
    let mut last = aligns[first_ok].expect("found above");
    let aligns: Vec<(f64, DQuat, DVec3)> = aligns
        .into_iter()
        .map(|a| match a {
            Some(a) => {
                last = a;
                a
            }
            None => {
                held += 1;
                last
            }
        })
        .collect();

    // Per-chain IK over all frames (chains in parallel, frames sequential for warm starts).
    let done = AtomicUsize::new(0);
    let total = (frames * chains.len()).max(1);
    let w_smooth = opts.smooth_mm_per_rad * scale;
    let w_coupling = opts.coupling_mm_per_rad * scale;
    let results: Vec<ChainResult> = chains
        .par_iter()
        .enumerate()
        .map(|(fi, c)| {
            let mine: Vec<usize> =
                (0..atts.len()).filter(|&i| matches!(chain_of[i], Some((f, _)) if f == fi)).collect();
            let knuckle = atts
                .iter()
                .find(|a| matches!(a.place, Place::Finger { finger, joint: 0 } if finger == FINGERS[fi]))
                .map(|a| a.marker_index);
            // The frame's targets in the rig's hand frame: the finger's markers, then its
            // knuckle's, sorted by segment (none when the finger has no marker in the frame).
            let targets_at = |f: usize, (s, r, t): Similarity| -> Vec<Target> {
                let mut targets: Vec<Target> = mine
                    .iter()
                    .filter_map(|&i| {
                        let p = take.get(f, atts[i].marker_index)?;
                        Some(Target {
                            seg: chain_of[i].expect("finger marker").1,
                            pos: s * (r * p.as_dvec3()) + t,
                        })
                    })
                    .collect();
                if !targets.is_empty() {
                    if let Some(p) = knuckle.and_then(|k| take.get(f, k)) {
                        targets.push(Target { seg: 0, pos: s * (r * p.as_dvec3()) + t });
                    }
                    targets.sort_by_key(|t| t.seg);
                }
                targets
            };
            // built once: the span scale reads every frame's, then the solve each frame's
            let mut all_targets: Vec<Vec<Target>> =
                aligns.iter().enumerate().map(|(f, &a)| targets_at(f, a)).collect();
            let span = span_scale(c, all_targets.iter().cloned());
            let mut theta = vec![0.0; c.n_dof()];
            let mut fresh = true;
            let mut rots = Vec::with_capacity(frames);
            let mut pts = Vec::with_capacity(frames);
            let mut buf = Vec::new();
            for f in 0..aligns.len() {
                if f.is_multiple_of(256) {
                    work.check()?;
                    let d = done.fetch_add(256.min(frames - f), Ordering::Relaxed);
                    work.report(d as f32 / total as f32);
                }
                let targets = std::mem::take(&mut all_targets[f]);
                if !targets.is_empty() {
                    // The DIP angle is unobserved without a tip marker, and the chain is
                    // under-determined with fewer than two of PIP / DIP / tip.
                    let has_tip = targets.iter().any(|t| t.seg == 3);
                    let distal = targets.iter().filter(|t| t.seg >= 1).count();
                    let beyond_pip = targets.iter().any(|t| t.seg >= 2);
                    let w = Weights {
                        smooth: w_smooth,
                        coupling: if has_tip && distal >= 2 { 0.0 } else { w_coupling },
                        synergy: if fi == 0 || beyond_pip { 0.0 } else { w_coupling },
                        span_scale: span,
                        directions: opts.objective == Objective::Directions,
                    };
                    if fresh {
                        // No warm start yet: also try from a half-curled pose, keep the better.
                        let mut alt: Vec<f64> = c
                            .dofs
                            .iter()
                            .flat_map(|d| {
                                d.iter()
                                    .enumerate()
                                    .map(|(k, dof)| if k == 0 { 0.5f64.clamp(dof.lo, dof.hi) } else { 0.0 })
                            })
                            .collect();
                        let a = solve_chain(c, &mut alt, &targets, w, opts.max_iters);
                        let b = solve_chain(c, &mut theta, &targets, w, opts.max_iters);
                        if a < b {
                            theta = alt;
                        }
                        fresh = false;
                    } else {
                        solve_chain(c, &mut theta, &targets, w, opts.max_iters);
                    }
                }
                rots.push(c.rotations(&theta));
                let all: Vec<Target> = mine
                    .iter()
                    .map(|&i| Target { seg: chain_of[i].expect("finger").1, pos: DVec3::ZERO })
                    .collect();
                chain_points(c, &theta, &all, &mut buf);
                pts.push(buf.clone());
            }
            Ok((rots, pts))
        })
        .collect();
    let mut per_chain = Vec::new();
    for r in results {
        per_chain.push(r?);
    }

    // Residuals over every attached marker (rigid ones through their fixed attachment).
    let mut fitted_pos: Vec<Vec<Option<DVec3>>> = vec![vec![None; atts.len()]; frames];
    for (fi, (_, pts)) in per_chain.iter().enumerate() {
        let mine: Vec<usize> =
            (0..atts.len()).filter(|&i| matches!(chain_of[i], Some((f, _)) if f == fi)).collect();
        for f in 0..frames {
            for (k, &i) in mine.iter().enumerate() {
                fitted_pos[f][i] = Some(pts[f][k]);
            }
        }
    }
    for &i in &rigid {
        let p = dmat(ch.rest_relative(hand.hand, atts[i].bone))
            .transform_point3(DVec3::from_array(atts[i].offset));
        for row in fitted_pos.iter_mut() {
            row[i] = Some(p);
        }
    }
    let mut per_marker = vec![(0.0f64, 0usize); atts.len()];
    let residual_mm: Vec<Option<f32>> = (0..frames)
        .map(|f| {
            let (s, r, t) = aligns[f];
            let mut sum = 0.0;
            let mut n = 0;
            for (i, a) in atts.iter().enumerate() {
                if let (Some(p), Some(q)) = (take.get(f, a.marker_index), fitted_pos[f][i]) {
                    let d2 = ((s * (r * p.as_dvec3()) + t) - q).length_squared();
                    sum += d2;
                    n += 1;
                    per_marker[i].0 += d2.sqrt() / s;
                    per_marker[i].1 += 1;
                }
            }
            (n > 0).then(|| ((sum / n as f64).sqrt() / s) as f32)
        })
        .collect();
    let marker_residual_mm =
        per_marker.iter().map(|(s, n)| if *n > 0 { (*s / *n as f64) as f32 } else { f32::NAN }).collect();

    let mut bones = Vec::new();
    let mut rotations = Vec::new();
    for (fi, f) in FINGERS.iter().enumerate() {
        let fb = hand.finger(*f);
        for j in 0..3 {
            bones.push(fb.bones[j]);
            let mut v: Vec<Quat> = per_chain[fi].0.iter().map(|q| q[j].as_quat().normalize()).collect();
            make_continuous(&mut v);
            rotations.push(v);
        }
    }
    let _ = finger_key;
    work.report(1.0);
    Ok(HandFit {
        side,
        rate_hz: take.rate_hz,
        bones,
        rotations,
        residual_mm,
        scale_rig_per_mm: scale,
        attachments: atts,
        held_frames: held,
        marker_residual_mm,
        mirrored,
        chirality_mm: chirality,
        dropped,
        alignment_warnings,
    })
}

/// Flips quaternion signs so consecutive keys are in the same hemisphere.
pub fn make_continuous(v: &mut [Quat]) {
    for i in 1..v.len() {
        if v[i].dot(v[i - 1]) < 0.0 {
            v[i] = -v[i];
        }
    }
}

/// Angle between two rotations in degrees.
pub fn angle_deg(a: Quat, b: Quat) -> f32 {
    let d = a.normalize().dot(b.normalize()).abs().min(1.0);
    (2.0 * d.acos()).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_continuity() {
        let mut v = vec![Quat::IDENTITY, -Quat::IDENTITY, Quat::from_rotation_x(0.1)];
        make_continuous(&mut v);
        assert!(v.windows(2).all(|w| w[0].dot(w[1]) > 0.0));
    }
}
