//! The one check every command that writes makes before any work starts: no output may be one
//! of the command's inputs, nor anything but a regular file ([`refuse_outputs`]).
//!
//! An output that exists as something else (a symbolic link, a folder, a device node such as
//! `/dev/null`, a FIFO, a socket; `/dev/stdout` is a link to one) is refused, not replaced:
//! [`super::write_atomic`] renames a new file over the name, which would turn a device into a
//! file and a link into a copy while the file it points to stays as it was. A link is not
//! followed either: the user names the file it points to.
//!
//! A path alone misses a hard link (two names, one file) and a symlink that does not resolve
//! the same way twice; the file's identity alone misses an output that does not exist yet. So
//! both are compared: the canonical path (for an output not yet there, its folder's canonical
//! path and its file name) and, on unix, the (device, inode) pair of files that exist.

use std::path::{Path, PathBuf};

/// An output a command may not write. Paths are as the caller spelled them.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OutputRefused {
    /// The output is one of the command's inputs.
    #[error("refusing to write {}: it is the input {}", crate::names::path(out), crate::names::path(input))]
    Input { out: PathBuf, input: PathBuf },
    /// The output exists and is not a regular file; `kind` says what it is ([`not_a_file`]).
    #[error("refusing to write {}: it is {kind}, not a regular file", crate::names::path(path))]
    NotAFile { kind: &'static str, path: PathBuf },
    /// A `.gltf` output would write its buffer over a `.bin` that is not its own: no glTF file
    /// at the output refers to it.
    #[error(
        "refusing to write {}: its buffer would replace {}, which no glTF file there refers to",
        crate::names::path(path),
        crate::names::path(bin)
    )]
    ForeignBuffer { bin: PathBuf, path: PathBuf },
}

/// What `path` is when it exists and is not a regular file ("a symbolic link", "a character
/// device", ...); `None` for a regular file or nothing there. A link is not followed.
pub fn not_a_file(path: &Path) -> Option<&'static str> {
    let t = std::fs::symlink_metadata(path).ok()?.file_type();
    if t.is_file() {
        return None;
    }
    if t.is_symlink() {
        return Some("a symbolic link");
    }
    if t.is_dir() {
        return Some("a folder");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let unix = [
            (t.is_char_device(), "a character device"),
            (t.is_block_device(), "a block device"),
            (t.is_fifo(), "a FIFO"),
            (t.is_socket(), "a socket"),
        ];
        if let Some((_, kind)) = unix.into_iter().find(|(is, _)| *is) {
            return Some(kind);
        }
    }
    Some("a special file")
}

/// What makes two paths the same file.
struct Identity {
    /// Canonical path, or for a file not there yet its folder's canonical path and its name.
    path: Option<PathBuf>,
    /// Device and inode of an existing file (unix).
    id: Option<(u64, u64)>,
}

impl Identity {
    fn of(p: &Path) -> Identity {
        Identity { path: canonical(p), id: file_id(p) }
    }

    fn same(&self, other: &Identity) -> bool {
        (self.id.is_some() && self.id == other.id) || (self.path.is_some() && self.path == other.path)
    }
}

fn canonical(p: &Path) -> Option<PathBuf> {
    if let Ok(c) = p.canonicalize() {
        return Some(c);
    }
    // not there (yet): the folder resolves, the name is what will be created in it
    let name = p.file_name()?;
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    match dir.canonicalize() {
        Ok(d) => Some(d.join(name)),
        // a folder that does not exist: the write fails anyway; compare the spelled path
        Err(_) => std::path::absolute(p).ok(),
    }
}

