//! The built-in demo, offline and without files: a procedural left hand with a full finger
//! skeleton (Mixamo joint names) driven by free-hand gesture motion at 120 Hz, giving a corpus
//! take and a different test take of virtual markers with joint-angle ground truth, and a simple
//! skinned full-body mannequin as GLB bytes (Mixamo bone names, one "Idle" animation).
//!
//! Everything is deterministic from a seed. The takes stay in memory ([`Demo`]); the only file
//! [`write_assets`] writes is the mannequin (`demo_character.glb`): the marker-file writers
//! belong to `io`.
//!
//! # The hand
//!
//! Left hand, millimetres, hand frame: fingers along +X, palm facing −Y, thumb towards +Z (a
//! left hand in a T-pose of a character facing +Z). 21 joints: `LeftHand` (wrist), then per
//! finger `LeftHand{Thumb,Index,Middle,Ring,Pinky}{1,2,3,4}` (1 = base joint: thumb CMC or
//! finger MCP, 4 = tip). Each joint's local rotation is `rest * Ry(-abd) * Rz(-flex)`:
//! flexion curls the child towards the palm, abduction turns it towards the thumb. The virtual
//! markers sit on all 21 joints and are named after them, so `layout::detect` finds the
//! `mixamo` preset.
//!
//! # The motion
//!
//! Per frame a gesture target (open, relaxed, fist, point, pinch, grasp; held 0.8–2.5 s, blended
//! with a smoothstep over 0.25–0.6 s) plus three synergy signals (sums of three sinusoids,
//! 0.08–0.6 Hz) mapped to the 20 degrees of freedom through a seeded loading matrix and an
//! independent sum of sinusoids per degree of freedom (0.15–1 Hz, smaller), squashed
//! by `tanh` into each joint's anatomical range (so ranges hold by construction, never by
//! clipping). Distal joints follow their middle joint (DIP ≈ 0.75 PIP). The wrist wanders
//! ±10–15 cm and turns up to ±60° (sums of sinusoids). Markers are exact forward kinematics
//! (no noise, nothing missing).

use std::f32::consts::PI;
use std::path::Path;

use glam::{Mat4, Quat, Vec3};
use gltf::json;
use json::validation::{Checked::Valid, USize64};

use crate::take::Take;

/// Frame rate of the demo takes.
pub const DEMO_RATE_HZ: f64 = 120.0;
/// Length of the corpus take.
pub const CORPUS_SECONDS: f64 = 60.0;
/// Length of the test take.
pub const TEST_SECONDS: f64 = 10.0;
/// File name [`write_assets`] gives the mannequin.
pub const CHARACTER_FILE: &str = "demo_character.glb";

/// One joint of the procedural hand.
#[derive(Debug, Clone, PartialEq)]
pub struct HandJoint {
    /// Mixamo-style name (`LeftHand`, `LeftHandIndex1`, ...).
    pub name: String,
    pub parent: Option<usize>,
    /// Offset from the parent joint in the parent's frame, mm.
    pub offset_mm: Vec3,
    /// Rest rotation relative to the parent (identity except the thumb's base).
    pub rest: Quat,
    /// Flexion range in degrees (`[0, 0]` for joints that do not move: wrist, tips).
    pub flex_range_deg: [f32; 2],
    /// Abduction range in degrees.
    pub abd_range_deg: [f32; 2],
}

/// The procedural hand's skeleton: joints in order, parents first.
#[derive(Debug, Clone, PartialEq)]
pub struct HandSkeleton {
    pub joints: Vec<HandJoint>,
}

/// Finger names in Mixamo order, thumb first.
pub const FINGER_NAMES: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Pinky"];

impl HandSkeleton {
    /// The demo's left hand (see the module documentation for its frame).
    pub fn left() -> HandSkeleton {
        let mut joints = vec![HandJoint {
            name: "LeftHand".into(),
            parent: None,
            offset_mm: Vec3::ZERO,
            rest: Quat::IDENTITY,
            flex_range_deg: [0.0, 0.0],
            abd_range_deg: [0.0, 0.0],
        }];
        // (base offset from the wrist, bone lengths, splay in degrees towards the thumb)
        let fingers: [(Vec3, [f32; 3], f32); 5] = [
            (Vec3::new(22.0, -8.0, 22.0), [46.0, 32.0, 28.0], 0.0),
            (Vec3::new(86.0, 2.0, 24.0), [44.0, 26.0, 22.0], 6.0),
            (Vec3::new(88.0, 3.0, 4.0), [48.0, 29.0, 23.0], 0.0),
            (Vec3::new(83.0, 1.0, -15.0), [44.0, 28.0, 22.0], -6.0),
            (Vec3::new(74.0, -4.0, -32.0), [34.0, 21.0, 20.0], -14.0),
        ];
        for (fi, (base, lens, splay)) in fingers.into_iter().enumerate() {
            let thumb = fi == 0;
            let rest = if thumb {
                // the thumb points forward-diagonal and curls across the palm
                Quat::from_rotation_y(-50f32.to_radians()) * Quat::from_rotation_x(60f32.to_radians())
            } else {
                Quat::from_rotation_y(-splay.to_radians())
            };
            let ranges: [([f32; 2], [f32; 2]); 3] = if thumb {
                [([-15.0, 45.0], [-20.0, 30.0]), ([-10.0, 60.0], [0.0, 0.0]), ([-15.0, 80.0], [0.0, 0.0])]
            } else {
                [([-20.0, 85.0], [-15.0, 15.0]), ([0.0, 100.0], [0.0, 0.0]), ([0.0, 75.0], [0.0, 0.0])]
            };
            let mut parent = 0usize;
            for k in 0..4 {
                let (offset_mm, rest) =
                    if k == 0 { (base, rest) } else { (Vec3::new(lens[k - 1], 0.0, 0.0), Quat::IDENTITY) };
                let (flex, abd) = if k < 3 { ranges[k] } else { ([0.0, 0.0], [0.0, 0.0]) };
                joints.push(HandJoint {
                    name: format!("LeftHand{}{}", FINGER_NAMES[fi], k + 1),
                    parent: Some(parent),
                    offset_mm,
                    rest,
                    flex_range_deg: flex,
                    abd_range_deg: abd,
                });
                parent = joints.len() - 1;
            }
        }
        HandSkeleton { joints }
    }

