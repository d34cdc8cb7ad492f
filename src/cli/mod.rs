//! The command line: `handover <subcommand>` for every step, each with `--json`; with no
//! subcommand the desktop app opens (on the built-in demo when no files are given).

use std::path::PathBuf;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

pub mod args;
pub mod batch;
pub mod build_db;
pub mod character;
pub mod compare;
pub mod fit;
pub mod handover;
pub mod inspect;
pub mod out;
pub mod progress;
pub mod reconstruct;
pub mod search;
pub mod table;

#[derive(Debug, Parser)]
#[command(name = "handover", version, about = "Finger animation from a few hand markers")]
#[command(args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Files to open in the app (corpus takes, test take, character .glb/.gltf).
    pub files: Vec<PathBuf>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Summarise capture files: format, frames, rate, markers, hand layouts.
    Inspect(inspect::Args),
    /// Cluster a full-resolution corpus into a pose database of p poses.
    BuildDb(build_db::Args),
    /// Rank every m-marker subset by reconstruction error on a held-out take.
    Search(search::Args),
    /// Reconstruct the full hand from a low-resolution take.
    Reconstruct(reconstruct::Args),
    /// The paper's Table 1 (p × m grid) and Table 2.
    Table(table::Args),
    /// Fit synthesized markers to a character's fingers and export glTF.
    Fit(fit::Args),
    /// One shot: reconstruct + fit + export.
    Handover(handover::Args),
    /// Compare reconstruction methods (error, jitter, missing markers).
    Compare(compare::Args),
    /// Run the one shot over every take of a manifest: in parallel, resumable, sharded.
    Batch(batch::Args),
}

/// The command line as clap builds it from [`Cli`], every option's value allowed to look like
/// a negative number: `--p -1` reaches the value's parser, which refuses it by name, rather
/// than being taken for an unknown flag `-1`; a number option's value may start with `-`
/// (`-inf`, which clap does not count as a number).
pub fn command() -> clap::Command {
    let numbers = |a: clap::Arg| {
        if a.is_positional() || !a.get_action().takes_values() {
            return a;
        }
        let t = a.get_value_parser().type_id();
        let float = t == std::any::TypeId::of::<f64>() || t == std::any::TypeId::of::<f32>();
        a.allow_negative_numbers(true).allow_hyphen_values(float)
    };
    Cli::command().mut_subcommands(move |c| c.mut_args(numbers))
}

/// Parses the process's arguments. Help and version print as clap prints them (exit 0); a
/// usage error is one line on standard error ([`usage_line`]) and exit 2.
pub fn parse() -> Cli {
    let parsed = command().try_get_matches().and_then(|mut m| Cli::from_arg_matches_mut(&mut m));
    match parsed {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            eprintln!("{}", usage_line(&e.render().to_string()));
            std::process::exit(e.exit_code())
        }
    }
}

/// clap's rendering of a usage error on one line: the message, its list (the missing
/// arguments), the possible values and the tips kept; the usage and the pointer to `--help`
/// left out (`--help` says both).
pub fn usage_line(rendered: &str) -> String {
    let mut line = String::new();
    let mut listing = false;
    for l in rendered.lines().map(str::trim).filter(|l| !l.is_empty()) {
        if l.starts_with("Usage:") || l.starts_with("For more information") {
            break;
        }
        if line.is_empty() {
            listing = l.ends_with(':');
        } else if l.starts_with('[') {
            line.push(' ');
        } else if listing && !l.starts_with("tip:") {
            line.push_str(if line.ends_with(':') { " " } else { ", " });
        } else {
            listing = false;
            line.push_str("; ");
        }
        line.push_str(l);
    }
    line
}

/// The exit status of a command ended by SIGINT or SIGTERM (the shell's 128 + SIGINT).
pub const INTERRUPTED_EXIT: i32 = 130;

/// Makes SIGINT and SIGTERM (Ctrl-C, `kill`) end a command without leaving a temporary file:
/// the temps of the writes in flight are removed ([`crate::io::remove_live_temps`]), every
/// output keeps what it held before, and the process exits with [`INTERRUPTED_EXIT`]. The
/// handler runs on a thread of its own, not in signal context. Call once, before any work.
pub fn remove_temps_on_interrupt() {
    // without a handler (one already set) the default action still ends the process; the
    // next write of the same output then removes the temps left (io::write_atomic)
    let _ = ctrlc::set_handler(|| {
        crate::io::remove_live_temps();
        std::process::exit(INTERRUPTED_EXIT);
    });
}

/// Runs a subcommand; errors come back as one readable line.
pub fn run(cmd: Command) -> anyhow::Result<()> {
    match cmd {
        Command::Inspect(a) => inspect::run(a),
        Command::BuildDb(a) => build_db::run(a),
        Command::Search(a) => search::run(a),
        Command::Reconstruct(a) => reconstruct::run(a),
        Command::Table(a) => table::run(a),
        Command::Fit(a) => fit::run(a),
        Command::Handover(a) => handover::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Batch(a) => batch::run(a),
    }
}
