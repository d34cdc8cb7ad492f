//! Integration tests: bounds on work — rates, filter windows, neighbour counts and node graphs
//! that would make a command run for ever are refused with one clear line (issue 11). Each
//! command runs as the built binary under a 10 s limit, so a hang fails the test instead of
//! stalling the suite.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use handover::layout::detect_side;
use handover::method::align::align_take;
use handover::method::posedb::{BuildOptions, PoseDb};
use handover::take::Take;
use handover::work::Work;

use crate::common::s;

/// Longest a refused command may take (they all fail before any real work).
const LIMIT: Duration = Duration::from_secs(10);

/// Exit code and stderr of `handover args`; panics when it runs past [`LIMIT`] (killed).
fn run_limited(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let err_path = dir.join(format!("stderr-{}.txt", args[0]));
    let err = std::fs::File::create(&err_path).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .expect("the handover binary runs");
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return (status.code(), std::fs::read_to_string(&err_path).unwrap());
        }
        if t0.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("handover {} ran past {LIMIT:?} (hangs)", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A BVH holding `take`'s markers as position-only roots (BVH units are dm), at `frame_time`.
fn bvh_of(take: &Take, frame_time: &str) -> String {
    let mut s = String::from("HIERARCHY\n");
    for m in &take.markers {
        s += &format!("ROOT {m}\n{{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n}}\n");
    }
    s += &format!("MOTION\nFrames: {}\nFrame Time: {frame_time}\n", take.n_frames());
    for f in 0..take.n_frames() {
        let row: Vec<String> = (0..take.n_markers())
            .flat_map(|m| take.get(f, m).unwrap().to_array())
            .map(|v| format!("{:.4}", v / 100.0))
            .collect();
        s += &row.join(" ");
        s.push('\n');
    }
    s
}

/// The demo's corpus as TRC, a pose database of it, its test take as a BVH at 1 GHz (`Frame
/// Time: 0.000000001`) and at 120 Hz, and the demo mannequin.
struct Fixture {
    dir: tempfile::TempDir,
    corpus: PathBuf,
    db: PathBuf,
    fast_bvh: PathBuf,
    test_bvh: PathBuf,
    character: PathBuf,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        let demo = handover::demo::generate(3);
        let corpus = dir.path().join("corpus.trc");
        handover::io::trc::write(&demo.corpus, &corpus).unwrap();
        let layout = detect_side(&demo.corpus.markers, None).unwrap();
        let al = align_take(&demo.corpus, &layout.align, &layout.candidates).unwrap();
        let db = PoseDb::build(&layout, &[al], vec![], &BuildOptions::new(40), Work::none()).unwrap();
        let db_path = dir.path().join("demo.hdb");
        crate::common::save_db(&db, &db_path);
        let short = demo.test.select_frames(0..240).unwrap();
        let fast_bvh = dir.path().join("fast.bvh");
        std::fs::write(&fast_bvh, bvh_of(&short, "0.000000001")).unwrap();
        let test_bvh = dir.path().join("test.bvh");
        std::fs::write(&test_bvh, bvh_of(&short, "0.008333334")).unwrap();
        let character = handover::demo::write_assets(&demo, dir.path()).unwrap();
        Fixture { dir, corpus, db: db_path, fast_bvh, test_bvh, character }
    }

    fn path(&self, name: &str) -> String {
        self.dir.path().join(name).to_str().unwrap().to_string()
    }

    /// `handover <cmd> --db DB --input INPUT --set SET <extra...>` under the time limit.
    fn run_with_db(&self, cmd: &str, input: &Path, extra: &[&str]) -> (Option<i32>, String) {
        let mut args = vec![cmd, "--db", s(&self.db), "--input", s(input), "--set", SET];
        args.extend(extra);
        run_limited(self.dir.path(), &args)
    }
}

const SET: &str = "LeftHandIndex4,LeftHandThumb4";

/// One line on stderr, exit status 1, naming what `must` holds.
fn assert_one_line_error(code: Option<i32>, err: &str, must: &[&str]) {
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for m in must {
        assert!(err.contains(m), "{m:?} missing from: {err}");
    }
}

