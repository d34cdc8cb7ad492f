//! Integration tests: the methods beyond the paper on real captures (ManipNet left hands: three
//! takes as the corpus, `mug1` as the held-out test; guitar: Arpeggio as the corpus, BendDual as
//! the test) and the `handover compare` command. Sizes are cut so debug runs stay short.

use std::process::Command;

use handover::layout::{self, Side};
use handover::method::Method;
use handover::method::align::{Aligned, align_take};
use handover::method::beyond::compare::jitter;
use handover::method::beyond::occlusion::{DropPattern, drop_markers};
use handover::method::nearest::Reference;
use handover::method::posedb::{BuildOptions, PoseDb};
use handover::method::reconstruct::{Options, Source, prepare, reconstruct_local};
use handover::take::Take;
use handover::work::Work;

use crate::common::shared_data;

/// Corpus takes (first `frames` of each), test take (first `test_frames`).
fn load(files: &[&str], test: &str, frames: usize, test_frames: usize) -> Option<(Vec<Take>, Take)> {
    let cut = |t: Take, n: usize| {
        let n = n.min(t.n_frames());
        t.select_frames(0..n).unwrap()
    };
    let mut corpus = Vec::new();
    for f in files {
        corpus.push(cut(handover::io::load(&shared_data(f)?).unwrap().1, frames));
    }
    let test = cut(handover::io::load(&shared_data(test)?).unwrap().1, test_frames);
    Some((corpus, test))
}

struct Bench {
    db: PoseDb,
    db_ref: Reference,
    corpus_ref: Reference,
    truth: Aligned,
    test: Take,
}

impl Bench {
    fn new(corpus: &[Take], test: Take, side: Side, p: usize) -> Bench {
        let l = layout::detect_side(&corpus[0].markers, Some(side)).unwrap();
        let al: Vec<Aligned> =
            corpus.iter().map(|t| align_take(t, &l.align, &l.candidates).unwrap()).collect();
        let db = PoseDb::build(&l, &al, vec![], &BuildOptions::new(p), Work::none()).unwrap();
        let truth = align_take(&test, &l.align, &l.candidates).unwrap();
        Bench { db_ref: Reference::from_db(&db), corpus_ref: Reference::from_corpus(&al), db, truth, test }
    }

    /// (mean error mm, jitter mm/frame²) of a method on the test with `drop` of the set dropped.
    fn run(&self, set: &[&str], opts: &Options, drop: f64) -> (f64, f64) {
        let align = self.db.header.layout.align.clone();
        let mut keep: Vec<&str> = align.iter().map(|s| s.as_str()).collect();
        keep.extend(set);
        let mut input = self.test.select_markers(&keep).unwrap();
        if drop > 0.0 {
            let d = drop_markers(&mut input, set, drop, DropPattern::OCCLUSION, 1).unwrap();
            assert!((d.fraction - drop).abs() < 0.02, "{d:?}");
        }
        let r = if opts.source == Source::Db { &self.db_ref } else { &self.corpus_ref };
        let (al, idx) = prepare(r, &align, &input, set).unwrap();
        let loc = reconstruct_local(r, &al, &idx, opts, Work::none()).unwrap();
        let ok: Vec<bool> = (0..self.truth.n_frames()).map(|f| self.truth.is_complete(f)).collect();
        let (mut s, mut c) = (0.0f64, 0usize);
        for f in (0..ok.len()).filter(|&f| ok[f]) {
            let e: f32 = loc
                .frame(f)
                .iter()
                .zip(self.truth.frame(f).0)
                .map(|(a, b)| glam::Vec3::from_array(*a).distance(glam::Vec3::from_array(*b)))
                .sum();
            s += (e / loc.n_markers as f32) as f64;
            c += 1;
        }
        assert!(c > 100, "only {c} scored frames");
        (s / c as f64, jitter(&loc.local_mm, loc.n_markers, |t| ok[t]).unwrap())
    }

    fn truth_jitter(&self) -> f64 {
        let m = self.truth.n_markers();
        let rows: Vec<[f32; 3]> =
            (0..self.truth.n_frames()).flat_map(|f| self.truth.frame(f).0.to_vec()).collect();
        jitter(&rows, m, |t| self.truth.is_complete(t)).unwrap()
    }
}

