//! Progress bars for long commands (stderr, hidden with `--json` or when not a terminal).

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
