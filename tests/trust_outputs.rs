//! Integration tests: trust_outputs — no command ever overwrites a file it read (whatever the
//! spelling of `--out`: the same path, relative against absolute, a hard link, a symlink), the
//! layout refuses repeated markers, and a failing standard output is a one-line error.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::common::{ended_pid, listing, s};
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

/// What a folder entry is, read without following a link or opening a FIFO: its kind, the
/// content's digest, the link's target or the device number, its mode and its owner.
fn entry(p: &Path) -> String {
    use std::os::unix::fs::{FileTypeExt, MetadataExt};
    let m = std::fs::symlink_metadata(p).unwrap();
    let t = m.file_type();
    let what = if t.is_symlink() {
        format!("link to {}", std::fs::read_link(p).unwrap().display())
    } else if t.is_file() {
        format!("file {}", sha256(p))
    } else if t.is_char_device() {
        format!("character device {}", m.rdev())
    } else if t.is_fifo() {
        "FIFO".into()
    } else {
        format!("{t:?}")
    };
    format!("{what}, mode {:o}, owner {}:{}", m.mode() & 0o7777, m.uid(), m.gid())
}

fn snapshot(dir: &Path) -> std::collections::BTreeMap<String, String> {
    listing(dir).into_iter().map(|n| (n.clone(), entry(&dir.join(&n)))).collect()
}

fn mode_and_owner(p: &Path) -> (u32, u32, u32) {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::metadata(p).unwrap();
    (m.mode() & 0o7777, m.uid(), m.gid())
}

