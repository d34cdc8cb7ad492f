//! Building a pose database from a corpus (the CLI's `build-db`, the app's "build", the
//! sweep's rows).

use super::OpsError;
use super::corpus::Corpus;
use crate::method::posedb::{BuildOptions, PoseDb};
use crate::work::Work;

/// Options of [`build_db`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DbOptions {
    /// Number of poses.
    pub p: usize,
    /// k-means++ seed.
    pub seed: u64,
}

impl DbOptions {
    pub fn new(p: usize) -> DbOptions {
        let b = BuildOptions::new(p);
        DbOptions { p, seed: b.seed }
    }
}

/// Clusters the corpus into `p` poses; the database records the corpus hand's size for
/// hand-size normalisation and which takes were mirrored onto its hand.
pub fn build_db(corpus: &Corpus, opts: &DbOptions, work: Work<'_>) -> Result<PoseDb, OpsError> {
    let bo = BuildOptions { seed: opts.seed, ..BuildOptions::new(opts.p) };
    let mut db = PoseDb::build(&corpus.layout, &corpus.aligned, corpus.sources.clone(), &bo, work)?;
    db.header.corpus_hand_mm = corpus.hand_mm;
    db.header.mirrored = corpus.mirrored.clone();
    Ok(db)
}
