//! Integration tests: no temporary file outlives its write (issue 11 item 9). An interrupted
//! command removes the temp it was writing and leaves the old output as it was; the next write
//! of an output removes that output's temps whose writer has ended (its lock is free), and
//! only those: never another name's temp, nor one a live writer holds (issue 22 items 2, 16).
//!
//! The interrupted write is made to wait with `HANDOVER_TEST_HOLD_TEMP_S` (the seconds
//! `io::write_atomic` holds a finished temp before renaming it), so the signal lands mid-write
//! on any machine without racing the write.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{ended_pid, listing, read_back_db, s};

/// A corpus (TRC) in `dir` and the `build-db` arguments that cluster it into `out`.
fn build_args(dir: &Path, out: &Path, p: usize) -> Vec<String> {
    let corpus = dir.join("corpus.trc");
    if !corpus.exists() {
        let take = handover::demo::generate(2).corpus.select_frames(0..600).unwrap();
        handover::io::trc::write(&take, &corpus).unwrap();
    }
    ["build-db", "--corpus", s(&corpus), "--p", &p.to_string(), "--out", s(out)].map(String::from).to_vec()
}

#[test]
fn an_interrupted_write_removes_its_temp_and_keeps_the_old_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("db.hodb");
    let st =
        Command::new(env!("CARGO_BIN_EXE_handover")).args(build_args(dir.path(), &out, 8)).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let before = std::fs::read(&out).unwrap();
    let files_before = listing(dir.path());

    for signal in [libc::SIGINT, libc::SIGTERM] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_handover"))
            .args(build_args(dir.path(), &out, 9))
            .env("HANDOVER_TEST_HOLD_TEMP_S", "60")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // wait for the temp of db.hodb to be written (a bound only against a hang)
        let t0 = Instant::now();
        let temp = loop {
            if let Some(t) =
                listing(dir.path()).into_iter().find(|n| n.starts_with(".db.hodb.") && n.ends_with(".tmp"))
            {
                break t;
            }
            if let Some(st) = child.try_wait().unwrap() {
                panic!("build-db ended ({st}) before its temp file was seen");
            }
            if t0.elapsed() > Duration::from_secs(120) {
                let _ = child.kill();
                panic!("no temp file appeared");
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        assert_eq!(temp, format!(".db.hodb.{}.0.tmp", child.id()));
        // SAFETY: sends a signal to our own child, which has not been reaped yet
        assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, signal) }, 0);
        let st = child.wait().unwrap();
        assert_eq!(st.code(), Some(130), "signal {signal}: exit status {st}");
        assert_eq!(listing(dir.path()), files_before, "signal {signal}: no temp left");
        assert_eq!(std::fs::read(&out).unwrap(), before, "signal {signal}: the old output is unchanged");
        read_back_db(&out);
    }
}

#[test]
fn a_write_removes_only_the_unlocked_temps_of_its_own_output() {
    use std::ffi::OsStr;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dead = ended_pid();
    let long = format!("{}.trc", "l".repeat(246));
    let long_stem = handover::io::atomic::temp_stem(OsStr::new(&long)).into_string().unwrap();
    // temps of out.trc and of the long name whose writer ended: its lock ended with it
    let stale = [
        format!(".out.trc.{dead}.0.tmp"),
        format!(".out.trc.{}.17.tmp", std::process::id()),
        format!(".{long_stem}.{dead}.0.tmp"),
    ];
    // a writer of out.trc in another PID namespace: its pid does not run here, it holds its lock
    let locked = format!(".out.trc.{dead}.1.tmp");
    let kept = [
        locked.clone(),
        // other names' temps, whoever wrote them
        format!(".thesis.docx.{dead}.0.tmp"),
        format!(".x.{dead}.0.tmp"),
        format!(".{long}.{dead}.0.tmp")[..255].to_string(),
        // not the pattern
        format!(".out.trc.{dead}.tmp"),
        format!("out.trc.{dead}.0.tmp"),
        format!(".out.trc.{dead}.0.tmp.bak"),
        format!(".out.trc.{dead}x.0.tmp"),
        "notes.txt".to_string(),
    ];
    for n in stale.iter().chain(&kept) {
        std::fs::write(d.join(n), b"temp").unwrap();
    }
    let lock = std::fs::File::open(d.join(&locked)).unwrap();
    lock.try_lock().unwrap();
    // a folder in the pattern is not a temp file
    let folder = format!(".out.trc.{dead}.2.tmp");
    std::fs::create_dir(d.join(&folder)).unwrap();

    handover::io::write_atomic(&d.join("out.trc"), b"written").unwrap();
    handover::io::write_atomic(&d.join(&long), b"long").unwrap();

    let mut want: Vec<String> =
        kept.iter().cloned().chain([folder, "out.trc".into(), long.clone()]).collect();
    want.sort();
    assert_eq!(listing(d), want);
    assert_eq!(std::fs::read(d.join("out.trc")).unwrap(), b"written");
    assert_eq!(std::fs::read(d.join(&locked)).unwrap(), b"temp", "a live writer's temp is untouched");
    // its writer gone, its temp goes at the next write of that output
    drop(lock);
    handover::io::write_atomic(&d.join("out.trc"), b"again").unwrap();
    assert!(!d.join(&locked).exists());
    // a command's write sweeps the same way (the .hodb writer)
    let stale_db = format!(".db.hodb.{dead}.0.tmp");
    std::fs::write(d.join(&stale_db), b"temp").unwrap();
    let out: PathBuf = d.join("db.hodb");
    let st = Command::new(env!("CARGO_BIN_EXE_handover")).args(build_args(d, &out, 5)).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    read_back_db(&out);
    assert!(!d.join(&stale_db).exists());
    assert!(d.join(&kept[1]).exists() && d.join(&kept[2]).exists());
}
