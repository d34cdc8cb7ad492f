//! Integration tests: real corpora (issue 12): markers with gaps, takes with different marker
//! sets, coincident markers, each message naming its file.

use std::path::{Path, PathBuf};
use std::process::Command;

use handover::layout::HandLayout;
use handover::layout::discover::{discover, triple_spread_mm};
use handover::method::synth;
use handover::ops::corpus::{LayoutChoice, load_corpus};
use handover::ops::database::{DbOptions, build_db};
use handover::take::Take;
use handover::work::Work;

use crate::common::{s, shared_data};

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_handover")).args(args).output().expect("the binary runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn explicit(take: &Take) -> LayoutChoice {
    let (align, cands) = synth::names(take);
    LayoutChoice { side: None, align: Some(align.to_vec()), markers: Some(cands) }
}

fn write(dir: &Path, name: &str, t: &Take) -> PathBuf {
    let p = dir.join(name);
    handover::io::trc::write(t, &p).unwrap();
    p
}

/// A take of 300 frames whose candidate `F1J3` is missing in 90% of the frames and `F2J3` in
/// every tenth: before the gap handling only the complete frames (27) counted.
fn gappy_take() -> Take {
    let mut t = synth::hand_take(300, 3, &synth::SynthOptions::default());
    let sparse = t.marker_index("F1J3").unwrap();
    let some = t.marker_index("F2J3").unwrap();
    for f in 0..300 {
        if f % 10 != 0 {
            t.set_missing(f, sparse);
        }
        if f % 10 == 3 {
            t.set_missing(f, some);
        }
    }
    t
}

#[test]
fn a_sparse_marker_is_left_out_and_frames_with_gaps_still_count() {
    let dir = tempfile::tempdir().unwrap();
    let t = gappy_take();
    let p = write(dir.path(), "gappy.trc", &t);
    let c = load_corpus(std::slice::from_ref(&p), &explicit(&t)).unwrap();
    let db = build_db(&c, &DbOptions::new(100), Work::none()).unwrap();
    assert!(!db.markers().contains(&"F1J3".to_string()), "{:?}", db.markers());
    assert!(db.markers().contains(&"F2J3".to_string()));
    // the 30 frames without F2J3 count too (imputed), but no pose lacks it
    assert_eq!(db.header.corpus_frames, 300);
    for o in &db.header.origins {
        assert_ne!(o.frame % 10, 3, "pose from frame {} which lacks F2J3", o.frame);
    }
}

#[test]
fn takes_with_different_marker_sets_use_the_markers_they_share() {
    let dir = tempfile::tempdir().unwrap();
    let a = synth::hand_take(200, 1, &synth::SynthOptions::default());
    let b = synth::hand_take(200, 2, &synth::SynthOptions::default());
    let keep: Vec<String> = b.markers.iter().filter(|m| *m != "F3J2" && *m != "F4J3").cloned().collect();
    let b = b.select_markers(&keep).unwrap();
    let pa = write(dir.path(), "full.trc", &a);
    let pb = write(dir.path(), "short.trc", &b);
    let c = load_corpus(&[pa, pb], &explicit(&a)).unwrap();
    let db = build_db(&c, &DbOptions::new(50), Work::none()).unwrap();
    assert_eq!(db.n_markers(), 18);
    assert!(!db.markers().iter().any(|m| m == "F3J2" || m == "F4J3"));
    assert_eq!(db.header.sources[1].frames_used, 200);
}

#[test]
fn a_marker_exported_twice_is_one_candidate() {
    let dir = tempfile::tempdir().unwrap();
    let t = synth::hand_take(200, 4, &synth::SynthOptions::default());
    let mut names = t.markers.clone();
    names.push("F0J3_copy".into());
    let twice = t.select_markers(&[t.markers.clone(), vec!["F0J3".into()]].concat()).unwrap();
    let mut twice = twice;
    twice.markers = names;
    let p = write(dir.path(), "twice.trc", &twice);
    let c = load_corpus(std::slice::from_ref(&p), &explicit(&twice)).unwrap();
    let db = build_db(&c, &DbOptions::new(40), Work::none()).unwrap();
    assert_eq!(db.markers().iter().filter(|m| m.starts_with("F0J3")).count(), 1, "{:?}", db.markers());
    assert!(db.markers().contains(&"F0J3".to_string()));
}

