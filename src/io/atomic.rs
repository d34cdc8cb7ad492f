//! Atomic writes, the one way any output reaches disk: a temporary file beside the target, then
//! a rename, so no reader ever sees a half-written file, and no temp outlives its write.
//!
//! * Only a regular file is replaced. An output that exists as anything else (a symbolic link,
//!   a folder, a device node, a FIFO, a socket) is refused ([`super::outputs::not_a_file`]; the
//!   commands refuse it up front with [`super::refuse_outputs`]).
//! * The temp takes the replaced file's permissions (and its owner, where the process may set
//!   it) when it is created, before any byte is written: the output keeps its mode and owner,
//!   and its new content is never readable by more users than the old.
//! * A temp is named `.{stem}.{pid}.{n}.tmp` (`n` counts this process's writes). The stem is
//!   the output's file name, or for a name too long to leave room for the rest within the
//!   255 bytes a file name may have, its first bytes, `~` and 16 hex digits of its SHA-256
//!   ([`temp_stem`]).
//! * The writer holds an exclusive lock (`flock`) on its temp from its creation to its rename.
//!   Every temp being written is registered here: [`remove_live_temps`] (the CLI's
//!   SIGINT/SIGTERM handler) removes them and stops any further write before the process
//!   exits. A process killed outright (SIGKILL, a crash, a power cut) cannot do that, but its
//!   lock ends with it: so each write first removes, from its target folder, the temps of the
//!   same output (its stem, then a decimal pid and count) whose lock it can take (unix). A live
//!   writer keeps its lock, whatever its PID namespace or machine, where the filesystem has
//!   locks; on one without, no lock can be taken and no temp is removed. The temps of other
//!   names and every other file are never touched.
//! * [`stage`] writes the temp and hands it back unrenamed, so a caller can check the written
//!   file (the glTF validator) before [`Staged::commit`] puts it in place; a [`Staged`] dropped
//!   uncommitted removes its temp and leaves the target as it was.

use std::ffi::{OsStr, OsString};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use super::IoError;

/// Test hook: seconds a finished temp is held before its rename, so a test can interrupt a
/// write while its temp exists (`tests/trust_temps.rs`). Unset in normal use.
pub const HOLD_TEMP_ENV: &str = "HANDOVER_TEST_HOLD_TEMP_S";

/// The longest file name (bytes) most filesystems take (`NAME_MAX`).
pub const NAME_MAX: usize = 255;

/// The longest stem that leaves room in [`NAME_MAX`] for the rest of a temp's name: the `.`
/// before it and `.{pid}.{n}.tmp` after it (a u32 pid, a u64 count).
pub const MAX_STEM: usize = NAME_MAX - (1 + 1 + 10 + 1 + 20 + 4);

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
/// command's inputs is the caller's check ([`super::refuse_outputs`]), made before any work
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
    stage(path, write)?.commit()
}

/// A finished temp of `target`, locked and fsynced, not yet renamed ([`stage`]).
#[derive(Debug)]
pub struct Staged {
    temp: PathBuf,
    target: PathBuf,
    /// Holds the lock that tells a sweep the temp is being written.
    _file: File,
    committed: bool,
}

impl Staged {
    /// The temp file, to check before [`Staged::commit`].
    pub fn temp(&self) -> &Path {
        &self.temp
    }

    /// Renames the temp over the target.
    pub fn commit(mut self) -> Result<(), IoError> {
        rename_registered(&self.temp, &self.target)
            .map_err(|cause| IoError::Write { path: self.target.clone(), cause })?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.temp);
            live().temps.retain(|t| t != &self.temp);
        }
    }
}

/// Writes the temp of `path` (see the module doc) and returns it unrenamed: [`Staged::commit`]
/// puts it in place, dropping it removes it. Refuses a `path` that exists and is not a regular
/// file.
pub fn stage(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<Staged, IoError> {
    let write_err = |cause| IoError::Write { path: path.to_path_buf(), cause };
    if let Some(kind) = super::outputs::not_a_file(path) {
        return Err(write_err(std::io::Error::other(format!("it is {kind}, not a regular file"))));
    }
    let old = std::fs::metadata(path).ok();
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let stem = temp_stem(path.file_name().unwrap_or(OsStr::new("out")));
    remove_stale_temps(&dir, &stem);
    let (temp, file) = create_registered(&dir, &stem, old.as_ref()).map_err(write_err)?;
    let staged = Staged { temp, target: path.to_path_buf(), _file: file, committed: false };
    (|| {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, &staged._file);
        write(&mut w)?;
        w.into_inner().map_err(|e| e.into_error())?;
        staged._file.sync_all()
    })()
    .map_err(write_err)?;
    hold_for_test();
    Ok(staged)
}

