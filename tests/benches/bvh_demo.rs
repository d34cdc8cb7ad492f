//! Benchmarks (divan) of the BVH importer and the built-in demo:
//! `cargo bench --no-default-features --bench bvh_demo`.

use handover::{demo, io::bvh};

fn main() {
    divan::main();
}

/// A ManipNet-shaped BVH (17 joints, 5 End Sites, 54 channels) with `frames` frames.
fn hand_bvh(frames: usize) -> Vec<u8> {
    let mut s = String::from(
        "HIERARCHY\nROOT WRIST\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation\n",
    );
    let fingers = [("THUMB", 4), ("INDEX", 3), ("MIDDLE", 3), ("RING", 3), ("PINKY", 3)];
    for (f, n) in fingers {
        for k in 0..n {
            s += &format!(
                "JOINT {f}_{k}\n{{\nOFFSET 0.3 0.05 0.01\nCHANNELS 3 Yrotation Xrotation Zrotation\n"
            );
        }
        s += "End Site\n{\nOFFSET 0 0 0\n}\n";
        s += &"}\n".repeat(n);
    }
    s += "}\nMOTION\n";
    s += &format!("Frames: {frames}\nFrame Time: 0.008333334\n");
    for f in 0..frames {
        let row: Vec<String> =
            (0..54).map(|c| format!("{:.6}", ((f * 7 + c * 13) % 360) as f64 - 180.0)).collect();
        s += &row.join(" ");
        s += "\n";
    }
    s.into_bytes()
}

/// Parse + forward kinematics of 4000 frames (the size of `cup1_leftHand.bvh`).
#[divan::bench]
fn bvh_from_bytes_4000_frames(b: divan::Bencher) {
    let bytes = hand_bvh(4000);
    b.counter(divan::counter::BytesCount::new(bytes.len()))
        .bench(|| bvh::from_bytes(divan::black_box(&bytes)).unwrap());
}

/// The whole demo: 60 s corpus + 10 s test take at 120 Hz and the mannequin GLB.
#[divan::bench(sample_count = 20)]
fn demo_generate() -> demo::Demo {
    demo::generate(divan::black_box(42))
}

/// The mannequin alone.
#[divan::bench]
fn demo_character_glb() -> Vec<u8> {
    demo::character_glb(&demo::HandSkeleton::left())
}
