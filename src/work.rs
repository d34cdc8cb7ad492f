//! Cancellation and progress for long domain work, without threads: domain functions take a
//! [`Work`] (a cancel flag and a progress callback) and know nothing of who runs them.

use std::sync::atomic::{AtomicBool, Ordering};

/// A cancel flag and a progress callback (fraction done in `0.0..=1.0`).
#[derive(Clone, Copy)]
pub struct Work<'a> {
    pub cancel: &'a AtomicBool,
    pub progress: &'a (dyn Fn(f32) + Sync),
}

static NEVER: AtomicBool = AtomicBool::new(false);
fn ignore(_: f32) {}

/// The work was cancelled through its flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cancelled")]
pub struct Cancelled;

impl Work<'static> {
    /// Never cancelled, progress ignored (tests and one-shot calls).
    pub fn none() -> Work<'static> {
        Work { cancel: &NEVER, progress: &ignore }
    }
}

impl<'a> Work<'a> {
    pub fn new(cancel: &'a AtomicBool, progress: &'a (dyn Fn(f32) + Sync)) -> Work<'a> {
        Work { cancel, progress }
    }

    #[inline]
    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once the flag is set: use with `?` at loop boundaries.
    #[inline]
    pub fn check(&self) -> Result<(), Cancelled> {
        if self.is_cancelled() { Err(Cancelled) } else { Ok(()) }
    }

    #[inline]
    pub fn report(&self, fraction: f32) {
        // NaN (0/0 from an empty loop) would reach a progress bar as NaN: report 0
        (self.progress)(if fraction.is_nan() { 0.0 } else { fraction.clamp(0.0, 1.0) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn progress_is_clamped_and_never_nan() {
        let seen = Mutex::new(Vec::new());
        let progress = |p: f32| seen.lock().unwrap().push(p);
        let cancel = AtomicBool::new(false);
        let w = Work::new(&cancel, &progress);
        for p in [0.5, -1.0, 2.0, f32::NAN, -f32::NAN] {
            w.report(p);
        }
        assert_eq!(*seen.lock().unwrap(), vec![0.5, 0.0, 1.0, 0.0, 0.0]);
        assert!(w.check().is_ok());
        cancel.store(true, Ordering::Relaxed);
        assert_eq!(w.check(), Err(Cancelled));
    }
}
