//! Integration tests: `handover batch` over a generated manifest of three takes, one broken —
//! exit 1 with both good GLBs and a report naming the bad take; a rerun skips the good takes
//! (their mtimes unchanged) and redoes one whose input, edits sidecar or output changed;
//! shards 1/2 and 2/2 write every output once; a bad manifest is refused before any work with
//! every problem on its line.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::SystemTime;

use handover::method::edits::{Edit, EditKind, Edits};
use handover::ops::corpus::{LayoutChoice, load_corpus};
use handover::ops::database::{DbOptions, build_db};
use handover::work::Work;
use serde_json::Value;

use crate::common::{listing, s};

/// The demo's files in a temporary folder: a pose database, the mannequin, two good takes
/// (`a`, `b`: 60 frames each) and a broken one (`c`: not a capture).
struct Fixture {
    dir: tempfile::TempDir,
    set: String,
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let d = handover::demo::generate(1);
    let corpus = dir.path().join("corpus.trc");
    handover::io::trc::write(&d.corpus.select_frames(0..600).unwrap(), &corpus).unwrap();
    let takes = dir.path().join("takes");
    std::fs::create_dir(&takes).unwrap();
    handover::io::trc::write(&d.test.select_frames(0..60).unwrap(), &takes.join("a.trc")).unwrap();
    handover::io::trc::write(&d.test.select_frames(60..120).unwrap(), &takes.join("b.trc")).unwrap();
    std::fs::write(takes.join("c.trc"), "PathFileType\tthis is no capture\n").unwrap();
    handover::demo::write_assets(&d, dir.path()).unwrap();
    let c = load_corpus(std::slice::from_ref(&corpus), &LayoutChoice::default()).unwrap();
    let db = build_db(&c, &DbOptions::new(12), Work::none()).unwrap();
    crate::common::save_db(&db, &dir.path().join("hand.hodb"));
    let set = db.markers()[..3].iter().map(|m| format!("\"{m}\"")).collect::<Vec<_>>().join(", ");
    std::fs::create_dir(dir.path().join("out")).unwrap();
    std::fs::create_dir(dir.path().join("shards")).unwrap();
    Fixture { dir, set }
}

impl Fixture {
    fn path(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }

    /// A manifest of the three takes writing into `out_dir`.
    fn manifest(&self, name: &str, out_dir: &str) -> PathBuf {
        let text = format!(
            "# a day's takes\n[defaults]\ndb = \"hand.hodb\"\nset = [{}]\ncharacter = \"{}\"\nout_dir = \"{out_dir}\"\n\n\
             [[take]]\ninput = \"takes/a.trc\"\n\n[[take]]\ninput = \"takes/b.trc\"\n\n[[take]]\ninput = \"takes/c.trc\"\n",
            self.set,
            handover::demo::CHARACTER_FILE
        );
        let p = self.path(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn batch(&self, args: &[&str]) -> Output {
        std::process::Command::new(env!("CARGO_BIN_EXE_handover"))
            .arg("batch")
            .args(args)
            .current_dir(self.dir.path())
            .output()
            .expect("the handover binary runs")
    }
}

fn json(o: &Output) -> Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
    })
}

fn mtime(p: &Path) -> SystemTime {
    std::fs::metadata(p).unwrap().modified().unwrap()
}

