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

/// Estimated seconds from which [`announce`] speaks with `--json` too: a quick command's
/// standard error stays empty, a long one never runs without a word.
pub const ANNOUNCE_JSON_S: f64 = 10.0;

/// `line` (a command's work and estimated time) on standard error before the work starts:
/// above the bar on a terminal, a plain line otherwise (a log, a pipe), where a hidden bar
/// would print nothing; with `--json` (`json`) only when `seconds` is at least
/// [`ANNOUNCE_JSON_S`].
pub fn announce(pb: &ProgressBar, line: &str, json: bool, seconds: f64) {
    if json && seconds < ANNOUNCE_JSON_S {
        return;
    }
    if pb.is_hidden() {
        eprintln!("{line}");
    } else {
        pb.println(line);
    }
}