    /// Joint names, in order.
    pub fn names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Index of a joint by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Local rotation of joint `j` for `(flex, abd)` in degrees.
    pub fn local_rotation(&self, j: usize, angles_deg: [f32; 2]) -> Quat {
        let [flex, abd] = angles_deg;
        self.joints[j].rest
            * Quat::from_rotation_y(-abd.to_radians())
            * Quat::from_rotation_z(-flex.to_radians())
    }

    /// World positions (mm) of every joint for one pose.
    pub fn positions(&self, world_from_hand: (Quat, Vec3), angles_deg: &[[f32; 2]]) -> Vec<Vec3> {
        let mut rot: Vec<Quat> = Vec::with_capacity(self.joints.len());
        let mut pos: Vec<Vec3> = Vec::with_capacity(self.joints.len());
        for (j, joint) in self.joints.iter().enumerate() {
            let local = self.local_rotation(j, angles_deg[j]);
            let (r, p) = match joint.parent {
                Some(pa) => (rot[pa] * local, pos[pa] + rot[pa] * joint.offset_mm),
                None => (world_from_hand.0 * local, world_from_hand.1 + world_from_hand.0 * joint.offset_mm),
            };
            rot.push(r.normalize());
            pos.push(p);
        }
        pos
    }
}

/// The ground truth of a demo take: the wrist's pose and every joint's angles, per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct HandMotion {
    pub rate_hz: f64,
    /// Per frame: rotation and translation (mm) of the hand frame in the world.
    pub world_from_hand: Vec<(Quat, Vec3)>,
    /// `angles_deg[f * n_joints + j] = [flex, abd]`.
    pub angles_deg: Vec<[f32; 2]>,
    pub n_joints: usize,
}

impl HandMotion {
    pub fn n_frames(&self) -> usize {
        self.world_from_hand.len()
    }

    /// The `[flex, abd]` of every joint in frame `f`.
    pub fn frame_angles(&self, f: usize) -> &[[f32; 2]] {
        &self.angles_deg[f * self.n_joints..(f + 1) * self.n_joints]
    }

    /// Local rotations of every joint in frame `f` (for drawing bones).
    pub fn local_rotations(&self, skeleton: &HandSkeleton, f: usize) -> Vec<Quat> {
        let a = self.frame_angles(f);
        (0..self.n_joints).map(|j| skeleton.local_rotation(j, a[j])).collect()
    }

    /// World joint positions (mm) in frame `f`.
    pub fn positions(&self, skeleton: &HandSkeleton, f: usize) -> Vec<Vec3> {
        skeleton.positions(self.world_from_hand[f], self.frame_angles(f))
    }
}

/// The built-in demo data.
#[derive(Debug, Clone)]
pub struct Demo {
    pub seed: u64,
    /// 60 s of virtual markers on the procedural hand.
    pub corpus: Take,
    /// 10 s from a different seed.
    pub test: Take,
    pub hand: HandSkeleton,
    pub corpus_motion: HandMotion,
    pub test_motion: HandMotion,
    /// The skinned mannequin, GLB bytes.
    pub character_glb: Vec<u8>,
}

/// SplitMix64: small, seedable, the same everywhere.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A sum of sinusoids, amplitude normalised to about ±1.
struct Wave {
    parts: Vec<(f64, f64, f64)>, // (amplitude, frequency Hz, phase)
}

impl Wave {
    fn new(rng: &mut Rng, n: usize, f_lo: f64, f_hi: f64) -> Wave {
        let mut parts: Vec<(f64, f64, f64)> = (0..n)
            .map(|_| (rng.range(0.3, 1.0), rng.range(f_lo, f_hi), rng.range(0.0, std::f64::consts::TAU)))
            .collect();
        let sum: f64 = parts.iter().map(|p| p.0).sum();
        for p in &mut parts {
            p.0 /= sum;
        }
        Wave { parts }
    }

    fn at(&self, t: f64) -> f64 {
        self.parts.iter().map(|(a, f, p)| a * (std::f64::consts::TAU * f * t + p).sin()).sum()
    }
}

/// Degrees of freedom: per finger (thumb first) base flex, base abd, middle flex, distal flex.
const N_DOF: usize = 20;

/// Gesture targets, normalised 0 (extended / towards the pinky) .. 1 (flexed / towards the
/// thumb), in DOF order.
fn gestures() -> Vec<[f64; N_DOF]> {
    let hand = |thumb: [f64; 4], f: [[f64; 4]; 4]| {
        let mut g = [0.0; N_DOF];
        g[..4].copy_from_slice(&thumb);
        for (i, v) in f.iter().enumerate() {
            g[4 + 4 * i..8 + 4 * i].copy_from_slice(v);
        }
        g
    };
    vec![
        // open, fingers spread
        hand(
            [0.2, 0.9, 0.1, 0.1],
            [
                [0.15, 0.85, 0.05, 0.05],
                [0.15, 0.5, 0.05, 0.05],
                [0.15, 0.25, 0.05, 0.05],
                [0.15, 0.1, 0.05, 0.05],
            ],
        ),
        // relaxed
        hand(
            [0.4, 0.5, 0.3, 0.3],
            [[0.3, 0.55, 0.35, 0.3], [0.35, 0.5, 0.4, 0.35], [0.4, 0.45, 0.45, 0.4], [0.45, 0.4, 0.5, 0.45]],
        ),
        // fist
        hand(
            [0.8, 0.2, 0.8, 0.7],
            [[0.95, 0.5, 0.95, 0.8], [0.95, 0.5, 0.95, 0.8], [0.95, 0.5, 0.95, 0.8], [0.95, 0.5, 0.95, 0.8]],
        ),
        // point
        hand(
            [0.75, 0.3, 0.7, 0.6],
            [[0.05, 0.5, 0.02, 0.02], [0.95, 0.5, 0.95, 0.8], [0.95, 0.5, 0.95, 0.8], [0.95, 0.5, 0.95, 0.8]],
        ),
        // pinch (thumb to index)
        hand(
            [0.7, 0.7, 0.45, 0.35],
            [[0.55, 0.55, 0.55, 0.4], [0.35, 0.5, 0.3, 0.25], [0.3, 0.45, 0.25, 0.2], [0.25, 0.4, 0.2, 0.2]],
        ),
        // cylinder grasp
        hand(
            [0.6, 0.6, 0.5, 0.4],
            [[0.6, 0.5, 0.65, 0.5], [0.6, 0.5, 0.65, 0.5], [0.62, 0.5, 0.68, 0.5], [0.65, 0.5, 0.7, 0.5]],
        ),
    ]
}

