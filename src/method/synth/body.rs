//! A synthetic full-body capture with both hands: a pelvis swaying through the room, a torso,
//! legs, and two arms of three segments (upper arm, forearm, hand) jointed at the shoulder,
//! elbow and wrist, with five fingers flexing on each hand. Each marker has a vendor-neutral
//! [`Mark`]; a naming function turns it into the take's name, so one geometry carries any
//! vendor's names (or none).
//!
//! The geometry follows where the vendors put the markers: the wrist markers on the styloids
//! (rigid with the forearm, on the wrist's flexion axis), a forearm marker halfway up the
//! forearm, the elbow markers on the epicondyles (rigid with the upper arm), the hand markers
//! on the back of the hand. The left side is the right side's mirror image through the
//! sagittal plane, so its hand is a left hand.

use glam::{EulerRot, Quat, Vec3};

use super::super::kmeans::SplitMix64;
use crate::layout::{Finger, Side};
use crate::take::Take;

/// Where a generated marker sits, whatever it is called.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mark {
    /// A body marker with its Vicon-style key (without the side letter): `FWT`, `ELB`, `FRM`...
    Body { side: Option<Side>, key: &'static str },
    /// A wrist marker on the radial (`radial: true`) or ulnar styloid.
    Wrist { side: Side, radial: bool },
    /// A marker on the back of the hand: radial, ulnar or central.
    Dorsum { side: Side, at: DorsumAt },
    /// A finger joint: 0 = base (finger MCP, thumb CMC), 1, 2, 3 = tip.
    Finger { side: Side, finger: Finger, joint: u8 },
}

/// Which marker on the back of the hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DorsumAt {
    Radial,
    Ulnar,
    Centre,
}

impl Mark {
    /// The hand this marker belongs to (`None` for the body's markers, the wrist's included
    /// when `wrist_is_hand` is false).
    pub fn hand(&self, wrist_is_hand: bool) -> Option<Side> {
        match *self {
            Mark::Body { .. } => None,
            Mark::Wrist { side, .. } => wrist_is_hand.then_some(side),
            Mark::Dorsum { side, .. } | Mark::Finger { side, .. } => Some(side),
        }
    }
}