/// The take names of a JSON report with the status `status`.
fn named(report: &Value, status: &str) -> Vec<String> {
    report["takes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["status"] == status)
        .map(|t| t["name"].as_str().unwrap().to_string())
        .collect()
}

fn has_fingers(p: &Path) -> bool {
    handover::rig::Character::load(p)
        .unwrap_or_else(|e| panic!("{e}"))
        .animations
        .iter()
        .any(|a| a.name.as_deref() == Some("fingers"))
}

#[test]
fn a_manifest_with_a_broken_take_writes_the_good_ones_resumes_and_shards() {
    let f = fixture();
    let m = f.manifest("day.toml", "out");

    // first run: exit 1, two valid GLBs, a report that names the bad take
    let o = f.batch(&[s(&m), "--jobs", "2", "--json"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim(), "error: 1 of 3 takes failed: c");
    let r = json(&o);
    assert_eq!((named(&r, "ok"), named(&r, "failed")), (vec!["a".into(), "b".into()], vec!["c".to_string()]));
    assert_eq!(
        (r["ok"].as_u64(), r["failed"].as_u64(), r["up_to_date"].as_u64()),
        (Some(2), Some(1), Some(0))
    );
    let c = &r["takes"][2];
    assert!(c["error"].as_str().unwrap().contains("c.trc"), "{c}");
    assert!(c["frames"].is_null());
    for t in &r["takes"].as_array().unwrap()[..2] {
        assert_eq!(t["frames"], 60, "{t}");
        let residual = t["residual_mm_mean"].as_f64().unwrap();
        assert!(residual.is_finite() && residual > 0.0, "{t}");
        assert!(t["error_mm_mean"].as_f64().unwrap() > 0.0, "{t}");
        assert!(t["seconds"].as_f64().unwrap() > 0.0, "{t}");
        assert!(t["error"].is_null());
    }
    let (a, b) = (f.path("out/a.glb"), f.path("out/b.glb"));
    assert!(has_fingers(&a) && has_fingers(&b));
    assert_eq!(listing(&f.path("out")), [".handover-batch", "a.glb", "b.glb"]);
    assert_eq!(listing(&f.path("out/.handover-batch")), ["a.glb.json", "b.glb.json"]);
    let (ta, tb) = (mtime(&a), mtime(&b));
    let (bytes_a, bytes_b) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());

    // a rerun skips both good takes, their outputs untouched; the text report names each take
    let o = f.batch(&[s(&m)]);
    assert_eq!(o.status.code(), Some(1));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("[a] up to date: ") && text.contains("[b] up to date: "), "{text}");
    assert!(text.lines().any(|l| l.starts_with("[c] failed: ") && l.contains("c.trc")), "{text}");
    let row = text.lines().find(|l| l.starts_with("a ")).unwrap();
    assert!(row.contains("up to date") && row.contains("60") && row.ends_with("a.glb"), "{row}");
    assert!(text.contains("3 takes: 0 ok, 1 failed, 2 up to date"), "{text}");
    assert_eq!((mtime(&a), mtime(&b)), (ta, tb));
    assert_eq!((std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap()), (bytes_a.clone(), bytes_b));

    // an input changed: that take is redone, the other still up to date
    let d = handover::demo::generate(1);
    handover::io::trc::write(&d.test.select_frames(120..180).unwrap(), &f.path("takes/b.trc")).unwrap();
    let r = json(&f.batch(&[s(&m), "--json"]));
    assert_eq!((named(&r, "up_to_date"), named(&r, "ok")), (vec!["a".to_string()], vec!["b".to_string()]));
    assert_eq!(mtime(&a), ta);
    assert_eq!(r["takes"][0]["edits"], serde_json::json!([]));
    // an edits sidecar beside a take's input is applied, and is one of its inputs: redone
    let side = f.path("takes/a.edits.json");
    Edits { edits: vec![Edit { first: 10, last: 40, blend: 4, kind: EditKind::Hold }] }.save(&side).unwrap();
    let r = json(&f.batch(&[s(&m), "--json"]));
    assert_eq!((named(&r, "ok"), named(&r, "up_to_date")), (vec!["a".to_string()], vec!["b".to_string()]));
    assert_eq!(r["takes"][0]["edits"], serde_json::json!([s(&side)]));
    assert_ne!(std::fs::read(&a).unwrap(), bytes_a, "the edits changed the fingers");
    // an output removed is written again
    std::fs::remove_file(&b).unwrap();
    let r = json(&f.batch(&[s(&m), "--json"]));
    assert_eq!((named(&r, "ok"), named(&r, "up_to_date")), (vec!["b".to_string()], vec!["a".to_string()]));
    assert!(has_fingers(&b));
    // --force redoes an up-to-date take (the first shard: a and c)
    let r = json(&f.batch(&[s(&m), "--json", "--force", "--shard", "1/2"]));
    assert_eq!((named(&r, "ok"), named(&r, "failed")), (vec!["a".to_string()], vec!["c".to_string()]));

    // shards 1/2 and 2/2 write every output exactly once
    let m2 = f.manifest("shards.toml", "shards");
    let one = json(&f.batch(&[s(&m2), "--json", "--shard", "1/2"]));
    assert_eq!(listing(&f.path("shards")), [".handover-batch", "a.glb"]);
    let ta = mtime(&f.path("shards/a.glb"));
    let two = json(&f.batch(&[s(&m2), "--json", "--shard", "2/2"]));
    assert_eq!(listing(&f.path("shards")), [".handover-batch", "a.glb", "b.glb"]);
    assert_eq!(mtime(&f.path("shards/a.glb")), ta, "shard 2/2 does not write shard 1/2's output");
    let names = |r: &Value| {
        r["takes"].as_array().unwrap().iter().map(|t| t["index"].as_u64().unwrap()).collect::<Vec<_>>()
    };
    assert_eq!((names(&one), names(&two)), (vec![0, 2], vec![1]));
    assert_eq!((named(&one, "ok"), named(&two, "ok")), (vec!["a".to_string()], vec!["b".to_string()]));
    assert_eq!(one["shard"], serde_json::json!({"index": 1, "count": 2}));
    let e = f.batch(&[s(&m2), "--shard", "3/2"]);
    let stderr = String::from_utf8_lossy(&e.stderr);
    assert_eq!(e.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("--shard wants I/N, whole numbers with 1 <= I <= N (such as 2/8), got \"3/2\""),
        "{stderr}"
    );
    let e = f.batch(&[s(&m2), "--jobs", "0"]);
    let stderr = String::from_utf8_lossy(&e.stderr);
    assert_eq!(e.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("'--jobs <JOBS>': wants at least 1"), "{stderr}");
}

#[test]
fn a_bad_manifest_is_refused_before_any_work_with_every_problem_on_its_line() {
    let f = fixture();
    let text = format!(
        "[defaults]\ndb = \"hand.hodb\"\nset = [{}]\ncharacter = \"{}\"\ncolour = \"blue\"\nout_dir = \"out\"\n\
         [[take]]\ninput = \"takes/a.trc\"\n\
         [[take]]\ninput = \"takes/missing.trc\"\n\
         [[take]]\ninput = \"takes/b.trc\"\nout = \"out/a.glb\"\n",
        f.set,
        handover::demo::CHARACTER_FILE
    );
    let m = f.path("bad.toml");
    std::fs::write(&m, text).unwrap();
    let o = f.batch(&[s(&m)]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    let missing = f.path("takes/missing.trc");
    let expected = format!(
        "error: 3 problems in the batch manifest: \
         line 5: unknown key `colour` in [defaults] (known: db, set, left, right, character, mapping, method, out_dir, merge_into, animation, time_offset, units); \
         line 10: the input {} does not exist; \
         line 13: take 3 (b) writes {}, as take 1 (a, line 7) does: {}",
        missing.display(),
        f.path("out/a.glb").display(),
        m.display()
    );
    assert_eq!(stderr.trim(), expected);
    assert!(o.stdout.is_empty());
    assert!(listing(&f.path("out")).is_empty(), "no take ran");
}
