//! Helpers shared by the integration tests: the real-data folder and temporary paths.

use std::path::PathBuf;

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
