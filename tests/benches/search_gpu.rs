//! Benchmarks of the marker-set search on the GPU (divan, feature `gpu`):
//! `cargo bench --no-default-features --features gpu --bench search_gpu`. The CPU `search`
//! bench's synthetic sizes (M = 20; m = 6, p = 1000, 1000 frames, and m = 3) through the same
//! streaming walk (`rank_subsets_on`, top 50), the blocks scored on the adapter wgpu picks
//! (`WGPU_BACKEND`, `VK_ICD_FILENAMES`) beside the CPU walk for the ratio on the same machine.
//! `HANDOVER_BENCH_FRAMES` sets the test frames of the big case (default 1000; a software
//! adapter needs minutes there, so the docs' lavapipe figures use 10). Without an adapter the
//! GPU benches measure nothing and say so.

use handover::gpu::Gpu;
use handover::method::align;
use handover::method::nearest::PoseTable;
use handover::method::search::{BlockScorer, Criterion, rank_subsets_on};
use handover::method::synth::{SynthOptions, hand_take, names};
use handover::work::Work;

fn main() {
    match Gpu::shared() {
        Ok(g) => eprintln!("GPU adapter: {}", g.label()),
        Err(e) => eprintln!("no GPU benchmarks: {e}"),
    }
    eprintln!("big case: {} test frames", big_frames());
    divan::main();
}

fn big_frames() -> usize {
    std::env::var("HANDOVER_BENCH_FRAMES").ok().and_then(|v| v.parse().ok()).unwrap_or(1000)
}

/// `frames` complete wrist-frame rows of a synthetic hand (M = 20).
fn rows(frames: usize, seed: u64) -> Vec<[f32; 3]> {
    let take = hand_take(frames, seed, &SynthOptions { noise_mm: 1.0, ..Default::default() });
    let (a, c) = names(&take);
    let al = align::align_take(&take, &a, &c).unwrap();
    (0..frames).flat_map(|f| al.frame(f).0.to_vec()).collect()
}

/// p poses: every 7th frame of a long synthetic take.
fn poses(p: usize) -> Vec<[f32; 3]> {
    let r = rows(p * 7, 101);
    (0..p).flat_map(|i| r[i * 7 * 20..i * 7 * 20 + 20].to_vec()).collect()
}

fn case(b: divan::Bencher, scorer: Option<&dyn BlockScorer>, m: usize, p: usize, frames: usize) {
    let t = PoseTable::from_poses(&poses(p), 20);
    let test = rows(frames, 7);
    b.bench(|| rank_subsets_on(&t, &test, &[m], Criterion::AllMarkers, 50, scorer, Work::none()).unwrap());
}

fn gpu_case(b: divan::Bencher, m: usize, p: usize, frames: usize) {
    let Ok(g) = Gpu::shared() else { return };
    case(b, Some(g), m, p, frames);
}

/// The big case: M = 20, m = 6 (38 760 subsets), p = 1000, `HANDOVER_BENCH_FRAMES` frames.
#[divan::bench(sample_count = 3, sample_size = 1)]
fn gpu_m6_p1000(b: divan::Bencher) {
    gpu_case(b, 6, 1000, big_frames());
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn cpu_m6_p1000(b: divan::Bencher) {
    case(b, None, 6, 1000, big_frames());
}

/// m = 3 (1140 subsets), p = 1000, 100 frames.
#[divan::bench(sample_count = 3, sample_size = 1)]
fn gpu_m3_p1000_f100(b: divan::Bencher) {
    gpu_case(b, 3, 1000, 100);
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn cpu_m3_p1000_f100(b: divan::Bencher) {
    case(b, None, 3, 1000, 100);
}
