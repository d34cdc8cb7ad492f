//! Integration tests: the method (align, pose database, search, reconstruction, tables) on the
//! real ManipNet hands, and the method's command-line subcommands on generated takes.

use std::path::{Path, PathBuf};
use std::process::Command;

use handover::method::align::align_take;
use handover::method::eval::table1;
use handover::method::posedb::{BuildOptions, PoseDb, SourceFile};
use handover::method::search::{SearchOptions, align_like_db, search};
use handover::method::synth;
use handover::work::Work;

use crate::common::shared_data;

const TAKES: [&str; 4] = ["cube_med2", "cup1", "cyl_med3", "mug1"];

fn manipnet(name: &str) -> Option<PathBuf> {
    shared_data(&format!("bvh/manipnet_hands/{name}_leftHand.bvh"))
}

/// The paper's Table 1 shape on real hands: three takes as corpus, 300 frames of the fourth as
/// the test (frames 1500..1800, where the hand moves: its first 1000 frames hold nearly one
/// pose); error falls with p and with m, and m = 6 comes within 10% of the Full column.
#[test]
fn table1_shape_on_manipnet_left_hands() {
    let Some(paths) = TAKES.iter().map(|t| manipnet(t)).collect::<Option<Vec<_>>>() else { return };
    let takes: Vec<_> = paths.iter().map(|p| handover::io::load(p).unwrap().1).collect();
    let layout = handover::layout::detect_side(&takes[0].markers, None).unwrap();
    assert_eq!(layout.preset, "manipnet");
    assert_eq!(layout.candidates.len(), 19);
    let corpus: Vec<_> =
        takes[..3].iter().map(|t| align_take(t, &layout.align, &layout.candidates).unwrap()).collect();
    assert!(corpus.iter().all(|a| a.skipped.is_empty()));
    let test = takes[3].select_frames(1500..1800).unwrap();
    let test = align_take(&test, &layout.align, &layout.candidates).unwrap();
    let srcs: Vec<SourceFile> = paths[..3].iter().map(|p| SourceFile::hash(p, 0).unwrap()).collect();
    let t = table1(
        &layout,
        &corpus,
        &srcs,
        &test,
        &[50, 500],
        &[2, 6],
        1,
        handover::method::search::DEFAULT_MAX_WORK,
        None,
        Work::none(),
    )
    .unwrap();
    assert_eq!(t.test_frames_used, 300);
    let (small, big) = (&t.rows[0], &t.rows[1]);
    eprintln!("{:#?}", t.rows);
    assert!(big.full_mean_mm < small.full_mean_mm, "Full should fall with p");
    for k in 0..2 {
        assert!(big.cells[k].mean_mm < small.cells[k].mean_mm, "m = {} should fall with p", t.ms[k]);
    }
    for r in &t.rows {
        assert!(r.cells[1].mean_mm < r.cells[0].mean_mm, "p = {}: m = 6 should beat m = 2", r.p);
        assert!(r.cells[1].mean_mm <= 1.10 * r.full_mean_mm, "p = {}: m = 6 not within 10% of Full", r.p);
        assert!(r.cells.iter().all(|c| c.mean_mm >= r.full_mean_mm - 1e-9), "Full is the floor");
        // errors of a few millimetres per marker, as the method notes report
        assert!(r.full_mean_mm > 1.0 && r.full_mean_mm < 10.0, "{}", r.full_mean_mm);
    }
}

/// The database file keeps the sources' hashes; searching the corpus itself with the full
/// resolution database finds errors near zero.
#[test]
fn database_round_trip_and_corpus_is_its_own_best_match() {
    let Some(path) = manipnet("cup1") else { return };
    let take = handover::io::load(&path).unwrap().1.select_frames(0..400).unwrap();
    let layout = handover::layout::detect_side(&take.markers, None).unwrap();
    let al = align_take(&take, &layout.align, &layout.candidates).unwrap();
    let src = SourceFile::hash(&path, 0).unwrap();
    assert_eq!(src.sha256.len(), 64);
    let db = PoseDb::build(&layout, &[al], vec![src], &BuildOptions::new(400), Work::none()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("cup.hodb");
    crate::common::save_db(&db, &f);
    let back = PoseDb::load(&f).unwrap();
    assert_eq!(back.header.sources[0].frames_used, 400);
    // p = frames: every frame is a pose, so the test take's own frames are found exactly
    let test = align_like_db(&back, &take).unwrap();
    let r = search(&back, &test, &SearchOptions::new(3), Work::none()).unwrap();
    assert!(r.ranking[0].mean_mm < 1e-3, "{}", r.ranking[0].mean_mm);
}

// ---- command line on generated takes

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_handover"))
}

fn write_trc(take: &handover::take::Take, path: &Path) {
    handover::io::trc::write(take, path).unwrap();
}

