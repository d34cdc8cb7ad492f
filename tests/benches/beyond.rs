//! Speed of the reconstruction methods beyond the paper: 2000 frames of a generated hand from 3
//! markers against a 1000-pose reference (divan). Frames per second = 2000 / the time shown.

use handover::method::Method;
use handover::method::align::align_take;
use handover::method::nearest::Reference;
use handover::method::reconstruct::{Options, Source, prepare, reconstruct_local};
use handover::method::synth;
use handover::work::Work;

fn main() {
    divan::main();
}

const FRAMES: usize = 2000;

fn setup(p: usize) -> (Reference, handover::method::align::Aligned, Vec<usize>) {
    let corpus = synth::hand_take(p * 4, 1, &synth::SynthOptions::default());
    let (align, cands) = synth::names(&corpus);
    let al = align_take(&corpus, &align, &cands).unwrap();
    // every 4th frame: p poses spread over the corpus
    let (_, rows) = al.complete_rows();
    let m = cands.len();
    let poses: Vec<[f32; 3]> = rows
        .chunks_exact(3 * m)
        .step_by(4)
        .flat_map(|r| r.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect::<Vec<_>>())
        .collect();
    let reference = Reference::from_poses(cands, poses);
    let test = synth::hand_take(FRAMES, 7, &synth::SynthOptions::default());
    let (tal, idx) = prepare(&reference, &align, &test, &["F0J3", "F2J3", "F4J3"]).unwrap();
    (reference, tal, idx)
}

#[divan::bench(args = [Method::NnCone, Method::Lwr, Method::Blend, Method::Coherent], sample_count = 10)]
fn reconstruct_2000_frames_p1000_m3(bencher: divan::Bencher, method: Method) {
    let (r, al, idx) = setup(1000);
    let opts = Options { source: Source::Db, ..Options::preset(method) };
    bencher.bench(|| reconstruct_local(&r, &al, &idx, &opts, Work::none()).unwrap());
}