#[test]
fn reconstruct_and_handover_refuse_a_nanosecond_frame_time() {
    let fx = Fixture::new();
    // the frame time is on line 5 × markers + 4 of the BVH (each root takes 5 lines)
    let line = format!("line {}", 5 * 21 + 4);
    for method in ["lwr", "nn-cone", "coherent"] {
        let out = fx.path("out.trc");
        let (code, err) = fx.run_with_db("reconstruct", &fx.fast_bvh, &["--method", method, "--out", &out]);
        assert_one_line_error(code, &err, &[&line, "fast.bvh", "Hz"]);
    }
    let out = fx.path("out.glb");
    let (code, err) =
        fx.run_with_db("handover", &fx.fast_bvh, &["--character", s(&fx.character), "--out", &out]);
    assert_one_line_error(code, &err, &[&line, "fast.bvh"]);
    // the same take at 120 Hz reconstructs (the bound refuses only what it must)
    let (code, err) = fx.run_with_db("reconstruct", &fx.test_bvh, &["--out", &fx.path("ok.trc")]);
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn compare_refuses_a_nanosecond_test_take_and_an_enormous_window() {
    let fx = Fixture::new();
    let base =
        ["compare", "--corpus", s(&fx.corpus), "--p", "20", "--m", "2", "--drop", "0", "--methods", "lwr"];
    let mut fast: Vec<&str> = base.to_vec();
    fast.extend(["--test", s(&fx.fast_bvh)]);
    let (code, err) = run_limited(fx.dir.path(), &fast);
    assert_one_line_error(code, &err, &["fast.bvh", "Hz"]);
    let mut wide: Vec<&str> = base.to_vec();
    wide.extend(["--test", s(&fx.test_bvh), "--smooth", "999999999999"]);
    let (code, err) = run_limited(fx.dir.path(), &wide);
    assert_one_line_error(code, &err, &["999999999999", "window"]);
    let mut many: Vec<&str> = base.to_vec();
    many.extend(["--test", s(&fx.test_bvh), "--k", "999999999999"]);
    let (code, err) = run_limited(fx.dir.path(), &many);
    assert_one_line_error(code, &err, &["999999999999", "k"]);
}

#[test]
fn an_enormous_filter_width_is_refused_before_any_file_is_read() {
    let fx = Fixture::new();
    for method in ["lwr", "nn-cone"] {
        let extra = ["--method", method, "--filter-width", "999999999", "--out", &fx.path("wide.trc")];
        let (code, err) = fx.run_with_db("reconstruct", &fx.test_bvh, &extra);
        assert_one_line_error(code, &err, &["--filter-width", "999999999"]);
    }
}

// ---------------------------------------------------------------- node graphs

/// The synth character's GLB with its JSON changed by `edit`.
fn patched_character(edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    use handover::rig::synth::{SynthOptions, synth_glb};
    let glb = synth_glb(&SynthOptions::default());
    let g = gltf::binary::Glb::from_slice(&glb).unwrap();
    let mut doc: serde_json::Value = serde_json::from_slice(&g.json).unwrap();
    edit(&mut doc);
    let json = serde_json::to_vec(&doc).unwrap();
    gltf::binary::Glb { header: g.header, json: json.into(), bin: g.bin.clone() }.to_vec().unwrap()
}

fn node_index(doc: &serde_json::Value, name: &str) -> usize {
    doc["nodes"].as_array().unwrap().iter().position(|n| n["name"] == name).unwrap()
}

/// Moves `child` from its parent's children to `new_parent`'s.
fn reparent(doc: &mut serde_json::Value, child: &str, new_parent: &str) {
    let (c, p) = (node_index(doc, child), node_index(doc, new_parent));
    for n in doc["nodes"].as_array_mut().unwrap() {
        if let Some(ch) = n.get_mut("children").and_then(|v| v.as_array_mut()) {
            ch.retain(|x| x.as_u64() != Some(c as u64));
        }
    }
    let node = doc["nodes"][p].as_object_mut().unwrap();
    let children = node.entry("children").or_insert_with(|| serde_json::json!([]));
    children.as_array_mut().unwrap().push(serde_json::json!(c));
}

/// `Character::from_slice` on a thread, joined within [`LIMIT`].
fn load_limited(bytes: Vec<u8>, name: &'static str) -> Result<handover::rig::Character, String> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let r = handover::rig::Character::from_slice(&bytes, Path::new("."), Path::new(name));
        let _ = tx.send(r.map_err(|e| e.to_string()));
    });
    rx.recv_timeout(LIMIT).unwrap_or_else(|_| panic!("loading {name} ran past {LIMIT:?} (hangs)"))
}

#[test]
fn a_finger_cycle_detached_from_the_scene_is_refused_at_load() {
    // index 1 → 2 → 3 → 4 → 1: every node keeps exactly one parent, none reaches the scene
    let bytes =
        patched_character(|doc| reparent(doc, "mixamorig:LeftHandIndex1", "mixamorig:LeftHandIndex4"));
    let e = load_limited(bytes.clone(), "cycle.glb").unwrap_err();
    for want in ["cycle", "mixamorig:LeftHandIndex1", "mixamorig:LeftHandIndex4", "cycle.glb"] {
        assert!(e.contains(want), "{want:?} missing from: {e}");
    }
    // `fit` on it: one line, at once
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("cycle.glb");
    std::fs::write(&glb, &bytes).unwrap();
    let demo = handover::demo::generate(2);
    let take = dir.path().join("take.trc");
    handover::io::trc::write(&demo.test.select_frames(0..60).unwrap(), &take).unwrap();
    let out = dir.path().join("out.glb");
    let (code, err) =
        run_limited(dir.path(), &["fit", "--character", s(&glb), "--markers", s(&take), "--out", s(&out)]);
    assert_one_line_error(code, &err, &["cycle", "cycle.glb"]);
    assert!(!out.exists());
}

#[test]
fn a_node_with_two_parents_and_a_self_parent_are_named() {
    let two = patched_character(|doc| {
        let (c, p) =
            (node_index(doc, "mixamorig:LeftHandIndex2"), node_index(doc, "mixamorig:LeftHandPinky1"));
        doc["nodes"][p]["children"].as_array_mut().unwrap().push(serde_json::json!(c));
    });
    let e = load_limited(two, "two.glb").unwrap_err();
    for want in
        ["mixamorig:LeftHandIndex2", "mixamorig:LeftHandIndex1", "mixamorig:LeftHandPinky1", "two.glb"]
    {
        assert!(e.contains(want), "{want:?} missing from: {e}");
    }
    let own = patched_character(|doc| {
        let c = node_index(doc, "mixamorig:RightHandRing3");
        doc["nodes"][c]["children"].as_array_mut().unwrap().push(serde_json::json!(c));
    });
    let e = load_limited(own, "own.glb").unwrap_err();
    assert!(e.contains("mixamorig:RightHandRing3") && e.contains("own.glb"), "{e}");
}
