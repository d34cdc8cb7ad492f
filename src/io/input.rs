//! The one way every input file is opened: captures, `--db`, `--character` (and the buffers and
//! images it refers to), `--edits`, `--mapping` and a batch manifest.
//!
//! [`Input::open`] opens without blocking and refuses anything but a regular file up front (a
//! named pipe would block the open itself until a writer comes, and `/dev/zero` never ends), then
//! checks the file's size against its kind's byte limit ([`InputKind`]) before a byte is read.
//! A caller checks the format's signature on [`Input::head`] before [`Input::read_all`] reads the
//! rest, so a 2 GB file of the wrong kind costs one small read. Pipes are refused rather than
//! sniffed: every reader here needs the file's length first (the C3D reader seeks, the others
//! size their buffers), and a refusal in one line beats a hang.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// What an input is read as, and the most bytes such a file may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputKind {
    /// Named in the size error: "above the 1 GiB limit for {what}".
    pub what: &'static str,
    pub max_bytes: u64,
}

const MIB: u64 = 1 << 20;
const GIB: u64 = 1 << 30;

/// A capture file (every format). A text capture is parsed whole (its text, then about 13 bytes
/// a sample), so 1 GiB takes a few GB at the peak; real takes are megabytes.
pub const CAPTURE: InputKind = InputKind { what: "a capture", max_bytes: GIB };
/// A pose database (`.hodb`, read whole): 12 bytes a marker of a pose, so 1 GiB holds 4 M poses
/// of 20 markers, ten times the largest corpus in use.
pub const DATABASE: InputKind = InputKind { what: "a pose database", max_bytes: GIB };
/// A character (`.glb`/`.gltf`, read whole, the JSON parsed into a tree).
pub const CHARACTER: InputKind = InputKind { what: "a character", max_bytes: 512 * MIB };
/// A file a character's buffer or image URI names (read whole, packed into the export).
pub const CHARACTER_PART: InputKind =
    InputKind { what: "a character's buffer or image", max_bytes: 512 * MIB };
/// An edits sidecar: JSON parsed twice (a tree, then the edits), about 20 bytes of memory a byte
/// of text; a sidecar the app writes holds a few hundred bytes an edit, so 4 MiB is over ten
/// thousand edits.
pub const EDITS: InputKind = InputKind { what: "an edits sidecar", max_bytes: 4 * MIB };
/// A `--mapping` file: a few dozen bone names.
pub const MAPPING: InputKind = InputKind { what: "a mapping file", max_bytes: MIB };
/// A `handover batch` manifest (TOML, parsed into a tree with spans): about 100 bytes a take,
/// so 16 MiB is over a hundred thousand takes.
pub const MANIFEST: InputKind = InputKind { what: "a batch manifest", max_bytes: 16 * MIB };

