//! The marker-set search's pruning of poses that cannot win against the plain walk on real
//! captures: the same rankings bit for bit (sets, order, means, deviations) at several p and m.

use handover::layout::{self, Side};
use handover::method::align::align_take;
use handover::method::nearest::PoseTable;
use handover::method::posedb::{BuildOptions, PoseDb};
use handover::method::search::{Criterion, Prune, align_like_db, complete_frames, rank_subsets_with};
use handover::work::Work;

use crate::common::shared_data;

#[test]
fn pruned_search_ranks_a_real_manipnet_take_like_the_plain_walk() {
    let (Some(c), Some(t)) = (
        shared_data("bvh/manipnet_hands/cube_med2_leftHand.bvh"),
        shared_data("bvh/manipnet_hands/mug1_leftHand.bvh"),
    ) else {
        return;
    };
    let corpus = handover::io::load(&c).unwrap().1.select_frames(0..3000).unwrap();
    let test = handover::io::load(&t).unwrap().1.select_frames(0..120).unwrap();
    let l = layout::detect_side(&corpus.markers, Some(Side::Left)).unwrap();
    let al = align_take(&corpus, &l.align, &l.candidates).unwrap();
    for p in [50, 400] {
        let db = PoseDb::build(&l, std::slice::from_ref(&al), vec![], &BuildOptions::new(p), Work::none())
            .unwrap();
        let (rows, _) = complete_frames(&align_like_db(&db, &test).unwrap());
        let table = PoseTable::new(&db);
        // a sweep's walk (every size ranked) and a search's (the leaves alone)
        for ms in [vec![2, 3, 4, 5, 6], vec![6]] {
            for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
                let run = |prune| rank_subsets_with(&table, &rows, &ms, c, 200, prune, Work::none()).unwrap();
                let ((plain, _), (pruned, dropped)) = (run(Prune::Off), run(Prune::Always));
                // measured pruning decides only where it runs: one check of its ranking per p
                let measured =
                    if c == Criterion::AllMarkers { run(Prune::Measured).0 } else { plain.clone() };
                let at = format!("p {p} {ms:?} {c:?}");
                assert!(dropped > 0, "{at}: nothing pruned");
                assert_eq!(plain.len(), ms.len());
                for (a, b) in plain.iter().zip(&pruned).chain(plain.iter().zip(&measured)) {
                    assert!(!a.is_empty(), "{at}");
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
