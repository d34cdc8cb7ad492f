//! Integration tests: the unit of a take decided from its proportions (`io::units`): a
//! Mixamo-named full-body BVH in centimetres, the ManipNet hands in decimetres, a file whose
//! declared unit the hand contradicts, `--units` and `inspect`'s report of it.

use std::path::Path;
use std::process::Command;

use handover::io;
use handover::take::{Take, Units, UnitsHow};

use crate::common::shared_data;

/// One joint of the generated skeleton: name, parent (index), offset in cm (T-pose, Y-up, the
/// character faces +Z, its left is +X).
type Bone = (&'static str, Option<usize>, [f64; 3]);

/// A full Mixamo-named skeleton, offsets in cm modelled on Mixamo's Y Bot (hips 87 cm up,
/// head top at 1.67 m, the left hand 18.9 cm wrist to middle tip). The right side mirrors the
/// left in X.
fn mixamo_bones() -> Vec<Bone> {
    let mut b: Vec<Bone> = vec![
        ("Hips", None, [0.0, 0.0, 0.0]),
        ("Spine", Some(0), [0.0, 10.0, -0.5]),
        ("Spine1", Some(1), [0.0, 12.0, 0.0]),
        ("Spine2", Some(2), [0.0, 13.5, 0.0]),
        ("Neck", Some(3), [0.0, 16.5, 0.5]),
        ("Head", Some(4), [0.0, 9.5, 2.0]),
        ("HeadTop_End", Some(5), [0.0, 18.5, 4.0]),
    ];
    for (side, sx) in [("Left", 1.0), ("Right", -1.0)] {
        let at = |b: &Vec<Bone>, name: &str| b.iter().position(|j| j.0 == name).unwrap();
        let name = |s: &str| -> &'static str { Box::leak(format!("{side}{s}").into_boxed_str()) };
        let push = |b: &mut Vec<Bone>, parent: &str, child: &str, o: [f64; 3]| {
            let p = if parent.is_empty() { at(b, "Spine2") } else { at(b, name(parent)) };
            b.push((name(child), Some(p), [o[0] * sx, o[1], o[2]]));
        };
        push(&mut b, "", "Shoulder", [6.1, 9.1, 0.0]);
        push(&mut b, "Shoulder", "Arm", [12.0, 0.0, 0.0]);
        push(&mut b, "Arm", "ForeArm", [27.5, 0.0, 0.0]);
        push(&mut b, "ForeArm", "Hand", [27.8, 0.0, 0.0]);
        let fingers: [(&str, [f64; 3], [f64; 3]); 5] = [
            ("Thumb", [2.5, -1.0, 2.5], [2.8, -0.6, 1.5]),
            ("Index", [9.5, 0.3, 2.3], [3.7, 0.0, 0.0]),
            ("Middle", [9.6, 0.2, 0.3], [4.0, 0.0, 0.0]),
            ("Ring", [9.1, 0.1, -1.7], [3.5, 0.0, 0.0]),
            ("Pinky", [8.4, -0.2, -3.5], [2.9, 0.0, 0.0]),
        ];
        for (f, base, second) in fingers {
            push(&mut b, "Hand", &format!("Hand{f}1"), base);
            push(&mut b, &format!("Hand{f}1"), &format!("Hand{f}2"), second);
            push(&mut b, &format!("Hand{f}2"), &format!("Hand{f}3"), [second[0] * 0.7, 0.0, second[2] * 0.7]);
            push(
                &mut b,
                &format!("Hand{f}3"),
                &format!("Hand{f}4"),
                [second[0] * 0.625, 0.0, second[2] * 0.5],
            );
        }
        let hips = |b: &Vec<Bone>| at(b, "Hips");
        let h = hips(&b);
        b.push((name("UpLeg"), Some(h), [9.1 * sx, -6.6, 0.0]));
        push(&mut b, "UpLeg", "Leg", [0.0, -36.5, 0.0]);
        push(&mut b, "Leg", "Foot", [0.0, -36.0, 0.0]);
        push(&mut b, "Foot", "ToeBase", [0.0, -6.5, 11.0]);
        push(&mut b, "ToeBase", "Toe_End", [0.0, -1.4, 8.5]);
    }
    b
}

/// The skeleton as a BVH at 30 fps: 12 frames, the hips 87 cm up and swaying, every joint
/// turning a little (leaves, the `*_End`/`*4` joints, carry End Sites).
fn mixamo_bvh() -> String {
    let bones = mixamo_bones();
    let children = |i: usize| -> Vec<usize> { (0..bones.len()).filter(|&c| bones[c].1 == Some(i)).collect() };
    fn write(bones: &[Bone], i: usize, depth: usize, out: &mut String, kids: &dyn Fn(usize) -> Vec<usize>) {
        let pad = "\t".repeat(depth);
        let (name, parent, o) = bones[i];
        let kw = if parent.is_none() { "ROOT" } else { "JOINT" };
        out.push_str(&format!("{pad}{kw} mixamorig:{name}\n{pad}{{\n"));
        out.push_str(&format!("{pad}\tOFFSET {:.4} {:.4} {:.4}\n", o[0], o[1], o[2]));
        if parent.is_none() {
            out.push_str(&format!(
                "{pad}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
            ));
        } else {
            out.push_str(&format!("{pad}\tCHANNELS 3 Zrotation Xrotation Yrotation\n"));
        }
        let k = kids(i);
        if k.is_empty() {
            out.push_str(&format!("{pad}\tEnd Site\n{pad}\t{{\n{pad}\t\tOFFSET 0 1.0 0\n{pad}\t}}\n"));
        }
        for c in k {
            write(bones, c, depth + 1, out, kids);
        }
        out.push_str(&format!("{pad}}}\n"));
    }
    let mut s = String::from("HIERARCHY\n");
    write(&bones, 0, 0, &mut s, &children);
    let frames = 12;
    s += &format!("MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n");
    for f in 0..frames {
        let t = f as f64 / 30.0;
        let mut row = vec![(t * 3.0).sin(), 87.0 + 0.5 * (t * 5.0).sin(), 2.0 * t, 0.0, 0.0, 3.0 * t];
        for j in 1..bones.len() {
            let a = 4.0 * ((t * 2.0) + j as f64).sin();
            row.extend([a, 0.5 * a, -0.3 * a]);
        }
        s += &row.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(" ");
        s.push('\n');
    }
    s
}

/// Wrist to middle fingertip, in mm, in the rest pose of the generated skeleton (the truth).
fn true_hand_mm() -> f64 {
    let b = mixamo_bones();
    let sum = ["LeftHandMiddle1", "LeftHandMiddle2", "LeftHandMiddle3", "LeftHandMiddle4"]
        .iter()
        .map(|n| glam::DVec3::from_array(b.iter().find(|j| j.0 == *n).unwrap().2))
        .fold(glam::DVec3::ZERO, |a, o| a + o)
        + glam::DVec3::Y; // the End Site
    sum.length() * 10.0
}

/// The largest wrist-to-middle-tip distance over the take (mm).
fn hand_mm(t: &Take, wrist: &str, tip: &str) -> f32 {
    let (w, m) = (t.marker_index(wrist).unwrap(), t.marker_index(tip).unwrap());
    (0..t.n_frames()).map(|f| t.get(f, w).unwrap().distance(t.get(f, m).unwrap())).fold(0.0, f32::max)
}

fn write_mixamo(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("speech_gesture_cm.bvh");
    std::fs::write(&p, mixamo_bvh()).unwrap();
    p
}

#[test]
fn a_mixamo_bvh_in_centimetres_reads_at_scale() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_mixamo(dir.path());
    let (_, t) = io::load(&p).unwrap();
    assert_eq!(t.rate_hz, 30.0);
    assert_eq!((t.units_read, t.units_from.how), (Units::Cm, UnitsHow::Inferred));
    let truth = true_hand_mm() as f32;
    let got = hand_mm(&t, "mixamorig:LeftHand", "mixamorig:LeftHandMiddle4_end");
    assert!((got / truth - 1.0).abs() < 0.10, "hand {got} mm, truly {truth} mm");
    assert!((170.0..210.0).contains(&truth), "{truth}");
    // the hips 87 cm up in the first frame
    let hips = t.get(0, t.marker_index("mixamorig:Hips").unwrap()).unwrap();
    assert!((hips.y - 870.0).abs() < 1.0, "hips at {} mm", hips.y);
    let note = io::units::describe(t.units_read, &t.units_from);
    assert!(note.starts_with("cm: inferred from a 1") && note.ends_with(" mm hand"), "{note}");
    // --units overrides: the same file read as decimetres is ten times larger, and says so
    let opts = io::LoadOptions { units: Some(Units::Dm), ..Default::default() };
    let (_, d) = io::load_with(&p, &opts).unwrap();
    assert_eq!((d.units_read, d.units_from.how), (Units::Dm, UnitsHow::Given));
    let big = hand_mm(&d, "mixamorig:LeftHand", "mixamorig:LeftHandMiddle4_end");
    assert!((big / got - 10.0).abs() < 1e-3, "{big} vs {got}");
}

