//! The one check that keeps a command from writing over a file it read: every writer's output
//! is compared with the command's inputs by canonical path and by file identity.
//!
//! A path alone misses a hard link (two names, one file) and a symlink that does not resolve
//! the same way twice; the file's identity alone misses an output that does not exist yet. So
//! both are compared: the canonical path (for an output not yet there, its folder's canonical
//! path and its file name) and, on unix, the (device, inode) pair of files that exist.

use std::path::{Path, PathBuf};

/// An output that is one of the command's inputs. Both paths are as the caller spelled them.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("refusing to write {}: it is the input {}", crate::names::path(out), crate::names::path(input))]
pub struct OutputIsInput {
    pub out: PathBuf,
    pub input: PathBuf,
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

/// Refuses when any of `outputs` is any of `inputs` (same canonical path or same file); the
/// error names the first such pair. Call it before any work starts, so a refused command
/// computes nothing and leaves no temporary file.
pub fn refuse_inputs<O: AsRef<Path>, I: AsRef<Path>>(
    outputs: &[O],
    inputs: &[I],
) -> Result<(), OutputIsInput> {
    let ins: Vec<Identity> = inputs.iter().map(|i| Identity::of(i.as_ref())).collect();
    for out in outputs {
        let o = Identity::of(out.as_ref());
        if let Some(i) = ins.iter().position(|i| o.same(i)) {
            return Err(OutputIsInput {
                out: out.as_ref().to_path_buf(),
                input: inputs[i].as_ref().to_path_buf(),
            });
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
            let e = refuse_inputs(&[out], &[&input]).unwrap_err();
            assert_eq!(e, OutputIsInput { out: out.clone(), input: input.clone() });
            assert_eq!(
                e.to_string(),
                format!("refusing to write {}: it is the input {}", out.display(), input.display())
            );
        }
        // the input named through a link is still the input
        assert!(refuse_inputs(&[&input], &[&outs[2]]).is_err());
    }

    #[test]
    fn other_files_and_files_not_there_yet_pass() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("a.trc");
        std::fs::write(&input, "x").unwrap();
        let copy = dir.path().join("b.trc");
        std::fs::copy(&input, &copy).unwrap();
        let fresh = dir.path().join("c.trc");
        refuse_inputs(&[&copy, &fresh], &[&input]).unwrap();
        refuse_inputs::<&Path, &Path>(&[], &[&input]).unwrap();
        refuse_inputs::<&Path, &Path>(&[&input], &[]).unwrap();
        // an output not there yet is compared by its folder's canonical path and its name
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        let missing_in = sub.join("new.trc");
        assert!(refuse_inputs(&[dir.path().join("sub/../sub/new.trc")], &[&missing_in]).is_err());
        assert!(refuse_inputs(&[dir.path().join("nope/x.trc")], &[dir.path().join("nope/./x.trc")]).is_err());
    }
}