const MANIP: [&str; 3] = [
    "bvh/manipnet_hands/cube_med2_leftHand.bvh",
    "bvh/manipnet_hands/cup1_leftHand.bvh",
    "bvh/manipnet_hands/cyl_med3_leftHand.bvh",
];
const MANIP_TEST: &str = "bvh/manipnet_hands/mug1_leftHand.bvh";
/// The best 3-marker set chosen by `handover compare` on held-out corpus frames (p = 500).
const MANIP_SET3: [&str; 3] = ["THUMB_IP_FE", "MIDDLE_DIP_FE", "PINKY_DIP_FE"];

#[test]
fn manipnet_default_beats_the_paper_is_smooth_and_survives_occlusion() {
    let Some((corpus, test)) = load(&MANIP, MANIP_TEST, 5000, 2000) else { return };
    let b = Bench::new(&corpus, test, Side::Left, 500);
    let (cone, cone_j) = b.run(&MANIP_SET3, &Options::preset(Method::NnCone), 0.0);
    let (nn, nn_j) = b.run(&MANIP_SET3, &Options::preset(Method::Nn), 0.0);
    let (def, def_j) = b.run(&MANIP_SET3, &Options::default(), 0.0);
    let (blend, _) = b.run(&MANIP_SET3, &Options::preset(Method::Blend), 0.0);
    let truth_j = b.truth_jitter();
    eprintln!(
        "manipnet m=3: nn {nn:.2} mm ({nn_j:.3}), nn-cone {cone:.2} ({cone_j:.3}), default {def:.2} ({def_j:.3}), \
         blend {blend:.2}; truth jitter {truth_j:.3}"
    );
    // at least 15% below the paper's nearest pose + cone
    assert!(def < 0.85 * cone, "default {def} vs nn-cone {cone}");
    // a corpus blend beats the paper's too
    assert!(blend < cone, "blend {blend} vs nn-cone {cone}");
    // the nearest pose jumps more than the filtered result; the default stays within 1.5x
    // the truth's own jitter
    assert!(nn_j > 2.0 * def_j && nn_j > 2.0 * cone_j, "nn jitter {nn_j}, default {def_j}, cone {cone_j}");
    assert!(nn_j > 1.5 * truth_j, "nn jitter {nn_j} vs truth {truth_j}");
    assert!(def_j <= 1.5 * truth_j, "default jitter {def_j} vs truth {truth_j}");
    // 30% of the set dropped in occlusion-like runs: within 20% of its own error, while the
    // paper's method degrades more
    let (def30, _) = b.run(&MANIP_SET3, &Options::default(), 0.3);
    let (cone30, _) = b.run(&MANIP_SET3, &Options::preset(Method::NnCone), 0.3);
    eprintln!("30% dropped: default {def30:.2} mm, nn-cone {cone30:.2}");
    assert!(def30 <= 1.2 * def, "{def30} vs {def}");
    assert!(cone30 / cone > def30 / def, "nn-cone {cone30}/{cone} vs default {def30}/{def}");
}

/// The guitar takes whole: Arpeggio as the corpus, BendDual as the test.
fn guitar() -> Option<(Vec<Take>, Take)> {
    let g = "markers/guitar_nokov/";
    load(&[&format!("{g}Arpeggio.csv")], &format!("{g}BendDual.csv"), 100_000, 100_000)
}

#[test]
fn guitar_lwr_beats_the_paper_and_its_full_bound_with_six_markers() {
    let Some((corpus, test)) = guitar() else { return };
    let b = Bench::new(&corpus, test, Side::Left, 300);
    let set = ["L-A2", "L-B2", "L-C2", "L-D1", "L-E2", "L-Wan-2"];
    let (cone, _) = b.run(&set, &Options::preset(Method::NnCone), 0.0);
    let (def, def_j) = b.run(&set, &Options::default(), 0.0);
    let truth_j = b.truth_jitter();
    eprintln!("guitar m=6: nn-cone {cone:.2} mm, default {def:.2} ({def_j:.3}); truth jitter {truth_j:.3}");
    assert!(def < 0.9 * cone, "default {def} vs nn-cone {cone}");
    assert!(def_j <= 1.5 * truth_j, "default jitter {def_j} vs truth {truth_j}");
}

/// The 3-marker guitar set `handover compare` chooses on held-out Arpeggio frames (p = 500 and 1000).
const GUITAR_SET3: [&str; 3] = ["L-B3", "L-C1", "L-E1"];

