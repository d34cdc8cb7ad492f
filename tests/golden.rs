//! Recorded outputs: every reconstruction method's markers on the demo and on a real ManipNet
//! take, reduced to a SHA-256 of the output's names, mask and position bits, through the path
//! the command line and the app take (`ops::reconstruct`). The digests were recorded on the
//! code before the paper's path and the new methods' path became one pipeline; a change of any
//! output sample (even one bit of one coordinate) fails here. After an intended change of a
//! method's output, print the new digests with `HANDOVER_RECORD_GOLDEN=1 cargo test golden --
//! --nocapture` and say why in the commit.

use handover::layout::{self, Side};
use handover::method::Method;
use handover::method::align::align_take;
use handover::method::posedb::{BuildOptions, PoseDb};
use handover::ops::reconstruct::{MethodChoice, reconstruct};
use handover::take::Take;
use handover::work::Work;
use sha2::Digest;

use crate::common::shared_data;

/// The product's reconstruction (what `handover reconstruct` and the app run).
fn run(db: &PoseDb, input: &Take, set: &[&str], method: Method, keep: bool, scale: bool) -> Take {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let choice = MethodChoice { method, keep_captured: keep, scale_hand: scale, filter_width: None };
    reconstruct(db, input, &set, &choice, Work::none()).unwrap().take
}

fn digest(t: &Take) -> String {
    let mut h = sha2::Sha256::new();
    for n in &t.markers {
        h.update(n.as_bytes());
        h.update([0]);
    }
    for (p, ok) in t.positions_mm().iter().zip(t.present_mask()) {
        h.update([*ok as u8]);
        if *ok {
            for c in p {
                h.update(c.to_bits().to_le_bytes());
            }
        }
    }
    h.finalize().iter().take(12).map(|b| format!("{b:02x}")).collect()
}

/// Every method, plus the switches the app and the CLI expose.
fn variants() -> Vec<(String, Method, bool, bool)> {
    let mut v: Vec<(String, Method, bool, bool)> =
        Method::ALL.iter().map(|&m| (m.id().to_string(), m, !m.is_paper(), false)).collect();
    v.push(("lwr+nokeep".into(), Method::Lwr, false, false));
    v.push(("lwr+scale".into(), Method::Lwr, true, true));
    v
}

fn check(case: &str, db: &PoseDb, input: &Take, set: &[&str], want: &[(&str, &str)]) {
    let record = std::env::var("HANDOVER_RECORD_GOLDEN").is_ok();
    let mut bad = Vec::new();
    for (name, method, keep, scale) in variants() {
        let got = digest(&run(db, input, set, method, keep, scale));
        if record {
            println!("        (\"{name}\", \"{got}\"),");
            continue;
        }
        let w = want.iter().find(|(n, _)| *n == name).map(|(_, d)| *d);
        if w != Some(got.as_str()) {
            bad.push(format!("{name}: recorded {w:?}, now {got}"));
        }
    }
    assert!(bad.is_empty(), "{case}: outputs changed:\n{}", bad.join("\n"));
}

/// Gaps that exercise every branch: a set marker's short and long gaps, a frame with no set
/// marker, a frame without a wrist frame.
fn with_gaps(mut t: Take, set: &[&str], align: &[String; 3]) -> Take {
    let s0 = t.marker_index(set[0]).unwrap();
    let s1 = t.marker_index(set[1]).unwrap();
    let a1 = t.marker_index(&align[1]).unwrap();
    for f in 100..108 {
        t.set_missing(f, s0);
    }
    for f in 300..420 {
        t.set_missing(f, s1);
    }
    for f in 500..504 {
        for s in set {
            let j = t.marker_index(s).unwrap();
            t.set_missing(f, j);
        }
    }
    t.set_missing(600, a1);
    t.set_missing(601, a1);
    t
}