/// Why an input cannot be read. The path comes last. The system's error is kept as its
/// message, so that the domain errors that wrap this one stay `Clone` and `PartialEq`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InputError {
    #[error("cannot read: {cause}: {}", crate::names::path(path))]
    Read { cause: String, path: PathBuf },
    #[error("cannot read {}, not a regular file: {}", kind, crate::names::path(path))]
    NotAFile { kind: &'static str, path: PathBuf },
    #[error("the file is {}, above the {} limit for {what}: {}", size_label(*size), size_label(*limit), crate::names::path(path))]
    TooLarge { size: u64, limit: u64, what: &'static str, path: PathBuf },
}

/// A byte count for messages: `2.0 GiB`, `512 MiB`, `300 KiB`, `12 bytes`.
pub fn size_label(bytes: u64) -> String {
    let (unit, name) = [(GIB, "GiB"), (MIB, "MiB"), (1 << 10, "KiB")]
        .into_iter()
        .find(|&(u, _)| bytes >= u)
        .unwrap_or((1, "bytes"));
    if unit == 1 {
        return format!("{bytes} bytes");
    }
    let v = bytes as f64 / unit as f64;
    if bytes.is_multiple_of(unit) { format!("{v} {name}") } else { format!("{v:.1} {name}") }
}

/// An input file, open, known to be a regular file within its kind's limit.
#[derive(Debug)]
pub struct Input {
    file: File,
    len: u64,
    path: PathBuf,
}

/// What a non-regular file is, for the refusal.
fn kind_of(t: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a named pipe (FIFO)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() { "a directory" } else { "a special file" }
}

impl Input {
    /// Opens `path` as `kind`: a regular file of at most `kind.max_bytes` bytes.
    pub fn open(path: &Path, kind: InputKind) -> Result<Input, InputError> {
        let err =
            |cause: std::io::Error| InputError::Read { cause: cause.to_string(), path: path.to_path_buf() };
        let mut o = std::fs::OpenOptions::new();
        o.read(true);
        // a FIFO's open blocks until a writer comes; without blocking it opens, and is refused
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::custom_flags(&mut o, libc::O_NONBLOCK);
        let file = o.open(path).map_err(err)?;
        // the open file's own type, so nothing can be swapped in between a check and the open
        let meta = file.metadata().map_err(err)?;
        if !meta.file_type().is_file() {
            return Err(InputError::NotAFile { kind: kind_of(meta.file_type()), path: path.to_path_buf() });
        }
        let len = meta.len();
        if len > kind.max_bytes {
            return Err(InputError::TooLarge {
                size: len,
                limit: kind.max_bytes,
                what: kind.what,
                path: path.to_path_buf(),
            });
        }
        Ok(Input { file, len, path: path.to_path_buf() })
    }

    /// The file's length when it was opened.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the file was empty when it was opened.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The path it was opened as.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Up to `n` leading bytes (fewer when the file is shorter), for a signature check before
    /// the whole file is read.
    pub fn head(&mut self, n: usize) -> Result<Vec<u8>, InputError> {
        let mut buf = Vec::with_capacity(n.min(self.len as usize));
        self.file.seek(SeekFrom::Start(0)).map_err(|e| self.read_err(e))?;
        (&mut self.file).take(n as u64).read_to_end(&mut buf).map_err(|e| self.read_err(e))?;
        Ok(buf)
    }

    /// The whole file. A file that grew since it was opened is read only to its opening length
    /// plus one byte, so the limit holds whatever a writer does meanwhile.
    pub fn read_all(mut self) -> Result<Vec<u8>, InputError> {
        let mut buf = Vec::with_capacity(self.len as usize);
        self.file.seek(SeekFrom::Start(0)).map_err(|e| self.read_err(e))?;
        (&mut self.file).take(self.len + 1).read_to_end(&mut buf).map_err(|e| self.read_err(e))?;
        buf.truncate(self.len as usize);
        Ok(buf)
    }

    /// The open file, for a reader that streams it (positioned at the start).
    pub fn into_file(mut self) -> Result<(File, u64), InputError> {
        self.file.seek(SeekFrom::Start(0)).map_err(|e| self.read_err(e))?;
        Ok((self.file, self.len))
    }

    fn read_err(&self, cause: std::io::Error) -> InputError {
        InputError::Read { cause: cause.to_string(), path: self.path.clone() }
    }
}

/// Reads a whole input of `kind` (see [`Input::open`]).
pub fn read_input(path: &Path, kind: InputKind) -> Result<Vec<u8>, InputError> {
    Input::open(path, kind)?.read_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_read_as_people_write_them() {
        assert_eq!(size_label(2 * GIB), "2 GiB");
        assert_eq!(size_label(2 * GIB + GIB / 10), "2.1 GiB");
        assert_eq!(size_label(512 * MIB), "512 MiB");
        assert_eq!(size_label(1536), "1.5 KiB");
        assert_eq!(size_label(12), "12 bytes");
    }

    #[test]
    fn a_sparse_file_above_the_limit_is_refused_before_it_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.trc");
        std::fs::File::create(&p).unwrap().set_len(2 * GIB).unwrap();
        let e = read_input(&p, CAPTURE).unwrap_err().to_string();
        assert_eq!(e, format!("the file is 2 GiB, above the 1 GiB limit for a capture: {}", p.display()));
        let small = InputKind { what: "a test", max_bytes: 4 };
        std::fs::write(&p, b"abcd").unwrap();
        assert_eq!(read_input(&p, small).unwrap(), b"abcd");
        let mut i = Input::open(&p, small).unwrap();
        assert_eq!((i.head(2).unwrap(), i.len()), (b"ab".to_vec(), 4));
        assert_eq!(i.read_all().unwrap(), b"abcd");
    }

    #[cfg(unix)]
    #[test]
    fn special_files_are_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe.bvh");
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        for (p, kind) in [
            (fifo.as_path(), "a named pipe (FIFO)"),
            (Path::new("/dev/zero"), "a character device"),
            (dir.path(), "a directory"),
        ] {
            let e = read_input(p, CAPTURE).unwrap_err().to_string();
            assert_eq!(e, format!("cannot read {kind}, not a regular file: {}", p.display()));
        }
    }
}
