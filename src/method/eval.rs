//! Evaluation (paper §4): Table 1, the p × m grid of the best m-marker set's error (mean and σ
//! over test frames of the per-marker error over all M markers) for pose databases of p
//! poses, with the Full column (nearest pose chosen with all M markers: the database's lower
//! bound); and Table 2, the best-error set against the best-spread set and a user-given fixed
//! set (for instance a Hoyet-style hand-picked set), error and spread.

use serde::Serialize;

use super::align::Aligned;
use super::nearest::PoseTable;
use super::posedb::{BuildOptions, PoseDb, PoseDbError, SourceFile};
use super::search::{
    BlockScorer, Criterion, SearchError, SearchOptions, WorkEstimate, complete_frames, count_complete,
    evaluate_set, pairwise_mean_distances, search, search_many, spread_of,
};
use crate::layout::HandLayout;
use crate::work::Work;

/// Errors of the evaluation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Db(#[from] PoseDbError),
    #[error(transparent)]
    Search(#[from] SearchError),
    #[error("unknown marker {name:?} in the fixed set; the database's markers are: {}", valid.join(", "))]
    UnknownMarker { name: String, valid: Vec<String> },
    #[error("marker {name:?} appears twice in the fixed set")]
    RepeatedMarker { name: String },
    #[error("nothing to tabulate: give at least one p and one m")]
    EmptyGrid,
}

/// One cell of Table 1.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    pub p: usize,
    pub m: usize,
    pub mean_mm: f64,
    pub std_mm: f64,
    /// The best set.
    pub best: Vec<String>,
}

/// One row of Table 1: a database size.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub p: usize,
    pub cells: Vec<Cell>,
    /// Full column: pose chosen with all M markers.
    pub full_mean_mm: f64,
    pub full_std_mm: f64,
    pub inertia_mm2: f64,
    pub kmeans_iterations: usize,
}

/// The paper's Table 1.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table1 {
    pub ms: Vec<usize>,
    pub rows: Vec<Row>,
    pub markers: Vec<String>,
    pub corpus_frames: usize,
    pub test_frames_used: usize,
    pub test_frames_skipped: usize,
    /// Work of the searches (subsets × frames × poses, summed over the rows; saturating).
    pub work: u64,
    /// The database of the largest p (for Table 2, so it is not built twice); not serialised.
    #[serde(skip)]
    pub largest_db: Option<PoseDb>,
}

/// The work of [`table1`]'s walks, one per p (at most p poses: a database is never larger),
/// every m of a row ranked in one walk.
pub fn table1_work(test: &Aligned, ps: &[usize], ms: &[usize]) -> Vec<WorkEstimate> {
    let (n, _) = count_complete(test);
    ps.iter().map(|&p| WorkEstimate::new(test.markers.len(), ms, n, p)).collect()
}

/// Builds one database per p from the aligned corpus and ranks every m on the aligned test
/// take (which must have the corpus's candidates in order) in one walk per p, its blocks
/// scored by `scorer` (`None`: the CPU walk). Refuses, before any database is built, a row
/// whose walk would exceed `max_work`.
#[allow(clippy::too_many_arguments)]
pub fn table1(
    layout: &HandLayout,
    corpus: &[Aligned],
    sources: &[SourceFile],
    test: &Aligned,
    ps: &[usize],
    ms: &[usize],
    seed: u64,
    max_work: u128,
    scorer: Option<&'static dyn BlockScorer>,
    work: Work<'_>,
) -> Result<Table1, EvalError> {
    if ps.is_empty() || ms.is_empty() {
        return Err(EvalError::EmptyGrid);
    }
    for &m in ms {
        super::search::check_m(test.markers.len(), m)?;
    }
    for est in table1_work(test, ps, ms) {
        est.check(max_work)?;
    }
    let steps = ps.len() * (ms.len() + 2);
    let mut total_work = 0u128;
    let mut step = 0usize;
    let mut rows = Vec::new();
    let mut corpus_frames = 0;
    let (mut used, mut skipped) = (0, 0);
    let mut largest: Option<PoseDb> = None;
    // the test's complete frames are the same for every p
    let (rows_t, _) = complete_frames(test);
    for &p in ps {
        let sub = |k: usize| move |f: f32| work.report((k as f32 + f) / steps as f32);
        let pr = sub(step);
        let db = PoseDb::build(
            layout,
            corpus,
            sources.to_vec(),
            &BuildOptions { seed, ..BuildOptions::new(p) },
            Work::new(work.cancel, &pr),
        )?;
        step += 1;
        corpus_frames = db.header.corpus_frames;
        let mut cells = Vec::new();
        let walk = |f: f32| work.report((step as f32 + f * ms.len() as f32) / steps as f32);
        let opts = SearchOptions { spread_top: 1, keep: 1, max_work, scorer, ..SearchOptions::new(1) };
        let mut row_work = 0;
        for r in search_many(&db, test, ms, &opts, Work::new(work.cancel, &walk))? {
            used = r.frames_used;
            skipped = r.frames_skipped;
            row_work = r.work.work;
            let b = &r.ranking[0];
            cells.push(Cell { p, m: r.m, mean_mm: b.mean_mm, std_mm: b.std_mm, best: b.names.clone() });
        }
        step += ms.len();
        total_work = total_work.saturating_add(row_work);
        let all: Vec<usize> = (0..db.n_markers()).collect();
        let (fm, fs) = evaluate_set(&PoseTable::new(&db), &rows_t, &all, Criterion::AllMarkers);
        step += 1;
        work.report(step as f32 / steps as f32);
        rows.push(Row {
            p,
            cells,
            full_mean_mm: fm,
            full_std_mm: fs,
            inertia_mm2: db.header.inertia_mm2,
            kmeans_iterations: db.header.iterations,
        });
        if largest.as_ref().is_none_or(|l| db.header.p > l.header.p) {
            largest = Some(db);
        }
    }
    Ok(Table1 {
        ms: ms.to_vec(),
        rows,
        markers: corpus[0].markers.clone(),
        corpus_frames,
        test_frames_used: used,
        test_frames_skipped: skipped,
        work: u64::try_from(total_work).unwrap_or(u64::MAX),
        largest_db: largest,
    })
}

