//! Building a pose database from a corpus (the CLI's `build-db`, the app's "build", the
//! sweep's rows).

use std::path::{Path, PathBuf};

use super::OpsError;
use super::corpus::Corpus;
use crate::layout::Side;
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

/// Where `build-db --hand both` writes the database of `side`: `--out`'s name with the side
/// before its extension (`db.hodb` → `db.left.hodb`, `db.right.hodb`; `db` → `db.left`).
pub fn hand_db_path(out: &Path, side: Side) -> PathBuf {
    let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match out.extension() {
        Some(ext) => format!("{stem}.{side}.{}", ext.to_string_lossy()),
        None => format!("{stem}.{side}"),
    };
    out.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hand_database_is_named_after_the_out_with_its_side() {
        assert_eq!(hand_db_path(Path::new("dbs/guitar.hodb"), Side::Left), Path::new("dbs/guitar.left.hodb"));
        assert_eq!(hand_db_path(Path::new("g.v2.hodb"), Side::Right), Path::new("g.v2.right.hodb"));
        assert_eq!(hand_db_path(Path::new("db"), Side::Right), Path::new("db.right"));
    }
}