#[cfg(unix)]
fn file_id(p: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    // follows symlinks: a link to an input is that input
    std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn file_id(_: &Path) -> Option<(u64, u64)> {
    None
}

/// Refuses when any of `outputs` is any of `inputs` (same canonical path or same file), or
/// exists and is not a regular file ([`not_a_file`]); the error names the first such output.
/// Call it before any work starts, so a refused command computes nothing and leaves no
/// temporary file.
pub fn refuse_outputs<O: AsRef<Path>, I: AsRef<Path>>(
    outputs: &[O],
    inputs: &[I],
) -> Result<(), OutputRefused> {
    let ins: Vec<Identity> = inputs.iter().map(|i| Identity::of(i.as_ref())).collect();
    for out in outputs {
        let o = Identity::of(out.as_ref());
        if let Some(i) = ins.iter().position(|i| o.same(i)) {
            return Err(OutputRefused::Input {
                out: out.as_ref().to_path_buf(),
                input: inputs[i].as_ref().to_path_buf(),
            });
        }
        if let Some(kind) = not_a_file(out.as_ref()) {
            return Err(OutputRefused::NotAFile { kind, path: out.as_ref().to_path_buf() });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_spelling_of_an_input_is_refused_and_names_both_paths() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("a.trc");
        std::fs::write(&input, "x").unwrap();
        let hard = dir.path().join("hard.trc");
        std::fs::hard_link(&input, &hard).unwrap();
        let mut outs = vec![input.clone(), dir.path().join(".").join("a.trc"), hard];
        #[cfg(unix)]
        {
            let soft = dir.path().join("soft.trc");
            std::os::unix::fs::symlink(&input, &soft).unwrap();
            outs.push(soft);
        }
        for out in &outs {
            let e = refuse_outputs(&[out], &[&input]).unwrap_err();
            assert_eq!(e, OutputRefused::Input { out: out.clone(), input: input.clone() });
            assert_eq!(
                e.to_string(),
                format!("refusing to write {}: it is the input {}", out.display(), input.display())
            );
        }
        // the input named through a link is still the input
        assert!(refuse_outputs(&[&input], &[&outs[2]]).is_err());
    }

    #[test]
    fn other_files_and_files_not_there_yet_pass() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("a.trc");
        std::fs::write(&input, "x").unwrap();
        let copy = dir.path().join("b.trc");
        std::fs::copy(&input, &copy).unwrap();
        let fresh = dir.path().join("c.trc");
        refuse_outputs(&[&copy, &fresh], &[&input]).unwrap();
        refuse_outputs::<&Path, &Path>(&[], &[&input]).unwrap();
        refuse_outputs::<&Path, &Path>(&[&input], &[]).unwrap();
        // an output not there yet is compared by its folder's canonical path and its name
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        let missing_in = sub.join("new.trc");
        assert!(refuse_outputs(&[dir.path().join("sub/../sub/new.trc")], &[&missing_in]).is_err());
        assert!(
            refuse_outputs(&[dir.path().join("nope/x.trc")], &[dir.path().join("nope/./x.trc")]).is_err()
        );
    }

    #[cfg(unix)]
    #[test]
    fn an_output_that_is_not_a_regular_file_is_refused_and_named() {
        // only looked at: refuse_outputs never writes
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.trc");
        std::fs::write(&file, "x").unwrap();
        let link = dir.path().join("link.trc");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        let cases = [
            (PathBuf::from("/dev/null"), "a character device"),
            (PathBuf::from("/dev/stdout"), "a symbolic link"),
            (link, "a symbolic link"),
            (dir.path().to_path_buf(), "a folder"),
        ];
        // a container may have no /dev/stdout
        for (out, kind) in cases.into_iter().filter(|(p, _)| std::fs::symlink_metadata(p).is_ok()) {
            let e = refuse_outputs::<_, &Path>(&[&out], &[]).unwrap_err();
            assert_eq!(e, OutputRefused::NotAFile { kind, path: out.clone() });
            assert_eq!(
                e.to_string(),
                format!("refusing to write {}: it is {kind}, not a regular file", out.display())
            );
        }
        refuse_outputs::<_, &Path>(&[&file, &dir.path().join("new.trc")], &[]).unwrap();
    }
}
