//! Ranking marker sets on a test take with a pose database (the CLI's `search`, the app's
//! search panel and sweep).

use super::OpsError;
use crate::method::posedb::PoseDb;
use crate::method::search::{self, SearchOptions, SearchResult};
use crate::take::Take;
use crate::work::Work;

/// Aligns `test` with the database's layout and ranks every subset of `opts.m` markers.
pub fn search(
    db: &PoseDb,
    test: &Take,
    opts: &SearchOptions,
    work: Work<'_>,
) -> Result<SearchResult, OpsError> {
    let al = search::align_like_db(db, test)?;
    Ok(search::search(db, &al, opts, work)?)
}