/// One row of Table 2.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetRow {
    /// `best_error`, `best_spread` or `fixed`.
    pub label: String,
    pub names: Vec<String>,
    pub mean_mm: f64,
    pub std_mm: f64,
    pub spread_mm: f64,
}

/// Refuses a fixed set for [`table2`] that names a marker twice, as reconstruction refuses
/// such a set: a face calls it before Table 1's work starts.
pub fn check_fixed(fixed: Option<&[String]>) -> Result<(), EvalError> {
    match fixed.and_then(crate::names::first_repeated) {
        Some(n) => Err(EvalError::RepeatedMarker { name: n.clone() }),
        None => Ok(()),
    }
}

/// The paper's Table 2 on one database: best-error m-set, best-spread set among the
/// `spread_top` best by error, and an optional fixed set (any size); the search's blocks scored
/// by `scorer` (`None`: the CPU walk).
pub fn table2(
    db: &PoseDb,
    test: &Aligned,
    m: usize,
    spread_top: usize,
    fixed: Option<&[String]>,
    scorer: Option<&'static dyn BlockScorer>,
    work: Work<'_>,
) -> Result<Vec<SetRow>, EvalError> {
    check_fixed(fixed)?;
    let r = search(db, test, &SearchOptions { spread_top, keep: 1, scorer, ..SearchOptions::new(m) }, work)?;
    let row = |label: &str, s: &super::search::SubsetScore| SetRow {
        label: label.into(),
        names: s.names.clone(),
        mean_mm: s.mean_mm,
        std_mm: s.std_mm,
        spread_mm: s.spread_mm,
    };
    let mut out = vec![row("best_error", &r.ranking[0]), row("best_spread", &r.by_spread[0])];
    if let Some(names) = fixed {
        let idx = db.marker_indices(names).map_err(|e| match e {
            crate::take::TakeError::UnknownMarker { name, valid } => EvalError::UnknownMarker { name, valid },
            other => EvalError::UnknownMarker { name: other.to_string(), valid: vec![] },
        })?;
        let (rows, _) = complete_frames(test);
        let (mean, std) = evaluate_set(&PoseTable::new(db), &rows, &idx, Criterion::AllMarkers);
        let pd = pairwise_mean_distances(db);
        out.push(SetRow {
            label: "fixed".into(),
            names: names.to_vec(),
            mean_mm: mean,
            std_mm: std,
            spread_mm: spread_of(&pd, db.n_markers(), &idx),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::align::align_take;
    use crate::method::posedb::tests::layout_of;
    use crate::method::search::DEFAULT_MAX_WORK;
    use crate::method::synth;

    #[test]
    fn table1_has_the_papers_shape_on_synthetic_hands() {
        let corpus = synth::hand_take(3000, 1, &synth::SynthOptions::default());
        let test = synth::hand_take(300, 2, &synth::SynthOptions { noise_mm: 0.5, ..Default::default() });
        let (a, c) = synth::names(&corpus);
        let al = align_take(&corpus, &a, &c).unwrap();
        let tl = align_take(&test, &a, &c).unwrap();
        let t = table1(
            &layout_of(&corpus),
            &[al],
            &[],
            &tl,
            &[10, 100],
            &[1, 4],
            1,
            DEFAULT_MAX_WORK,
            None,
            Work::none(),
        )
        .unwrap();
        assert_eq!(t.rows.len(), 2);
        assert_eq!(t.test_frames_used, 300);
        let (small, big) = (&t.rows[0], &t.rows[1]);
        // error falls with p (every column) and with m; Full is the floor of each row
        assert!(big.full_mean_mm < small.full_mean_mm);
        for k in 0..2 {
            assert!(big.cells[k].mean_mm < small.cells[k].mean_mm);
        }
        for r in &t.rows {
            assert!(r.cells[1].mean_mm < r.cells[0].mean_mm);
            assert!(r.cells.iter().all(|c| c.mean_mm >= r.full_mean_mm - 1e-9));
            assert_eq!(r.cells[1].best.len(), 4);
        }
    }

    #[test]
    fn table2_compares_sets() {
        let (_, db) = crate::method::posedb::tests::small_db(40, 800, 1);
        let test = synth::hand_take(200, 2, &synth::SynthOptions::default());
        let tl = crate::method::search::align_like_db(&db, &test).unwrap();
        let fixed: Vec<String> = ["F0J0", "F1J0"].map(String::from).to_vec();
        let rows = table2(&db, &tl, 2, 20, Some(&fixed), None, Work::none()).unwrap();
        assert_eq!(rows.len(), 3);
        assert!(rows[0].mean_mm <= rows[1].mean_mm && rows[0].mean_mm <= rows[2].mean_mm);
        assert!(rows[1].spread_mm >= rows[0].spread_mm);
        // two knuckles: poor error
        assert!(rows[2].mean_mm > rows[0].mean_mm * 1.5);
        let bad: Vec<String> = vec!["zz".into()];
        assert!(
            table2(&db, &tl, 2, 5, Some(&bad), None, Work::none()).unwrap_err().to_string().contains("zz")
        );
    }
}
