//! Integration tests: edits of a reconstruction — applied on the demo (the frames outside the
//! range and blend untouched, the blend without a jump, finger and hold edits), the sidecar
//! through the command line (`--edits` on `reconstruct` and `handover`, the same markers as
//! the library's edit, one clear error for a bad sidecar).

use std::path::Path;
use std::process::Command;

use handover::layout::{self, Finger, Side};
use handover::method::align::align_take;
use handover::method::edits::{Edit, EditKind, Edits, Limits, PosePick};
use handover::method::posedb::{BuildOptions, PoseDb};
use handover::ops::reconstruct::{MethodChoice, apply_edits, reconstruct, reconstruct_edited};
use handover::take::Take;
use handover::work::Work;

use crate::common::s;

struct Fixture {
    db: PoseDb,
    test: Take,
    set: Vec<String>,
    align: [String; 3],
}

/// The demo with a database of `p` poses and the first `frames` frames of its test take.
fn fixture(p: usize, frames: usize) -> Fixture {
    let d = handover::demo::generate(1);
    let l = layout::detect_side(&d.corpus.markers, Some(Side::Left)).unwrap();
    let al = align_take(&d.corpus, &l.align, &l.candidates).unwrap();
    let db = PoseDb::build(&l, &[al], vec![], &BuildOptions::new(p), Work::none()).unwrap();
    let set = vec![l.candidates[3].clone(), l.candidates[8].clone(), l.candidates[13].clone()];
    Fixture { db, test: d.test.select_frames(0..frames).unwrap(), set, align: l.align.clone() }
}

/// The largest frame-to-frame move of any marker over frames `range` (mm).
fn max_step(t: &Take, cols: &[usize], range: std::ops::Range<usize>) -> f32 {
    let mut m = 0.0f32;
    for f in range.start.max(1)..range.end {
        for &c in cols {
            m = m.max(t.get(f, c).unwrap().distance(t.get(f - 1, c).unwrap()));
        }
    }
    m
}

#[test]
fn a_pose_edit_changes_its_range_blends_without_a_jump_and_leaves_the_rest_bit_identical() {
    // a static pose bridged in 12 frames: a database dense enough to hold a pose near the
    // result where the range starts and ends (p = 50 has none within 70 mm)
    let fx = fixture(500, 1200);
    let choice = MethodChoice::new(handover::method::Method::Lwr);
    let rec = reconstruct(&fx.db, &fx.test, &fx.set, &choice, Work::none()).unwrap();
    let n = rec.take.n_frames();
    let cols: Vec<usize> =
        (0..rec.take.n_markers()).filter(|&c| !fx.align.contains(&rec.take.markers[c])).collect();
    // the pose nearest to the range's captured set markers: a correction, not a jump
    let observed: Vec<Option<usize>> = fx
        .db
        .markers()
        .iter()
        .map(|m| if fx.set.contains(m) { fx.test.marker_index(m) } else { None })
        .collect();
    let near = handover::method::edits::nearest_poses(
        &fx.test,
        &rec.world_from_wrist,
        &fx.db,
        rec.local.scale,
        &observed,
        100..=160,
        5,
    );
    assert_eq!(near.len(), 5);
    assert!(near.windows(2).all(|w| w[0].1 <= w[1].1), "sorted by error: {near:?}");
    // of every database pose, the one closest to the result where the range starts and ends:
    // the blend has the least to bridge
    let jump = |i: usize| {
        handover::method::edits::pose_jump_mm(
            &rec.take,
            &rec.world_from_wrist,
            &fx.db,
            rec.local.scale,
            i,
            100,
            160,
        )
    };
    let pose = (0..fx.db.p()).min_by(|&a, &b| jump(a).total_cmp(&jump(b))).unwrap();
    let edits = Edits {
        edits: vec![Edit {
            first: 100,
            last: 160,
            blend: 12,
            kind: EditKind::Pose(PosePick::of(&fx.db, pose)),
        }],
    };
    let ed = apply_edits(&fx.db, &fx.test, &rec, &edits).unwrap();
    for f in 0..n {
        for c in 0..rec.take.n_markers() {
            let (a, b) = (rec.take.get(f, c), ed.take.get(f, c));
            let same = a.map(|v| v.to_array().map(f32::to_bits)) == b.map(|v| v.to_array().map(f32::to_bits));
            if !(88..=172).contains(&f) || fx.align.contains(&rec.take.markers[c]) {
                assert!(same, "frame {f} marker {} changed outside the edit", rec.take.markers[c]);
            }
        }
    }
    // in the range every hand marker is the pose, in the wrist frame of the frame
    for f in 100..=160 {
        let w = rec.world_from_wrist[f];
        for (j, name) in fx.db.markers().iter().enumerate() {
            let Some(c) = ed.take.marker_index(name).filter(|_| !fx.align.contains(name)) else { continue };
            let want = w.transform_point3(glam::Vec3::from_array(fx.db.pose(pose)[j]) * rec.local.scale);
            assert!(ed.take.get(f, c).unwrap().distance(want) < 1e-3, "frame {f} {name}");
        }
        // (a marker rigid with the wrist, such as a thumb's base, is the same in every pose)
        let changed = cols.iter().filter(|&&c| ed.take.get(f, c) != rec.take.get(f, c)).count();
        assert!(changed * 2 > cols.len(), "frame {f}: {changed} of {} markers changed", cols.len());
    }
    let before = max_step(&rec.take, &cols, 0..n);
    let blend_in = max_step(&ed.take, &cols, 88..101);
    let blend_out = max_step(&ed.take, &cols, 160..174);
    assert!(
        blend_in <= before && blend_out <= before,
        "blend steps {blend_in} / {blend_out} mm, result's largest {before} mm; pose {pose} {} mm from the result",
        jump(pose)
    );
    // the error against the ground truth is recomputed for the edited markers
    let (e0, e1) = (rec.error.as_ref().unwrap(), ed.error.as_ref().unwrap());
    assert_eq!(e0.per_frame_mm[50], e1.per_frame_mm[50]);
    assert_ne!(e0.per_frame_mm[130], e1.per_frame_mm[130]);
}