/// A squashing map from the real line into (0, 1), near-linear on [0, 1].
fn squash(v: f64) -> f64 {
    0.5 + 0.5 * (3.0 * (v - 0.5)).tanh()
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Generates `seconds` of hand motion deterministically from `seed`.
pub fn hand_motion(skeleton: &HandSkeleton, seed: u64, seconds: f64) -> HandMotion {
    let mut rng = Rng(seed ^ 0x5EED_0F4A_4D00);
    let n_frames = (seconds * DEMO_RATE_HZ).round().max(1.0) as usize;
    let n_joints = skeleton.joints.len();
    // gesture schedule: (start time, gesture, blend duration)
    let targets = gestures();
    let mut schedule: Vec<(f64, usize, f64)> = Vec::new();
    let mut t = 0.0;
    let mut g = 1usize;
    // at least one gesture, also for a zero, negative or NaN duration (NaN.max(0) is 0)
    while t <= seconds.max(0.0) + 3.0 {
        schedule.push((t, g, rng.range(0.25, 0.6)));
        let next = (rng.next_u64() % (targets.len() as u64 - 1)) as usize;
        g = if next >= g { next + 1 } else { next };
        t += rng.range(0.8, 2.5);
    }
    // three synergies: overall curl, radial-ulnar gradient, thumb opposition
    let synergies: Vec<Wave> = (0..3).map(|_| Wave::new(&mut rng, 3, 0.08, 0.6)).collect();
    let mut loading = [[0.0f64; 3]; N_DOF];
    for (d, row) in loading.iter_mut().enumerate() {
        let finger = d / 4;
        let kind = d % 4;
        let radial = 1.5 - finger as f64; // thumb 1.5 .. pinky -2.5
        row[0] = if kind == 1 { 0.0 } else { rng.range(0.6, 1.0) };
        row[1] = if kind == 1 { rng.range(0.3, 0.6) } else { 0.25 * radial * rng.range(0.5, 1.0) };
        row[2] = if finger == 0 { rng.range(0.6, 1.0) } else { rng.range(-0.2, 0.2) };
    }
    let jitter: Vec<Wave> = (0..N_DOF).map(|_| Wave::new(&mut rng, 3, 0.15, 1.0)).collect();
    let wrist_pos: Vec<Wave> = (0..3).map(|_| Wave::new(&mut rng, 3, 0.05, 0.35)).collect();
    let wrist_rot: Vec<Wave> = (0..3).map(|_| Wave::new(&mut rng, 3, 0.04, 0.3)).collect();
    let centre = Vec3::new(250.0, 1100.0, 250.0);
    let reach = [150.0, 100.0, 120.0];
    let turn_deg = [60.0, 35.0, 60.0];

    let mut world_from_hand = Vec::with_capacity(n_frames);
    let mut angles_deg = Vec::with_capacity(n_frames * n_joints);
    let mut k = 0usize;
    for f in 0..n_frames {
        let t = f as f64 / DEMO_RATE_HZ;
        while k + 1 < schedule.len() && schedule[k + 1].0 <= t {
            k += 1;
        }
        let (t0, cur, blend) = schedule[k];
        let prev = if k == 0 { cur } else { schedule[k - 1].1 };
        let w = smoothstep((t - t0) / blend);
        let z: Vec<f64> = synergies.iter().map(|s| s.at(t)).collect();
        let mut n = [0.0f64; N_DOF];
        for d in 0..N_DOF {
            let gesture = (1.0 - w) * targets[prev][d] + w * targets[cur][d];
            let syn: f64 = (0..3).map(|i| loading[d][i] * z[i]).sum();
            n[d] = gesture + 0.18 * syn + 0.10 * jitter[d].at(t);
        }
        // distal joints follow the middle joint
        for finger in 0..5 {
            let (mid, dist) = (4 * finger + 2, 4 * finger + 3);
            n[dist] = 0.75 * n[mid] + 0.25 * n[dist];
        }
        let pos = Vec3::new(
            centre.x + reach[0] * wrist_pos[0].at(t) as f32,
            centre.y + reach[1] * wrist_pos[1].at(t) as f32,
            centre.z + reach[2] * wrist_pos[2].at(t) as f32,
        );
        let rot = Quat::from_euler(
            glam::EulerRot::YXZ,
            (turn_deg[0] * wrist_rot[0].at(t)).to_radians() as f32,
            (turn_deg[1] * wrist_rot[1].at(t)).to_radians() as f32,
            (turn_deg[2] * wrist_rot[2].at(t)).to_radians() as f32,
        );
        world_from_hand.push((rot.normalize(), pos));
        angles_deg.push([0.0, 0.0]); // wrist
        for finger in 0..5 {
            for k in 0..4 {
                let j = 1 + 4 * finger + k;
                let joint = &skeleton.joints[j];
                let lerp = |r: [f32; 2], v: f64| r[0] + (r[1] - r[0]) * squash(v) as f32;
                let a = match k {
                    0 => [
                        lerp(joint.flex_range_deg, n[4 * finger]),
                        lerp(joint.abd_range_deg, n[4 * finger + 1]),
                    ],
                    1 | 2 => [lerp(joint.flex_range_deg, n[4 * finger + k + 1]), 0.0],
                    _ => [0.0, 0.0],
                };
                angles_deg.push(a);
            }
        }
    }
    HandMotion { rate_hz: DEMO_RATE_HZ, world_from_hand, angles_deg, n_joints }
}

/// The virtual-marker take of a motion: one marker per joint, named after it.
pub fn motion_take(skeleton: &HandSkeleton, motion: &HandMotion) -> Take {
    let frames: Vec<Vec<Option<Vec3>>> = (0..motion.n_frames())
        .map(|f| motion.positions(skeleton, f).into_iter().map(Some).collect())
        .collect();
    let mut take = Take::from_mm(skeleton.names(), motion.rate_hz, frames)
        .expect("the demo skeleton has unique names and at least one frame");
    take.format = "demo".into();
    take
}

/// The whole demo from one seed: corpus, test take (seed-derived, different), mannequin.
pub fn generate(seed: u64) -> Demo {
    let hand = HandSkeleton::left();
    let corpus_motion = hand_motion(&hand, seed, CORPUS_SECONDS);
    let test_motion =
        hand_motion(&hand, seed.wrapping_mul(0x2545_F491_4F6C_DD1D).wrapping_add(1), TEST_SECONDS);
    Demo {
        seed,
        corpus: motion_take(&hand, &corpus_motion),
        test: motion_take(&hand, &test_motion),
        character_glb: character_glb(&hand),
        hand,
        corpus_motion,
        test_motion,
    }
}

/// Errors of writing the demo assets.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    #[error("cannot write the demo character: {source}: {}", path.display())]
    Write { path: std::path::PathBuf, source: std::io::Error },
}