#[test]
fn the_guitar_corpora_build_for_the_right_hand() {
    let Some(a) = shared_data("markers/guitar_nokov/Arpeggio.csv") else { return };
    let Some(b) = shared_data("markers/guitar_nokov/BendDual.csv") else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.hodb");
    let (code, stdout, stderr) =
        run(&["build-db", "--corpus", s(&a), s(&b), "--hand", "R", "--p", "500", "--out", s(&out)]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(out.exists());
    // which markers were left out, by which file, and the coverage of each
    assert!(stdout.contains("BendDual.csv lacks R-B1, R-C1, R-D1"), "{stdout}");
    assert!(stdout.contains("R-D1") && stdout.contains("coverage"), "{stdout}");
}

/// The take with every marker renamed `p00`, `p01`, ... in a shuffled order (so neither the
/// names nor their order say anything), and the old name of each new one.
fn renamed(t: &Take) -> (Take, Vec<(String, String)>) {
    let m = t.n_markers();
    let mut order: Vec<usize> = (0..m).collect();
    // a fixed shuffle (multiplicative step coprime to m)
    let step = (1..m).rev().find(|s| gcd(*s, m) == 1 && *s > m / 3).unwrap_or(1);
    order = order.iter().map(|&i| (i * step + 7) % m).collect();
    let old: Vec<String> = order.iter().map(|&i| t.markers[i].clone()).collect();
    let mut r = t.select_markers(&old).unwrap();
    r.markers = (0..m).map(|i| format!("p{i:02}")).collect();
    let map = r.markers.iter().cloned().zip(old).collect();
    (r, map)
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 { a } else { gcd(b, a % b) }
}

fn old_name(map: &[(String, String)], new: &str) -> String {
    map.iter().find(|(n, _)| n == new).unwrap().1.clone()
}

/// Every hand of `take` (named by a preset) is found again on the renamed take: same side, a
/// triple as rigid as the preset's (within 1 mm), and the preset's markers as candidates less
/// the triple (and less the markers coincident with another, which are one marker).
fn assert_found_like_the_preset(take: &Take, presets: &[HandLayout]) {
    let (r, map) = renamed(take);
    assert!(handover::layout::detect(&r.markers).is_empty(), "renamed names still match a preset");
    let found = discover(&r);
    assert_eq!(found.len(), presets.len(), "{:?}", found.iter().map(|h| &h.layout.align).collect::<Vec<_>>());
    for p in presets {
        let want: Vec<String> = p.all_markers();
        // one physical marker under two names counts once, whichever name stands for it
        let pairs = handover::method::coverage::coincident(&[take], &want);
        let physical = |n: &str| -> String {
            pairs.iter().find(|c| c.dropped == n).map_or(n.to_string(), |c| c.kept.clone())
        };
        let h = found
            .iter()
            .find(|h| want.contains(&old_name(&map, &h.layout.align[0])))
            .unwrap_or_else(|| panic!("no hand found for the {} preset hand", p.side));
        let triple: Vec<String> = h.layout.align.iter().map(|n| old_name(&map, n)).collect();
        assert_eq!(h.layout.side, p.side, "side of the hand holding {:?} (found triple {triple:?})", p.align);
        assert!(!h.side_from_names);
        assert_eq!(h.layout.preset, "data");
        let phys_triple: Vec<String> = triple.iter().map(|n| physical(n)).collect();
        let mut cands: Vec<String> =
            h.layout.candidates.iter().map(|n| physical(&old_name(&map, n))).collect();
        let mut expect: Vec<String> =
            want.iter().map(|n| physical(n)).filter(|n| !phys_triple.contains(n)).collect();
        cands.sort();
        expect.sort();
        expect.dedup();
        assert_eq!(cands, expect, "candidates of the {} hand (triple {triple:?})", p.side);
        let idx =
            |names: &[String]| -> [usize; 3] { [0, 1, 2].map(|i| take.marker_index(&names[i]).unwrap()) };
        let preset_spread = triple_spread_mm(take, idx(&p.align)).unwrap();
        assert!(
            h.spread_mm <= preset_spread + 1.0,
            "{} hand: triple {triple:?} spread {} mm, preset's {preset_spread} mm",
            p.side,
            h.spread_mm
        );
    }
}

#[test]
fn guitar_hands_are_found_from_the_geometry_alone() {
    let Some(a) = shared_data("markers/guitar_nokov/Arpeggio.csv") else { return };
    let t = handover::ops::corpus::load_take(&a).unwrap();
    assert_found_like_the_preset(&t, &handover::layout::detect(&t.markers));
}

#[test]
fn manipnet_hands_are_found_from_the_geometry_alone() {
    for object in ["cube_med2", "cup1", "cyl_med3", "mug1"] {
        for hand in ["leftHand", "rightHand"] {
            let name = format!("{object}_{hand}.bvh");
            let Some(p) = shared_data(&format!("bvh/manipnet_hands/{name}")) else { return };
            let t = handover::ops::corpus::load_take(&p).unwrap();
            let presets = handover::layout::detect_named(&t.markers, &name, None);
            assert_eq!(presets.len(), 1);
            assert_found_like_the_preset(&t, &presets);
        }
    }
}

/// The whole chain on `corpus` and `test` under `layout`: build-db (p), the best m-set by
/// search, and that set's reconstruction error (mm) with the default method.
fn chain_error_mm(layout: HandLayout, corpus: &Take, test: &Take, p: usize, m: usize) -> (f64, f64) {
    use handover::method::posedb::SourceFile;
    use handover::ops::reconstruct::{MethodChoice, reconstruct};
    let src = SourceFile { path: "corpus".into(), sha256: String::new(), frames_used: 0 };
    let c = handover::ops::corpus::Corpus::from_takes(layout, &[(corpus, src)]).unwrap();
    let db = build_db(&c, &DbOptions::new(p), Work::none()).unwrap();
    let opts = handover::method::search::SearchOptions::new(m);
    let r = handover::ops::search::search(&db, test, &opts, Work::none()).unwrap();
    let best = &r.ranking[0];
    let choice = MethodChoice::new(handover::method::Method::DEFAULT);
    let rec = reconstruct(&db, test, &best.names, &choice, Work::none()).unwrap();
    (best.mean_mm, rec.error.unwrap().mean_mm)
}

/// Renamed takes (names say nothing) give errors at most 5% above the named ones' through the
/// whole chain.
fn assert_chain_survives_renaming(corpus: &Take, test: &Take, preset: HandLayout, p: usize) {
    let (rc, map) = renamed(corpus);
    // the test renamed the same way
    let new_of = |old: &str| map.iter().find(|(_, o)| o == old).unwrap().0.clone();
    let mut rt = test.select_markers(&map.iter().map(|(_, o)| o.clone()).collect::<Vec<_>>()).unwrap();
    rt.markers = rt.markers.iter().map(|o| new_of(o)).collect();
    let found = discover(&rc);
    let h = found
        .into_iter()
        .find(|h| preset.all_markers().contains(&old_name(&map, &h.layout.align[0])))
        .expect("the hand is found");
    let (s0, e0) = chain_error_mm(preset, corpus, test, p, 3);
    let triple: Vec<String> = h.layout.align.iter().map(|n| old_name(&map, n)).collect();
    let (s1, e1) = chain_error_mm(h.layout, &rc, &rt, p, 3);
    eprintln!("chain: triple {:?}; search {s0:.3} vs {s1:.3} mm, reconstruct {e0:.3} vs {e1:.3} mm", triple);
    // no more than 5% worse: the order of the triple (which marker is the origin, which sets
    // the x axis) changes the frame's conditioning, and the found order may be the better one
    // (on the guitar the same three markers as the preset's, in another order, err 14% and 8%
    // less); names cannot be asked for the preset's order
    assert!(s1 <= 1.05 * s0, "search {s1} vs {s0}");
    assert!(e1 <= 1.05 * e0, "reconstruct {e1} vs {e0}");
}

#[test]
fn the_chain_on_renamed_guitar_and_manipnet_takes_matches_the_named_one() {
    let Some(a) = shared_data("markers/guitar_nokov/Arpeggio.csv") else { return };
    let t = handover::ops::corpus::load_take(&a).unwrap();
    let (corpus, test) = (t.select_frames(0..2300).unwrap(), t.select_frames(2300..2968).unwrap());
    let r = handover::layout::detect_side(&t.markers, Some(handover::layout::Side::Right)).unwrap();
    assert_chain_survives_renaming(&corpus, &test, r, 200);
    let Some(c) = shared_data("bvh/manipnet_hands/cup1_leftHand.bvh") else { return };
    let Some(m) = shared_data("bvh/manipnet_hands/mug1_leftHand.bvh") else { return };
    let corpus = handover::ops::corpus::load_take(&c).unwrap();
    let test = handover::ops::corpus::load_take(&m).unwrap();
    let test = test.select_frames(0..test.n_frames().min(1000)).unwrap();
    let l = handover::layout::detect_side(&corpus.markers, None).unwrap();
    assert_chain_survives_renaming(&corpus, &test, l, 200);
}

#[test]
fn search_on_a_manipnet_database_lists_each_physical_set_once() {
    let Some(c) = shared_data("bvh/manipnet_hands/cup1_leftHand.bvh") else { return };
    let Some(m) = shared_data("bvh/manipnet_hands/mug1_leftHand.bvh") else { return };
    let corpus = handover::ops::corpus::load_take(&c).unwrap();
    let test = handover::ops::corpus::load_take(&m).unwrap();
    let test = test.select_frames(0..600).unwrap();
    let l = handover::layout::detect_side(&corpus.markers, None).unwrap();
    // a database built as before the merge: every `_end` column beside its joint
    let al = handover::method::align::align_take(&corpus, &l.align, &l.candidates).unwrap();
    let old = handover::method::posedb::PoseDb::build(
        &l,
        &[al],
        vec![],
        &handover::method::posedb::BuildOptions::new(100),
        Work::none(),
    )
    .unwrap();
    assert!(old.markers().contains(&"THUMB_IP_FE_end".to_string()));
    let opts = handover::method::search::SearchOptions::new(3);
    let (r, notes) = handover::ops::search::search_noted(&old, &test, &opts, Work::none()).unwrap();
    assert!(
        notes.iter().any(|n| n.to_string().starts_with("THUMB_IP_FE_end coincides with THUMB_IP_FE")),
        "{notes:?}"
    );
    // each list on its own: the spread re-rank holds sets of the error ranking
    for list in [&r.ranking, &r.by_spread] {
        assert!(!list.is_empty());
        let mut seen = std::collections::HashSet::new();
        for s in list {
            assert!(!s.names.iter().any(|n| n.ends_with("_end")), "{:?}", s.names);
            let mut key = s.names.clone();
            key.sort();
            assert!(seen.insert(key), "{:?} twice", s.names);
        }
    }
    // and a database built now holds no `_end` column at all
    let src = handover::method::posedb::SourceFile {
        path: "cup1_leftHand.bvh".into(),
        sha256: String::new(),
        frames_used: 0,
    };
    let c = handover::ops::corpus::Corpus::from_takes(l, &[(&corpus, src)]).unwrap();
    assert!(!c.layout.candidates.iter().any(|n| n.ends_with("_end")), "{:?}", c.layout.candidates);
    // 19 candidates less the 5 End Sites
    assert_eq!(c.layout.candidates.len(), 14);
}

#[test]
fn compare_on_the_guitar_right_hand_scores_on_the_markers_the_test_has() {
    let Some(a) = shared_data("markers/guitar_nokov/Arpeggio.csv") else { return };
    let Some(b) = shared_data("markers/guitar_nokov/BendDual.csv") else { return };
    let (code, stdout, stderr) = run(&[
        "compare",
        "--corpus",
        s(&a),
        "--test",
        s(&b),
        "--hand",
        "R",
        "--m",
        "3",
        "--p",
        "500",
        "--drop",
        "0",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let notes: Vec<&str> = v["notes"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
    assert!(notes.iter().any(|n| n.starts_with("BendDual.csv lacks R-B1")), "{notes:?}");
    assert!(notes.iter().any(|n| n.starts_with("R-D1 left out: coverage 4.2%")), "{notes:?}");
    let err = |m: &str| {
        v["rows"].as_array().unwrap().iter().find(|r| r["method"] == m).unwrap()["mean_mm"].as_f64().unwrap()
    };
    let default = handover::method::Method::DEFAULT.id();
    assert!(err(default) < err("nn-cone"), "{default} {} vs nn-cone {}", err(default), err("nn-cone"));
}

/// The mean reconstruction error (mm) of `test` from `db` on `set` with the default method.
fn reconstruct_mm(db: &handover::method::posedb::PoseDb, test: &Take, set: &[String]) -> f64 {
    use handover::ops::reconstruct::{MethodChoice, reconstruct};
    let choice = MethodChoice::new(handover::method::Method::DEFAULT);
    reconstruct(db, test, set, &choice, Work::none()).unwrap().error.unwrap().mean_mm
}

#[test]
fn a_corpus_mixing_hands_is_refused_unless_mirrored_and_the_mirrored_take_serves_the_other_hand() {
    use handover::layout::Side;
    use handover::ops::refine::CorpusOptions;
    let Some(left) = shared_data("bvh/manipnet_hands/cup1_leftHand.bvh") else { return };
    let Some(right) = shared_data("bvh/manipnet_hands/cube_med2_rightHand.bvh") else { return };
    let Some(cup_r) = shared_data("bvh/manipnet_hands/cup1_rightHand.bvh") else { return };
    let Some(mug) = shared_data("bvh/manipnet_hands/mug1_rightHand.bvh") else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.hodb");
    // refused, naming each file with its hand, and what would take it
    let (code, _, stderr) =
        run(&["build-db", "--corpus", s(&left), s(&right), "--hand", "R", "--p", "100", "--out", s(&out)]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("left hand: ") && stderr.contains("cup1_leftHand.bvh"), "{stderr}");
    assert!(stderr.contains("right hand: ") && stderr.contains("cube_med2_rightHand.bvh"), "{stderr}");
    assert!(stderr.contains("--mirror"), "{stderr}");
    assert!(!out.exists());
    // mirrored: the database says which take, and inspect shows it
    let (code, stdout, stderr) = run(&[
        "build-db",
        "--corpus",
        s(&left),
        s(&right),
        "--hand",
        "R",
        "--p",
        "100",
        "--mirror",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stdout.contains("mirrored onto the right hand: ") && stdout.contains("cup1_leftHand.bvh"),
        "{stdout}"
    );
    let db = handover::method::posedb::PoseDb::load(&out).unwrap();
    assert_eq!(db.header.mirrored, [0]);
    assert_eq!(db.header.layout.side, Side::Right);
    let (code, stdout, stderr) = run(&["inspect", s(&out), "--json"]);
    assert_eq!(code, Some(0), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["files"][0]["side"], "right");
    assert_eq!(v["files"][0]["mirrored"].as_array().unwrap().len(), 1);
    assert!(v["files"][0]["mirrored"][0].as_str().unwrap().ends_with("cup1_leftHand.bvh"), "{stdout}");
    let (_, text, _) = run(&["inspect", s(&out)]);
    assert!(text.contains("cup1_leftHand.bvh (mirrored onto the right hand)"), "{text}");

    // the left take alone, mirrored, reconstructs a right hand about as well as the right take
    // of the same task; unmirrored it does not
    let test = handover::ops::corpus::load_take(&mug).unwrap();
    let test = test.select_frames(0..test.n_frames().min(1000)).unwrap();
    let choice = LayoutChoice { side: Some(Side::Right), ..Default::default() };
    let mirror = CorpusOptions { mirror: true, ..Default::default() };
    let right_only = load_corpus(std::slice::from_ref(&cup_r), &choice).unwrap();
    let rdb = build_db(&right_only, &DbOptions::new(200), Work::none()).unwrap();
    let mirrored =
        handover::ops::corpus::load_corpus_with(std::slice::from_ref(&left), &choice, &mirror).unwrap();
    assert_eq!(mirrored.mirrored, [0]);
    assert_eq!(mirrored.layout.candidates, right_only.layout.candidates);
    let mdb = build_db(&mirrored, &DbOptions::new(200), Work::none()).unwrap();
    let set = handover::ops::search::search(
        &rdb,
        &test,
        &handover::method::search::SearchOptions::new(3),
        Work::none(),
    )
    .unwrap()
    .ranking[0]
        .names
        .clone();
    let (e_right, e_mirrored) = (reconstruct_mm(&rdb, &test, &set), reconstruct_mm(&mdb, &test, &set));
    // the same left take, not mirrored, as if it were a right hand
    let raw = handover::ops::corpus::load_take(&left).unwrap();
    let l = &mirrored.layout;
    let al = handover::method::align::align_take(&raw, &l.align, &l.candidates).unwrap();
    let udb = handover::method::posedb::PoseDb::build(
        l,
        &[al],
        vec![handover::method::posedb::SourceFile {
            path: "l".into(),
            sha256: String::new(),
            frames_used: 0,
        }],
        &handover::method::posedb::BuildOptions::new(200),
        Work::none(),
    )
    .unwrap();
    let e_unmirrored = reconstruct_mm(&udb, &test, &set);
    eprintln!(
        "mirror: set {set:?}; right-only {e_right:.3} mm, mirrored left {e_mirrored:.3} mm, unmirrored left {e_unmirrored:.3} mm"
    );
    assert!(e_mirrored <= 1.5 * e_right, "mirrored {e_mirrored} vs right-only {e_right}");
    assert!(e_unmirrored > 1.5 * e_mirrored, "unmirrored {e_unmirrored} vs mirrored {e_mirrored}");
}
