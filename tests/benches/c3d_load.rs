//! Benchmark (divan): streaming a generated C3D file from disk into a `Take`, in MB/s.
//!
//! `cargo bench --no-default-features --bench c3d_load`; the file size is
//! `HANDOVER_C3D_BENCH_MB` (default 100 MB of float frames, 40 markers at 120 Hz), generated
//! once into a temporary folder and deleted afterwards.

use std::path::PathBuf;
use std::sync::LazyLock;

use divan::counter::BytesCount;
use handover::io::c3d;
use handover::take::{RawTake, Take, Units, UpAxis};

const MARKERS: usize = 40;

struct Fixture {
    _dir: tempfile::TempDir,
    path: PathBuf,
    bytes: u64,
}

static FILE: LazyLock<Fixture> = LazyLock::new(|| {
    let mb: f64 = std::env::var("HANDOVER_C3D_BENCH_MB").ok().and_then(|s| s.parse().ok()).unwrap_or(100.0);
    let frames = ((mb * 1e6) / (MARKERS * 16) as f64).max(1.0) as usize;
    let take = generated(frames);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bench.c3d");
    c3d::write(&take, &path).unwrap();
    let bytes = std::fs::metadata(&path).unwrap().len();
    Fixture { _dir: dir, path, bytes }
});

fn generated(frames: usize) -> Take {
    let n = frames * MARKERS;
    let mut pos = Vec::with_capacity(n);
    let mut present = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f32 * 1e-3;
        pos.push([t.sin() * 800.0, 1000.0 + t.cos() * 300.0, (i % MARKERS) as f32]);
        present.push(i % 17 != 0);
    }
    let markers = (0..MARKERS).map(|m| format!("M{m:02}")).collect();
    let raw = RawTake {
        format: "generated",
        markers,
        rate_hz: 120.0,
        first_frame: 1,
        units: Units::Mm,
        up: UpAxis::Y,
        pos,
        present,
        source: None,
        side: None,
    };
    Take::from_raw(raw).unwrap()
}

fn main() {
    divan::main();
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn load(b: divan::Bencher) {
    let f = &*FILE;
    b.counter(BytesCount::new(f.bytes)).bench(|| c3d::load(&f.path).unwrap());
}
