//! Integration tests: trust_outputs — no command ever overwrites a file it read (whatever the
//! spelling of `--out`: the same path, relative against absolute, a hard link, a symlink), the
//! layout refuses repeated markers, and a failing standard output is a one-line error.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::common::{listing, s};
use handover::ops::corpus::{LayoutChoice, load_corpus};
use handover::ops::database::{DbOptions, build_db};
use handover::work::Work;
use sha2::Digest;

fn handover_in(dir: &Path, args: &[&str]) -> Output {
    handover_with(dir, args, Stdio::piped())
}

fn handover_with(dir: &Path, args: &[&str], stdout: Stdio) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(args)
        .current_dir(dir)
        .stdout(stdout)
        .output()
        .expect("the handover binary runs")
}

fn sha256(p: &Path) -> String {
    let bytes = std::fs::read(p).unwrap();
    sha2::Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// The demo's files in a temporary folder: a short corpus and test take (TRC), the mannequin,
/// and a small pose database built from the corpus.
struct Fixture {
    dir: tempfile::TempDir,
    corpus: PathBuf,
    test: PathBuf,
    character: PathBuf,
    db: PathBuf,
    /// Three of the database's candidate markers, comma separated.
    set: String,
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let d = handover::demo::generate(1);
    let corpus = dir.path().join("corpus.trc");
    handover::io::trc::write(&d.corpus.select_frames(0..600).unwrap(), &corpus).unwrap();
    let test = dir.path().join("test.trc");
    handover::io::trc::write(&d.test.select_frames(0..60).unwrap(), &test).unwrap();
    let character = handover::demo::write_assets(&d, dir.path()).unwrap();
    let c = load_corpus(std::slice::from_ref(&corpus), &LayoutChoice::default()).unwrap();
    let db_built = build_db(&c, &DbOptions::new(12), Work::none()).unwrap();
    let db = dir.path().join("hand.hodb");
    crate::common::save_db(&db_built, &db);
    let set = db_built.markers()[..3].join(",");
    Fixture { dir, corpus, test, character, db, set }
}

/// The spellings of an input as `--out`: the path itself, the absolute path while the inputs
/// are given relative to the working folder, a hard link and a symlink to it. Each returns
/// (inputs relative to the folder?, the `--out` argument).
fn spellings(input: &Path) -> Vec<(&'static str, bool, PathBuf)> {
    let dir = input.parent().unwrap();
    let name = input.file_name().unwrap().to_string_lossy().into_owned();
    let ext = input.extension().unwrap().to_string_lossy().into_owned();
    let hard = dir.join(format!("hard-{name}"));
    if !hard.exists() {
        std::fs::hard_link(input, &hard).unwrap();
    }
    let soft = dir.join(format!("soft-{name}"));
    if !soft.exists() {
        std::os::unix::fs::symlink(input, &soft).unwrap();
    }
    assert_eq!(soft.extension().unwrap().to_string_lossy(), ext);
    vec![
        ("same path", false, input.to_path_buf()),
        ("absolute against relative", true, dir.join(".").join(&name)),
        ("hard link", false, hard),
        ("symlink", false, soft),
    ]
}

/// Runs `args(out)` for every spelling of `input` as the output and checks the refusal: exit
/// 1, one stderr line naming the input, every file of the folder unchanged and nothing added.
fn refuses_every_spelling(f: &Fixture, input: &Path, args: impl Fn(bool, &str) -> Vec<String>) {
    for (what, relative, out) in spellings(input) {
        let before: Vec<(String, String)> = listing(f.dir.path())
            .into_iter()
            .map(|n| {
                let h = sha256(&f.dir.path().join(&n));
                (n, h)
            })
            .collect();
        let a = args(relative, s(&out));
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let o = handover_in(f.dir.path(), &a);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{what}: {a:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{what}: {stderr}");
        let name = input.file_name().unwrap().to_string_lossy();
        assert!(stderr.starts_with("error: refusing to write "), "{what}: {stderr}");
        assert!(stderr.contains("it is the input ") && stderr.contains(&*name), "{what}: {stderr}");
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
        let after: Vec<(String, String)> = listing(f.dir.path())
            .into_iter()
            .map(|n| {
                let h = sha256(&f.dir.path().join(&n));
                (n, h)
            })
            .collect();
        assert_eq!(before, after, "{what}: a file changed or was added");
    }
}

/// An input as the command line names it: relative to the working folder or absolute.
fn arg(f: &Fixture, relative: bool, p: &Path) -> String {
    if relative { p.strip_prefix(f.dir.path()).unwrap().display().to_string() } else { s(p).to_string() }
}

#[test]
fn build_db_never_writes_over_its_corpus() {
    let f = fixture();
    let other = f.dir.path().join("other.trc");
    std::fs::copy(&f.corpus, &other).unwrap();
    for input in [&f.corpus, &other] {
        refuses_every_spelling(&f, input, |rel, out| {
            let mut v: Vec<String> = vec!["build-db".into(), "--corpus".into()];
            v.extend([arg(&f, rel, &f.corpus), arg(&f, rel, &other)]);
            v.extend(["--p".into(), "5".into(), "--out".into(), out.into()]);
            v
        });
    }
}

#[test]
fn reconstruct_never_writes_over_its_input() {
    let f = fixture();
    refuses_every_spelling(&f, &f.test, |rel, out| {
        let (db, input) = (arg(&f, rel, &f.db), arg(&f, rel, &f.test));
        ["reconstruct", "--db", &db, "--input", &input, "--set", &f.set, "--out", out]
            .map(String::from)
            .to_vec()
    });
}

#[test]
fn fit_never_writes_over_its_character_or_its_markers() {
    let f = fixture();
    refuses_every_spelling(&f, &f.character, |rel, out| {
        let (m, c) = (arg(&f, rel, &f.test), arg(&f, rel, &f.character));
        ["fit", "--markers", &m, "--character", &c, "--out", out].map(String::from).to_vec()
    });
    // a .gltf output writes a .bin beside it: that .bin may not be an input either
    let markers = f.dir.path().join("take.bin");
    std::fs::copy(&f.test, &markers).unwrap();
    let h = sha256(&markers);
    let out = f.dir.path().join("take.gltf");
    let o = handover_in(
        f.dir.path(),
        &["fit", "--markers", s(&markers), "--character", s(&f.character), "--out", s(&out)],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("refusing to write ") && stderr.contains("take.bin"), "{stderr}");
    assert_eq!(sha256(&markers), h);
    assert!(!out.exists());
}

#[test]
fn handover_never_writes_over_its_character() {
    let f = fixture();
    refuses_every_spelling(&f, &f.character, |rel, out| {
        let (db, input, c) = (arg(&f, rel, &f.db), arg(&f, rel, &f.test), arg(&f, rel, &f.character));
        ["handover", "--db", &db, "--input", &input, "--set", &f.set, "--character", &c, "--out", out]
            .map(String::from)
            .to_vec()
    });
}

#[test]
fn a_fresh_output_beside_the_inputs_is_written() {
    // the refusal compares files, not folders: an output that is no input still works
    let f = fixture();
    let out = f.dir.path().join("db2.hodb");
    let o = handover_in(
        f.dir.path(),
        &["build-db", "--corpus", "corpus.trc", "--p", "5", "--out", "db2.hodb", "--json"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    crate::common::read_back_db(&out);
    let out = f.dir.path().join("rec.trc");
    let o = handover_in(
        f.dir.path(),
        &["reconstruct", "--db", s(&f.db), "--input", "test.trc", "--set", &f.set, "--out", "rec.trc"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
}

#[test]
fn repeated_markers_are_refused_when_the_layout_is_resolved() {
    let f = fixture();
    let names = handover::io::load(&f.corpus).unwrap().1.markers;
    let (a, b) = (&names[3], &names[5]);
    let out = f.dir.path().join("dup.hodb");
    let cases: [(&str, Vec<String>); 3] = [
        ("candidates", vec!["--markers".into(), format!("{a},{b},{a}")]),
        (
            "candidates with explicit alignment",
            vec![
                "--align".into(),
                format!("{},{},{}", names[0], names[1], names[2]),
                "--markers".into(),
                format!("{a},{b},{a}"),
            ],
        ),
        ("alignment", vec!["--align".into(), format!("{},{},{}", names[0], names[1], names[0])]),
    ];
    for (what, extra) in cases {
        let mut args: Vec<String> =
            ["build-db", "--corpus", s(&f.corpus), "--p", "5", "--out", s(&out)].map(String::from).to_vec();
        args.extend(extra);
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = handover_in(f.dir.path(), &argv);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{what}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{what}: {stderr}");
        let dup = if what == "alignment" { &names[0] } else { a };
        assert!(stderr.contains(&format!("{dup:?}")) && stderr.contains("twice"), "{what}: {stderr}");
        assert!(stderr.contains("corpus.trc"), "{what}: {stderr}");
        assert!(!out.exists(), "{what}");
    }
}

#[test]
fn a_full_standard_output_is_a_one_line_error() {
    let f = fixture();
    let full = || Stdio::from(std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap());
    let out = f.dir.path().join("full.hodb");
    let cases: [Vec<&str>; 5] = [
        vec!["inspect", s(&f.test)],
        vec!["inspect", "--json", s(&f.test)],
        vec!["search", "--db", s(&f.db), "--test", s(&f.test), "--m", "2"],
        vec!["search", "--db", s(&f.db), "--test", s(&f.test), "--m", "2", "--json"],
        vec!["build-db", "--corpus", s(&f.corpus), "--p", "5", "--out", s(&out)],
    ];
    for args in cases {
        let o = handover_with(f.dir.path(), &args, full());
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.starts_with("error: ") && stderr.contains("standard output"), "{args:?}: {stderr}");
    }
}