#[test]
fn hold_and_finger_edits_move_what_they_name() {
    let fx = fixture(50, 400);
    let choice = MethodChoice::new(handover::method::Method::Lwr);
    let rec = reconstruct(&fx.db, &fx.test, &fx.set, &choice, Work::none()).unwrap();
    let hold = Edits { edits: vec![Edit { first: 200, last: 260, blend: 0, kind: EditKind::Hold }] };
    let h = apply_edits(&fx.db, &fx.test, &rec, &hold).unwrap().take;
    let c = h.marker_index(&fx.db.markers()[10]).unwrap();
    let local = |t: &Take, f: usize| rec.world_from_wrist[f].inverse().transform_point3(t.get(f, c).unwrap());
    for f in 200..=260 {
        assert!(local(&h, f).distance(local(&rec.take, 200)) < 1e-3, "frame {f} holds frame 200's pose");
    }
    assert_eq!(h.get(199, c), rec.take.get(199, c));
    let layout = &fx.db.header.layout;
    let index_markers: Vec<&String> = fx
        .db
        .markers()
        .iter()
        .filter(|n| matches!(layout.place_of(n), Some(layout::Place::Finger { finger: Finger::Index, .. })))
        .collect();
    assert!(index_markers.len() >= 3, "{index_markers:?}");
    let curl = Edits {
        edits: vec![Edit {
            first: 50,
            last: 60,
            blend: 2,
            kind: EditKind::Finger { finger: Finger::Index, curl_deg: 30.0, spread_deg: 0.0 },
        }],
    };
    let t = apply_edits(&fx.db, &fx.test, &rec, &curl).unwrap().take;
    let moved = |n: &str| {
        let c = t.marker_index(n).unwrap();
        t.get(55, c).unwrap().distance(rec.take.get(55, c).unwrap())
    };
    let tip = index_markers.last().unwrap();
    assert!(moved(tip) > 5.0, "the index tip moved {} mm", moved(tip));
    let other = fx
        .db
        .markers()
        .iter()
        .find(|n| matches!(layout.place_of(n), Some(layout::Place::Finger { finger: Finger::Ring, .. })))
        .unwrap();
    assert_eq!(moved(other), 0.0, "the ring finger stays");
    // the edits are checked against the take and the database before anything is applied
    let bad = Edits {
        edits: vec![Edit { first: 390, last: 420, blend: 0, kind: EditKind::Pose(PosePick::index_only(50)) }],
    };
    let e = apply_edits(&fx.db, &fx.test, &rec, &bad).unwrap_err().to_string();
    assert!(
        e.contains("edit 0: frames 390..=420") && e.contains("edit 0: pose 50 is named by index only"),
        "{e}"
    );
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_handover"))
}

fn c3d_markers(path: &Path) -> Take {
    handover::io::load(path).unwrap().1
}

