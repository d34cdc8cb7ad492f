//! Reconstruction with a pose database under a method chosen by the user (the CLI's
//! `reconstruct` and `handover`, the app's set selection and picked sets).

use std::path::{Path, PathBuf};

use super::OpsError;
use super::corpus::{db_hand, detect_layouts};
use crate::layout::{self, Side};
use crate::method::Method;
use crate::method::edits::{self, Edits, Limits};
use crate::method::methods::Filter;
use crate::method::posedb::PoseDb;
use crate::method::reconstruct::{Options, Reconstruction, error_report, reconstruct_with_db};
use crate::take::Take;
use crate::work::Work;

/// What the user picks: a method and its switches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodChoice {
    pub method: Method,
    /// Output the captured set markers as captured (the new methods).
    pub keep_captured: bool,
    /// Scale the database hand to the capture's (the new methods).
    pub scale_hand: bool,
    /// The filter window in samples (odd), instead of the method's window scaled to the rate.
    pub filter_width: Option<usize>,
}

impl MethodChoice {
    /// The method with its own defaults (the new methods keep the captured markers).
    pub fn new(method: Method) -> MethodChoice {
        let o = Options::preset(method);
        MethodChoice { method, keep_captured: o.keep_observed, scale_hand: o.scale_hand, filter_width: None }
    }

    /// Refuses switches that do not apply to the method; checks the numbers.
    pub fn validate(&self) -> Result<(), OpsError> {
        if self.scale_hand && self.method.is_paper() {
            return Err(OpsError::ScaleHandPaper { method: self.method.id() });
        }
        if self.filter_width.is_some() && self.method.info().filter == Filter::None {
            return Err(OpsError::NoFilter { method: self.method.id() });
        }
        Ok(self.options().validate()?)
    }

    /// The pipeline's options: the method's preset with the switches applied.
    pub fn options(&self) -> Options {
        Options {
            keep_observed: self.keep_captured,
            scale_hand: self.scale_hand,
            window_samples: self.filter_width,
            ..Options::preset(self.method)
        }
    }
}

/// Reconstructs every database marker of `input` from its markers `set`; a take of the other
/// hand than the database's is refused ([`super::corpus::check_db_hand`]).
pub fn reconstruct(
    db: &PoseDb,
    input: &Take,
    set: &[String],
    choice: &MethodChoice,
    work: Work<'_>,
) -> Result<Reconstruction, OpsError> {
    choice.validate()?;
    super::corpus::check_db_hand(db, input)?;
    reconstruct_with_db(db, input, set, &choice.options(), work)
        .map_err(|e| OpsError::reconstruct_in(e, db.source.as_deref(), input.source.as_deref()))
}

/// [`reconstruct`], then the `edits` (when given) over its output ([`apply_edits`]): what
/// `handover reconstruct --edits` and `handover handover --edits` run.
pub fn reconstruct_edited(
    db: &PoseDb,
    input: &Take,
    set: &[String],
    choice: &MethodChoice,
    edits: Option<&Edits>,
    work: Work<'_>,
) -> Result<Reconstruction, OpsError> {
    let rec = reconstruct(db, input, set, choice, work)?;
    match edits {
        Some(e) if !e.is_empty() => apply_edits(db, input, &rec, e),
        _ => Ok(rec),
    }
}

/// What edits of a reconstruction of `input` with `db` are checked against.
pub fn edit_limits(db: &PoseDb, input: &Take) -> Limits {
    Limits::new(input.n_frames(), db)
}

/// A sidecar read by [`load_edits`], and what is to be said about it.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedEdits {
    pub edits: Edits,
    /// Index-only poses (a version 1 sidecar's) taken from the database
    /// ([`edits::adopted_note`]); empty when none was.
    pub notes: Vec<String>,
}

/// Reads an edits sidecar and checks it against `input`'s frames and `db`'s poses and layout;
/// the poses a version 1 sidecar names by index are taken from `db`, with a note (the CLI's
/// `--edits` and the app's "Load edits" alike).
pub fn load_edits(path: &Path, db: &PoseDb, input: &Take) -> Result<LoadedEdits, OpsError> {
    let mut edits = Edits::load(path, &edit_limits(db, input))?;
    let taken = edits.adopt_poses(db);
    let notes =
        if taken.is_empty() { Vec::new() } else { vec![edits::adopted_note(&edits, &taken, db, path)] };
    Ok(LoadedEdits { edits, notes })
}

