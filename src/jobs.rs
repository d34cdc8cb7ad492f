//! The one place that owns threads: a [`Job`] runs a domain function on a worker thread with a
//! cancel flag and progress; dropping the job cancels it. [`for_each_parallel`] runs a list of
//! independent items on a few workers (the takes of `handover batch`).

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::work::Work;

struct Shared<T> {
    cancel: AtomicBool,
    progress_bits: AtomicU32,
    result: Mutex<Option<T>>,
}

/// A background computation producing `T`. Poll it each frame with [`Job::poll`].
pub struct Job<T: Send + 'static> {
    name: String,
    shared: Arc<Shared<T>>,
    handle: Option<JoinHandle<()>>,
}

impl<T: Send + 'static> Job<T> {
    /// Starts `f` on a new thread. `on_progress` is called from the worker after each progress
    /// report (the app passes `ctx.request_repaint`).
    pub fn spawn(
        name: impl Into<String>,
        on_progress: impl Fn() + Send + Sync + 'static,
        f: impl FnOnce(Work<'_>) -> T + Send + 'static,
    ) -> Job<T> {
        let shared = Arc::new(Shared {
            cancel: AtomicBool::new(false),
            progress_bits: AtomicU32::new(0f32.to_bits()),
            result: Mutex::new(None),
        });
        let s = shared.clone();
        let name = name.into();
        let handle = std::thread::Builder::new()
            .name(format!("job: {name}"))
            .spawn(move || {
                let progress = |p: f32| {
                    s.progress_bits.store(p.to_bits(), Ordering::Relaxed);
                    on_progress();
                };
                let out = f(Work::new(&s.cancel, &progress));
                s.progress_bits.store(1f32.to_bits(), Ordering::Relaxed);
                *s.result.lock().unwrap_or_else(|e| e.into_inner()) = Some(out);
                on_progress();
            })
            .expect("spawn a worker thread");
        Job { name, shared, handle: Some(handle) }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Fraction done, `0.0..=1.0`.
    pub fn progress(&self) -> f32 {
        f32::from_bits(self.shared.progress_bits.load(Ordering::Relaxed))
    }

    /// Asks the worker to stop; it returns at its next check.
    pub fn cancel(&self) {
        self.shared.cancel.store(true, Ordering::Relaxed);
    }

    pub fn is_cancelled(&self) -> bool {
        self.shared.cancel.load(Ordering::Relaxed)
    }

    /// The result once, when it is ready.
    pub fn poll(&mut self) -> Option<T> {
        let out = self.shared.result.lock().unwrap_or_else(|e| e.into_inner()).take();
        if out.is_some()
            && let Some(h) = self.handle.take()
        {
            let _ = h.join();
        }
        out
    }

    /// Blocks until the result is ready (command line and tests).
    /// A panic on the worker is resumed here, with the worker's own message.
    pub fn wait(mut self) -> T {
        if let Some(h) = self.handle.take()
            && let Err(payload) = h.join()
        {
            std::panic::resume_unwind(payload);
        }
        self.shared
            .result
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()
            .expect("a finished job has a result")
    }
}

impl<T: Send + 'static> Drop for Job<T> {
    fn drop(&mut self) {
        self.cancel();
    }
}

/// Calls `f(index, item)` for every item of `items` on up to `threads` workers (at least one),
/// each worker taking the next item not yet taken, in order; returns when every item is done.
/// A panic in `f` is resumed here once the other workers have finished their items.
pub fn for_each_parallel<T: Sync>(items: &[T], threads: usize, f: impl Fn(usize, &T) + Sync) {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let worker = || {
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(item) = items.get(i) else { break };
            f(i, item);
        }
    };
    let n = threads.clamp(1, items.len().max(1));
    std::thread::scope(|s| {
        for k in 0..n {
            std::thread::Builder::new()
                .name(format!("worker {k}"))
                .spawn_scoped(s, worker)
                .expect("spawn a worker thread");
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn every_item_runs_once_on_at_most_the_threads_asked() {
        let items: Vec<u32> = (0..40).collect();
        let seen = Mutex::new(Vec::new());
        let busy = AtomicU32::new(0);
        let most = AtomicU32::new(0);
        for_each_parallel(&items, 3, |i, &x| {
            let now = busy.fetch_add(1, Ordering::SeqCst) + 1;
            most.fetch_max(now, Ordering::SeqCst);
            std::thread::sleep(Duration::from_millis(2));
            seen.lock().unwrap().push((i, x));
            busy.fetch_sub(1, Ordering::SeqCst);
        });
        let mut seen = seen.into_inner().unwrap();
        seen.sort();
        assert_eq!(seen, items.iter().map(|&x| (x as usize, x)).collect::<Vec<_>>());
        let most = most.load(Ordering::SeqCst);
        assert!((2..=3).contains(&most), "{most} workers at once");
        // nothing to do, and zero threads asked: no hang, no panic
        for_each_parallel(&[] as &[u32], 0, |_, _| unreachable!());
        let one = Mutex::new(0);
        for_each_parallel(&[7u32], 0, |_, &x| *one.lock().unwrap() += x);
        assert_eq!(*one.lock().unwrap(), 7);
    }

    #[test]
    fn runs_reports_and_returns() {
        let job = Job::spawn(
            "sum",
            || {},
            |w| {
                w.report(0.5);
                (1..=10).sum::<i32>()
            },
        );
        assert_eq!(job.wait(), 55);
    }

    #[test]
    fn a_worker_panic_reaches_wait_with_its_message() {
        let job: Job<i32> = Job::spawn("boom", || {}, |_| panic!("worker says boom"));
        let payload = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job.wait())).unwrap_err();
        let msg = payload.downcast_ref::<&str>().copied().unwrap_or("");
        assert_eq!(msg, "worker says boom");
    }

    #[test]
    fn dropping_cancels() {
        let seen = Arc::new(AtomicBool::new(false));
        let s = seen.clone();
        let job = Job::spawn(
            "spin",
            || {},
            move |w| {
                let t = Instant::now();
                while !w.is_cancelled() && t.elapsed() < Duration::from_secs(10) {
                    std::thread::sleep(Duration::from_millis(1));
                }
                s.store(w.is_cancelled(), Ordering::SeqCst);
            },
        );
        drop(job);
        let t = Instant::now();
        while !seen.load(Ordering::SeqCst) && t.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(seen.load(Ordering::SeqCst), "the worker never saw the cancel");
    }
}
