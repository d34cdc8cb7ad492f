//! Ranking marker sets on a test take with a pose database (the CLI's `search`, the app's
//! search panel), the p × m sweep of the app's heat map, and the device that scores the
//! subsets (the CPU walk or the GPU, feature `gpu`).

use std::borrow::Cow;

use super::OpsError;
use super::corpus::Corpus;
use super::database::{DbOptions, build_db};
use super::refine::CorpusNote;
use crate::geom::COINCIDENT_MM;
use crate::method::posedb::PoseDb;
use crate::method::search::{self, BlockScorer, SearchOptions, SearchResult, WorkEstimate};
use crate::take::Take;
use crate::work::Work;

/// Where the search scores its subsets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Device {
    /// The GPU where a hardware adapter that runs compute shaders is found; else the CPU, with
    /// a note saying why (a software adapter such as lavapipe is slower than the CPU walk).
    #[default]
    Auto,
    Cpu,
    /// The GPU, a software adapter too; an error where none is found or the build has no GPU
    /// support.
    Gpu,
}

/// What a [`Device`] resolved to.
#[derive(Debug, Clone)]
pub struct Engine {
    /// For [`SearchOptions::scorer`]: `None` is the CPU walk.
    pub scorer: Option<&'static dyn BlockScorer>,
    /// One line for the user when [`Device::Auto`] did not get the GPU.
    pub note: Option<String>,
}

impl Engine {
    /// Where the subsets are scored, for reports: `CPU` or `GPU: <adapter> (<backend>, <kind>)`.
    pub fn label(&self) -> String {
        self.scorer.map_or_else(|| "CPU".to_string(), |s| s.label())
    }
}

/// The default work (subset·frame·pose) below which [`Device::Auto`] scores on the CPU without
/// opening the GPU ([`engine_for`]): under about a second of the CPU walk, less than opening an
/// adapter and compiling the kernel may cost (0.15 s of a 0.45 s search at m = 3, lavapipe).
pub const AUTO_GPU_MIN_WORK: u128 = 10_000_000_000;

/// [`engine`] for a search of `work` subset·frame·pose: [`Device::Auto`] is the CPU, with no
/// note and the GPU left unopened, below `gpu_min_work` (default [`AUTO_GPU_MIN_WORK`]).
pub fn engine_for(device: Device, work: u128, gpu_min_work: u128) -> Result<Engine, OpsError> {
    if device == Device::Auto && work < gpu_min_work {
        return Ok(Engine { scorer: None, note: None });
    }
    engine(device)
}

/// The scorer of `device` (the GPU is opened once per process and shared).
pub fn engine(device: Device) -> Result<Engine, OpsError> {
    let cpu = Engine { scorer: None, note: None };
    match device {
        Device::Cpu => Ok(cpu),
        #[cfg(not(feature = "gpu"))]
        Device::Auto => Ok(cpu),
        #[cfg(not(feature = "gpu"))]
        Device::Gpu => Err(OpsError::NoGpuSupport),
        #[cfg(feature = "gpu")]
        Device::Gpu => Ok(Engine { scorer: Some(crate::gpu::Gpu::shared()?), note: None }),
        #[cfg(feature = "gpu")]
        Device::Auto => Ok(auto_engine(crate::gpu::Gpu::shared())),
    }
}

/// [`Device::Auto`]'s choice given the outcome of opening the GPU.
#[cfg(feature = "gpu")]
fn auto_engine(gpu: Result<&'static crate::gpu::Gpu, crate::gpu::GpuError>) -> Engine {
    match gpu {
        Ok(g) if !g.is_software() => Engine { scorer: Some(g), note: None },
        Ok(g) => Engine {
            scorer: None,
            note: Some(format!(
                "searching on the CPU: the only GPU adapter, {}, is a software one (slower than the CPU)",
                g.label()
            )),
        },
        Err(e) => Engine { scorer: None, note: Some(format!("searching on the CPU: {e}")) },
    }
}

/// [`search_noted`] without the notes.
pub fn search(
    db: &PoseDb,
    test: &Take,
    opts: &SearchOptions,
    work: Work<'_>,
) -> Result<SearchResult, OpsError> {
    plan(db, test, &[opts.m])?.search(opts, work)
}