/// Writes the mannequin as `dir/demo_character.glb` (temp file, then rename) and returns its path.
pub fn write_assets(demo: &Demo, dir: &Path) -> Result<std::path::PathBuf, DemoError> {
    let path = dir.join(CHARACTER_FILE);
    // a temp file unique per call, removed on failure, then a rename
    crate::io::write_atomic(&path, &demo.character_glb).map_err(|e| match e {
        crate::io::IoError::Write { source, .. } => DemoError::Write { path: path.clone(), source },
        other => DemoError::Write { path: path.clone(), source: std::io::Error::other(other.to_string()) },
    })?;
    Ok(path)
}

// ---------------------------------------------------------------------------------------------
// The mannequin
// ---------------------------------------------------------------------------------------------

/// Prefix of the mannequin's bone names.
pub const BONE_PREFIX: &str = "mixamorig:";

/// One bone of the mannequin: name (without prefix), parent, rest translation (m) and rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct Bone {
    pub name: String,
    pub parent: Option<usize>,
    pub translation: Vec3,
    pub rotation: Quat,
}

/// A rotation mirrored across the X = 0 plane: turns a left-hand joint rotation of the demo
/// hand into the matching right-hand one (`mirror_x(q) * (-x, y, z) = mirror of q * (x, y, z)`).
pub fn mirror_x(q: Quat) -> Quat {
    Quat::from_xyzw(q.x, -q.y, -q.z, q.w)
}

/// The mannequin's bones in T-pose, facing +Z, Y up, metres. The hands are the demo hand
/// (`LeftHand*` bones have the demo joints' offsets and rest rotations, mm → m; the right hand
/// is its mirror image, see [`mirror_x`]), so demo joint rotations drive the mannequin's
/// fingers directly.
pub fn mannequin_bones(hand: &HandSkeleton) -> Vec<Bone> {
    let mut bones: Vec<Bone> = Vec::new();
    let add = |bones: &mut Vec<Bone>, name: &str, parent: Option<usize>, t: [f32; 3]| {
        bones.push(Bone {
            name: name.into(),
            parent,
            translation: Vec3::from_array(t),
            rotation: Quat::IDENTITY,
        });
        bones.len() - 1
    };
    let hips = add(&mut bones, "Hips", None, [0.0, 0.95, 0.0]);
    let spine = add(&mut bones, "Spine", Some(hips), [0.0, 0.10, 0.0]);
    let spine1 = add(&mut bones, "Spine1", Some(spine), [0.0, 0.12, 0.0]);
    let spine2 = add(&mut bones, "Spine2", Some(spine1), [0.0, 0.12, 0.0]);
    let neck = add(&mut bones, "Neck", Some(spine2), [0.0, 0.14, 0.0]);
    let head = add(&mut bones, "Head", Some(neck), [0.0, 0.09, 0.0]);
    add(&mut bones, "HeadTop_End", Some(head), [0.0, 0.20, 0.0]);
    for (side, s) in [("Left", 1.0f32), ("Right", -1.0)] {
        let sh = add(&mut bones, &format!("{side}Shoulder"), Some(spine2), [0.06 * s, 0.10, 0.0]);
        let arm = add(&mut bones, &format!("{side}Arm"), Some(sh), [0.12 * s, 0.0, 0.0]);
        let fore = add(&mut bones, &format!("{side}ForeArm"), Some(arm), [0.28 * s, 0.0, 0.0]);
        let hand_bone = add(&mut bones, &format!("{side}Hand"), Some(fore), [0.25 * s, 0.0, 0.0]);
        // fingers: the demo hand, mm -> m, mirrored across X for the right hand
        let base = bones.len();
        for (j, joint) in hand.joints.iter().enumerate().skip(1) {
            let parent = match joint.parent {
                Some(0) | None => hand_bone,
                Some(p) => base + p - 1,
            };
            let o = joint.offset_mm / 1000.0;
            let r = joint.rest;
            let (t, q) = if s > 0.0 { (o, r) } else { (Vec3::new(-o.x, o.y, o.z), mirror_x(r)) };
            let name = hand.joints[j].name.replacen("Left", side, 1);
            bones.push(Bone { name, parent: Some(parent), translation: t, rotation: q });
        }
    }
    for (side, s) in [("Left", 1.0f32), ("Right", -1.0)] {
        let up = add(&mut bones, &format!("{side}UpLeg"), Some(hips), [0.09 * s, -0.05, 0.0]);
        let leg = add(&mut bones, &format!("{side}Leg"), Some(up), [0.0, -0.42, 0.0]);
        let foot = add(&mut bones, &format!("{side}Foot"), Some(leg), [0.0, -0.40, 0.0]);
        let toe = add(&mut bones, &format!("{side}ToeBase"), Some(foot), [0.0, -0.06, 0.12]);
        add(&mut bones, &format!("{side}Toe_End"), Some(toe), [0.0, 0.0, 0.06]);
    }
    bones
}

fn world_matrices(bones: &[Bone]) -> Vec<Mat4> {
    let mut out: Vec<Mat4> = Vec::with_capacity(bones.len());
    for b in bones {
        let local = Mat4::from_rotation_translation(b.rotation, b.translation);
        out.push(match b.parent {
            Some(p) => out[p] * local,
            None => local,
        });
    }
    out
}

