//! The built-in demo, offline and without files: a procedural left hand with a full finger
//! skeleton (Mixamo joint names) driven by free-hand gesture motion at 120 Hz, giving a corpus
//! take and a different test take of virtual markers with joint-angle ground truth, and a simple
//! skinned full-body mannequin as GLB bytes (Mixamo bone names, one "Idle" animation).
//!
//! Everything is deterministic from a seed. The takes stay in memory ([`Demo`]); the only file
//! [`write_assets`] writes is the mannequin (`demo_character.glb`): the marker-file writers
//! belong to `io`.
//!
//! `hand.rs` holds the procedural hand and its motion, `mannequin.rs` the character (written
//! with the crate's one GLB writer, `rig::glb`); their items are re-exported here.

use std::path::Path;

use crate::take::Take;
mod hand;
mod mannequin;

pub use hand::{DEMO_RATE_HZ, FINGER_NAMES, HandJoint, HandMotion, HandSkeleton, hand_motion, motion_take};
pub use mannequin::{BONE_PREFIX, Bone, IDLE_SECONDS, character_glb, mannequin_bones, mirror_x};

/// Length of the corpus take.
pub const CORPUS_SECONDS: f64 = 60.0;
/// Length of the test take.
pub const TEST_SECONDS: f64 = 10.0;
/// File name [`write_assets`] gives the mannequin.
pub const CHARACTER_FILE: &str = "demo_character.glb";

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
    #[error("cannot write the demo character: {cause}: {}", crate::names::path(path))]
    Write { path: std::path::PathBuf, cause: std::io::Error },
}

/// Writes the mannequin as `dir/demo_character.glb` (temp file, then rename) and returns its path.
pub fn write_assets(demo: &Demo, dir: &Path) -> Result<std::path::PathBuf, DemoError> {
    let path = dir.join(CHARACTER_FILE);
    // a temp file unique per call, removed on failure, then a rename
    crate::io::write_atomic(&path, &demo.character_glb).map_err(|e| match e {
        crate::io::IoError::Write { cause, .. } => DemoError::Write { path: path.clone(), cause },
        other => DemoError::Write { path: path.clone(), cause: std::io::Error::other(other.to_string()) },
    })?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout;
    use glam::{Quat, Vec3};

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