/// Aligns `test` with the database's layout and ranks every subset of `opts.m` markers, each
/// physical marker once (a database column that coincides with an earlier one in every pose,
/// as in databases built before coincident markers were merged, is left out) and on the
/// candidates the test holds; the notes say what was left out, naming the test's file.
pub fn search_noted(
    db: &PoseDb,
    test: &Take,
    opts: &SearchOptions,
    work: Work<'_>,
) -> Result<(SearchResult, Vec<CorpusNote>), OpsError> {
    let plan = plan(db, test, &[opts.m])?;
    let r = plan.search(opts, work)?;
    Ok((r, plan.notes))
}

/// A search made ready once: the [`searchable`] database, the test aligned with it, what was
/// left out, and the work, so a face can print the estimate before the search starts without
/// narrowing or aligning twice.
pub struct Plan<'a> {
    pub db: Cow<'a, PoseDb>,
    pub notes: Vec<CorpusNote>,
    /// The work of the sizes planned for (checked as the search checks, not against the limit).
    pub estimate: WorkEstimate,
    aligned: crate::method::align::Aligned,
    /// The test take's file, for the errors about it.
    test_source: Option<std::path::PathBuf>,
}

/// Narrows `db` to what `test` can score, aligns `test` with it and estimates the work of the
/// sizes `ms`; a test take of the other hand than the database's is refused
/// ([`super::corpus::check_db_hand`]).
pub fn plan<'a>(db: &'a PoseDb, test: &Take, ms: &[usize]) -> Result<Plan<'a>, OpsError> {
    super::corpus::check_db_hand(db, test)?;
    let (db, notes) = searchable(db, test);
    let in_file = |e| OpsError::search_in(e, db.source.as_deref(), test.source.as_deref());
    let aligned = search::align_like_db(&db, test).map_err(in_file)?;
    let estimate = search::estimate(&db, &aligned, ms).map_err(in_file)?;
    Ok(Plan { db, notes, estimate, aligned, test_source: test.source.clone() })
}

impl Plan<'_> {
    /// Ranks every subset of `opts.m` markers (see [`search_noted`]).
    pub fn search(&self, opts: &SearchOptions, work: Work<'_>) -> Result<SearchResult, OpsError> {
        search::search(&self.db, &self.aligned, opts, work)
            .map_err(|e| OpsError::search_in(e, self.db.source.as_deref(), self.test_source.as_deref()))
    }
}

/// The database less the columns that repeat an earlier one (within [`COINCIDENT_MM`] in every
/// pose) and those `test` lacks; borrowed when nothing is left out.
pub fn searchable<'a>(db: &'a PoseDb, test: &Take) -> (Cow<'a, PoseDb>, Vec<CorpusNote>) {
    let m = db.n_markers();
    let names = db.markers();
    let mut keep = vec![true; m];
    let mut notes = Vec::new();
    for b in 0..m {
        for a in (0..b).filter(|&a| keep[a]) {
            let max_mm = (0..db.p()).map(|i| db.get(i, a).distance(db.get(i, b))).fold(0.0f32, f32::max);
            if max_mm <= COINCIDENT_MM {
                keep[b] = false;
                notes.push(CorpusNote::Coincident {
                    kept: names[a].clone(),
                    dropped: names[b].clone(),
                    max_mm,
                });
                break;
            }
        }
    }
    let lacks: Vec<String> = (0..m)
        .filter(|&j| keep[j] && test.marker_index(&names[j]).is_none())
        .map(|j| names[j].clone())
        .collect();
    for (j, n) in names.iter().enumerate() {
        if lacks.contains(n) {
            keep[j] = false;
        }
    }
    let kept: Vec<usize> = (0..m).filter(|&j| keep[j]).collect();
    if !lacks.is_empty() && !kept.is_empty() {
        let path = test.source.clone().unwrap_or_default();
        notes.push(CorpusNote::TestLacks { path, markers: lacks, scored_on: kept.len() });
    }
    // nothing left: the search's own error names what the test lacks
    if kept.len() == m || kept.is_empty() {
        return (Cow::Borrowed(db), if kept.is_empty() { Vec::new() } else { notes });
    }
    let mut header = db.header.clone();
    header.markers = kept.iter().map(|&j| names[j].clone()).collect();
    header.layout.candidates.retain(|c| header.markers.contains(c));
    let kept_names = header.layout.all_markers();
    header.layout.places.retain(|(n, _)| kept_names.contains(n));
    let poses: Vec<[f32; 3]> = (0..db.p()).flat_map(|i| kept.iter().map(move |&j| db.pose(i)[j])).collect();
    let mut narrowed = PoseDb::from_parts(header, poses);
    narrowed.source = db.source.clone();
    (Cow::Owned(narrowed), notes)
}

