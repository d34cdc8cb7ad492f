//! Progress bars for long commands (stderr, hidden with `--json` or when not a terminal), and
//! the line that says a long command's work before it starts.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar driven by fractions `0.0..=1.0`, as domain [`crate::work::Work`] reports them.
pub fn bar(label: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(1000);
    pb.set_style(
        ProgressStyle::with_template("{msg:>14} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_message(label.to_string());
    pb
}

/// A `Fn(f32)` that moves `pb`.
pub fn reporter(pb: &ProgressBar) -> impl Fn(f32) + Sync + '_ {
    move |f: f32| pb.set_position((f * 1000.0) as u64)
}

/// Estimated seconds from which [`AnnounceArgs::announce`] speaks outside a terminal (a log, a pipe, or with
/// `--json`): a quick command's standard error stays for its errors, a long one never runs
/// without a word.
pub const ANNOUNCE_S: f64 = 10.0;

/// When a long command says its work outside a terminal.
#[derive(Debug, Clone, clap::Args)]
pub struct AnnounceArgs {
    /// Estimated seconds from which the work is said outside a terminal (hidden: for the tests
    /// of what a long command says in a log).
    #[arg(long, hide = true, value_parser = super::args::finite::<f64>, default_value_t = ANNOUNCE_S)]
    pub announce_after_s: f64,
}

impl AnnounceArgs {
    /// `line` (a command's work and estimated time) on standard error before the work starts:
    /// above the bar on a terminal; a plain line elsewhere (where a hidden bar would print
    /// nothing) when `seconds` is at least `--announce-after-s`.
    pub fn announce(&self, pb: &ProgressBar, line: &str, seconds: f64) {
        if !pb.is_hidden() {
            pb.println(line);
        } else if seconds >= self.announce_after_s {
            eprintln!("{line}");
        }
    }
}
