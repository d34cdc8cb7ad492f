//! Speed of the finger fit: the built-in demo's 10 s test take (1200 frames at 120 Hz, one marker
//! per joint) fitted to the demo mannequin's left hand (divan). Frames per second = 1200 / the
//! time shown.

use std::path::Path;

use handover::layout::{self, Side};
use handover::rig::Character;
use handover::rig::fit::{FitOptions, fit_hand};
use handover::work::Work;

fn main() {
    divan::main();
}

#[divan::bench(sample_count = 5)]
fn fit_demo_take_1200_frames(bencher: divan::Bencher) {
    let d = handover::demo::generate(1);
    let ch = Character::from_slice(&d.character_glb, Path::new("."), Path::new("demo.glb")).unwrap();
    let l = layout::detect_side(&d.test.markers, Some(Side::Left)).unwrap();
    bencher.bench(|| fit_hand(&ch, &d.test, &l, &FitOptions::default(), Work::none()).unwrap());
}