#[test]
fn golden_every_method_on_the_demo() {
    let d = handover::demo::generate(7);
    let l = layout::detect_side(&d.corpus.markers, Some(Side::Left)).unwrap();
    let al = align_take(&d.corpus, &l.align, &l.candidates).unwrap();
    let mut db = PoseDb::build(&l, &[al], vec![], &BuildOptions::new(100), Work::none()).unwrap();
    db.header.corpus_hand_mm = handover::method::handsize::corpus_hand_mm([&d.corpus], &l.align).unwrap();
    let set = [l.candidates[3].as_str(), l.candidates[8].as_str(), l.candidates[13].as_str()];
    let full = d.test.select_frames(0..800).unwrap();
    check("demo, full test take", &db, &full, &set, DEMO_FULL);
    let mut keep: Vec<&str> = l.align.iter().map(|s| s.as_str()).collect();
    keep.extend(set);
    let low = with_gaps(full.select_markers(&keep).unwrap(), &set, &l.align);
    check("demo, low-resolution take with gaps", &db, &low, &set, DEMO_GAPS);
}

#[test]
fn golden_every_method_on_a_real_manipnet_take() {
    let (Some(c), Some(t)) = (
        shared_data("bvh/manipnet_hands/cube_med2_leftHand.bvh"),
        shared_data("bvh/manipnet_hands/mug1_leftHand.bvh"),
    ) else {
        return;
    };
    let corpus = handover::io::load(&c).unwrap().1.select_frames(0..3000).unwrap();
    let test = handover::io::load(&t).unwrap().1.select_frames(0..900).unwrap();
    let l = layout::detect_side(&corpus.markers, Some(Side::Left)).unwrap();
    let al = align_take(&corpus, &l.align, &l.candidates).unwrap();
    let mut db = PoseDb::build(&l, &[al], vec![], &BuildOptions::new(64), Work::none()).unwrap();
    db.header.corpus_hand_mm = handover::method::handsize::corpus_hand_mm([&corpus], &l.align).unwrap();
    let set = ["THUMB_IP_FE", "INDEX_DIP_FE", "RING_DIP_FE"];
    let mut keep: Vec<&str> = l.align.iter().map(|s| s.as_str()).collect();
    keep.extend(set);
    let low = with_gaps(test.select_markers(&keep).unwrap(), &set, &l.align);
    check("manipnet mug1, full markers", &db, &test, &set, MANIP_FULL);
    check("manipnet mug1, three markers with gaps", &db, &low, &set, MANIP_GAPS);
}

const DEMO_FULL: &[(&str, &str)] = &[
    ("nn", "681c7a33584d57742dd6e17f"),
    ("nn-cone", "4f988cd1f7ec002b5e5961f0"),
    ("blend", "e3fe4c20db0d1bfe47fb75c2"),
    ("lwr", "744604f977cf3ca0df8747fd"),
    ("coherent", "b8126172315c0e5d4730f2ca"),
    ("lwr+nokeep", "9233ecb1da841f0c4b170c83"),
    ("lwr+scale", "744604f977cf3ca0df8747fd"),
];
const DEMO_GAPS: &[(&str, &str)] = &[
    ("nn", "abd63f02577a41ee41697b94"),
    ("nn-cone", "c3ee1dc7ee1d201f94edd65a"),
    ("blend", "c521df593ab84ddc1ca086c6"),
    ("lwr", "ea1502fd396935a97fa1c92e"),
    ("coherent", "03b0bae3f8973535ccabb833"),
    ("lwr+nokeep", "9034ecf653d358a5bf072aea"),
    ("lwr+scale", "ea1502fd396935a97fa1c92e"),
];
const MANIP_FULL: &[(&str, &str)] = &[
    ("nn", "8b7c83c47bedd95a07052d46"),
    ("nn-cone", "d72edb04f116c5c14046dfe1"),
    ("blend", "e52fcc8e329909bc4da2302d"),
    ("lwr", "10e435508ca6dbe558233711"),
    ("coherent", "53441c80300cd1d94785f1b2"),
    ("lwr+nokeep", "513a8050a4b4d09ffebc0f82"),
    ("lwr+scale", "a5635bc42b45993693865d79"),
];
const MANIP_GAPS: &[(&str, &str)] = &[
    ("nn", "37ac1f01a25064632e637932"),
    ("nn-cone", "c0a51c2114522c8ba748c1bf"),
    ("blend", "83209f393c18a1ffad731c02"),
    ("lwr", "ddd6c6b535d6f85875a0ceb0"),
    ("coherent", "52a144e096232b80be2e40e7"),
    ("lwr+nokeep", "8748ee817ab8f0a4cbb5d5d6"),
    ("lwr+scale", "b2c2a8f2f10607a0350c8316"),
];
