//! Benchmarks (divan): `cargo bench --no-default-features`. The method's hot paths on
//! synthetic hands of the task's sizes: the marker-set search (M = 20, m = 6, p = 1000,
//! 1000 test frames), the naive loop of Fig. 1 on a small size for the speed-up ratio, k-means
//! for the pose database, and reconstruction frames per second.

use handover::method::kmeans::{KMeansOptions, kmeans};
use handover::method::nearest::PoseTable;
use handover::method::search::{Criterion, Prune, rank_subsets, rank_subsets_with, score_subsets_naive};
use handover::method::synth::{SynthOptions, hand_take, names};
use handover::method::{align, posedb, reconstruct};
use handover::work::Work;

fn main() {
    divan::main();
}

/// `frames` complete wrist-frame rows of a synthetic hand (M = 20).
fn rows(frames: usize, seed: u64) -> Vec<[f32; 3]> {
    let take = hand_take(frames, seed, &SynthOptions { noise_mm: 1.0, ..Default::default() });
    let (a, c) = names(&take);
    let al = align::align_take(&take, &a, &c).unwrap();
    (0..frames).flat_map(|f| al.frame(f).0.to_vec()).collect()
}

/// p poses: every k-th frame of a long synthetic take (no clustering needed to time the search).
fn poses(p: usize) -> Vec<[f32; 3]> {
    let r = rows(p * 7, 101);
    (0..p).flat_map(|i| r[i * 7 * 20..i * 7 * 20 + 20].to_vec()).collect()
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn search_m6_p1000_f1000(b: divan::Bencher) {
    let t = PoseTable::from_poses(&poses(1000), 20);
    let test = rows(1000, 7);
    b.counter(divan::counter::ItemsCount::new(38_760usize * 1000 * 1000))
        .bench(|| rank_subsets(&t, &test, &[6], Criterion::AllMarkers, 50, Work::none()).unwrap());
}

/// The same without the pruning of poses that cannot win (the plain walk), for the ratio in
/// one run.
#[divan::bench(sample_count = 3, sample_size = 1)]
fn plain_m6_p1000_f1000(b: divan::Bencher) {
    let t = PoseTable::from_poses(&poses(1000), 20);
    let test = rows(1000, 7);
    b.counter(divan::counter::ItemsCount::new(38_760usize * 1000 * 1000)).bench(|| {
        rank_subsets_with(&t, &test, &[6], Criterion::AllMarkers, 50, Prune::Off, Work::none()).unwrap()
    });
}

/// The pruning's effect by m and p (M = 20, 250 frames): `pruned` against `plain`.
#[divan::bench(consts = [2, 3, 4, 5, 6], args = [100, 1000], sample_count = 3, sample_size = 1)]
fn pruned_f250<const M: usize>(b: divan::Bencher, p: usize) {
    let t = PoseTable::from_poses(&poses(p), 20);
    let test = rows(250, 7);
    b.bench(|| {
        rank_subsets_with(&t, &test, &[M], Criterion::AllMarkers, 50, Prune::Measured, Work::none()).unwrap()
    });
}

#[divan::bench(consts = [2, 3, 4, 5, 6], args = [100, 1000], sample_count = 3, sample_size = 1)]
fn plain_f250<const M: usize>(b: divan::Bencher, p: usize) {
    let t = PoseTable::from_poses(&poses(p), 20);
    let test = rows(250, 7);
    b.bench(|| {
        rank_subsets_with(&t, &test, &[M], Criterion::AllMarkers, 50, Prune::Off, Work::none()).unwrap()
    });
}

/// Every m = 2 … 6 in one walk, as the sweep ranks a row (M = 20, p = 1000, 250 frames).
#[divan::bench(args = [true, false], sample_count = 3, sample_size = 1)]
fn sweep_row_m2to6_p1000_f250(b: divan::Bencher, prune: bool) {
    let t = PoseTable::from_poses(&poses(1000), 20);
    let test = rows(250, 7);
    b.bench(|| {
        rank_subsets_with(
            &t,
            &test,
            &[2, 3, 4, 5, 6],
            Criterion::AllMarkers,
            1,
            if prune { Prune::Measured } else { Prune::Off },
            Work::none(),
        )
        .unwrap()
    });
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn search_m6_p1000_f250(b: divan::Bencher) {
    let t = PoseTable::from_poses(&poses(1000), 20);
    let test = rows(250, 7);
    b.bench(|| rank_subsets(&t, &test, &[6], Criterion::AllMarkers, 50, Work::none()).unwrap());
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn search_m6_p250_f1000(b: divan::Bencher) {
    let t = PoseTable::from_poses(&poses(250), 20);
    let test = rows(1000, 7);
    b.bench(|| rank_subsets(&t, &test, &[6], Criterion::AllMarkers, 50, Work::none()).unwrap());
}

/// Small size: M = 20, m = 3 (1140 subsets), p = 100, 100 frames.
#[divan::bench(sample_count = 5, sample_size = 1)]
fn small_fast_m3_p100_f100(b: divan::Bencher) {
    let t = PoseTable::from_poses(&poses(100), 20);
    let test = rows(100, 7);
    b.bench(|| rank_subsets(&t, &test, &[3], Criterion::AllMarkers, 50, Work::none()).unwrap());
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn small_naive_m3_p100_f100(b: divan::Bencher) {
    let p = poses(100);
    let test = rows(100, 7);
    b.bench(|| score_subsets_naive(&p, &test, 20, 3, Criterion::AllMarkers));
}

/// k-means++ and Hamerly, 30k frames × 60 values, p = 1000.
#[divan::bench(sample_count = 1, sample_size = 1)]
fn kmeans_30k_x60_p1000(b: divan::Bencher) {
    let r: Vec<f32> = rows(30_000, 3).iter().flatten().copied().collect();
    b.bench(|| kmeans(&r, 60, &KMeansOptions::new(1000, 1), Work::none()).unwrap());
}

/// Reconstruction (nearest pose by a 6-marker set + cone filter + back to world), 20k frames.
#[divan::bench(sample_count = 3, sample_size = 1)]
fn reconstruct_20k_frames_p1000(b: divan::Bencher) {
    let corpus = hand_take(8000, 5, &SynthOptions::default());
    let (a, c) = names(&corpus);
    let al = align::align_take(&corpus, &a, &c).unwrap();
    let layout = handover::layout::HandLayout {
        side: handover::layout::Side::Left,
        preset: "explicit".into(),
        align: a.clone(),
        candidates: c.clone(),
        places: vec![],
    };
    let db = posedb::PoseDb::build(&layout, &[al], vec![], &posedb::BuildOptions::new(1000), Work::none())
        .unwrap();
    let input = hand_take(20_000, 9, &SynthOptions::default());
    let set: Vec<String> = ["F0J3", "F1J3", "F2J2", "F3J3", "F4J3", "F1J1"].map(String::from).to_vec();
    // the paper's method, as measured before the pipelines were merged
    let opts = reconstruct::Options::preset(handover::method::Method::NnCone);
    b.counter(divan::counter::ItemsCount::new(20_000usize))
        .bench(|| reconstruct::reconstruct_with_db(&db, &input, &set, &opts, Work::none()).unwrap());
}
