//! Reconstruction with a pose database under a method chosen by the user (the CLI's
//! `reconstruct` and `handover`, the app's set selection and picked sets).

use std::path::Path;

use super::OpsError;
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
