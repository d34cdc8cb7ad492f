//! Atomic writes, the one way any output reaches disk: a temporary file beside the target, then
//! a rename, so no reader ever sees a half-written file, and no temp outlives its write.
//!
//! A temp is named `.{name}.{pid}.{n}.tmp` (`n` counts this process's writes). Every temp
//! being written is registered here: [`remove_live_temps`] (the CLI's SIGINT/SIGTERM handler)
//! removes them and stops any further write before the process exits. A process killed
//! outright (SIGKILL, a crash, a power cut) cannot do that, so each write first removes, from
//! its target folder, the temps in that pattern whose process no longer runs (unix; the temps
//! of running processes, this one's included, are never touched, nor any other file).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use super::IoError;

/// Test hook: seconds a finished temp is held before its rename, so a test can interrupt a
/// write while its temp exists (`tests/trust_temps.rs`). Unset in normal use.
pub const HOLD_TEMP_ENV: &str = "HANDOVER_TEST_HOLD_TEMP_S";

/// The temps being written, and whether [`remove_live_temps`] has closed writing.
struct Live {
    temps: Vec<PathBuf>,
    closed: bool,
}

static LIVE: Mutex<Live> = Mutex::new(Live { temps: Vec::new(), closed: false });

fn live() -> std::sync::MutexGuard<'static, Live> {
    // the list stays valid whatever a panicking writer left half done
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

/// Writes `bytes` to `path` atomically (see the module doc). Whether `path` is one of the
/// command's inputs is the caller's check ([`super::refuse_inputs`]), made before any work
/// starts.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// [`write_atomic`] for a writer that streams its output (`write` gets a buffered writer on
/// the temp file). The temp is fsynced, then renamed over `path`; on any error it is removed
/// and `path` is left as it was.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let write_err = |cause| IoError::Write { path: path.to_path_buf(), cause };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    remove_stale_temps(&dir);
    // unique per process and per call: two threads writing the same file never share a temp
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.{}.{n}.tmp", std::process::id()));
    let file = create_registered(&tmp).map_err(write_err)?;
    let result = (|| {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        hold_for_test();
        rename_registered(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
        live().temps.retain(|t| t != &tmp);
    }
    result.map_err(write_err)
}

fn interrupted() -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::Interrupted, "interrupted")
}

/// Creates the temp and registers it in one step under the lock, so [`remove_live_temps`]
/// either sees it or runs before it exists (and then it is never made).
fn create_registered(tmp: &Path) -> std::io::Result<std::fs::File> {
    let mut live = live();
    if live.closed {
        return Err(interrupted());
    }
    let file = std::fs::File::create_new(tmp)?;
    live.temps.push(tmp.to_path_buf());
    Ok(file)
}

/// Renames under the lock: after [`remove_live_temps`] no temp becomes an output.
fn rename_registered(tmp: &Path, path: &Path) -> std::io::Result<()> {
    let mut live = live();
    if live.closed {
        return Err(interrupted());
    }
    std::fs::rename(tmp, path)?;
    live.temps.retain(|t| t != tmp);
    Ok(())
}

fn hold_for_test() {
    if let Some(s) = std::env::var(HOLD_TEMP_ENV).ok().and_then(|v| v.parse::<f64>().ok())
        && s.is_finite()
        && s > 0.0
    {
        std::thread::sleep(std::time::Duration::from_secs_f64(s.min(600.0)));
    }
}

/// Removes every temp this process is writing and makes every later write fail before it
/// creates a file: for a signal handler, right before the process exits. The targets keep
/// what they held before.
pub fn remove_live_temps() {
    let mut live = live();
    live.closed = true;
    for t in live.temps.drain(..) {
        let _ = std::fs::remove_file(t);
    }
}

/// The pid in a temp name of ours, `.{name}.{pid}.{n}.tmp` (name not empty, pid and n
/// decimal); `None` for any other name.
pub fn temp_pid(file_name: &str) -> Option<u32> {
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let stem = file_name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (rest, n) = stem.rsplit_once('.')?;
    let (name, pid) = rest.rsplit_once('.')?;
    if name.is_empty() || !digits(n) || !digits(pid) {
        return None;
    }
    pid.parse().ok()
}

/// Removes the regular files in `dir` named like our temps whose process no longer runs.
/// Best effort: a folder that cannot be listed, or a file that cannot be removed, is left.
#[cfg(unix)]
fn remove_stale_temps(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let own = std::process::id();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(temp_pid) else { continue };
        if pid == own || process_runs(pid) {
            continue;
        }
        if e.file_type().is_ok_and(|t| t.is_file()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Without a portable way to ask whether a pid runs, stale temps stay.
#[cfg(not(unix))]
fn remove_stale_temps(_dir: &Path) {}

/// Whether a process `pid` exists (running or not yet reaped); one we may not signal exists.
#[cfg(unix)]
fn process_runs(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else { return false };
    if pid <= 0 {
        // 0 would ask about our process group: not a process of its own, keep its temps
        return true;
    }
    // SAFETY: signal 0 delivers nothing; it only checks that the process exists
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.trc");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        let bad = dir.path().join("missing-dir").join("a.trc");
        assert!(matches!(write_atomic(&bad, b"x"), Err(IoError::Write { .. })));
        // concurrent writers of one file: each write is whole, no temp is left
        let big: Vec<Vec<u8>> = (0..4u8).map(|i| vec![b'a' + i; 1 << 20]).collect();
        std::thread::scope(|s| {
            for b in &big {
                let p = &p;
                s.spawn(move || write_atomic(p, b).unwrap());
            }
        });
        let got = std::fs::read(&p).unwrap();
        assert!(big.contains(&got), "a torn write");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn only_our_temp_names_give_a_pid() {
        assert_eq!(temp_pid(".a.trc.123.0.tmp"), Some(123));
        assert_eq!(temp_pid(".db.hodb.4194304.17.tmp"), Some(4_194_304));
        assert_eq!(temp_pid("..1.0.tmp"), None);
        for n in [".a.123.tmp", "a.trc.1.0.tmp", ".a.1x.0.tmp", ".a.1.0.tmp.bak", ".a.1..tmp", ".a.-1.0.tmp"]
        {
            assert_eq!(temp_pid(n), None, "{n}");
        }
        assert_eq!(temp_pid(".a.99999999999.0.tmp"), None, "past u32");
    }

    #[test]
    fn a_streamed_write_that_fails_leaves_the_target_and_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.c3d");
        write_atomic(&p, b"old").unwrap();
        let e = write_atomic_with(&p, |w| {
            w.write_all(b"new, half")?;
            Err(std::io::Error::other("disk on fire"))
        })
        .unwrap_err();
        assert_eq!(e.to_string(), format!("cannot write: disk on fire: {}", p.display()));
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert!(live().temps.iter().all(|t| !t.starts_with(dir.path())));
    }
}
