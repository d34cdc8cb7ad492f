//! Standard output for every subcommand: writes that return their error instead of
//! `println!`'s panic, so a full disk or a closed file is a one-line error and exit 1.
//!
//! A closed pipe (`handover inspect ... | head`) is no error to report: on unix `main`
//! restores SIGPIPE's default action, so the process ends quietly at the write as other tools
//! do; elsewhere the write fails with [`StdoutError::is_broken_pipe`] and `main` says nothing.

use std::fmt;
use std::io::Write;

/// A write to standard output that failed.
#[derive(Debug, thiserror::Error)]
// the cause is in the message, not a `source`: the CLI prints error chains, it would repeat
#[error("cannot write to standard output: {0}")]
pub struct StdoutError(pub std::io::Error);

impl StdoutError {
    /// The reader went away (`| head`): the output is no longer wanted.
    pub fn is_broken_pipe(&self) -> bool {
        self.0.kind() == std::io::ErrorKind::BrokenPipe
    }
}

/// Writes `args` to standard output and flushes, so the error surfaces at this write (at exit
/// it would be lost).
pub fn write(args: fmt::Arguments<'_>) -> Result<(), StdoutError> {
    let mut out = std::io::stdout().lock();
    out.write_fmt(args).and_then(|()| out.flush()).map_err(StdoutError)
}

/// `print!` that returns the write error (see [`write`]).
macro_rules! out {
    ($($arg:tt)*) => { $crate::cli::out::write(format_args!($($arg)*)) };
}

/// `println!` that returns the write error (see [`write`]).
macro_rules! outln {
    () => { $crate::cli::out::write(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::cli::out::write(format_args!("{}\n", format_args!($($arg)*))) };
}

pub(crate) use {out, outln};
