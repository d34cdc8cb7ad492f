//! Tests of the search: the walk against the reference loop, pruning, devices, bounds.

use super::*;
use crate::method::posedb::tests::small_db;
use crate::method::synth;

fn test_rows(db: &PoseDb, frames: usize, seed: u64) -> (Aligned, Vec<[f32; 3]>) {
    let take = synth::hand_take(frames, seed, &synth::SynthOptions { noise_mm: 1.0, ..Default::default() });
    let al = align_like_db(db, &take).unwrap();
    let (rows, _) = complete_frames(&al);
    (al, rows)
}

/// The search before the walk kept only what it reports: every subset's sums held at once
/// (per tile, in frame order; tiles combined in order), the portable walk of one size.
fn full_sums(t: &PoseTable, frames: &[[f32; 3]], m: usize, c: Criterion) -> (Vec<f64>, Vec<f64>) {
    let (big_m, pp) = (t.m, t.pp);
    let n = frames.len() / big_m;
    let ns = n_subsets(big_m, m) as usize;
    let (mut sums, mut sumsq) = (vec![0.0f64; ns], vec![0.0f64; ns]);
    for tile in 0..n.div_ceil(TILE_FRAMES) {
        let (mut s, mut s2) = (vec![0.0f64; ns], vec![0.0f64; ns]);
        let mut d = vec![0.0f32; big_m * pp];
        let mut e = vec![0.0f32; pp];
        let mut levels = vec![0.0f32; m * pp];
        for fi in tile * TILE_FRAMES..((tile + 1) * TILE_FRAMES).min(n) {
            let q = &frames[fi * big_m..(fi + 1) * big_m];
            for (j, &qj) in q.iter().enumerate() {
                let row = &mut d[j * pp..(j + 1) * pp];
                row.iter_mut().for_each(|x| *x = 0.0);
                t.add_dist(j, qj, row);
            }
            e.iter_mut().for_each(|x| *x = 0.0);
            for j in 0..big_m {
                for (e, d) in e.iter_mut().zip(&d[j * pp..(j + 1) * pp]) {
                    *e += d;
                }
            }
            let inv = 1.0 / big_m as f32;
            e.iter_mut().for_each(|x| *x *= inv);
            levels[..pp].iter_mut().for_each(|x| *x = 0.0);
            let k_pre = m - 1;
            let mut cc: Vec<usize> = (0..k_pre).collect();
            let (mut valid_from, mut counter) = (0, 0usize);
            let inv_m = 1.0 / m as f64;
            loop {
                for k in valid_from..k_pre {
                    let (lo, hi) = levels.split_at_mut((k + 1) * pp);
                    add_into(&mut hi[..pp], &lo[k * pp..], &d[cc[k] * pp..(cc[k] + 1) * pp]);
                }
                let prev = &levels[k_pre * pp..(k_pre + 1) * pp];
                let start = if k_pre == 0 { 0 } else { cc[k_pre - 1] + 1 };
                for j in start..big_m {
                    let (i, v) = argmin_sum(prev, &d[j * pp..(j + 1) * pp]);
                    let err = match c {
                        Criterion::AllMarkers => e[i as usize] as f64,
                        Criterion::SubsetOnly => v as f64 * inv_m,
                    };
                    s[counter] += err;
                    s2[counter] += err * err;
                    counter += 1;
                }
                let Some(i) = (0..k_pre).rev().find(|&i| cc[i] < big_m - m + i) else { break };
                cc[i] += 1;
                for k in i + 1..k_pre {
                    cc[k] = cc[k - 1] + 1;
                }
                valid_from = i;
            }
        }
        sums.iter_mut().zip(&s).for_each(|(a, b)| *a += b);
        sumsq.iter_mut().zip(&s2).for_each(|(a, b)| *a += b);
    }
    (sums, sumsq)
}

/// The old ranking: every subset scored, stable-sorted by mean, the first `k`.
fn full_ranking(t: &PoseTable, frames: &[[f32; 3]], m: usize, c: Criterion, k: usize) -> Vec<Ranked> {
    let n = (frames.len() / t.m) as f64;
    let (s, s2) = full_sums(t, frames, m, c);
    let mut all: Vec<Ranked> = subsets(t.m, m)
        .into_iter()
        .enumerate()
        .map(|(i, set)| {
            let mean = s[i] / n;
            let var = (s2[i] / n - mean * mean).max(0.0);
            Ranked { markers: set, index: i as u64, mean_mm: mean, std_mm: var.sqrt() }
        })
        .collect();
    all.sort_by(|a, b| a.mean_mm.total_cmp(&b.mean_mm));
    all.truncate(k);
    all
}

