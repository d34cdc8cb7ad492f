//! The marker-set search with its blocks scored on the GPU (feature `gpu`) against the CPU
//! walk: the same subsets in the same order, errors within 1e-4 mm, ties broken alike; on the
//! demo and a real ManipNet take, at m = 2 and 3, at an m whose walk takes several blocks, and
//! every m of one walk. Run on the software Vulkan adapter (lavapipe) where no GPU is present;
//! without any adapter the tests skip with a line naming `mesa-vulkan-drivers`, and fail under
//! `CI=true`.

use handover::gpu::Gpu;
use handover::layout::{self, Side};
use handover::method::align::{Aligned, align_take};
use handover::method::posedb::{BuildOptions, PoseDb};
use handover::method::search::{
    BLOCK_NODES, Criterion, SearchOptions, SearchResult, align_like_db, n_subsets, search, search_many,
};
use handover::take::Take;
use handover::work::Work;

use crate::common::{pin_software_adapter, shared_data};

/// The shared adapter, or `None` (the test skips) where wgpu finds none.
fn gpu() -> Option<&'static Gpu> {
    pin_software_adapter();
    match Gpu::shared() {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("CI=true and the GPU search cannot be tested: {e}");
            }
            eprintln!("skipping the GPU search test (install mesa-vulkan-drivers for lavapipe): {e}");
            None
        }
    }
}

/// Both rankings: the same subsets in the same order, means and σ within 1e-4 mm, and the
/// same re-ranking by spread; on a software adapter (whose f32 is the CPU's) bit for bit.
fn assert_same_ranking(case: &str, g: &Gpu, cpu: &SearchResult, gpu: &SearchResult) {
    assert_eq!((cpu.m, cpu.frames_used, cpu.subsets), (gpu.m, gpu.frames_used, gpu.subsets), "{case}");
    assert_eq!(cpu.ranking.len(), gpu.ranking.len(), "{case}");
    assert!(!cpu.ranking.is_empty(), "{case}");
    for (r, (c, x)) in cpu.ranking.iter().zip(&gpu.ranking).enumerate() {
        assert_eq!(c.markers, x.markers, "{case}: rank {r}");
        assert!((c.mean_mm - x.mean_mm).abs() <= 1e-4, "{case}: rank {r}: {} vs {}", c.mean_mm, x.mean_mm);
        assert!((c.std_mm - x.std_mm).abs() <= 1e-4, "{case}: rank {r}: σ {} vs {}", c.std_mm, x.std_mm);
    }
    let sets = |r: &SearchResult| r.by_spread.iter().map(|s| s.markers.clone()).collect::<Vec<_>>();
    assert_eq!(sets(cpu), sets(gpu), "{case}: by spread");
    if g.is_software() {
        assert_eq!(cpu.ranking, gpu.ranking, "{case}: not bit-identical on {}", g.label());
    }
}

/// One search per m and one walk of every m, both criteria, on the CPU and on `g`.
fn compare(case: &str, g: &'static Gpu, db: &PoseDb, test: &Aligned, ms: &[usize], many: &[usize]) {
    for criterion in [Criterion::AllMarkers, Criterion::SubsetOnly] {
        let cpu = SearchOptions { criterion, spread_top: 20, keep: 200, ..SearchOptions::new(1) };
        let on_gpu = SearchOptions { scorer: Some(g), ..cpu };
        for &m in ms {
            let c = search(db, test, &SearchOptions { m, ..cpu }, Work::none()).unwrap();
            let x = search(db, test, &SearchOptions { m, ..on_gpu }, Work::none()).unwrap();
            assert_same_ranking(&format!("{case}, m = {m}, {criterion:?}"), g, &c, &x);
        }
        let c = search_many(db, test, many, &cpu, Work::none()).unwrap();
        let x = search_many(db, test, many, &on_gpu, Work::none()).unwrap();
        for (c, x) in c.iter().zip(&x) {
            assert_same_ranking(&format!("{case}, m = {} of {many:?}, {criterion:?}", c.m), g, c, x);
        }
    }
}

fn db_of(corpus: &Take, p: usize) -> PoseDb {
    let l = layout::detect_side(&corpus.markers, Some(Side::Left)).unwrap();
    let al = align_take(corpus, &l.align, &l.candidates).unwrap();
    PoseDb::build(&l, &[al], vec![], &BuildOptions::new(p), Work::none()).unwrap()
}

#[test]
fn gpu_search_ranks_the_demo_as_the_cpu_does() {
    let Some(g) = gpu() else { return };
    let d = handover::demo::generate(7);
    let db = db_of(&d.corpus, 40);
    let test = align_like_db(&db, &d.test.select_frames(0..30).unwrap()).unwrap();
    assert_eq!(db.n_markers(), 18);
    // 2 … 9 of 18 in one walk: 150 000 subsets, three blocks and more
    let many = [2, 3, 4, 5, 6, 7, 8, 9];
    let nodes: u128 = many.iter().map(|&m| n_subsets(18, m)).sum();
    assert!(nodes > 2 * BLOCK_NODES as u128, "{nodes}");
    compare("demo", g, &db, &test, &[2, 3], &many);
}

#[test]
fn gpu_search_ranks_a_real_manipnet_take_as_the_cpu_does() {
    let Some(g) = gpu() else { return };
    let (Some(c), Some(t)) = (
        shared_data("bvh/manipnet_hands/cube_med2_leftHand.bvh"),
        shared_data("bvh/manipnet_hands/mug1_leftHand.bvh"),
    ) else {
        return;
    };
    let corpus = handover::io::load(&c).unwrap().1.select_frames(0..3000).unwrap();
    let db = db_of(&corpus, 32);
    let test = handover::io::load(&t).unwrap().1.select_frames(0..40).unwrap();
    let test = align_like_db(&db, &test).unwrap();
    // m = 8 of 19: 75 582 subsets, more than one block holds
    assert_eq!(db.n_markers(), 19);
    assert!(n_subsets(19, 8) > BLOCK_NODES as u128);
    compare("manipnet mug1", g, &db, &test, &[2, 3, 8], &[2, 3, 8]);
}