/// Box segments of the body: (bone, to-bone, half width, half depth).
fn body_boxes(bones: &[Bone]) -> Vec<(usize, Option<usize>, f32, f32)> {
    let idx = |n: &str| bones.iter().position(|b| b.name == n);
    let mut v = Vec::new();
    let mut seg = |from: &str, to: &str, a: f32, b: f32| {
        if let (Some(f), Some(t)) = (idx(from), idx(to)) {
            v.push((f, Some(t), a, b));
        }
    };
    seg("Spine", "Spine1", 0.13, 0.09);
    seg("Spine1", "Spine2", 0.14, 0.09);
    seg("Spine2", "Neck", 0.15, 0.09);
    seg("Neck", "Head", 0.035, 0.035);
    seg("Head", "HeadTop_End", 0.08, 0.09);
    for s in ["Left", "Right"] {
        seg(&format!("{s}Shoulder"), &format!("{s}Arm"), 0.04, 0.04);
        seg(&format!("{s}Arm"), &format!("{s}ForeArm"), 0.045, 0.045);
        seg(&format!("{s}ForeArm"), &format!("{s}Hand"), 0.035, 0.035);
        seg(&format!("{s}Hand"), &format!("{s}HandMiddle1"), 0.045, 0.014);
        for f in FINGER_NAMES {
            for k in 1..=3 {
                let w = if f == "Thumb" { 0.01 } else { 0.008 };
                seg(&format!("{s}Hand{f}{k}"), &format!("{s}Hand{f}{}", k + 1), w, w);
            }
        }
        seg(&format!("{s}UpLeg"), &format!("{s}Leg"), 0.07, 0.07);
        seg(&format!("{s}Leg"), &format!("{s}Foot"), 0.055, 0.055);
        seg(&format!("{s}Foot"), &format!("{s}ToeBase"), 0.045, 0.04);
        seg(&format!("{s}ToeBase"), &format!("{s}Toe_End"), 0.045, 0.02);
    }
    if let Some(h) = idx("Hips") {
        v.push((h, None, 0.15, 0.09)); // pelvis block around the hips
    }
    v
}

struct MeshData {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    joints: Vec<[u16; 4]>,
    weights: Vec<[f32; 4]>,
    indices: Vec<u16>,
}

fn push_box(m: &mut MeshData, bone: u16, from: Vec3, to: Vec3, a: f32, b: f32) {
    let d = (to - from).normalize_or(Vec3::Y);
    let mut u = Vec3::Z - d * Vec3::Z.dot(d);
    if u.length() < 0.3 {
        u = Vec3::X - d * Vec3::X.dot(d);
    }
    let u = u.normalize();
    let v = d.cross(u);
    // corners: along d from `from` to `to`, ±a along u, ±b along v
    let corner = |i: usize, j: f32, k: f32| (if i == 0 { from } else { to }) + u * (a * j) + v * (b * k);
    let faces: [(Vec3, [Vec3; 4]); 6] = [
        (u, [corner(0, 1., -1.), corner(1, 1., -1.), corner(1, 1., 1.), corner(0, 1., 1.)]),
        (-u, [corner(0, -1., 1.), corner(1, -1., 1.), corner(1, -1., -1.), corner(0, -1., -1.)]),
        (v, [corner(0, 1., 1.), corner(1, 1., 1.), corner(1, -1., 1.), corner(0, -1., 1.)]),
        (-v, [corner(0, -1., -1.), corner(1, -1., -1.), corner(1, 1., -1.), corner(0, 1., -1.)]),
        (d, [corner(1, 1., -1.), corner(1, -1., -1.), corner(1, -1., 1.), corner(1, 1., 1.)]),
        (-d, [corner(0, 1., 1.), corner(0, -1., 1.), corner(0, -1., -1.), corner(0, 1., -1.)]),
    ];
    for (n, quad) in faces {
        let base = m.positions.len() as u16;
        // wind counter-clockwise seen from outside
        let ccw = (quad[1] - quad[0]).cross(quad[2] - quad[0]).dot(n) > 0.0;
        for p in quad {
            m.positions.push(p.to_array());
            m.normals.push(n.to_array());
            m.joints.push([bone, 0, 0, 0]);
            m.weights.push([1.0, 0.0, 0.0, 0.0]);
        }
        let tri: [u16; 6] = if ccw { [0, 1, 2, 0, 2, 3] } else { [0, 2, 1, 0, 3, 2] };
        m.indices.extend(tri.iter().map(|i| base + i));
    }
}

/// Builds the buffer and accessors as we go; every view is 4-byte aligned, every accessor
/// carries min/max computed from its data.
struct GlbBuilder {
    root: json::Root,
    bin: Vec<u8>,
}