/// The reconstruction `rec` of `input` with `edits` applied to its output markers (the
/// alignment markers stay as captured), its error against `input` recomputed. The app's
/// export and the CLI's both go through here, so they write the same markers.
pub fn apply_edits(
    db: &PoseDb,
    input: &Take,
    rec: &Reconstruction,
    edits: &Edits,
) -> Result<Reconstruction, OpsError> {
    let take = edits::apply(&rec.take, &rec.world_from_wrist, db, rec.local.scale, edits)?;
    let error = error_report(db.markers(), &db.header.layout.align, input, &take);
    Ok(Reconstruction { take, error, ..rec.clone() })
}

/// One hand of a run over both hands of a take: its database, the markers of its set and the
/// edits of its result (a sidecar is per database: its poses are the database's).
#[derive(Debug, Clone, Copy)]
pub struct HandJob<'a> {
    pub db: &'a PoseDb,
    pub set: &'a [String],
    pub edits: Option<&'a Edits>,
}

/// One hand's reconstruction in [`HandsReconstruction`].
#[derive(Debug, Clone)]
pub struct HandResult {
    /// The database's hand ([`job_side`]).
    pub side: Side,
    pub reconstruction: Reconstruction,
}

/// The reconstruction of every hand of a take ([`reconstruct_hands`]).
#[derive(Debug, Clone)]
pub struct HandsReconstruction {
    /// Every hand's output markers side by side ([`Take::join`]), in the order of the jobs:
    /// what the marker writers write and the fit reads.
    pub take: Take,
    /// Each hand's own result, in the order of the jobs.
    pub hands: Vec<HandResult>,
}

/// The hand a job's database holds: the one its names, sources or build say ([`db_hand`]), else
/// its layout's.
pub fn job_side(db: &PoseDb) -> Side {
    db_hand(db).unwrap_or(db.header.layout.side)
}

fn other_side(s: Side) -> Side {
    if s == Side::Left { Side::Right } else { Side::Left }
}

fn db_path(db: &PoseDb) -> PathBuf {
    db.source.clone().unwrap_or_default()
}