/// Aligns `test` with the database's layout and ranks every size in `ms` in one walk
/// ([`search::search_many`]).
pub fn search_many(
    db: &PoseDb,
    test: &Take,
    ms: &[usize],
    opts: &SearchOptions,
    work: Work<'_>,
) -> Result<Vec<SearchResult>, OpsError> {
    let (db, _) = searchable(db, test);
    let in_file = |e| OpsError::search_in(e, db.source.as_deref(), test.source.as_deref());
    let al = search::align_like_db(&db, test).map_err(in_file)?;
    search::search_many(&db, &al, ms, opts, work).map_err(in_file)
}

/// One cell of the p × m heat map: the best mean error of any m-marker set with p poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepCell {
    pub p: usize,
    pub m: usize,
    pub best_mean_mm: f64,
}

/// Rows of a sweep that could not be built, with why (a corpus too small for that p).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepReport {
    pub skipped: Vec<(usize, String)>,
}

/// The p × m grid: a database per p, every m of it ranked on `test` in one walk
/// ([`search_many`]); each cell goes to `on_cell` when it is final (a row's cells together,
/// when its walk ends). A p the corpus cannot serve skips its row (listed in the report); the
/// other rows still fill in. Cancelling stops within the current walk. The walks' blocks are
/// scored by `scorer` (`None`: the CPU walk, [`engine`]).
pub fn sweep(
    corpus: &Corpus,
    test: &Take,
    ps: &[usize],
    ms: &[usize],
    on_cell: &(dyn Fn(SweepCell) + Sync),
    scorer: Option<&'static dyn BlockScorer>,
    work: Work<'_>,
) -> Result<SweepReport, OpsError> {
    super::corpus::check_hand(super::corpus::corpus_hand(corpus), super::corpus::HeldBy::Corpus, test)?;
    let total = (ps.len() * (ms.len() + 1)).max(1) as f32;
    let mut done = 0.0;
    let mut report = SweepReport::default();
    let quiet = |_: f32| {};
    for &p in ps {
        work.check()?;
        let db = match build_db(corpus, &DbOptions::new(p), Work::new(work.cancel, &quiet)) {
            Ok(db) => db,
            Err(e) if e.is_cancelled() => return Err(e),
            Err(e) => {
                report.skipped.push((p, e.to_string()));
                done += (ms.len() + 1) as f32;
                work.report(done / total);
                continue;
            }
        };
        done += 1.0;
        work.report(done / total);
        let walk = |f: f32| work.report((done + f * ms.len() as f32) / total);
        let opts = SearchOptions { spread_top: 1, keep: 1, scorer, ..SearchOptions::new(1) };
        for r in search_many(&db, test, ms, &opts, Work::new(work.cancel, &walk))? {
            if let Some(best) = r.ranking.first() {
                on_cell(SweepCell { p, m: r.m, best_mean_mm: best.mean_mm });
            }
        }
        done += ms.len() as f32;
        work.report(done / total);
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(not(feature = "gpu"))]
    #[test]
    fn without_the_gpu_feature_auto_is_the_cpu_and_gpu_an_error() {
        let e = engine(Device::Auto).unwrap();
        assert_eq!((e.label().as_str(), e.note), ("CPU", None));
        let err = engine(Device::Gpu).unwrap_err();
        assert!(matches!(err, OpsError::NoGpuSupport), "{err:?}");
        assert_eq!(
            err.to_string(),
            "the GPU was asked for, but this build has no GPU support (cargo feature `gpu`)"
        );
        assert_eq!(engine(Device::Cpu).unwrap().label(), "CPU");
    }

    #[test]
    fn auto_keeps_a_small_search_on_the_cpu_without_opening_the_gpu() {
        // opening lavapipe (or any adapter) would give a note or a GPU scorer
        let e = engine_for(Device::Auto, AUTO_GPU_MIN_WORK - 1, AUTO_GPU_MIN_WORK).unwrap();
        assert_eq!((e.label().as_str(), e.note), ("CPU", None));
        assert_eq!(engine_for(Device::Cpu, u128::MAX, 0).unwrap().label(), "CPU");
        #[cfg(not(feature = "gpu"))]
        assert!(matches!(engine_for(Device::Gpu, 1, AUTO_GPU_MIN_WORK), Err(OpsError::NoGpuSupport)));
        #[cfg(feature = "gpu")]
        {
            // a big search opens the GPU as `engine` does: the scorer, or a note saying why not
            let big = engine_for(Device::Auto, 1, 1).unwrap();
            assert!(big.scorer.is_some() || big.note.is_some());
        }
    }

    #[cfg(feature = "gpu")]
    #[test]
    fn auto_falls_back_to_the_cpu_with_one_line_naming_the_driver_package() {
        let e = auto_engine(Err(crate::gpu::GpuError::NoAdapter));
        assert!(e.scorer.is_none());
        assert_eq!(e.label(), "CPU");
        let note = e.note.unwrap();
        assert!(note.starts_with("searching on the CPU: no GPU adapter found"), "{note}");
        assert!(note.contains("mesa-vulkan-drivers") && !note.contains('\n'), "{note}");
        let e = auto_engine(Err(crate::gpu::GpuError::NoCompute { adapter: "X (Gl)".into() }));
        assert_eq!(
            e.note.unwrap(),
            "searching on the CPU: the GPU adapter X (Gl) cannot run compute shaders"
        );
    }
    use crate::layout::{self, Side};
    use crate::method::posedb::SourceFile;
    use crate::method::synth;
    use std::sync::Mutex;

    /// A corpus of one generated take with the generator's layout.
    fn corpus_of(take: &crate::take::Take) -> Corpus {
        let (align, cands) = synth::names(take);
        let l = layout::explicit(&take.markers, Side::Left, align, Some(&cands)).unwrap();
        let src = SourceFile { path: "c.trc".into(), sha256: String::new(), frames_used: 0 };
        Corpus::from_takes(l, &[(take, src)]).unwrap()
    }

    #[test]
    fn a_sweep_fills_every_cell_it_can_and_names_the_rows_it_skips() {
        let corpus = synth::hand_take(400, 1, &synth::SynthOptions::default());
        let test = synth::hand_take(60, 2, &synth::SynthOptions::default());
        let c = corpus_of(&corpus);
        let cells = Mutex::new(Vec::new());
        let r = sweep(
            &c,
            &test,
            &[10, 100_000, 20],
            &[1, 2],
            &|x| cells.lock().unwrap().push(x),
            None,
            Work::none(),
        )
        .unwrap();
        let cells = cells.into_inner().unwrap();
        let at: Vec<(usize, usize)> = cells.iter().map(|x| (x.p, x.m)).collect();
        assert_eq!(at, [(10, 1), (10, 2), (20, 1), (20, 2)]);
        assert_eq!(r.skipped.len(), 1);
        assert_eq!(r.skipped[0].0, 100_000);
        // more markers and more poses never fit the test worse on the same corpus
        assert!(cells[1].best_mean_mm <= cells[0].best_mean_mm);
        // each cell is the search's best set
        let db = build_db(&c, &DbOptions::new(20), Work::none()).unwrap();
        let best = search(&db, &test, &SearchOptions::new(2), Work::none()).unwrap().ranking[0].mean_mm;
        assert_eq!(cells[3].best_mean_mm, best);
    }

    #[test]
    fn a_cancelled_sweep_stops_without_cells() {
        let corpus = synth::hand_take(200, 1, &synth::SynthOptions::default());
        let test = synth::hand_take(30, 2, &synth::SynthOptions::default());
        let c = corpus_of(&corpus);
        let cancel = std::sync::atomic::AtomicBool::new(true);
        let cells = Mutex::new(Vec::new());
        let e = sweep(
            &c,
            &test,
            &[10, 20],
            &[1, 2],
            &|x| cells.lock().unwrap().push(x),
            None,
            Work::new(&cancel, &|_| {}),
        )
        .unwrap_err();
        assert!(e.is_cancelled(), "{e}");
        assert!(cells.into_inner().unwrap().is_empty());
    }
}