impl GlbBuilder {
    fn accessor(
        &mut self,
        bytes: &[u8],
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
        target: Option<json::buffer::Target>,
        min_max: (Vec<f64>, Vec<f64>),
    ) -> json::Index<json::Accessor> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        let view = self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64(bytes.len() as u64),
            byte_offset: Some(USize64(offset as u64)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        });
        let num = |v: Vec<f64>| {
            json::Value::Array(
                v.into_iter()
                    .map(|x| serde_json::Number::from_f64(x).map_or(json::Value::Null, json::Value::Number))
                    .collect(),
            )
        };
        let int = matches!(component, json::accessor::ComponentType::U16);
        let num_or_int = |v: Vec<f64>| {
            if int {
                json::Value::Array(v.into_iter().map(|x| json::Value::from(x as u64)).collect())
            } else {
                num(v)
            }
        };
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(count as u64),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min: Some(num_or_int(min_max.0)),
            max: Some(num_or_int(min_max.1)),
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    fn floats<const N: usize>(
        &mut self,
        data: &[[f32; N]],
        type_: json::accessor::Type,
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::Accessor> {
        let mut lo = vec![f64::INFINITY; N];
        let mut hi = vec![f64::NEG_INFINITY; N];
        let mut bytes = Vec::with_capacity(data.len() * N * 4);
        for e in data {
            for (c, x) in e.iter().enumerate() {
                lo[c] = lo[c].min(*x as f64);
                hi[c] = hi[c].max(*x as f64);
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
        self.accessor(&bytes, data.len(), json::accessor::ComponentType::F32, type_, target, (lo, hi))
    }

    fn u16s<const N: usize>(
        &mut self,
        data: &[[u16; N]],
        type_: json::accessor::Type,
        target: json::buffer::Target,
    ) -> json::Index<json::Accessor> {
        let mut lo = vec![f64::INFINITY; N];
        let mut hi = vec![f64::NEG_INFINITY; N];
        let mut bytes = Vec::with_capacity(data.len() * N * 2);
        for e in data {
            for (c, x) in e.iter().enumerate() {
                lo[c] = lo[c].min(*x as f64);
                hi[c] = hi[c].max(*x as f64);
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
        self.accessor(&bytes, data.len(), json::accessor::ComponentType::U16, type_, Some(target), (lo, hi))
    }
}

/// Length of the mannequin's "Idle" animation.
pub const IDLE_SECONDS: f32 = 4.0;

/// The idle animation: per animated bone, (bone name without prefix, rotation at time t).
fn idle_rotation(name: &str, t: f32) -> Option<Quat> {
    let w = 2.0 * PI / IDLE_SECONDS;
    let deg = |d: f32| d.to_radians();
    let curl = |sign: f32, phase: f32| Quat::from_rotation_z(sign * -deg(12.0 + 6.0 * (w * t + phase).sin()));
    Some(match name {
        "Spine" => Quat::from_rotation_z(deg(2.5 * (w * t).sin())),
        "Spine2" => Quat::from_rotation_y(deg(4.0 * (w * t + 0.5).sin())),
        "Head" => {
            Quat::from_rotation_y(deg(8.0 * (w * t).sin()))
                * Quat::from_rotation_x(deg(3.0 * (2.0 * w * t).sin()))
        }
        "LeftArm" => {
            Quat::from_rotation_y(deg(10.0 * (w * t).sin()))
                * Quat::from_rotation_z(-deg(70.0 + 5.0 * (w * t).cos()))
        }
        "RightArm" => {
            Quat::from_rotation_y(deg(10.0 * (w * t).sin()))
                * Quat::from_rotation_z(deg(70.0 + 5.0 * (w * t).cos()))
        }
        "LeftForeArm" => Quat::from_rotation_y(-deg(20.0 + 10.0 * (w * t).sin())),
        "RightForeArm" => Quat::from_rotation_y(deg(20.0 + 10.0 * (w * t).sin())),
        n => {
            let (side, rest) = if let Some(r) = n.strip_prefix("LeftHand") {
                (1.0, r)
            } else if let Some(r) = n.strip_prefix("RightHand") {
                (-1.0, r)
            } else {
                return None;
            };
            let f = ["Index", "Middle", "Ring", "Pinky"].iter().position(|f| rest.starts_with(f))?;
            let k: u32 = rest[rest.len() - 1..].parse().ok()?;
            if !(1..=3).contains(&k) {
                return None;
            }
            curl(side, 0.4 * f as f32 + 0.2 * k as f32)
        }
    })
}

/// The mannequin as GLB bytes: nodes named `mixamorig:<Bone>`, one skinned mesh of boxes
/// (rigid weights, one bone a box), inverse bind matrices, and the "Idle" animation.
pub fn character_glb(hand: &HandSkeleton) -> Vec<u8> {
    let bones = mannequin_bones(hand);
    let world = world_matrices(&bones);
    let mut b = GlbBuilder { root: json::Root::default(), bin: Vec::new() };
    b.root.asset = json::Asset {
        generator: Some(format!("handover {} demo", env!("CARGO_PKG_VERSION"))),
        version: "2.0".into(),
        copyright: None,
        extensions: None,
        extras: Default::default(),
        min_version: None,
    };
    // nodes
    for (i, bone) in bones.iter().enumerate() {
        let children: Vec<json::Index<json::Node>> = bones
            .iter()
            .enumerate()
            .filter(|(_, c)| c.parent == Some(i))
            .map(|(c, _)| json::Index::new(c as u32))
            .collect();
        let q = bone.rotation.normalize();
        b.root.push(json::Node {
            name: Some(format!("{BONE_PREFIX}{}", bone.name)),
            translation: Some(bone.translation.to_array()),
            rotation: (q != Quat::IDENTITY).then_some(json::scene::UnitQuaternion(q.to_array())),
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        });
    }
    // mesh
    let mut m =
        MeshData { positions: vec![], normals: vec![], joints: vec![], weights: vec![], indices: vec![] };
    for (from, to, a, bb) in body_boxes(&bones) {
        let p0 = world[from].w_axis.truncate();
        match to {
            Some(t) => push_box(&mut m, from as u16, p0, world[t].w_axis.truncate(), a, bb),
            None => push_box(&mut m, from as u16, p0 - Vec3::Y * 0.06, p0 + Vec3::Y * 0.1, a, bb),
        }
    }
    use json::accessor::Type;
    use json::buffer::Target;
    let pos = b.floats(&m.positions, Type::Vec3, Some(Target::ArrayBuffer));
    let nrm = b.floats(&m.normals, Type::Vec3, Some(Target::ArrayBuffer));
    let jnt = b.u16s(&m.joints, Type::Vec4, Target::ArrayBuffer);
    let wgt = b.floats(&m.weights, Type::Vec4, Some(Target::ArrayBuffer));
    let idx_data: Vec<[u16; 1]> = m.indices.iter().map(|&i| [i]).collect();
    let idx = b.u16s(&idx_data, Type::Scalar, Target::ElementArrayBuffer);
    let material = b.root.push(json::Material {
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor([0.72, 0.74, 0.78, 1.0]),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(0.7),
            ..Default::default()
        },
        name: Some("Mannequin".into()),
        ..Default::default()
    });
    let mut attributes = std::collections::BTreeMap::new();
    attributes.insert(Valid(json::mesh::Semantic::Positions), pos);
    attributes.insert(Valid(json::mesh::Semantic::Normals), nrm);
    attributes.insert(Valid(json::mesh::Semantic::Joints(0)), jnt);
    attributes.insert(Valid(json::mesh::Semantic::Weights(0)), wgt);
    let mesh = b.root.push(json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some("Mannequin".into()),
        primitives: vec![json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(idx),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        }],
        weights: None,
    });
    // skin
    let ibm: Vec<[f32; 16]> = world.iter().map(|w| w.inverse().to_cols_array()).collect();
    let ibm = b.floats(&ibm, Type::Mat4, None);
    let skin = b.root.push(json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(ibm),
        joints: (0..bones.len()).map(|i| json::Index::new(i as u32)).collect(),
        name: Some("Mannequin".into()),
        skeleton: Some(json::Index::new(0)),
    });
    let body = b.root.push(json::Node {
        name: Some("Mannequin".into()),
        mesh: Some(mesh),
        skin: Some(skin),
        ..Default::default()
    });
    // animation
    let n_keys = (IDLE_SECONDS * 30.0) as usize + 1;
    let times: Vec<[f32; 1]> = (0..n_keys).map(|i| [i as f32 * IDLE_SECONDS / (n_keys - 1) as f32]).collect();
    let input = b.floats(&times, Type::Scalar, None);
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    for (i, bone) in bones.iter().enumerate() {
        if idle_rotation(&bone.name, 0.0).is_none() {
            continue;
        }
        let q: Vec<[f32; 4]> = times
            .iter()
            .map(|t| {
                (bone.rotation * idle_rotation(&bone.name, t[0]).unwrap_or(Quat::IDENTITY))
                    .normalize()
                    .to_array()
            })
            .collect();
        let output = b.floats(&q, Type::Vec4, None);
        push_linear_channel(
            &mut samplers,
            &mut channels,
            input,
            output,
            i,
            json::animation::Property::Rotation,
        );
    }
    // a slight bob of the hips
    let hips_t: Vec<[f32; 3]> = times
        .iter()
        .map(|t| {
            let y = bones[0].translation.y + 0.006 * (4.0 * PI * t[0] / IDLE_SECONDS).sin();
            [bones[0].translation.x, y, bones[0].translation.z]
        })
        .collect();
    let output = b.floats(&hips_t, Type::Vec3, None);
    push_linear_channel(
        &mut samplers,
        &mut channels,
        input,
        output,
        0,
        json::animation::Property::Translation,
    );
    b.root.push(json::Animation {
        extensions: None,
        extras: Default::default(),
        channels,
        name: Some("Idle".into()),
        samplers,
    });
    let scene = b.root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("Scene".into()),
        nodes: vec![json::Index::new(0), body],
    });
    b.root.scene = Some(scene);
    while !b.bin.len().is_multiple_of(4) {
        b.bin.push(0);
    }
    b.root.push(json::Buffer {
        byte_length: USize64(b.bin.len() as u64),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let json_bytes = json::serialize::to_vec(&b.root).expect("glTF JSON serialises");
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: std::borrow::Cow::Owned(json_bytes),
        bin: Some(std::borrow::Cow::Owned(b.bin)),
    };
    glb.to_vec().expect("writing GLB to memory cannot fail")
}

