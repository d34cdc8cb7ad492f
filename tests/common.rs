//! Helpers shared by the integration tests: the real-data folder and temporary paths.

use std::path::{Path, PathBuf};

/// `../shared/data/<rel>` if present. When it is missing the test is skipped locally, but it
/// **fails** under `CI=true`, so CI can never pass by silently skipping real data.
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    let p = root.join(rel);
    if p.exists() {
        return Some(p);
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!("CI=true but the real test data {} is missing", p.display());
    }
    eprintln!("skipping: {} is missing", p.display());
    None
}

/// Saves `db` to `path` and reads it back: every database a test writes must load again, equal
/// to what was saved (issue 11: a database was written that could not be read back).
pub fn save_db(db: &handover::method::posedb::PoseDb, path: &std::path::Path) {
    db.save(path).unwrap_or_else(|e| panic!("saving {}: {e}", path.display()));
    assert_eq!(&read_back_db(path), db, "{} reads back as saved", path.display());
}

/// Loads the database a test (or a command it ran) wrote; panics with the error when it cannot.
pub fn read_back_db(path: &std::path::Path) -> handover::method::posedb::PoseDb {
    handover::method::posedb::PoseDb::load(path)
        .unwrap_or_else(|e| panic!("a written database does not read back: {e}"))
}

/// A path as the `&str` a command line takes (test paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The names in `dir`, sorted: what a command left in a folder.
pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The pid of a process that has ended (and been reaped): no process runs under it here, as
/// for a writer in another PID namespace.
#[cfg(unix)]
pub fn ended_pid() -> u32 {
    let mut c = std::process::Command::new("true").spawn().unwrap();
    let pid = c.id();
    c.wait().unwrap();
    pid
}

/// Pins the software Vulkan adapter (lavapipe) when it is installed and the caller did not choose
/// a backend, so a plain `cargo test` renders the snapshots and runs the GPU search the way CI
/// does (GL and Vulkan differ in line rasterisation). Tests that open wgpu call it first.
#[cfg(any(feature = "gui", feature = "gpu"))]
pub fn pin_software_adapter() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("WGPU_BACKEND").is_none() && Path::new(LAVAPIPE_ICD).exists() {
            // SAFETY: runs once, before the first harness creates any wgpu instance; nothing in
            // this process reads these variables concurrently at that point.
            unsafe {
                std::env::set_var("WGPU_BACKEND", "vulkan");
                std::env::set_var("VK_ICD_FILENAMES", LAVAPIPE_ICD);
            }
        }
    });
}

/// The software Vulkan driver's manifest (mesa-vulkan-drivers).
#[cfg(any(feature = "gui", feature = "gpu"))]
pub const LAVAPIPE_ICD: &str = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json";