/// The best `k` of size `m` with blocks of `block` nodes, pruning wherever it may.
fn ranked_in_blocks(
    t: &PoseTable,
    frames: &[[f32; 3]],
    m: usize,
    c: Criterion,
    k: usize,
    block: usize,
) -> Vec<Ranked> {
    rank_blocks(t, frames, &[m], c, k, block, Prune::Always, None, Work::none()).unwrap().0.remove(0)
}

/// Random poses and frames around them (uniform noise), frame-major `n × big_m`.
fn random_data(big_m: usize, p: usize, n: usize, seed: u64) -> (PoseTable, Vec<[f32; 3]>) {
    let mut r = crate::method::kmeans::SplitMix64(seed);
    let mut u = move || (r.next_u64() % 10_000) as f32 / 100.0;
    let poses: Vec<[f32; 3]> = (0..p * big_m).map(|_| [u(), u(), u()]).collect();
    let frames: Vec<[f32; 3]> = (0..n)
        .flat_map(|f| poses[(f % p) * big_m..(f % p + 1) * big_m].to_vec())
        .map(|x| [x[0] + u() * 0.3, x[1] + u() * 0.3, x[2] - u() * 0.3])
        .collect();
    (PoseTable::from_poses(&poses, big_m), frames)
}

#[test]
fn subsets_are_lexicographic_and_counted() {
    let s = subsets(5, 3);
    assert_eq!(s.len(), 10);
    assert_eq!(n_subsets(5, 3), 10);
    assert_eq!(n_subsets(20, 6), 38760);
    assert_eq!(n_subsets(39, 6), 3_262_623);
    assert_eq!(n_subsets(60, 30), 118_264_581_564_861_424);
    assert_eq!(n_subsets(10_000, 3), 166_616_670_000);
    assert_eq!(n_subsets(400, 200), u128::MAX, "saturates instead of overflowing");
    assert_eq!(check_m(20, 10), Ok(184_756));
    assert_eq!(check_m(20, 0), Err(SearchError::ZeroM));
    assert_eq!(check_m(20, 21), Err(SearchError::TooManyMarkers { m: 21, candidates: 20 }));
    assert_eq!(check_m(100, 50), Err(SearchError::TooManySubsets { m: 50, candidates: 100 }));
    assert_eq!(s[0], vec![0, 1, 2]);
    assert_eq!(s[1], vec![0, 1, 3]);
    assert_eq!(s[9], vec![2, 3, 4]);
    assert!(s.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn fast_walk_matches_the_naive_loop() {
    // p = 37 (not a multiple of 8) exercises the padding
    let (_, db) = small_db(37, 400, 1);
    let (_, rows) = test_rows(&db, 90, 9);
    let t = PoseTable::new(&db);
    let n = (rows.len() / 20) as f64;
    for m in [1, 3, 20] {
        for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
            let all = n_subsets(20, m) as usize;
            let r = rank_subsets(&t, &rows, &[m], c, all, Work::none()).unwrap().remove(0);
            let (ns, ns2) = score_subsets_naive(db.poses_mm(), &rows, 20, m, c);
            assert_eq!(r.len(), ns.len());
            for x in &r {
                let i = x.index as usize;
                assert_eq!(x.markers, subsets(20, m)[i]);
                let mean = ns[i] / n;
                let std = (ns2[i] / n - mean * mean).max(0.0).sqrt();
                assert!((x.mean_mm - mean).abs() <= 1e-6 * mean.abs().max(1.0), "m={m} {c:?} subset {i}");
                assert!((x.std_mm - std).abs() <= 1e-4 * std.abs().max(1.0), "m={m} {c:?} subset {i}");
            }
        }
    }
}

#[test]
fn top_k_equals_the_full_materialised_ranking_bit_for_bit() {
    // random data, several sizes and criteria, whole blocks, tiny blocks (many blocks and
    // passes) and k below and above the number of subsets
    for (seed, p, n) in [(1u64, 13, 70), (2, 40, 33), (3, 5, 100)] {
        let (t, frames) = random_data(9, p, n, seed);
        for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
            for m in [1, 2, 4, 6, 9] {
                for k in [1, 7, 500] {
                    let want = full_ranking(&t, &frames, m, c, k);
                    for block in [BLOCK_NODES, 40, 3, 1] {
                        let got = ranked_in_blocks(&t, &frames, m, c, k, block);
                        assert_eq!(got.len(), want.len(), "seed {seed} m {m} k {k} block {block}");
                        for (g, w) in got.iter().zip(&want) {
                            assert_eq!(g.markers, w.markers, "seed {seed} {c:?} m {m} k {k} block {block}");
                            assert_eq!(g.index, w.index);
                            assert_eq!(g.mean_mm.to_bits(), w.mean_mm.to_bits());
                            assert_eq!(g.std_mm.to_bits(), w.std_mm.to_bits());
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn pruning_drops_poses_and_ranks_like_the_plain_walk_bit_for_bit() {
    // random poses with frames near them (the nearest pose stands out: much is pruned)
    // and synthetic hands (a realistic spread), several sizes, one and many per walk, both
    // criteria, one block and many
    let (_, db) = small_db(300, 3000, 1);
    let (_, hand) = test_rows(&db, 40, 9);
    let hand_t = PoseTable::new(&db);
    let cases: Vec<(String, PoseTable, Vec<[f32; 3]>)> =
        [(12usize, 200usize, 60usize, 1u64), (14, 37, 50, 2)]
            .into_iter()
            .map(|(big_m, p, n, seed)| {
                let (t, f) = random_data(big_m, p, n, seed);
                (format!("random M {big_m} p {p}"), t, f)
            })
            .chain([("synthetic hand p 300".to_string(), hand_t, hand)])
            .collect();
    for (name, t, frames) in &cases {
        // the hand (M = 20) on the sizes the search runs, the random data on every shape
        let hand = name.starts_with("synthetic");
        let sizes = if hand {
            vec![vec![6], vec![2, 3, 4, 5, 6]]
        } else {
            vec![vec![6], vec![4], vec![2, 3, 4, 5, 6], vec![3, 7]]
        };
        for ms in sizes {
            for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
                for block in if hand { vec![BLOCK_NODES] } else { vec![BLOCK_NODES, 50] } {
                    let run =
                        |prune| rank_blocks(t, frames, &ms, c, 40, block, prune, None, Work::none()).unwrap();
                    let ((plain, none), (pruned, dropped)) = (run(Prune::Off), run(Prune::Always));
                    // measured pruning decides only where it runs: one check of its ranking
                    let measured = match (c, block) {
                        (Criterion::AllMarkers, BLOCK_NODES) => run(Prune::Measured).0,
                        _ => plain.clone(),
                    };
                    assert_eq!(none, 0);
                    let at = format!("{name} {ms:?} {c:?} block {block}");
                    assert!(dropped > 0, "{at}: nothing pruned");
                    for (a, b) in plain.iter().zip(&pruned).chain(plain.iter().zip(&measured)) {
                        assert_eq!(a.len(), b.len(), "{at}");
                        for (x, y) in a.iter().zip(b) {
                            assert_eq!((&x.markers, x.index), (&y.markers, y.index), "{at}");
                            assert_eq!(x.mean_mm.to_bits(), y.mean_mm.to_bits(), "{at}");
                            assert_eq!(x.std_mm.to_bits(), y.std_mm.to_bits(), "{at}");
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn pruning_keeps_the_first_of_tied_poses() {
    // every pose doubled: each nearest pose has a twin of equal sums on every subset, and
    // the plain walk takes the lower index; poses far off are pruned around them
    let (t0, frames) = random_data(10, 40, 30, 11);
    let mut poses = Vec::new();
    for i in 0..40 {
        for _ in 0..2 {
            poses.extend((0..10).map(|j| [t0.axis(j, 0)[i], t0.axis(j, 1)[i], t0.axis(j, 2)[i]]));
        }
    }
    let t = PoseTable::from_poses(&poses, 10);
    for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
        let (plain, _) =
            rank_blocks(&t, &frames, &[2, 5], c, 300, BLOCK_NODES, Prune::Off, None, Work::none()).unwrap();
        let (pruned, dropped) =
            rank_blocks(&t, &frames, &[2, 5], c, 300, BLOCK_NODES, Prune::Always, None, Work::none())
                .unwrap();
        assert!(dropped > 0);
        assert_eq!(plain, pruned, "{c:?}");
    }
}

#[test]
fn unrank_and_next_combination_follow_the_lexicographic_order() {
    for big_m in 1..8 {
        for m in 1..=big_m {
            let all = subsets(big_m, m);
            assert_eq!(all.len() as u128, n_subsets(big_m, m));
            for (r, want) in all.iter().enumerate() {
                let mut c = unrank(big_m, m, r as u128);
                assert_eq!(&c, want, "rank {r} of C({big_m}, {m})");
                let more = next_combination(&mut c, big_m);
                assert_eq!(more, r + 1 < all.len());
                if more {
                    assert_eq!(c, all[r + 1]);
                }
            }
        }
    }
}

#[test]
fn ties_keep_the_lexicographic_order() {
    // one pose: every subset picks it, every all-marker error is the same
    let (t, frames) = random_data(8, 1, 20, 4);
    for block in [BLOCK_NODES, 5] {
        let r = ranked_in_blocks(&t, &frames, 3, Criterion::AllMarkers, 12, block);
        let want: Vec<Vec<usize>> = subsets(8, 3).into_iter().take(12).collect();
        assert_eq!(r.iter().map(|x| x.markers.clone()).collect::<Vec<_>>(), want);
        assert!(r.iter().all(|x| x.mean_mm == r[0].mean_mm));
    }
}

#[test]
fn blocks_cover_the_walk_and_stay_bounded() {
    // 39 candidates at m = 6 (3.26 million subsets): the blocks hold at most BLOCK_NODES
    // subsets each (the sums a tile holds), and cover every subset once, in order
    for (big_m, ms) in
        [(39usize, vec![6usize]), (39, vec![2, 3, 4, 5, 6]), (25, vec![1, 12]), (10_000, vec![3])]
    {
        let mut per_size = vec![0u128; ms.iter().max().unwrap() + 1];
        let passes = plan(big_m, &ms, BLOCK_NODES);
        for pass in &passes {
            let mut blocks = Blocks::new(pass);
            // the 10 000-candidate walk is far too large to list: its first blocks only
            let limit = if big_m > 100 { 50 } else { usize::MAX };
            for block in blocks.by_ref().take(limit) {
                assert!(block.nodes <= BLOCK_NODES, "{big_m} {ms:?}: a block of {}", block.nodes);
                assert_eq!(block.count.iter().sum::<usize>(), block.nodes);
                for d in 0..=pass.hi {
                    per_size[d] += block.count[d] as u128;
                }
            }
        }
        if big_m <= 100 {
            for &m in &ms {
                assert_eq!(per_size[m], n_subsets(big_m, m), "{big_m} {ms:?} size {m}");
            }
        }
    }
    // the walk of 39 candidates at m = 6 with few frames and poses completes and keeps k
    let (t, frames) = random_data(39, 3, 2, 6);
    let r = rank_subsets(&t, &frames, &[6], Criterion::AllMarkers, 10, Work::none()).unwrap().remove(0);
    assert_eq!(r.len(), 10);
    assert!(r.windows(2).all(|w| (w[0].mean_mm, w[0].index) <= (w[1].mean_mm, w[1].index)));
    assert!(r.iter().all(|x| x.markers.len() == 6 && x.markers.windows(2).all(|w| w[0] < w[1])));
}

#[test]
fn many_sizes_in_one_walk_rank_like_one_size_each() {
    let (t, frames) = random_data(10, 24, 50, 8);
    for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
        for block in [BLOCK_NODES, 30, 2] {
            let ms = [5, 1, 3, 10, 3];
            let many =
                rank_blocks(&t, &frames, &ms, c, 9, block, Prune::Always, None, Work::none()).unwrap().0;
            assert_eq!(many.len(), ms.len());
            for (&m, got) in ms.iter().zip(&many) {
                assert_eq!(got, &full_ranking(&t, &frames, m, c, 9), "{c:?} m {m} block {block}");
            }
        }
    }
    // through the search: the same results as one search per size
    let (_, db) = small_db(40, 400, 2);
    let (al, _) = test_rows(&db, 70, 3);
    let opts = SearchOptions { spread_top: 5, keep: 20, ..SearchOptions::new(1) };
    let many = search_many(&db, &al, &[2, 3, 4], &opts, Work::none()).unwrap();
    for r in &many {
        let one = search(&db, &al, &SearchOptions { m: r.m, ..opts }, Work::none()).unwrap();
        assert_eq!(r.ranking, one.ranking, "m {}", r.m);
        assert_eq!(r.by_spread, one.by_spread, "m {}", r.m);
        assert_eq!(r.subsets, n_subsets(20, r.m));
    }
    assert_eq!(many[0].work, WorkEstimate::new(20, &[2, 3, 4], 70, db.p()));
}

#[test]
fn deterministic_on_any_thread_count_and_cancellable() {
    let (_, db) = small_db(50, 400, 2);
    let (_, rows) = test_rows(&db, 200, 5);
    let t = PoseTable::new(&db);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    let run = || rank_subsets(&t, &rows, &[2, 4], Criterion::AllMarkers, 100, Work::none()).unwrap();
    assert_eq!(one.install(run), three.install(run));
    let cancel = std::sync::atomic::AtomicBool::new(true);
    let w = Work::new(&cancel, &|_| {});
    assert_eq!(
        rank_subsets(&t, &rows, &[4], Criterion::AllMarkers, 5, w),
        Err(SearchError::Cancelled(Cancelled))
    );
}

#[test]
fn too_much_work_is_refused_with_the_estimate() {
    // 10 000 candidates at m = 3 on 4000 frames and 500 poses: refused by the estimate
    let est = WorkEstimate::new(10_000, &[3], 4000, 500);
    assert_eq!(est.subsets, 166_616_670_000);
    assert_eq!(est.work, 166_616_670_000 * 4000 * 500);
    let e = est.check(DEFAULT_MAX_WORK).unwrap_err();
    let msg = e.to_string();
    for part in [
        "1.666e11 subsets",
        "4000 test frames",
        "500 poses",
        "(500 poses + 50)",
        "3.666e17 subset·frame·pose",
        "--max-work",
        "2.000e12",
    ] {
        assert!(msg.contains(part), "{part:?} not in {msg}");
    }
    assert!(WorkEstimate::new(20, &[6], 1000, 1000).check(DEFAULT_MAX_WORK).is_ok());
    // the search checks before any work: 190 subsets × 150 frames × (60 poses + 50)
    let (_, db) = small_db(60, 600, 3);
    let (al, _) = test_rows(&db, 150, 4);
    let e = search(&db, &al, &SearchOptions { max_work: 1_000_000, ..SearchOptions::new(2) }, Work::none())
        .unwrap_err();
    assert_eq!(
        e,
        SearchError::TooMuchWork { subsets: 190, frames: 150, poses: 60, work: 3_135_000, max: 1_000_000 }
    );
    // a whole walk counts every size it ranks
    assert_eq!(WorkEstimate::new(20, &[2, 3, 3], 10, 2).subsets, 190 + 1140);
}

#[test]
fn ranking_is_sorted_full_set_is_the_floor_and_spread_reranks() {
    let (_, db) = small_db(60, 600, 3);
    let (al, rows) = test_rows(&db, 150, 4);
    let r2 =
        search(&db, &al, &SearchOptions { spread_top: 10, ..SearchOptions::new(2) }, Work::none()).unwrap();
    assert_eq!(r2.ranking.len() as u128, n_subsets(20, 2));
    assert_eq!(r2.subsets, 190);
    assert!(r2.ranking.windows(2).all(|w| w[0].mean_mm <= w[1].mean_mm));
    assert_eq!(r2.by_spread.len(), 10);
    assert!(r2.by_spread.windows(2).all(|w| w[0].spread_mm >= w[1].spread_mm));
    // the spread list holds the same subsets as the top 10 by error
    let mut a: Vec<_> = r2.by_spread.iter().map(|s| s.markers.clone()).collect();
    let mut b: Vec<_> = r2.ranking[..10].iter().map(|s| s.markers.clone()).collect();
    a.sort();
    b.sort();
    assert_eq!(a, b);
    // keeping fewer keeps the head of the ranking and the same spread pool
    let few =
        search(&db, &al, &SearchOptions { spread_top: 10, keep: 3, ..SearchOptions::new(2) }, Work::none())
            .unwrap();
    assert_eq!(few.ranking, r2.ranking[..3]);
    assert_eq!(few.by_spread, r2.by_spread);
    // the best scored subset agrees with evaluate_set
    let t = PoseTable::new(&db);
    let (mean, std) = evaluate_set(&t, &rows, &r2.ranking[0].markers, Criterion::AllMarkers);
    assert!((mean - r2.ranking[0].mean_mm).abs() < 1e-4 && (std - r2.ranking[0].std_mm).abs() < 1e-3);
    // using every marker to choose the pose gives the lowest all-marker error
    let all: Vec<usize> = (0..20).collect();
    let (full, _) = evaluate_set(&t, &rows, &all, Criterion::AllMarkers);
    assert!(full <= r2.ranking[0].mean_mm + 1e-9, "{full} vs {}", r2.ranking[0].mean_mm);
    // the worst 2-set is much worse than the best: knuckles say nothing about the fingers
    assert!(r2.ranking.last().unwrap().mean_mm > 1.5 * r2.ranking[0].mean_mm);
}

#[test]
fn subset_only_favours_rigid_markers() {
    // knuckles (joint 0) are rigid in the wrist frame: their own error is near the noise,
    // so Fig. 1's subset-only criterion ranks them first while they predict the hand badly
    let (_, db) = small_db(60, 600, 3);
    let (al, _) = test_rows(&db, 150, 4);
    let opts = SearchOptions { criterion: Criterion::SubsetOnly, ..SearchOptions::new(2) };
    let r = search(&db, &al, &opts, Work::none()).unwrap();
    assert!(r.ranking[0].names.iter().all(|n| n.ends_with("J0")), "{:?}", r.ranking[0].names);
    let all = search(&db, &al, &SearchOptions::new(2), Work::none()).unwrap();
    let knuckles = all.ranking.iter().find(|s| s.markers == r.ranking[0].markers).unwrap();
    assert!(knuckles.mean_mm > all.ranking[0].mean_mm * 1.5);
}

#[test]
fn bad_requests_are_errors() {
    let (take, db) = small_db(10, 100, 1);
    let al = align_like_db(&db, &take).unwrap();
    assert_eq!(
        search(&db, &al, &SearchOptions::new(21), Work::none()).unwrap_err(),
        SearchError::TooManyMarkers { m: 21, candidates: 20 }
    );
    let less = take.select_markers(&["A0", "A1", "A2", "F0J0"]).unwrap();
    let e = align_like_db(&db, &less).unwrap_err();
    assert!(e.to_string().contains("F4J3"), "{e}");
}

#[test]
fn measured_pruning_takes_pruning_early_and_plain_only_on_the_fastest_of_each() {
    // pruned frames first: nothing is decided before a pair
    assert_eq!(probe_decision([100, u64::MAX], 1), None);
    // a pair with pruning clearly faster decides at once
    assert_eq!(probe_decision([100, 200], 2), Some(true));
    // plain faster, or pruning only a little faster: time all the pairs
    assert_eq!(probe_decision([200, 100], 2), None);
    assert_eq!(probe_decision([100, 120], 4), None);
    assert_eq!(probe_decision([200, 100], 2 * PROBE_FRAMES), Some(false));
    assert_eq!(probe_decision([100, 120], 2 * PROBE_FRAMES), Some(true));
    // equal: pruning (its scores are the same; its worst case is the milder)
    assert_eq!(probe_decision([100, 100], 2 * PROBE_FRAMES), Some(true));
}

#[test]
fn leaf_argmin_takes_the_first_minimum_in_every_lane_layout() {
    let mut r = crate::method::kmeans::SplitMix64(5);
    for case in 0..200 {
        // multiples of 8: short rows (a pruned table) pad to 8, the others to 16
        let n = 8 * (1 + case % 14);
        // few distinct values: many ties across lanes and accumulators
        let a: Vec<f32> = (0..n).map(|_| (r.next_u64() % 4) as f32).collect();
        let b: Vec<f32> = (0..n).map(|_| (r.next_u64() % 3) as f32).collect();
        let want = (0..n)
            .map(|i| (i as u32, a[i] + b[i]))
            .fold((0u32, f32::INFINITY), |m, x| if x.1 < m.1 { x } else { m });
        assert_eq!(argmin_sum(&a, &b), want, "portable, case {case}");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            if n.is_multiple_of(16) {
                // SAFETY: AVX2 is available.
                assert_eq!(unsafe { avx2::argmin_sum_rows::<1>(&a, &b, n) }, [want], "avx2, case {case}");
            }
            // SAFETY: AVX2 is available.
            assert_eq!(unsafe { avx2::argmin_sum(&a, &b) }, want, "avx2 short rows, case {case}");
            // four rows at once, each a shifted copy: the same first minimum as each alone
            let rows: Vec<f32> =
                (0..4).flat_map(|r| (0..n).map(move |i| (i + r) % n)).map(|i| b[i]).collect();
            let each: Vec<(u32, f32)> = (0..4).map(|r| argmin_sum(&a, &rows[r * n..(r + 1) * n])).collect();
            if n.is_multiple_of(16) {
                // SAFETY: as above.
                assert_eq!(unsafe { avx2::argmin_sum_rows::<4>(&a, &rows, n) }.to_vec(), each, "case {case}");
                // SAFETY: as above.
                assert_eq!(
                    unsafe { avx2::argmin_sum_rows::<3>(&a, &rows, n) }.to_vec(),
                    each[..3],
                    "case {case}"
                );
            }
            assert_eq!(leaves::<false, 4>(&a, &rows, n).to_vec(), each, "portable rows, case {case}");
            // SAFETY: as above.
            assert_eq!(
                unsafe { avx2::argmin_sum_rows_short::<4>(&a, &rows, n) }.to_vec(),
                each,
                "case {case}"
            );
            // fewer rows than a tournament of four: the same, row by row
            // SAFETY: as above.
            assert_eq!(unsafe { avx2::argmin_sum_rows_short::<3>(&a, &rows, n) }.to_vec(), each[..3]);
            // SAFETY: as above.
            assert_eq!(unsafe { avx2::argmin_sum_rows_short::<2>(&a, &rows, n) }.to_vec(), each[..2]);
        }
        // the inner nodes' sums and argmin, portable and AVX2: the same bits
        let sum: Vec<u32> = (0..n).map(|i| (a[i] + b[i]).to_bits()).collect();
        let mut out = vec![f32::NAN; n];
        assert_eq!(add_argmin(&mut out, &a, &b), want, "portable add_argmin, case {case}");
        assert_eq!(out.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), sum);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut out = vec![f32::NAN; n];
            // SAFETY: AVX2 is available.
            assert_eq!(unsafe { avx2::add_argmin(&mut out, &a, &b) }, want, "avx2 add_argmin, case {case}");
            assert_eq!(out.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), sum, "case {case}");
            let mut out = vec![f32::NAN; n];
            // SAFETY: as above.
            unsafe { avx2::add_into(&mut out, &a, &b) };
            assert_eq!(out.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), sum, "case {case}");
        }
    }
}

#[test]
fn the_vector_check_of_poses_keeps_the_poses_of_the_scalar_one() {
    let mut r = crate::method::kmeans::SplitMix64(8);
    let pp = 64;
    let (mut dropped, mut stayed) = (0, 0);
    for case in 0..300 {
        // every count of poses, some positions mapped to other poses (a compacted table)
        let n = 1 + case % pp;
        // past n, positions no pose holds: the vector check's loads there must stay in bounds
        let idx: Vec<u32> = (0..pp as u32)
            .map(|q| if (q as usize) < n { (q * 7 + case as u32) % pp as u32 } else { u32::MAX })
            .collect();
        let mut f = || (r.next_u64() % 9) as f32 - 4.0;
        let sums: Vec<f32> = (0..pp).map(|_| f()).collect();
        let bounds: Vec<f32> = (0..3 * pp).map(|_| f()).collect();
        let at: Vec<usize> = (0..1 + case % 3).map(|k| k * pp).collect();
        let (sj, margin) = (f(), 0.5 * (case % 3) as f32);
        let mut want = vec![0u32; pp];
        let check = Check { sums: &sums, sj, idx: &idx, n, bounds: &bounds, at: &at, pp, margin };
        let kept = keep_poses::<false>(&check, &mut want);
        (dropped, stayed) = (dropped + n - kept, stayed + kept);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut got = vec![u32::MAX; pp];
            // SAFETY: AVX2 is available.
            let k = unsafe { avx2::keep_poses(&check, &mut got) };
            assert_eq!((k, &got[..k]), (kept, &want[..kept]), "case {case}");
        }
    }
    // the check is a real one: poses go and poses stay
    assert!(dropped > 1000 && stayed > 1000, "{dropped} dropped, {stayed} kept");
}