/// Adds one LINEAR sampler and the channel that drives `node`'s `path` with it.
fn push_linear_channel(
    samplers: &mut Vec<json::animation::Sampler>,
    channels: &mut Vec<json::animation::Channel>,
    input: json::Index<json::Accessor>,
    output: json::Index<json::Accessor>,
    node: usize,
    path: json::animation::Property,
) {
    samplers.push(json::animation::Sampler {
        extensions: None,
        extras: Default::default(),
        input,
        interpolation: Valid(json::animation::Interpolation::Linear),
        output,
    });
    channels.push(json::animation::Channel {
        sampler: json::Index::new(samplers.len() as u32 - 1),
        target: json::animation::Target {
            extensions: None,
            extras: Default::default(),
            node: json::Index::new(node as u32),
            path: Valid(path),
        },
        extensions: None,
        extras: Default::default(),
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout;

    #[test]
    fn assets_written_concurrently_are_whole() {
        let demo = generate(5);
        let dir = tempfile::tempdir().unwrap();
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| write_assets(&demo, dir.path()).unwrap());
            }
        });
        assert_eq!(std::fs::read(dir.path().join(CHARACTER_FILE)).unwrap(), demo.character_glb);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "no temp left");
        let e = write_assets(&demo, &dir.path().join("missing")).unwrap_err().to_string();
        assert!(e.ends_with(CHARACTER_FILE), "{e}");
    }

    #[test]
    fn hand_motion_of_no_time_is_one_frame_not_a_panic() {
        let hand = HandSkeleton::left();
        for seconds in [-1.0, 0.0, f64::NAN] {
            let m = hand_motion(&hand, 7, seconds);
            assert_eq!(m.n_frames(), 1, "{seconds}");
            assert!(m.positions(&hand, 0).iter().all(|p| p.is_finite()));
        }
    }

    #[test]
    fn same_seed_same_demo_other_seed_other_data() {
        let a = generate(7);
        let b = generate(7);
        assert_eq!(a.corpus, b.corpus);
        assert_eq!(a.test, b.test);
        assert_eq!(a.character_glb, b.character_glb);
        let c = generate(8);
        assert_ne!(a.corpus.positions_mm(), c.corpus.positions_mm());
        // test take differs from the corpus
        assert_ne!(a.test.positions_mm()[..1000], a.corpus.positions_mm()[..1000]);
    }

    #[test]
    fn takes_have_the_documented_shape() {
        let d = generate(1);
        assert_eq!(d.corpus.n_frames(), 7200);
        assert_eq!(d.test.n_frames(), 1200);
        assert_eq!(d.corpus.rate_hz, 120.0);
        assert_eq!(d.corpus.n_markers(), 21);
        assert_eq!(d.corpus.markers, d.hand.names());
        assert!(d.corpus.present_mask().iter().all(|&p| p));
        // hand length at rest: wrist to middle tip 188 mm
        let rest = vec![[0.0, 0.0]; 21];
        let p = d.hand.positions((Quat::IDENTITY, Vec3::ZERO), &rest);
        let tip = d.hand.index("LeftHandMiddle4").unwrap();
        assert!((p[tip].length() - 188.0).abs() < 1.0, "{}", p[tip].length());
    }

    #[test]
    fn mixamo_layout_is_detected_on_the_demo_take() {
        let d = generate(3);
        let l = layout::detect_side(&d.corpus.markers, None).unwrap();
        assert_eq!(l.preset, "mixamo");
        assert_eq!(l.side, layout::Side::Left);
        assert_eq!(l.align, ["LeftHand", "LeftHandIndex1", "LeftHandPinky1"]);
        assert_eq!(l.candidates.len(), 18);
    }

    #[test]
    fn angles_stay_in_range_and_move() {
        let d = generate(11);
        for m in [&d.corpus_motion, &d.test_motion] {
            let mut lo = vec![[f32::INFINITY; 2]; m.n_joints];
            let mut hi = vec![[f32::NEG_INFINITY; 2]; m.n_joints];
            for f in 0..m.n_frames() {
                for (j, a) in m.frame_angles(f).iter().enumerate() {
                    let joint = &d.hand.joints[j];
                    let (fr, ar) = (joint.flex_range_deg, joint.abd_range_deg);
                    assert!(a[0] >= fr[0] && a[0] <= fr[1], "{} flex {} at {f}", joint.name, a[0]);
                    assert!(a[1] >= ar[0] && a[1] <= ar[1], "{} abd {} at {f}", joint.name, a[1]);
                    for c in 0..2 {
                        lo[j][c] = lo[j][c].min(a[c]);
                        hi[j][c] = hi[j][c].max(a[c]);
                    }
                }
            }
            // every moving joint uses a good part of its flexion range
            for (j, joint) in d.hand.joints.iter().enumerate() {
                let span = joint.flex_range_deg[1] - joint.flex_range_deg[0];
                if span > 0.0 {
                    assert!(
                        hi[j][0] - lo[j][0] > 0.4 * span,
                        "{} moves {}..{}",
                        joint.name,
                        lo[j][0],
                        hi[j][0]
                    );
                }
            }
        }
    }

    #[test]
    fn motion_is_smooth() {
        let d = generate(5);
        // no marker jumps more than 2 m/s frame to frame (a smooth free-hand motion)
        let t = &d.corpus;
        for f in 1..t.n_frames() {
            for m in 0..t.n_markers() {
                let v = (t.get(f, m).unwrap() - t.get(f - 1, m).unwrap()).length() * 120.0;
                assert!(v < 2000.0, "marker {} at frame {f}: {v} mm/s", t.markers[m]);
            }
        }
    }

    #[test]
    fn bone_lengths_are_rigid_in_the_take() {
        let d = generate(2);
        let t = &d.test;
        for (j, joint) in d.hand.joints.iter().enumerate() {
            let Some(p) = joint.parent else { continue };
            let want = joint.offset_mm.length();
            for f in (0..t.n_frames()).step_by(37) {
                let len = (t.get(f, j).unwrap() - t.get(f, p).unwrap()).length();
                assert!((len - want).abs() < 0.01, "{} at {f}: {len} vs {want}", joint.name);
            }
        }
    }

    #[test]
    fn glb_parses_with_bones_skin_and_idle() {
        let d = generate(0);
        let g = gltf::Gltf::from_slice(&d.character_glb).unwrap();
        let names: Vec<String> = g.nodes().filter_map(|n| n.name().map(str::to_string)).collect();
        for want in [
            "mixamorig:Hips",
            "mixamorig:Spine",
            "mixamorig:Neck",
            "mixamorig:Head",
            "mixamorig:LeftShoulder",
            "mixamorig:LeftArm",
            "mixamorig:LeftForeArm",
            "mixamorig:LeftHand",
            "mixamorig:LeftHandThumb1",
            "mixamorig:LeftHandIndex4",
            "mixamorig:RightHandPinky3",
            "mixamorig:RightUpLeg",
            "mixamorig:LeftFoot",
        ] {
            assert!(names.iter().any(|n| n == want), "{want} missing");
        }
        let skin = g.skins().next().expect("a skin");
        assert_eq!(skin.joints().count(), mannequin_bones(&d.hand).len());
        assert!(skin.inverse_bind_matrices().is_some());
        let anim = g.animations().next().expect("an animation");
        assert_eq!(anim.name(), Some("Idle"));
        // every hand bone of the skin is found by the mixamo preset, both hands
        let found = layout::detect(&names);
        assert_eq!(found.len(), 2);
        assert!(found.iter().all(|l| l.preset == "mixamo" && l.candidates.len() == 18));

        // the data round-trips: positions, skin weights sum to 1, joints in range
        let (doc, buffers, _) = gltf::import_slice(&d.character_glb).unwrap();
        let mesh = doc.meshes().next().unwrap();
        let prim = mesh.primitives().next().unwrap();
        let reader = prim.reader(|b| Some(&buffers[b.index()]));
        let n = reader.read_positions().unwrap().count();
        assert!(n > 1000);
        let joints: Vec<[u16; 4]> = reader.read_joints(0).unwrap().into_u16().collect();
        assert!(joints.iter().all(|j| (j[0] as usize) < skin.joints().count()));
        let weights: Vec<[f32; 4]> = reader.read_weights(0).unwrap().into_f32().collect();
        assert!(weights.iter().all(|w| (w.iter().sum::<f32>() - 1.0).abs() < 1e-6));
        // inverse bind matrices undo the bind pose: the left hand's IBM maps its world position to 0
        let ibm: Vec<[[f32; 4]; 4]> =
            skin.reader(|b| Some(&buffers[b.index()])).read_inverse_bind_matrices().unwrap().collect();
        let bones = mannequin_bones(&d.hand);
        let li = bones.iter().position(|b| b.name == "LeftHand").unwrap();
        let w = world_matrices(&bones)[li];
        let back = Mat4::from_cols_array_2d(&ibm[li]) * w;
        assert!(back.abs_diff_eq(Mat4::IDENTITY, 1e-5));
        assert!((w.w_axis.x - 0.71).abs() < 1e-5, "left wrist at x = {}", w.w_axis.x);
    }

    #[test]
    fn mannequin_hands_are_the_demo_hand() {
        let hand = HandSkeleton::left();
        let bones = mannequin_bones(&hand);
        let world = world_matrices(&bones);
        let mut angles = [[30.0f32, 10.0]; 21];
        angles[0] = [0.0, 0.0]; // the wrist joint is the hand bone itself, not posed here
        let local = hand.positions((Quat::IDENTITY, Vec3::ZERO), &angles);
        for (side, sx) in [("Left", 1.0f32), ("Right", -1.0)] {
            let wrist = bones.iter().position(|b| b.name == format!("{side}Hand")).unwrap();
            // pose the mannequin's fingers with the demo angles (mirrored for the right hand)
            let mut posed = bones.clone();
            for (j, joint) in hand.joints.iter().enumerate().skip(1) {
                let name = joint.name.replacen("Left", side, 1);
                let b = posed.iter_mut().find(|b| b.name == name).unwrap();
                let q = hand.local_rotation(j, angles[j]);
                b.rotation = if sx > 0.0 { q } else { mirror_x(q) };
            }
            let pw = world_matrices(&posed);
            for (j, joint) in hand.joints.iter().enumerate().skip(1) {
                let name = joint.name.replacen("Left", side, 1);
                let b = bones.iter().position(|b| b.name == name).unwrap();
                let rel = (pw[b].w_axis - world[wrist].w_axis).truncate() * 1000.0;
                let want = Vec3::new(sx * local[j].x, local[j].y, local[j].z);
                assert!((rel - want).length() < 1e-3, "{name}: {rel} vs {want}");
            }
        }
    }

    #[test]
    fn write_assets_writes_the_glb() {
        let d = generate(0);
        let dir = tempfile::tempdir().unwrap();
        let p = write_assets(&d, dir.path()).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), d.character_glb);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "no temp file left");
        let e = write_assets(&d, &dir.path().join("missing")).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
    }
}