#[test]
fn every_writing_command_changes_only_its_output_and_keeps_its_mode() {
    let f = fixture();
    let d = f.dir.path();
    // SAFETY: geteuid only reads the process's effective user id
    let root = unsafe { libc::geteuid() } == 0;
    let dead = ended_pid();
    // other programs' temps, whatever their pid: never ours to remove
    for n in [
        format!(".thesis.docx.{dead}.0.tmp"),
        format!(".x.{dead}.0.tmp"),
        format!(".corpus.trc.{dead}.3.tmp"),
    ] {
        std::fs::write(d.join(n), b"someone else's").unwrap();
    }
    std::fs::write(d.join("X.bin"), b"someone's buffer, no X.gltf refers to it").unwrap();
    let (db, test, ch) = (s(&f.db), s(&f.test), s(&f.character));
    let cases: [(&str, &str, Vec<&str>); 6] = [
        ("db", "hodb", vec!["build-db", "--corpus", s(&f.corpus), "--p", "5"]),
        ("rec", "trc", vec!["reconstruct", "--db", db, "--input", test, "--set", &f.set]),
        ("rec", "c3d", vec!["reconstruct", "--db", db, "--input", test, "--set", &f.set]),
        ("fit", "glb", vec!["fit", "--markers", test, "--character", ch]),
        ("fit", "gltf", vec!["fit", "--markers", test, "--character", ch]),
        ("one", "glb", vec!["handover", "--db", db, "--input", test, "--set", &f.set, "--character", ch]),
    ];
    // a writer of the same output in another PID namespace: its pid does not run here, its lock
    // is held (by this test)
    let mut live_writers = Vec::new();
    let mut refused: Vec<(usize, String, &str)> = Vec::new();
    for (i, (cmd, ext, _)) in cases.iter().enumerate() {
        let name = |what: &str| format!("{what}-{cmd}.{ext}");
        let out = d.join(name("out"));
        std::fs::write(&out, b"old").unwrap();
        std::fs::set_permissions(&out, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
        if root {
            std::os::unix::fs::chown(&out, Some(1234), Some(1234)).unwrap();
        }
        let temp = std::fs::File::create(d.join(format!(".{}.{dead}.0.tmp", name("out")))).unwrap();
        temp.try_lock().unwrap();
        live_writers.push(temp);
        std::fs::write(d.join(name("target")), b"the link's target").unwrap();
        std::os::unix::fs::symlink(name("target"), d.join(name("link"))).unwrap();
        refused.push((i, name("link"), "a symbolic link"));
        // as /dev/stdout is: a link to a pipe here
        std::os::unix::fs::symlink("/proc/self/fd/1", d.join(name("stdout"))).unwrap();
        refused.push((i, name("stdout"), "a symbolic link"));
        let c = |p: &Path| std::ffi::CString::new(s(p)).unwrap();
        // SAFETY: mkfifo and mknod read a NUL-terminated path that lives across the call
        assert_eq!(unsafe { libc::mkfifo(c(&d.join(name("fifo"))).as_ptr(), 0o644) }, 0);
        refused.push((i, name("fifo"), "a FIFO"));
        let dev = c(&d.join(name("dev")));
        // SAFETY: as above; the node is made like /dev/null (character device 1, 3)
        if root && unsafe { libc::mknod(dev.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) } == 0 {
            refused.push((i, name("dev"), "a character device"));
        } else if i == 0 {
            eprintln!("not root (or no mknod here): the device-node outputs are not tried");
        }
    }
    let seeded = snapshot(d);
    let run = |i: usize, out: &str| {
        let mut a = cases[i].2.clone();
        a.extend(["--out", out]);
        (a.join(" "), handover_in(d, &a))
    };
    for (i, out, kind) in &refused {
        let (a, o) = run(*i, out);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{a}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{a}: {stderr}");
        let want = format!("error: refusing to write {out}: it is {kind}, not a regular file");
        assert_eq!(stderr.trim(), want, "{a}");
        assert_eq!(snapshot(d), seeded, "{a}: a file changed");
    }
    for i in [4, 5] {
        let (a, o) = run(i, "X.gltf");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{a}: {stderr}");
        assert_eq!(
            stderr.trim(),
            "error: refusing to write X.gltf: its buffer would replace X.bin, which no glTF file there refers to",
            "{a}"
        );
        assert_eq!(snapshot(d), seeded, "{a}: a file changed");
    }
    let mut expected = seeded.clone();
    let mut written = Vec::new();
    for (i, (cmd, ext, _)) in cases.iter().enumerate() {
        let out = format!("out-{cmd}.{ext}");
        written.extend([out.clone(), format!("out-{cmd}.bin")]);
        let owner = mode_and_owner(&d.join(&out));
        // twice: a .gltf's own .bin is its to replace
        for round in 0..2 {
            let (a, o) = run(i, &out);
            assert!(o.status.success(), "{a}: {}", String::from_utf8_lossy(&o.stderr));
            assert_ne!(std::fs::read(d.join(&out)).unwrap(), b"old", "{a}");
            assert_eq!(mode_and_owner(&d.join(&out)), owner, "{a}: the output keeps its mode and owner");
            let mut now = snapshot(d);
            for n in &written {
                now.remove(n);
                expected.remove(n);
            }
            assert_eq!(now, expected, "{a} (round {round}): only the output changed");
        }
    }
    drop(live_writers);
}

#[test]
fn an_output_name_of_up_to_255_bytes_is_written() {
    let f = fixture();
    let before = listing(f.dir.path());
    for (len, ext) in [(241, "trc"), (255, "c3d")] {
        let out = format!("{}.{ext}", "n".repeat(len - 4));
        assert_eq!(out.len(), len);
        let o = handover_in(
            f.dir.path(),
            &["reconstruct", "--db", s(&f.db), "--input", s(&f.test), "--set", &f.set, "--out", &out],
        );
        assert!(o.status.success(), "{len} bytes: {}", String::from_utf8_lossy(&o.stderr));
        handover::io::load(&f.dir.path().join(&out)).unwrap();
    }
    let out = format!("{}.hodb", "d".repeat(250));
    let o = handover_in(f.dir.path(), &["build-db", "--corpus", s(&f.corpus), "--p", "5", "--out", &out]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    crate::common::read_back_db(&f.dir.path().join(&out));
    let added: Vec<String> = listing(f.dir.path()).into_iter().filter(|n| !before.contains(n)).collect();
    assert_eq!(added.len(), 3, "the outputs and no temp: {added:?}");
    assert!(added.iter().all(|n| !n.ends_with(".tmp")), "{added:?}");
}

/// A stand-in for the Khronos validator (`HANDOVER_GLTF_VALIDATOR`): it reports `FAKE_ERRORS`
/// errors in a file that is whole (a GLB, or a .gltf whose buffer file is there), and a
/// `NOT_WHOLE` error in any other.
fn fake_validator(dir: &Path) -> PathBuf {
    let v = dir.join("validator");
    std::fs::create_dir_all(v.join("node_modules/gltf-validator")).unwrap();
    let script = v.join("validate.mjs");
    std::fs::write(
        &script,
        r#"import { readFileSync, existsSync } from "node:fs";
import path from "node:path";
const file = process.argv[2];
const data = readFileSync(file);
let whole = data.subarray(0, 4).toString() === "glTF";
if (!whole) {
  const uri = JSON.parse(data.toString()).buffers[0].uri;
  whole = existsSync(path.join(path.dirname(file), uri));
}
const errors = whole ? Number(process.env.FAKE_ERRORS) : 1;
const code = whole ? "FAKE_ERROR" : "NOT_WHOLE";
const messages = errors ? [{ code, severity: 0, pointer: "/animations/0", message: "made up" }] : [];
console.log(JSON.stringify({ files: [{ file, errors, warnings: 0, infos: 0, hints: 0, messages }] }));
process.exit(errors ? 1 : 0);
"#,
    )
    .unwrap();
    script
}

#[test]
fn a_file_the_validator_finds_errors_in_never_replaces_the_output() {
    if Command::new("node").arg("--version").output().is_err() {
        eprintln!("skipping: node is not installed");
        return;
    }
    let f = fixture();
    let d = f.dir.path();
    let script = fake_validator(d);
    // the refused file differs from the old one: its animation has another name
    let fit = |out: &str, errors: &str| {
        let name = if errors == "0" { "fingers" } else { "refused" };
        Command::new(env!("CARGO_BIN_EXE_handover"))
            .args(["fit", "--markers", s(&f.test), "--character", s(&f.character), "--out", out, "--json"])
            .args(["--name", name])
            .current_dir(d)
            .env("HANDOVER_GLTF_VALIDATOR", &script)
            .env("FAKE_ERRORS", errors)
            .output()
            .unwrap()
    };
    for out in ["a.glb", "b.gltf"] {
        let o = fit(out, "0");
        assert!(o.status.success(), "{out}: {}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["validator"]["file"], out, "the report names the output, not its temp");
        let before = snapshot(d);
        let o = fit(out, "2");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{out}: {stderr}");
        assert_eq!(
            stderr.trim(),
            format!(
                "error: the glTF-Validator found 2 errors (first: FAKE_ERROR at /animations/0: made up) in the export, so it was not written: {out}"
            )
        );
        assert_eq!(snapshot(d), before, "{out}: the old output (and its .bin) unchanged, no temp left");
    }
}