/// The stem of the temps of an output named `name`: the name itself, or for one longer than
/// [`MAX_STEM`] bytes its first bytes (whole characters), `~` and the first 16 hex digits of
/// the SHA-256 of the whole name, [`MAX_STEM`] bytes at most.
pub fn temp_stem(name: &OsStr) -> OsString {
    use sha2::Digest;
    let bytes = name.as_encoded_bytes();
    if bytes.len() <= MAX_STEM {
        return name.to_owned();
    }
    let hex: String = sha2::Sha256::digest(bytes)[..8].iter().map(|b| format!("{b:02x}")).collect();
    let lossy = name.to_string_lossy();
    let mut keep = (MAX_STEM - 1 - hex.len()).min(lossy.len());
    while !lossy.is_char_boundary(keep) {
        keep -= 1;
    }
    OsString::from(format!("{}~{hex}", &lossy[..keep]))
}

/// Whether `file_name` is a temp of the outputs whose stem is `stem`: `.{stem}.{pid}.{n}.tmp`
/// with a decimal pid and count.
pub fn is_temp_of(stem: &OsStr, file_name: &OsStr) -> bool {
    let digits = |s: &[u8]| !s.is_empty() && s.iter().all(u8::is_ascii_digit);
    let rest = file_name
        .as_encoded_bytes()
        .strip_prefix(b".")
        .and_then(|r| r.strip_prefix(stem.as_encoded_bytes()))
        .and_then(|r| r.strip_prefix(b"."))
        .and_then(|r| r.strip_suffix(b".tmp"));
    let Some(rest) = rest else { return false };
    let mut parts = rest.split(|b| *b == b'.');
    matches!((parts.next(), parts.next(), parts.next()), (Some(pid), Some(n), None) if digits(pid) && digits(n))
}

fn interrupted() -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::Interrupted, "interrupted")
}

/// Creates a temp of `stem` in `dir`, locks it and registers it, under the registry's lock so
/// [`remove_live_temps`] either sees it or runs before it exists (and then it is never made).
/// A name already taken (a writer of another PID namespace with the same pid and count), or
/// one a sweep took the lock of between its creation and ours, is passed over for the next.
fn create_registered(
    dir: &Path,
    stem: &OsStr,
    old: Option<&std::fs::Metadata>,
) -> std::io::Result<(PathBuf, File)> {
    // unique per process and per call: two threads writing the same file never share a temp
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let mut live = live();
    let mut tries = 0;
    loop {
        if live.closed {
            return Err(interrupted());
        }
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let mut name = OsString::from(".");
        name.push(stem);
        name.push(format!(".{}.{n}.tmp", std::process::id()));
        let temp = dir.join(name);
        tries += 1;
        let file = match create_new(&temp, old) {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && tries < 100 => continue,
            r => r?,
        };
        match file.try_lock() {
            // where the filesystem has no locks, no sweep can take one either
            Ok(()) | Err(std::fs::TryLockError::Error(_)) => {}
            // a sweep holds it and removes it
            Err(std::fs::TryLockError::WouldBlock) => continue,
        }
        if !same_file(&file, &temp) {
            // a sweep removed it before the lock was ours
            continue;
        }
        if let Some(m) = old {
            keep_owner_and_mode(&file, m)?;
        }
        live.temps.push(temp.clone());
        return Ok((temp, file));
    }
}

/// Creates `temp`; where it replaces `old`, readable by its owner only until
/// [`keep_owner_and_mode`] gives it the old file's mode.
fn create_new(temp: &Path, old: Option<&std::fs::Metadata>) -> std::io::Result<File> {
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    if old.is_some() {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(0o600);
    }
    #[cfg(not(unix))]
    let _ = old;
    o.open(temp)
}

/// Gives `file` the owner (where the process may: root, or a group it is in) and the mode of
/// `old`. The set-user and set-group bits are kept only with the owner.
#[cfg(unix)]
fn keep_owner_and_mode(file: &File, old: &std::fs::Metadata) -> std::io::Result<()> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt, fchown};
    let owned = fchown(file, Some(old.uid()), Some(old.gid())).is_ok()
        || (fchown(file, None, Some(old.gid())).is_ok() && old.uid() == file.metadata()?.uid());
    let mode = if owned { old.mode() & 0o7777 } else { old.mode() & 0o1777 };
    file.set_permissions(std::fs::Permissions::from_mode(mode))
}