/// `handover reconstruct --db DB --input INPUT --set SET --out OUT`.
fn reconstruct_cmd(db: &Path, input: &Path, set: &str, out: &Path) -> Command {
    let mut c = bin();
    c.arg("reconstruct")
        .arg("--db")
        .arg(db)
        .arg("--input")
        .arg(input)
        .arg("--set")
        .arg(set)
        .arg("--out")
        .arg(out);
    c
}

fn run_ok(cmd: &mut Command) -> serde_json::Value {
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

fn run_err(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
    e
}

#[test]
fn cli_build_search_reconstruct_on_generated_takes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let corpus = synth::hand_take(1500, 1, &synth::SynthOptions::default());
    let test = synth::hand_take(300, 2, &synth::SynthOptions::default());
    write_trc(&corpus, &d.join("corpus.trc"));
    write_trc(&test, &d.join("test.trc"));
    let db = d.join("db.hodb");
    let ps = |p: &Path| p.display().to_string();
    let v = run_ok(
        bin()
            .args(["build-db", "--corpus", &ps(&d.join("corpus.trc")), "--align", "A0,A1,A2", "--p", "60"])
            .args(["--out", &ps(&db), "--json"]),
    );
    assert_eq!(v["p"], 60);
    assert_eq!(crate::common::read_back_db(&db).p(), 60);
    assert_eq!(v["markers"].as_array().unwrap().len(), 20);
    assert_eq!(v["sources"][0]["sha256"].as_str().unwrap().len(), 64);

    let v = run_ok(bin().args([
        "search",
        "--db",
        &ps(&db),
        "--test",
        &ps(&d.join("test.trc")),
        "--m",
        "2",
        "--top",
        "3",
        "--json",
    ]));
    assert_eq!(v["subsets"], 190);
    assert_eq!(v["ranking"].as_array().unwrap().len(), 3);
    assert_eq!(v["frames_used"], 300);
    let r0 = v["ranking"][0]["mean_mm"].as_f64().unwrap();
    let r2 = v["ranking"][2]["mean_mm"].as_f64().unwrap();
    assert!(r0 <= r2);
    let best: Vec<String> = v["ranking"][0]["markers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();

    // low-resolution input: only the set and the alignment markers
    let mut names = vec!["A0".to_string(), "A1".into(), "A2".into()];
    names.extend(best.iter().cloned());
    let low = test.select_markers(&names).unwrap();
    write_trc(&low, &d.join("low.trc"));
    let out = d.join("out.trc");
    let v = run_ok(reconstruct_cmd(&db, &d.join("low.trc"), &best.join(","), &out).arg("--json"));
    assert_eq!(v["frames"], 300);
    assert!(v["error"].is_null(), "no ground truth in a low-resolution take");
    // the default method outputs every captured sample of the set as captured
    assert_eq!(v["method"], "lwr");
    assert_eq!(v["samples_kept"].as_u64(), Some((300 * best.len()) as u64));
    let back = handover::io::load(&out).unwrap().1;
    assert_eq!(back.n_markers(), 23);
    assert_eq!(back.n_frames(), 300);
    for name in &best {
        let (i, j) = (low.marker_index(name).unwrap(), back.marker_index(name).unwrap());
        let worst =
            (0..300).map(|f| low.get(f, i).unwrap().distance(back.get(f, j).unwrap())).fold(0.0, f32::max);
        assert!(worst < 0.01, "{name} differs from the capture by {worst} mm");
    }
    // with ground truth the error is reported
    let v =
        run_ok(reconstruct_cmd(&db, &d.join("test.trc"), &best.join(","), &d.join("out2.c3d")).arg("--json"));
    let e = v["error"]["mean_mm"].as_f64().unwrap();
    assert!(e > 0.0 && e < 3.0 * r0, "{e} vs search {r0}");

    // bad input: one clear line each
    let e = run_err(&mut reconstruct_cmd(&db, &d.join("low.trc"), "F0J3,bogus", &d.join("x.trc")));
    assert!(e.contains("bogus") && e.contains("F4J3"), "{e}");
    assert!(!d.join("x.trc").exists());
    let e =
        run_err(bin().args(["search", "--db", &ps(&db), "--test", &ps(&d.join("test.trc")), "--m", "21"]));
    assert!(e.contains("21") && e.contains("20 candidate"), "{e}");
    // a test take lacking candidates is scored on the ones it has, and says so
    let v = run_ok(bin().args([
        "search",
        "--db",
        &ps(&db),
        "--test",
        &ps(&d.join("low.trc")),
        "--m",
        "2",
        "--json",
    ]));
    let note = v["notes"][0].as_str().unwrap();
    assert!(note.starts_with("low.trc lacks F0J0") && note.contains("scored on the"), "{note}");
    assert!(v["ranking"][0]["markers"].as_array().unwrap().iter().all(|n| n != "F0J0"), "{v}");
    std::fs::write(d.join("bad.hodb"), b"HOPOSEDB\x02\0\0\0garbage").unwrap();
    let e = run_err(bin().args([
        "search",
        "--db",
        &ps(&d.join("bad.hodb")),
        "--test",
        &ps(&d.join("test.trc")),
        "--m",
        "2",
    ]));
    assert!(e.contains("corrupt") && e.contains("bad.hodb"), "{e}");
    let e = run_err(
        bin()
            .args(["build-db", "--corpus", &ps(&d.join("corpus.trc")), "--align", "A0,A1,nope", "--p", "5"])
            .args(["--out", &ps(&d.join("y.hodb"))]),
    );
    assert!(e.contains("nope"), "{e}");
    let e = run_err(
        bin()
            .args(["build-db", "--corpus", &ps(&d.join("test.trc")), "--align", "A0,A1,A2", "--p", "301"])
            .args(["--out", &ps(&d.join("y.hodb"))]),
    );
    assert!(e.contains("301") && e.contains("300"), "{e}");
}

#[test]
fn cli_scale_hand_maps_the_database_hand_onto_a_bigger_capture() {
    use handover::method::handsize::scale_hand;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ps = |p: &Path| p.display().to_string();
    write_trc(&synth::hand_take(1500, 1, &synth::SynthOptions::default()), &d.join("corpus.trc"));
    let big = scale_hand(&synth::hand_take(300, 8, &synth::SynthOptions::default()), "A0", 1.2).unwrap();
    write_trc(&big, &d.join("big.trc"));
    let db = d.join("db.hodb");
    let v = run_ok(
        bin()
            .args(["build-db", "--corpus", &ps(&d.join("corpus.trc")), "--align", "A0,A1,A2", "--p", "100"])
            .args(["--out", &ps(&db), "--json"]),
    );
    let corpus_mm = v["corpus_hand_mm"].as_f64().expect("the database records the hand size");
    assert_eq!(crate::common::read_back_db(&db).header.corpus_hand_mm, Some(corpus_mm as f32));
    assert!(corpus_mm > 10.0, "{corpus_mm}");
    let set = "F0J3,F2J3,F4J3";
    let plain = run_ok(reconstruct_cmd(&db, &d.join("big.trc"), set, &d.join("a.trc")).arg("--json"));
    let scaled = run_ok(
        reconstruct_cmd(&db, &d.join("big.trc"), set, &d.join("b.trc")).args(["--scale-hand", "--json"]),
    );
    assert_eq!(plain["hand_scale"].as_f64(), Some(1.0));
    let s = scaled["hand_scale"].as_f64().unwrap();
    assert!((s - 1.2).abs() < 0.01, "scale {s}");
    let (e0, e1) =
        (plain["error"]["mean_mm"].as_f64().unwrap(), scaled["error"]["mean_mm"].as_f64().unwrap());
    assert!(e1 < 0.7 * e0, "scaled {e1} mm vs plain {e0} mm");
    // the paper's method never scales: refused, and no output written
    let e = run_err(reconstruct_cmd(&db, &d.join("big.trc"), set, &d.join("c.trc")).args([
        "--method",
        "nn-cone",
        "--scale-hand",
    ]));
    assert!(e.contains("--scale-hand") && e.contains("nn-cone"), "{e}");
    assert!(!d.join("c.trc").exists());
    // a database without the hand size (an older file) says so
    let mut old = handover::method::posedb::PoseDb::load(&db).unwrap();
    old.header.corpus_hand_mm = None;
    let old_path = d.join("old.hodb");
    crate::common::save_db(&old, &old_path);
    let e =
        run_err(reconstruct_cmd(&old_path, &d.join("big.trc"), set, &d.join("c.trc")).arg("--scale-hand"));
    assert!(e.contains("hand's size") && e.contains("build the database again"), "{e}");
}

#[test]
fn cli_table_prints_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_trc(&synth::hand_take(1200, 3, &synth::SynthOptions::default()), &d.join("c.trc"));
    write_trc(&synth::hand_take(200, 4, &synth::SynthOptions::default()), &d.join("t.trc"));
    let ps = |p: &Path| p.display().to_string();
    let v = run_ok(
        bin().args(["table", "--corpus", &ps(&d.join("c.trc")), "--test", &ps(&d.join("t.trc"))]).args([
            "--align",
            "A0,A1,A2",
            "--p",
            "10,40",
            "--m",
            "1,3",
            "--test-frames",
            "0..150",
            "--fixed",
            "F0J3,F1J3,F2J3",
            "--json",
        ]),
    );
    let rows = v["table1"]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["cells"].as_array().unwrap().len(), 2);
    assert_eq!(v["table1"]["test_frames_used"], 150);
    let t2 = v["table2"]["rows"].as_array().unwrap();
    assert_eq!(t2.len(), 3);
    assert_eq!(t2[2]["label"], "fixed");
    // Table 2 runs on the largest database at the largest m; its best set is Table 1's cell
    assert_eq!((v["table2"]["p"].as_u64(), v["table2"]["m"].as_u64()), (Some(40), Some(3)));
    let cell = &rows[1]["cells"][1];
    assert_eq!(t2[0]["mean_mm"].as_f64(), cell["mean_mm"].as_f64(), "{t2:?} vs {cell}");
    assert!(t2[0]["mean_mm"].as_f64().unwrap() <= t2[2]["mean_mm"].as_f64().unwrap());
}