#[test]
fn guitar_default_beats_the_paper_with_three_markers_by_keeping_them() {
    let Some((corpus, test)) = guitar() else { return };
    let b = Bench::new(&corpus, test, Side::Left, 500);
    let (cone, _) = b.run(&GUITAR_SET3, &Options::preset(Method::NnCone), 0.0);
    let (def, def_j) = b.run(&GUITAR_SET3, &Options::default(), 0.0);
    let (def30, _) = b.run(&GUITAR_SET3, &Options::default(), 0.3);
    let fixed = Options { ridge_adapt: 0.0, ..Options::default() };
    let (fixed_e, _) = b.run(&GUITAR_SET3, &fixed, 0.0);
    let free = Options { keep_observed: false, ..Options::default() };
    let (free_e, _) = b.run(&GUITAR_SET3, &free, 0.0);
    let truth_j = b.truth_jitter();
    eprintln!(
        "guitar m=3: nn-cone {cone:.2} mm, default {def:.2} ({def_j:.3}), 30% dropped {def30:.2}, \
         fixed ridge {fixed_e:.2}, not kept {free_e:.2}; truth jitter {truth_j:.3}"
    );
    assert!(def < 0.85 * cone, "default {def} vs nn-cone {cone}");
    assert!(def_j <= 1.5 * truth_j, "default jitter {def_j} vs truth {truth_j}");
    assert!(def30 <= 1.2 * def, "{def30} vs {def}");
    // the growing ridge is what keeps the regression from extrapolating off this take: with a
    // fixed ridge the default would lose to the paper even with the markers kept
    assert!(fixed_e > 0.9 * cone, "fixed ridge {fixed_e} vs nn-cone {cone}");
    // and the gain over the paper is the kept markers: without them it is on a par
    assert!(free_e > 0.95 * cone, "not kept {free_e} vs nn-cone {cone}");
}

#[test]
fn compare_command_prints_the_table_as_json() {
    let Some(test) = shared_data(MANIP_TEST) else { return };
    let Some(c0) = shared_data(MANIP[0]) else { return };
    let Some(c1) = shared_data(MANIP[1]) else { return };
    let out = Command::new(env!("CARGO_BIN_EXE_handover"))
        .arg("compare")
        .arg("--corpus")
        .args([&c0, &c1])
        .arg("--test")
        .arg(&test)
        .args(["--test-frames", "0..800", "--p", "100", "--m", "3", "--drop", "0,0.3"])
        .args(["--methods", "nn-cone,lwr", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 4);
    assert_eq!(v["sets_chosen_on"], "heldout_corpus");
    assert_eq!(v["test_frames"], 800);
    let full = v["full"][0]["mean_mm"].as_f64().unwrap();
    let cell = |method: &str, drop: f64| {
        v["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["method"] == method && r["drop"].as_f64() == Some(drop))
            .unwrap()
            .clone()
    };
    let (cone, lwr) = (cell("nn-cone", 0.0), cell("lwr", 0.0));
    // the paper's method cannot beat its own Full bound by much; lwr can
    assert!(cone["mean_mm"].as_f64().unwrap() > 0.95 * full);
    assert!(lwr["mean_mm"].as_f64().unwrap() < cone["mean_mm"].as_f64().unwrap());
    assert!((cell("lwr", 0.3)["dropped"].as_f64().unwrap() - 0.3).abs() < 0.03);
    assert_eq!(lwr["set"].as_array().unwrap().len(), 3);
    // kept set markers score 0 at drop 0, so the whole-hand mean is the unobserved mean scaled
    // by (M − m)/M; the paper's method substitutes them too, so its unobserved mean differs
    let big_m = v["markers"].as_array().unwrap().len() as f64;
    let f = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap();
    let scaled = f(&lwr, "mean_unobserved_mm") * (big_m - 3.0) / big_m;
    assert!((f(&lwr, "mean_mm") - scaled).abs() < 1e-6 * scaled, "{lwr}");
    let cone_scaled = f(&cone, "mean_unobserved_mm") * (big_m - 3.0) / big_m;
    assert!(f(&cone, "mean_mm") > cone_scaled + 1e-3, "{cone}");
    // a bad method is one clear line
    let out = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["compare", "--corpus"])
        .arg(&c0)
        .arg("--test")
        .arg(&test)
        .args(["--methods", "bogus"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("bogus") && e.trim().lines().count() == 1, "{e}");
}