#[test]
fn the_manipnet_hands_still_read_in_decimetres() {
    let Some(p) = shared_data("bvh/manipnet_hands/cup1_rightHand.bvh") else { return };
    let (_, t) = io::load(&p).unwrap();
    assert_eq!((t.units_read, t.units_from.how), (Units::Dm, UnitsHow::Inferred));
    // the bones add up to 18.6 cm (fully stretched); a bent hand is shorter, never 10x off
    let got = hand_mm(&t, "WRIST", "MIDDLE_DIP_FE_end");
    assert!((got / 186.5 - 1.0).abs() < 0.10, "hand {got} mm");
    // bit for bit what the reader alone gives
    let alone = io::bvh::load(&p).unwrap();
    assert_eq!(t.positions_mm(), alone.positions_mm());
}

#[test]
fn a_declared_unit_the_hand_contradicts_is_corrected() {
    // a TRC that says cm over numbers in mm: a ManipNet-named hand 186 long
    let names = ["WRIST", "INDEX_MCP", "PINKY_MCP", "MIDDLE_MCP", "MIDDLE_DIP_FE_end"];
    let pos = ["0\t0\t0", "95\t0\t20", "85\t0\t-30", "100\t0\t0", "186\t0\t0"];
    let mut s = String::from("PathFileType\t4\t(X/Y/Z)\thand.trc\n");
    s += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
    s += &format!("100\t100\t2\t{}\tcm\t100\t1\t2\n", names.len());
    s += &format!("Frame#\tTime\t{}\n", names.map(|n| format!("{n}\t\t")).concat());
    s += &format!("\t\t{}\n", (1..=names.len()).map(|i| format!("X{i}\tY{i}\tZ{i}\t")).collect::<String>());
    for f in 1..=2 {
        s += &format!("{f}\t{}\t{}\n", (f - 1) as f64 / 100.0, pos.join("\t"));
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("hand.trc");
    std::fs::write(&p, s).unwrap();
    let (_, t) = io::load(&p).unwrap();
    assert_eq!(
        (t.units_read, t.units_from.how, t.units_from.file),
        (Units::Mm, UnitsHow::Inferred, Some(Units::Cm))
    );
    assert!((hand_mm(&t, "WRIST", "MIDDLE_DIP_FE_end") - 186.0).abs() < 0.01);
    assert_eq!(
        io::units::describe(t.units_read, &t.units_from),
        "mm: inferred from a 186 mm hand; the file declares cm"
    );
}

#[test]
fn inspect_reports_the_unit_and_how_it_was_decided() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_mixamo(dir.path());
    let run = |extra: &[&str]| {
        let o =
            Command::new(env!("CARGO_BIN_EXE_handover")).arg("inspect").arg(&p).args(extra).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let json: serde_json::Value = serde_json::from_str(&run(&["--json"])).unwrap();
    let f = &json["files"][0];
    assert_eq!((f["units"].as_str(), f["units_from"].as_str()), (Some("cm"), Some("inferred")), "{f}");
    assert!(f["units_note"].as_str().unwrap().starts_with("cm: inferred from a "), "{f}");
    let text = run(&[]);
    assert!(text.contains("units cm (inferred from a "), "{text}");
    let json: serde_json::Value = serde_json::from_str(&run(&["--json", "--units", "mm"])).unwrap();
    assert_eq!(
        (json["files"][0]["units"].as_str(), json["files"][0]["units_from"].as_str()),
        (Some("mm"), Some("given"))
    );
}

/// `cup1_leftHand.bvh`'s first `frames` frames, every length times `k` (`name` in `dir`).
fn manipnet_scaled(dir: &Path, name: &str, k: f64, frames: usize) -> Option<std::path::PathBuf> {
    let src = std::fs::read_to_string(shared_data("bvh/manipnet_hands/cup1_leftHand.bvh")?).unwrap();
    let (head, motion) = src.split_once("MOTION").unwrap();
    let scale = |w: &str| format!("{:.6}", w.parse::<f64>().unwrap() * k);
    let mut out = String::new();
    for l in head.lines() {
        match l.trim().strip_prefix("OFFSET") {
            Some(rest) => {
                out +=
                    &format!("OFFSET {}\n", rest.split_whitespace().map(scale).collect::<Vec<_>>().join(" "))
            }
            None => out += &format!("{l}\n"),
        }
    }
    let mut lines = motion.lines().filter(|l| !l.trim().is_empty());
    let _frames = lines.next();
    out += &format!("MOTION\nFrames: {frames}\n{}\n", lines.next().unwrap());
    for l in lines.take(frames) {
        let v: Vec<&str> = l.split_whitespace().collect();
        let pos: Vec<String> = v[..3].iter().map(|w| scale(w)).collect();
        out += &format!("{} {}\n", pos.join(" "), v[3..].join(" "));
    }
    let p = dir.join(name);
    std::fs::write(&p, out).unwrap();
    Some(p)
}

#[test]
fn corpus_takes_whose_hand_sizes_disagree_are_refused_naming_both() {
    use handover::ops::corpus::{LayoutChoice, load_corpus_with};
    use handover::ops::refine::CorpusOptions;
    let dir = tempfile::tempdir().unwrap();
    let Some(dm) = manipnet_scaled(dir.path(), "a_leftHand.bvh", 1.0, 120) else { return };
    let cm = manipnet_scaled(dir.path(), "b_leftHand.bvh", 10.0, 120).unwrap();
    let corpus = [dm.clone(), cm.clone()];
    // decided from the data, both hands are the same size
    let c = load_corpus_with(&corpus, &LayoutChoice::default(), &CorpusOptions::default()).unwrap();
    let sizes: Vec<f32> = corpus
        .iter()
        .map(|p| {
            let t = io::load(p).unwrap().1;
            handover::method::handsize::hand_size_mm(&t, &c.layout.align, &[]).unwrap().unwrap()
        })
        .collect();
    assert!((sizes[1] / sizes[0] - 1.0).abs() < 1e-3, "{sizes:?}");
    // one unit forced on both: ten times apart, refused in one line naming both files
    let forced = CorpusOptions { units: Some(Units::Dm), ..Default::default() };
    let e = load_corpus_with(&corpus, &LayoutChoice::default(), &forced).unwrap_err().to_string();
    assert!(!e.contains('\n') && e.starts_with("the corpus takes' units disagree: hand sizes "), "{e}");
    assert!(e.contains("a_leftHand.bvh (dm: given") && e.contains("b_leftHand.bvh (dm: given"), "{e}");
    assert!(e.contains("--scale-hand"), "{e}");
    // --scale-hand: each scaled to the mean
    let scaled = CorpusOptions { scale_hand: true, ..forced };
    let c = load_corpus_with(&corpus, &LayoutChoice::default(), &scaled).unwrap();
    let mean = (sizes[0] + sizes[1] * 10.0) / 2.0;
    assert!((c.hand_mm.unwrap() / mean - 1.0).abs() < 1e-3, "{:?} vs {mean}", c.hand_mm);
}
