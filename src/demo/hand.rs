//! The demo's procedural left hand: a full finger skeleton (Mixamo joint names) and its
//! free-hand gesture motion at 120 Hz, deterministic from a seed, with joint-angle ground truth
//! and a virtual-marker take on the joints.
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

use glam::{Quat, Vec3};

use crate::take::Take;

/// Frame rate of the demo takes.
pub const DEMO_RATE_HZ: f64 = 120.0;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::generate;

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
}