/// Writes the k-means inputs used for the scikit-learn comparison in the README, method section as raw
/// little-endian f32 files (`rows × d`) into `$HANDOVER_DUMP_DIR`: the aligned ManipNet corpus
/// (three left-hand takes) and the synthetic 30k-frame hand of the benchmark.
#[test]
#[ignore = "tool: run with HANDOVER_DUMP_DIR=... cargo test -- --ignored dump_kmeans_inputs"]
fn dump_kmeans_inputs() {
    let dir = PathBuf::from(std::env::var("HANDOVER_DUMP_DIR").expect("set HANDOVER_DUMP_DIR"));
    let write = |name: &str, rows: &[f32]| {
        let bytes: Vec<u8> = rows.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(dir.join(name), bytes).unwrap();
    };
    if let Some(paths) = TAKES[..3].iter().map(|t| manipnet(t)).collect::<Option<Vec<_>>>() {
        let mut all = Vec::new();
        for p in &paths {
            let take = handover::io::load(p).unwrap().1;
            let layout = handover::layout::detect_side(&take.markers, None).unwrap();
            let al = align_take(&take, &layout.align, &layout.candidates).unwrap();
            all.extend(al.complete_rows().1);
        }
        write("manipnet_corpus_57.f32", &all);
        if let Some(t) = manipnet(TAKES[3]) {
            let take = handover::io::load(&t).unwrap().1;
            let layout = handover::layout::detect_side(&take.markers, None).unwrap();
            let al = align_take(&take, &layout.align, &layout.candidates).unwrap();
            write("manipnet_mug1_57.f32", &al.complete_rows().1);
        }
    }
    let take = synth::hand_take(30_000, 3, &synth::SynthOptions { noise_mm: 1.0, ..Default::default() });
    let (a, c) = synth::names(&take);
    let al = align_take(&take, &a, &c).unwrap();
    write("synth_30k_60.f32", &al.complete_rows().1);
    handover::io::trc::write(&take, &dir.join("synth_30k.trc")).unwrap();
}

