//! Small synthetic hands for tests and benchmarks: five chains of points flexing smoothly over
//! time, driven by a few shared "grip" signals, carried through space by a moving wrist.
//! No real data, no other module: the method's tests and benches generate their own input.
//!
//! Markers: three alignment markers `A0` (origin), `A1` (primary), `A2` (plane), rigid on the
//! wrist, then `F{finger}J{joint}` for each finger and joint (joint 0 is the knuckle, rigid
//! with the hand; the last is the tip).

pub mod body;

use glam::{EulerRot, Quat, Vec3};

use super::kmeans::SplitMix64;
use crate::take::Take;

/// Shape of the generated hand.
#[derive(Debug, Clone)]
pub struct SynthOptions {
    pub fingers: usize,
    /// Markers per finger (knuckle + joints + tip).
    pub joints: usize,
    pub rate_hz: f64,
    /// Uniform noise added to every marker (mm, half-width).
    pub noise_mm: f32,
    /// Whether the wrist moves rigidly through the world.
    pub move_wrist: bool,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions { fingers: 5, joints: 4, rate_hz: 120.0, noise_mm: 0.0, move_wrist: true }
    }
}

/// Alignment marker names and candidate names of a generated take.
pub fn names(take: &Take) -> ([String; 3], Vec<String>) {
    (["A0", "A1", "A2"].map(String::from), take.markers[3..].to_vec())
}

/// Wrist-frame positions of the alignment markers.
pub const ALIGN_LOCAL: [Vec3; 3] = [Vec3::ZERO, Vec3::new(70.0, 0.0, 0.0), Vec3::new(20.0, 55.0, 0.0)];

/// A take of `frames` frames, deterministic in `seed`.
pub fn hand_take(frames: usize, seed: u64, o: &SynthOptions) -> Take {
    // the hand (loadings of each joint on the grip signals) is the same for every seed
    let mut h = SplitMix64(0x4A4D);
    let mut uh = move |a: f32, b: f32| a + (b - a) * h.next_f64() as f32;
    let load: Vec<[f32; 4]> = (0..o.fingers * o.joints)
        .map(|_| [uh(0.2, 0.7), uh(-0.4, 0.4), uh(-0.3, 0.3), uh(0.3, 0.8)])
        .collect();
    let spread: Vec<f32> = (0..o.fingers).map(|_| uh(-0.2, 0.2)).collect();
    // the motion depends on the seed: three latent grip signals, sums of two sines each
    let mut r = SplitMix64(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x5EED);
    let mut u = move |a: f32, b: f32| a + (b - a) * r.next_f64() as f32;
    let sig: Vec<[f32; 4]> = (0..3).map(|_| [u(0.2, 1.3), u(0.0, 6.3), u(0.05, 0.5), u(0.0, 6.3)]).collect();
    let wrist: [f32; 6] = [u(0.1, 0.4), u(0.1, 0.4), u(0.1, 0.4), u(0.0, 6.0), u(0.0, 6.0), u(0.0, 6.0)];
    let seg = [45.0f32, 28.0, 22.0, 18.0, 15.0];
    let mut noise = SplitMix64(seed ^ 0xA5A5);
    let mut names: Vec<String> = ["A0", "A1", "A2"].map(String::from).to_vec();
    for f in 0..o.fingers {
        for j in 0..o.joints {
            names.push(format!("F{f}J{j}"));
        }
    }
    let mut out = Vec::with_capacity(frames);
    for t in 0..frames {
        let ts = t as f32 / o.rate_hz as f32;
        let s: Vec<f32> = sig
            .iter()
            .map(|p| {
                (std::f32::consts::TAU * p[0] * ts + p[1]).sin() * 0.7
                    + (std::f32::consts::TAU * p[2] * ts + p[3]).sin() * 0.5
            })
            .collect();
        let mut local = ALIGN_LOCAL.to_vec();
        for f in 0..o.fingers {
            let lateral = (f as f32 - (o.fingers as f32 - 1.0) / 2.0) * 20.0;
            let base = Vec3::new(85.0 - (f as f32 - 1.0).abs() * 4.0, lateral, 0.0);
            let yaw = spread[f] * (1.0 + s[2]);
            let dir0 = Vec3::new(yaw.cos(), yaw.sin(), 0.0);
            let mut p = base;
            let mut angle = 0.0f32;
            local.push(p);
            for j in 1..o.joints {
                let l = load[f * o.joints + j];
                let flex = (l[0] * s[0] + l[1] * s[1] + l[2] * s[2] + l[3]).clamp(0.0, 1.6);
                angle += flex;
                // flexion bends the chain towards -z in the plane of dir0 and z
                let dir = dir0 * angle.cos() - Vec3::Z * angle.sin();
                p += dir * seg[(j - 1).min(seg.len() - 1)];
                local.push(p);
            }
        }
        let (q, tr) = if o.move_wrist {
            (
                Quat::from_euler(
                    EulerRot::XYZ,
                    (wrist[0] * ts + wrist[3]).sin() * 1.5,
                    (wrist[1] * ts + wrist[4]).sin() * 1.5,
                    (wrist[2] * ts + wrist[5]).sin() * 1.5,
                ),
                Vec3::new(
                    300.0 * (0.3 * ts).sin(),
                    1000.0 + 100.0 * (0.5 * ts).cos(),
                    200.0 * (0.2 * ts).sin(),
                ),
            )
        } else {
            (Quat::IDENTITY, Vec3::ZERO)
        };
        let row = local
            .iter()
            .map(|p| {
                let mut n = Vec3::ZERO;
                if o.noise_mm > 0.0 {
                    n = Vec3::new(
                        noise.next_f64() as f32 - 0.5,
                        noise.next_f64() as f32 - 0.5,
                        noise.next_f64() as f32 - 0.5,
                    ) * (2.0 * o.noise_mm);
                }
                Some(q * (*p + n) + tr)
            })
            .collect();
        out.push(row);
    }
    Take::from_mm(names, o.rate_hz, out).expect("generated take is valid")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generates_moving_fingers_with_rigid_knuckles() {
        let t = hand_take(300, 1, &SynthOptions::default());
        assert_eq!(t.n_markers(), 23);
        assert_eq!(t.n_frames(), 300);
        let al = crate::method::align::align_take(&t, &["A0", "A1", "A2"].map(String::from), &names(&t).1)
            .unwrap();
        // knuckle F0J0 is rigid in the wrist frame, the tip F0J3 moves
        let range = |j: usize| {
            let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
            for f in 0..300 {
                let p = al.local(f, j).unwrap();
                lo = lo.min(p);
                hi = hi.max(p);
            }
            (hi - lo).length()
        };
        assert!(range(0) < 1e-2, "knuckle moved {}", range(0));
        assert!(range(3) > 20.0, "tip barely moved {}", range(3));
        assert_ne!(hand_take(10, 1, &SynthOptions::default()), hand_take(10, 2, &SynthOptions::default()));
    }
}