#[cfg(not(unix))]
fn keep_owner_and_mode(file: &File, old: &std::fs::Metadata) -> std::io::Result<()> {
    file.set_permissions(old.permissions())
}

/// Whether the open `file` is the one named `path` now (not removed nor replaced).
#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::symlink_metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_: &File, path: &Path) -> bool {
    path.exists()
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

/// Removes the regular files in `dir` that are temps of `stem` ([`is_temp_of`]) and whose
/// lock can be taken: their writer has ended. This process's own temps are passed over by
/// name too (a filesystem whose locks are per process would grant them). Best effort: a
/// folder that cannot be listed, or a file that cannot be opened or removed, is left.
#[cfg(unix)]
fn remove_stale_temps(dir: &Path, stem: &OsStr) {
    use std::os::unix::fs::OpenOptionsExt;
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let name = e.file_name();
        if !is_temp_of(stem, &name) || !e.file_type().is_ok_and(|t| t.is_file()) {
            continue;
        }
        if live().temps.iter().any(|t| t.file_name() == Some(&name)) {
            continue;
        }
        let path = e.path();
        let Ok(f) = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
            .open(&path)
        else {
            continue;
        };
        // the lock is held until `f` closes: no writer can take this temp over meanwhile
        if f.try_lock().is_ok() && same_file(&f, &path) {
            let _ = std::fs::remove_file(&path);
        }
    }
}

/// Without a check that the file removed is the one locked, stale temps stay.
#[cfg(not(unix))]
fn remove_stale_temps(_dir: &Path, _stem: &OsStr) {}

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
    fn only_our_temp_names_of_that_output_are_its_temps() {
        let stem = OsStr::new("a.trc");
        for n in [".a.trc.123.0.tmp", ".a.trc.4194304.17.tmp"] {
            assert!(is_temp_of(stem, OsStr::new(n)), "{n}");
        }
        for n in [
            ".b.trc.123.0.tmp",
            ".xa.trc.1.0.tmp",
            ".a.trc.123.tmp",
            "a.trc.1.0.tmp",
            ".a.trc.1x.0.tmp",
            ".a.trc.1.0.tmp.bak",
            ".a.trc.1..tmp",
            ".a.trc.-1.0.tmp",
            ".a.trc.1.2.3.tmp",
            ".a.trc..1.0.tmp",
        ] {
            assert!(!is_temp_of(stem, OsStr::new(n)), "{n}");
        }
    }

    #[test]
    fn a_long_name_gets_a_short_stem_of_its_own() {
        let short = OsStr::new("a.trc");
        assert_eq!(temp_stem(short), short);
        let at_limit = "a".repeat(MAX_STEM);
        assert_eq!(temp_stem(OsStr::new(&at_limit)), OsStr::new(&at_limit));
        let long = |c: char| format!("{}{c}.trc", "é".repeat(120));
        let (x, y) = (temp_stem(OsStr::new(&long('x'))), temp_stem(OsStr::new(&long('y'))));
        assert_ne!(x, y, "names that differ only past the cut differ in their hash");
        let x = x.to_str().unwrap();
        assert!(x.len() <= MAX_STEM && x.starts_with("éé") && x.contains('~'), "{x}");
        // the longest temp name of a 255-byte output name fits in a file name
        let worst = format!(".{x}.{}.{}.tmp", u32::MAX, u64::MAX);
        assert!(worst.len() <= NAME_MAX, "{}", worst.len());
    }

    #[cfg(unix)]
    #[test]
    fn a_replaced_file_keeps_its_mode_and_a_dropped_stage_leaves_it() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("secret.trc");
        std::fs::write(&p, b"old").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o640)).unwrap();
        let staged = stage(&p, |w| w.write_all(b"new")).unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o7777;
        assert_eq!(mode(staged.temp()), 0o640);
        assert_eq!(std::fs::read(staged.temp()).unwrap(), b"new");
        drop(staged);
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&p, b"new").unwrap();
        assert_eq!((std::fs::read(&p).unwrap(), mode(&p)), (b"new".to_vec(), 0o640));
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