#[test]
fn the_cli_applies_a_sidecar_like_the_library_and_refuses_a_bad_one_with_one_line() {
    let fx = fixture(50, 400);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (dbf, input) = (d.join("demo.hodb"), d.join("test.c3d"));
    crate::common::save_db(&fx.db, &dbf);
    handover::io::c3d::write(&fx.test, &input).unwrap();
    let loaded = handover::ops::corpus::load_take(&input).unwrap();
    let edits = Edits {
        edits: vec![
            Edit { first: 100, last: 160, blend: 12, kind: EditKind::Pose(PosePick::of(&fx.db, 7)) },
            Edit {
                first: 150,
                last: 200,
                blend: 6,
                kind: EditKind::Finger { finger: Finger::Thumb, curl_deg: -20.0, spread_deg: 10.0 },
            },
            Edit { first: 300, last: 330, blend: 12, kind: EditKind::Hold },
        ],
    };
    let side = d.join("test.edits.json");
    edits.save(&side).unwrap();
    let lim = Limits::new(loaded.n_frames(), &fx.db);
    assert_eq!(Edits::load(&side, &lim).unwrap(), edits, "the sidecar round-trips");
    let out = d.join("out.c3d");
    let set = fx.set.join(",");
    let run = bin()
        .args(["reconstruct", "--db", s(&dbf), "--input", s(&input), "--set", &set, "--out", s(&out)])
        .args(["--edits", s(&side), "--json"])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(v["edits"], 3);
    let cli = c3d_markers(&out);
    let choice = MethodChoice::new(handover::method::Method::DEFAULT);
    let lib = reconstruct_edited(&fx.db, &loaded, &fx.set, &choice, Some(&edits), Work::none()).unwrap().take;
    let plain = reconstruct(&fx.db, &loaded, &fx.set, &choice, Work::none()).unwrap().take;
    assert_eq!(cli.markers, lib.markers);
    let mut worst = 0.0f32;
    let mut edited = 0.0f32;
    for f in 0..lib.n_frames() {
        for c in 0..lib.n_markers() {
            if let (Some(a), Some(b)) = (cli.get(f, c), lib.get(f, c)) {
                worst = worst.max(a.distance(b));
                edited = edited.max(b.distance(plain.get(f, c).unwrap()));
            }
        }
    }
    assert!(worst < 1e-4, "the CLI's markers differ from the library's edit by {worst} mm");
    assert!(edited > 1.0, "the edits moved markers ({edited} mm)");

    // `handover handover --edits`: the fingers are fitted to the edited markers
    let glb_in = d.join("hand.glb");
    std::fs::write(&glb_in, handover::demo::character_glb(&handover::demo::HandSkeleton::left())).unwrap();
    let glb_out = d.join("edited.glb");
    let run = bin()
        .args(["handover", "--db", s(&dbf), "--input", s(&input), "--set", &set, "--edits", s(&side)])
        .args(["--character", s(&glb_in), "--out", s(&glb_out), "--json"])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(v["reconstruct"]["edits"], 3);
    assert!(
        handover::rig::Character::load(&glb_out)
            .unwrap()
            .animations
            .iter()
            .any(|a| a.name.as_deref() == Some("fingers"))
    );

    // a sidecar out of range: one line naming each problem and the file, non-zero exit
    std::fs::write(
        &side,
        r#"{"version": 1, "edits": [{"first": 100, "last": 9000, "blend": 12, "kind": "pose", "pose": 99}]}"#,
    )
    .unwrap();
    let before = std::fs::read(&out).unwrap();
    for cmd in ["reconstruct", "handover"] {
        let mut c = bin();
        c.args([cmd, "--db", s(&dbf), "--input", s(&input), "--set", &set, "--edits", s(&side)]);
        if cmd == "reconstruct" {
            c.args(["--out", s(&out)]);
        } else {
            c.args(["--character", s(&d.join("none.glb")), "--out", s(&d.join("o.glb"))]);
        }
        let r = c.output().unwrap();
        assert!(!r.status.success());
        let e = String::from_utf8_lossy(&r.stderr);
        assert_eq!(e.trim().lines().count(), 1, "{e}");
        assert!(
            e.contains(
                "2 invalid edit(s): edit 0: frames 100..=9000 are not a range within the take's 400 frames"
            ),
            "{e}"
        );
        assert!(
            e.contains("pose 99 is not in the database (0..=49)") && e.trim().ends_with("test.edits.json"),
            "{e}"
        );
    }
    assert_eq!(std::fs::read(&out).unwrap(), before, "the output is left as it was");
    std::fs::write(&side, "{\"version\": 1, \"edits\": [").unwrap();
    let r = bin()
        .args(["reconstruct", "--db", s(&dbf), "--input", s(&input), "--set", &set, "--edits", s(&side)])
        .args(["--out", s(&out)])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success() && e.contains("not an edits sidecar (JSON) at line 1"), "{e}");
}