/// Which hand markers a generated capture carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandSet {
    /// Wrist markers, two dorsum markers (radial, ulnar) and the given finger joints.
    WristAndDorsum(&'static [(Finger, u8)]),
    /// One dorsum marker (centre) and the given finger joints; no wrist markers.
    Dorsum(&'static [(Finger, u8)]),
}

/// Every joint of every finger (ART's finger tracking: inner, middle, outer, tip).
pub const ALL_JOINTS: [(Finger, u8); 20] = {
    let f = [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Pinky];
    let mut v = [(Finger::Thumb, 0u8); 20];
    let mut i = 0;
    while i < 20 {
        v[i] = (f[i / 4], (i % 4) as u8);
        i += 1;
    }
    v
};

/// Sixteen finger markers: the thumb's four joints, then base, second joint and tip of the
/// other four fingers.
pub const SIXTEEN: [(Finger, u8); 16] = [
    (Finger::Thumb, 0),
    (Finger::Thumb, 1),
    (Finger::Thumb, 2),
    (Finger::Thumb, 3),
    (Finger::Index, 0),
    (Finger::Index, 1),
    (Finger::Index, 3),
    (Finger::Middle, 0),
    (Finger::Middle, 1),
    (Finger::Middle, 3),
    (Finger::Ring, 0),
    (Finger::Ring, 1),
    (Finger::Ring, 3),
    (Finger::Pinky, 0),
    (Finger::Pinky, 1),
    (Finger::Pinky, 3),
];

/// The generated capture: `frames` frames at `rate_hz`, deterministic in `seed`, uniform noise
/// of `noise_mm` half-width on every marker, each marker named by `name` (markers named `None`
/// are left out). The right arm gestures; the left one hangs by the waist and moves a quarter
/// as much (the wrist and the fingers as much as the right's).
pub fn body_take(
    frames: usize,
    rate_hz: f64,
    seed: u64,
    noise_mm: f32,
    hands: HandSet,
    name: &dyn Fn(Mark) -> Option<String>,
) -> (Take, Vec<Mark>) {
    let marks = marks(hands);
    let mut rng = SplitMix64(seed.wrapping_mul(0x9E37_79B9) ^ 0xB0D7);
    let mut u = move |a: f32, b: f32| a + (b - a) * rng.next_f64() as f32;
    // per side: shoulder (3), elbow flexion, pronation, wrist flexion; frequency and phase each
    let mut arm = [[[0f32; 3]; 6]; 2];
    for (side, s) in arm.iter_mut().enumerate() {
        for (k, j) in s.iter_mut().enumerate() {
            let amp = if side == side_index(Side::Left) && k < 5 { 0.25 } else { 1.0 };
            *j = [u(0.15, 0.6), u(0.0, 6.3), amp];
        }
    }
    let mut noise = SplitMix64(seed ^ 0x0A15E);
    let mut jitter = move || {
        let mut c = || (noise.next_f64() as f32 - 0.5) * 2.0 * noise_mm;
        Vec3::new(c(), c(), c())
    };
    // per side, per finger, per joint: frequency, phase
    let mut fing = [[[[0f32; 2]; 3]; 5]; 2];
    for s in &mut fing {
        for f in s.iter_mut() {
            for j in f.iter_mut() {
                *j = [u(0.3, 1.5), u(0.0, 6.3)];
            }
        }
    }
    let kept: Vec<(usize, String)> =
        marks.iter().enumerate().filter_map(|(i, m)| name(*m).map(|n| (i, n))).collect();
    let names: Vec<String> = kept.iter().map(|(_, n)| n.clone()).collect();
    let mut out = Vec::with_capacity(frames);
    for t in 0..frames {
        let ts = t as f32 / rate_hz as f32;
        let wave = |p: [f32; 2]| (std::f32::consts::TAU * p[0] * ts + p[1]).sin();
        // the pelvis: walks a slow loop and turns
        let root =
            Vec3::new(600.0 * (0.05 * ts).sin(), 1000.0 + 15.0 * (0.9 * ts).sin(), 400.0 * (0.07 * ts).cos());
        let yaw = Quat::from_rotation_y(0.8 * (0.04 * ts).sin());
        let lean = Quat::from_euler(EulerRot::XYZ, 0.12 * (0.3 * ts).sin(), 0.0, 0.06 * (0.23 * ts).cos());
        let torso = yaw * lean;
        let world = |q: Quat, p: Vec3| root + q * p;
        let row: Vec<Option<Vec3>> = kept
            .iter()
            .map(|&(i, _)| {
                let m = marks[i];
                let p = match m {
                    Mark::Body { side, key } => body_point(side, key, &yaw, &torso, &arm, &wave),
                    _ => {
                        let side = match m {
                            Mark::Wrist { side, .. }
                            | Mark::Dorsum { side, .. }
                            | Mark::Finger { side, .. } => side,
                            Mark::Body { .. } => unreachable!(),
                        };
                        let s = side_index(side);
                        let local = arm_point(m, &arm[s], &fing[s], &wave);
                        let p = mirror(side, local);
                        return Some(world(torso, p) + jitter());
                    }
                };
                Some(root + p + jitter())
            })
            .collect();
        out.push(row);
    }
    let used: Vec<Mark> = kept.iter().map(|&(i, _)| marks[i]).collect();
    (Take::from_mm(names, rate_hz, out).expect("generated take is valid"), used)
}

fn side_index(side: Side) -> usize {
    match side {
        Side::Right => 0,
        Side::Left => 1,
    }
}

/// The right side is modelled; the left is its mirror image through the sagittal plane
/// (x = 0; the subject faces +z, their right is −x).
fn mirror(side: Side, p: Vec3) -> Vec3 {
    match side {
        Side::Right => p,
        Side::Left => Vec3::new(-p.x, p.y, p.z),
    }
}

fn marks(hands: HandSet) -> Vec<Mark> {
    let mut v = Vec::new();
    for key in ["C7", "T10", "CLAV", "STRN"] {
        v.push(Mark::Body { side: None, key });
    }
    for side in [Side::Left, Side::Right] {
        for key in ["FHD", "BHD", "SHO", "UPA", "ELB", "IEL", "FRM", "FWT", "BWT", "THI", "KNE", "ANK"] {
            v.push(Mark::Body { side: Some(side), key });
        }
    }
    for side in [Side::Left, Side::Right] {
        let joints = match hands {
            HandSet::WristAndDorsum(j) => {
                v.push(Mark::Wrist { side, radial: true });
                v.push(Mark::Wrist { side, radial: false });
                v.push(Mark::Dorsum { side, at: DorsumAt::Radial });
                v.push(Mark::Dorsum { side, at: DorsumAt::Ulnar });
                j
            }
            HandSet::Dorsum(j) => {
                v.push(Mark::Dorsum { side, at: DorsumAt::Centre });
                j
            }
        };
        for &(finger, joint) in joints {
            v.push(Mark::Finger { side, finger, joint });
        }
    }
    v
}

/// A body marker relative to the pelvis (right side modelled, left mirrored).
fn body_point(
    side: Option<Side>,
    key: &'static str,
    yaw: &Quat,
    torso: &Quat,
    arm: &[[[f32; 3]; 6]; 2],
    wave: &dyn Fn([f32; 2]) -> f32,
) -> Vec3 {
    let on_torso = |p: Vec3| *torso * p;
    let s = side.unwrap_or(Side::Right);
    let m = |p: Vec3| if side.is_some() { mirror(s, p) } else { p };
    match key {
        "C7" => on_torso(Vec3::new(0.0, 480.0, -80.0)),
        "T10" => on_torso(Vec3::new(0.0, 250.0, -110.0)),
        "CLAV" => on_torso(Vec3::new(0.0, 430.0, 80.0)),
        "STRN" => on_torso(Vec3::new(0.0, 300.0, 110.0)),
        "FHD" => on_torso(m(Vec3::new(-60.0, 680.0, 80.0))),
        "BHD" => on_torso(m(Vec3::new(-60.0, 690.0, -60.0))),
        "FWT" => *yaw * m(Vec3::new(-120.0, 30.0, 110.0)),
        "BWT" => *yaw * m(Vec3::new(-80.0, 40.0, -120.0)),
        "THI" | "KNE" | "ANK" => {
            // the leg swings a little about the hip
            let hip = Vec3::new(-90.0, -60.0, 0.0);
            let swing = Quat::from_rotation_x(0.25 * (0.5 * arm[0][0][0]).sin() * wave([0.4, 1.0]));
            let local = match key {
                "THI" => Vec3::new(-50.0, -220.0, 20.0),
                "KNE" => Vec3::new(-45.0, -430.0, 30.0),
                _ => Vec3::new(-35.0, -840.0, -10.0),
            };
            *yaw * m(hip + swing * local)
        }
        _ => {
            let p = arm_point(Mark::Body { side, key }, &arm[side_index(s)], &[[[0.0; 2]; 3]; 5], wave);
            on_torso(m(p))
        }
    }
}

/// Shoulder, elbow and wrist of the right arm (in the torso's frame, pelvis origin): the
/// rotations of the upper arm, forearm and hand and the wrist centre.
struct Arm {
    shoulder: Vec3,
    upper: Quat,
    elbow: Vec3,
    fore: Quat,
    wrist: Vec3,
    hand: Quat,
}

const UPPER_ARM_MM: f32 = 280.0;
const FOREARM_MM: f32 = 235.0;

fn pose_arm(a: &[[f32; 3]; 6], wave: &dyn Fn([f32; 2]) -> f32) -> Arm {
    // a quiet arm (amplitude `p[2]` under 1) also hangs nearer straight down
    let wave = |p: [f32; 3]| p[2] * wave([p[0], p[1]]);
    let shoulder = Vec3::new(-180.0, 450.0, 0.0);
    // flexion forward (−x axis turns −y towards +z), abduction outwards, rotation about the arm
    let upper = Quat::from_rotation_x(-(0.45 * a[0][2] + 0.4 * wave(a[0])))
        * Quat::from_rotation_z(-(0.2 * a[1][2] + 0.15 * wave(a[1])))
        * Quat::from_rotation_y(0.3 * wave(a[2]));
    let elbow = shoulder + upper * Vec3::new(0.0, -UPPER_ARM_MM, 0.0);
    let fore = upper
        * Quat::from_rotation_x(-(0.9 * a[3][2] + 0.5 * wave(a[3])))
        * Quat::from_rotation_y(0.4 * wave(a[4]));
    let wrist = elbow + fore * Vec3::new(0.0, -FOREARM_MM, 0.0);
    // wrist flexion turns the hand about the styloids' line (z in the forearm's frame), the
    // radial and ulnar deviation about the dorso-palmar axis (x)
    let hand = fore
        * Quat::from_rotation_z(0.5 * wave(a[5]))
        * Quat::from_rotation_x(0.1 * wave([a[5][0] * 1.7, a[5][1], 1.0]));
    Arm { shoulder, upper, elbow, fore, wrist, hand }
}

/// A point of the right arm in the torso's frame. Hand points are given in the hand's own
/// axes (dorsal, distal, radial) and turned into the model's (−x, −y, +z at rest).
fn arm_point(m: Mark, a: &[[f32; 3]; 6], f: &[[[f32; 2]; 3]; 5], wave: &dyn Fn([f32; 2]) -> f32) -> Vec3 {
    let arm = pose_arm(a, wave);
    let hand =
        |dorsal: f32, distal: f32, radial: f32| arm.wrist + arm.hand * Vec3::new(-dorsal, -distal, radial);
    match m {
        Mark::Body { key, .. } => match key {
            "SHO" => arm.shoulder + Vec3::new(-10.0, 40.0, 0.0),
            "UPA" => arm.shoulder + arm.upper * Vec3::new(-45.0, -150.0, 0.0),
            "ELB" => arm.elbow + arm.upper * Vec3::new(-35.0, 0.0, 0.0),
            "IEL" => arm.elbow + arm.upper * Vec3::new(35.0, 0.0, 0.0),
            "FRM" => arm.elbow + arm.fore * Vec3::new(-30.0, -130.0, 0.0),
            _ => arm.shoulder,
        },
        Mark::Wrist { radial, .. } => {
            arm.wrist + arm.fore * Vec3::new(0.0, 0.0, if radial { 27.0 } else { -27.0 })
        }
        Mark::Dorsum { at, .. } => match at {
            DorsumAt::Radial => hand(16.0, 55.0, 22.0),
            DorsumAt::Ulnar => hand(16.0, 50.0, -24.0),
            DorsumAt::Centre => hand(18.0, 48.0, 0.0),
        },
        Mark::Finger { finger, joint, .. } => {
            let (fi, base, dir0, bend, seg) = finger_geometry(finger);
            let mut p = base;
            let mut angle = 0.0f32;
            for j in 0..joint as usize {
                let flex = 0.35 + 0.25 * wave(f[fi][j]);
                angle += flex;
                let dir = dir0 * angle.cos() + bend * angle.sin();
                p += dir * seg[j];
            }
            hand(p.x, p.y, p.z)
        }
    }
}

/// A finger's index, base joint (hand axes: dorsal, distal, radial), rest direction, the
/// direction it curls towards, and its segments (mm).
fn finger_geometry(finger: Finger) -> (usize, Vec3, Vec3, Vec3, [f32; 3]) {
    let palmar = Vec3::new(-1.0, 0.0, 0.0);
    match finger {
        Finger::Thumb => {
            let dir = Vec3::new(0.1, 0.5, 0.85).normalize();
            let b = Vec3::new(0.0, 0.0, -1.0);
            let bend = (b - dir * b.dot(dir)).normalize();
            (0, Vec3::new(-5.0, 25.0, 25.0), dir, bend, [45.0, 32.0, 25.0])
        }
        Finger::Index => (1, Vec3::new(8.0, 92.0, 24.0), Vec3::Y, palmar, [45.0, 25.0, 20.0]),
        Finger::Middle => (2, Vec3::new(8.0, 96.0, 6.0), Vec3::Y, palmar, [50.0, 28.0, 21.0]),
        Finger::Ring => (3, Vec3::new(8.0, 91.0, -12.0), Vec3::Y, palmar, [46.0, 27.0, 20.0]),
        Finger::Pinky => (4, Vec3::new(8.0, 82.0, -28.0), Vec3::Y, palmar, [36.0, 20.0, 18.0]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hands_are_mirror_images_and_segments_keep_their_lengths() {
        let name = |m: Mark| Some(format!("{m:?}"));
        let (t, marks) = body_take(200, 60.0, 1, 0.0, HandSet::Dorsum(&SIXTEEN), &name);
        assert_eq!(t.n_markers(), marks.len());
        assert_eq!(t.n_markers(), 4 + 24 + 2 * 17);
        let idx = |m: Mark| marks.iter().position(|x| *x == m).unwrap();
        let d = |a: Mark, b: Mark, f: usize| t.get(f, idx(a)).unwrap().distance(t.get(f, idx(b)).unwrap());
        let elb = Mark::Body { side: Some(Side::Left), key: "ELB" };
        let upa = Mark::Body { side: Some(Side::Left), key: "UPA" };
        let tip = Mark::Finger { side: Side::Left, finger: Finger::Index, joint: 3 };
        let knuckle = Mark::Finger { side: Side::Left, finger: Finger::Index, joint: 0 };
        let dorsum = Mark::Dorsum { side: Side::Left, at: DorsumAt::Centre };
        // rigid pairs stay rigid, a fingertip moves against the back of the hand
        assert!((d(elb, upa, 0) - d(elb, upa, 150)).abs() < 1e-2);
        assert!((d(knuckle, dorsum, 0) - d(knuckle, dorsum, 150)).abs() < 1e-2);
        let tips: Vec<f32> = (0..200).map(|f| d(tip, dorsum, f)).collect();
        let spread =
            tips.iter().copied().fold(f32::MIN, f32::max) - tips.iter().copied().fold(f32::MAX, f32::min);
        assert!(spread > 15.0, "{spread}");
    }
}