/// The demo's database and search give the same ranking on 1 and 2 threads (the issue asks for
/// "same input, same database, on any thread count"; the app once saw a different best set
/// under load).
#[test]
fn demo_database_and_search_do_not_depend_on_thread_count() {
    use handover::method::{align, posedb, search};
    let demo = handover::demo::generate(1);
    let layout = handover::layout::detect_side(&demo.corpus.markers, Some(handover::layout::Side::Left))
        .expect("the demo's layout");
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let al = align::align_take(&demo.corpus, &layout.align, &layout.candidates).unwrap();
            let db = posedb::PoseDb::build(
                &layout,
                &[al],
                Vec::new(),
                &posedb::BuildOptions::new(100),
                handover::work::Work::none(),
            )
            .unwrap();
            let test = search::align_like_db(&db, &demo.test).unwrap();
            let r = search::search(&db, &test, &search::SearchOptions::new(3), handover::work::Work::none())
                .unwrap();
            let top: Vec<(Vec<String>, u64)> =
                r.ranking.iter().take(20).map(|s| (s.names.clone(), s.mean_mm.to_bits())).collect();
            (db.poses_mm().to_vec(), top)
        })
    };
    let (db1, top1) = run(1);
    let (db2, top2) = run(2);
    assert!(db1 == db2, "the database differs between 1 and 2 threads");
    assert_eq!(top1, top2, "the ranking differs between 1 and 2 threads");
}

/// Writes the built-in demo's takes (seed 42) as `demo_corpus.trc` and `demo_test.trc` into
/// `$HANDOVER_DEMO_DIR`, for timing `handover table` on them (docs/benchmarks.md).
#[test]
#[ignore]
fn dump_demo_takes() {
    let dir = PathBuf::from(std::env::var("HANDOVER_DEMO_DIR").expect("HANDOVER_DEMO_DIR"));
    let demo = handover::demo::generate(42);
    handover::io::trc::write(&demo.corpus, &dir.join("demo_corpus.trc")).unwrap();
    handover::io::trc::write(&demo.test, &dir.join("demo_test.trc")).unwrap();
}