/// Refuses, before any work, the runs whose hands do not pair up: two databases of one hand
/// ([`OpsError::SameHand`]), a set naming markers of the other hand's database, or named for
/// the other hand where there is one database ([`OpsError::SetOtherHand`]), and with more than
/// one database, a database of a hand the take has no layout of ([`OpsError::HandNotInTake`]).
pub fn check_hands(jobs: &[HandJob<'_>], input: &Take) -> Result<(), OpsError> {
    for (i, a) in jobs.iter().enumerate() {
        if let Some(b) = jobs[..i].iter().find(|b| job_side(b.db) == job_side(a.db)) {
            return Err(OpsError::SameHand {
                side: job_side(a.db),
                what: "databases",
                first: db_path(b.db),
                second: db_path(a.db),
            });
        }
    }
    for a in jobs {
        let side = job_side(a.db);
        let foreign: Vec<&String> = a.set.iter().filter(|m| !a.db.markers().contains(m)).collect();
        // a marker of another database in the run, else a name that spells the other hand
        let other = jobs
            .iter()
            .find(|b| job_side(b.db) != side && foreign.iter().any(|m| b.db.markers().contains(m)));
        let markers: Vec<String> = match other {
            Some(b) => foreign.iter().filter(|m| b.db.markers().contains(m)).map(|m| m.to_string()).collect(),
            None => foreign
                .iter()
                .filter(|m| layout::discover::side_from_names(&[m.to_string()]).is_some_and(|s| s != side))
                .map(|m| m.to_string())
                .collect(),
        };
        if !markers.is_empty() {
            return Err(OpsError::SetOtherHand {
                markers,
                side,
                other: other_side(side),
                other_db: other.map(|b| db_path(b.db)),
                db: db_path(a.db),
            });
        }
    }
    if jobs.len() > 1 {
        let found = detect_layouts(input);
        for a in jobs {
            let side = job_side(a.db);
            if !found.iter().any(|l| l.side == side) {
                return Err(OpsError::HandNotInTake {
                    side,
                    db: db_path(a.db),
                    found: layout::describe(&found),
                    path: input.source.clone().unwrap_or_default(),
                });
            }
        }
    }
    Ok(())
}

/// Loads each hand's database and, where it has one, its edits sidecar (checked against that
/// database and `input` before any reconstruction, so a bad sidecar costs nothing): the pairs
/// of `handover reconstruct` and of the one shot ([`crate::ops::handover::run_one`]).
pub fn load_hands(
    hands: &[(&Path, Option<&Path>)],
    input: &Take,
) -> Result<Vec<(PoseDb, Option<LoadedEdits>)>, OpsError> {
    hands
        .iter()
        .map(|&(p, edits)| {
            let db = PoseDb::load(p)?;
            let e = edits.map(|e| load_edits(e, &db, input)).transpose()?;
            Ok((db, e))
        })
        .collect()
}

/// Reconstructs each hand of `input` with its own database, set and edits
/// ([`reconstruct_edited`]) under one method choice, and joins the results into one take
/// ([`Take::join`]): `handover reconstruct` and `handover handover` with one `--db` per hand,
/// and the app's both-hands session. The pairing is checked first ([`check_hands`]).
pub fn reconstruct_hands(
    jobs: &[HandJob<'_>],
    input: &Take,
    choice: &MethodChoice,
    work: Work<'_>,
) -> Result<HandsReconstruction, OpsError> {
    // the choice is validated by each hand's `reconstruct_edited`, before any work
    check_hands(jobs, input)?;
    let n = jobs.len().max(1) as f32;
    let mut hands = Vec::with_capacity(jobs.len());
    for (i, j) in jobs.iter().enumerate() {
        let progress = |f: f32| work.report((i as f32 + f) / n);
        let rec = reconstruct_edited(j.db, input, j.set, choice, j.edits, Work::new(work.cancel, &progress))?;
        hands.push(HandResult { side: job_side(j.db), reconstruction: rec });
    }
    let parts: Vec<&Take> = hands.iter().map(|h| &h.reconstruction.take).collect();
    let take = join_hands(&parts, input)?;
    Ok(HandsReconstruction { take, hands })
}

/// Every hand's output markers side by side in one take ([`Take::join`]), in the order given:
/// what the marker writers write and the one fit reads, so both hands go into one file and one
/// animation (`reconstruct_hands` here, the app's export of both hands). One part is itself.
pub fn join_hands(parts: &[&Take], input: &Take) -> Result<Take, OpsError> {
    match parts {
        [one] => Ok((*one).clone()),
        all => Take::join(all)
            .map_err(|cause| OpsError::Take { cause, path: input.source.clone().unwrap_or_default() }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::reconstruct::ReconstructError;

    #[test]
    fn switches_that_do_not_apply_to_the_method_are_refused() {
        let scale = MethodChoice { scale_hand: true, ..MethodChoice::new(Method::NnCone) };
        let e = scale.validate().unwrap_err();
        assert!(matches!(e, OpsError::ScaleHandPaper { method: "nn-cone" }), "{e}");
        assert!(e.to_string().contains("blend, lwr, coherent"), "{e}");
        let nn = MethodChoice { filter_width: Some(5), ..MethodChoice::new(Method::Nn) };
        assert!(matches!(nn.validate().unwrap_err(), OpsError::NoFilter { method: "nn" }));
        let even = MethodChoice { filter_width: Some(4), ..MethodChoice::new(Method::Lwr) };
        assert!(matches!(
            even.validate().unwrap_err(),
            OpsError::Reconstruct(ReconstructError::BadWidth { width: 4 })
        ));
        // the new methods keep the captured markers by default, the paper's do not
        assert!(
            MethodChoice::new(Method::Lwr).keep_captured && !MethodChoice::new(Method::NnCone).keep_captured
        );
        let ok = MethodChoice { filter_width: Some(31), scale_hand: true, ..MethodChoice::new(Method::Lwr) };
        ok.validate().unwrap();
        assert_eq!(ok.options().window(120.0).unwrap(), 31);
    }
}