/// Issue 24: a pose edit stored only its index, so after a rebuild at another p "pose 7" was
/// another pose and the hand changed shape without a word, in the app and through the sidecar.
/// The edit keeps the pose itself: applied with a database of another p, by the library and by
/// `reconstruct --edits`, the range is the pose it was made with. An old index-only sidecar
/// still loads, with a note that its poses were taken from the database given.
#[test]
fn a_pose_edit_keeps_its_pose_after_a_rebuild_at_another_p_in_the_library_and_on_the_cli() {
    let (a, b) = (fixture(50, 300), fixture(100, 300));
    assert!(a.db.pose(7) != b.db.pose(7), "pose 7 is another pose in the other database");
    let choice = MethodChoice::new(handover::method::Method::DEFAULT);
    let kept = Edits {
        edits: vec![Edit { first: 100, last: 160, blend: 12, kind: EditKind::Pose(PosePick::of(&a.db, 7)) }],
    };
    let ra = reconstruct(&a.db, &a.test, &a.set, &choice, Work::none()).unwrap();
    let rb = reconstruct(&b.db, &b.test, &b.set, &choice, Work::none()).unwrap();
    let ea = apply_edits(&a.db, &a.test, &ra, &kept).unwrap().take;
    let eb = apply_edits(&b.db, &b.test, &rb, &kept).unwrap().take;
    let by_index = Edits {
        edits: vec![Edit { first: 100, last: 160, blend: 12, kind: EditKind::Pose(PosePick::of(&b.db, 7)) }],
    };
    let other = apply_edits(&b.db, &b.test, &rb, &by_index).unwrap().take;
    let hand: Vec<usize> = (0..ea.n_markers()).filter(|&c| !a.align.contains(&ea.markers[c])).collect();
    let (mut same, mut moved) = (0.0f32, 0.0f32);
    for f in 100..=160 {
        for &c in &hand {
            same = same.max(ea.get(f, c).unwrap().distance(eb.get(f, c).unwrap()));
            moved = moved.max(eb.get(f, c).unwrap().distance(other.get(f, c).unwrap()));
        }
    }
    assert!(same < 1e-3, "the kept pose differs by {same} mm under the other database");
    assert!(moved > 5.0, "database b's pose 7 is another hand ({moved} mm away)");

    // the sidecar keeps the pose too: `reconstruct --edits` with database b writes pose 7 of a
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (dbf, input, side, out) =
        (d.join("b.hodb"), d.join("test.c3d"), d.join("t.edits.json"), d.join("o.c3d"));
    crate::common::save_db(&b.db, &dbf);
    handover::io::c3d::write(&b.test, &input).unwrap();
    kept.save(&side).unwrap();
    let loaded = handover::ops::corpus::load_take(&input).unwrap();
    let run = |side: &Path| {
        let r = bin()
            .args(["reconstruct", "--db", s(&dbf), "--input", s(&input), "--set", &b.set.join(",")])
            .args(["--edits", s(side), "--out", s(&out)])
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        (c3d_markers(&out), String::from_utf8_lossy(&r.stderr).into_owned())
    };
    let want = reconstruct_edited(&b.db, &loaded, &b.set, &choice, Some(&kept), Work::none()).unwrap().take;
    let (cli, stderr) = run(&side);
    assert_eq!(stderr, "", "a kept pose needs no note");
    let worst = |x: &Take, y: &Take| {
        let mut w = 0.0f32;
        for f in 100..=160 {
            for &c in &hand {
                w = w.max(x.get(f, c).unwrap().distance(y.get(f, c).unwrap()));
            }
        }
        w
    };
    assert!(worst(&cli, &want) < 1e-3 && worst(&cli, &ea) < 1e-2, "the CLI applies the kept pose");
    // a version 1 sidecar (pose by index): read, its pose taken from database b, and said
    std::fs::write(
        &side,
        r#"{"version": 1, "edits": [{"first": 100, "last": 160, "blend": 12, "kind": "pose", "pose": 7}]}"#,
    )
    .unwrap();
    let (cli, stderr) = run(&side);
    assert!(
        stderr.starts_with("note: ")
            && stderr.contains("t.edits.json names database poses by index only (edit 0: pose 7;")
            && stderr.contains("taken from this database (p = 100, ")
            && stderr.trim().lines().count() == 1,
        "{stderr}"
    );
    assert!(worst(&cli, &other) < 1e-2, "the index is database b's pose 7");
    let lib = handover::ops::reconstruct::load_edits(&side, &b.db, &loaded).unwrap();
    assert_eq!(lib.edits, by_index, "the library takes the same pose");
    assert_eq!(lib.notes.len(), 1);
}
