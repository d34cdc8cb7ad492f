//! The character: glTF loading and hand-bone naming, finger fitting (IK), glTF export.
//!
//! Flow: [`character::Character::load`] → [`fit::fit_hand`] (markers of a [`crate::take::Take`]
//! placed by a [`crate::layout::HandLayout`]) → [`export::export`] (a copy of the input asset plus
//! the fitted finger rotations). Errors of the whole module are one [`RigError`].
//!
//! Besides: `synth` (feature `testkit`) builds procedural test characters, `glb` is the crate's one GLB writer
//! (those characters and the demo mannequin), `linalg` the fit's small linear algebra, `buffers`
//! the check of a glTF's buffers, views and accessors that both loading and export read through.

use std::path::PathBuf;

use crate::layout::Side;

pub mod buffers;
pub mod character;
pub mod export;
pub mod fit;
pub(crate) mod glb;
mod linalg;
pub mod naming;
#[cfg(any(test, feature = "testkit"))]
pub mod synth;

pub use character::Character;
pub use naming::{Convention, FingerBones, HandBones, MappingFile};

/// Errors of loading, fitting and exporting a character. Paths come last.
///
/// A wrapped error is part of the message and its field a `cause` ([`crate::io::IoError`]
/// says why). `Read` and `Naming` still call it `source` (src/rig/character.rs builds them by
/// that name), so [`crate::ops::OpsError::Rig`] does not pass the chain on: the faces see the
/// cause once, in the message.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error("cannot read {}: {source}", crate::names::path(path))]
    Read { path: PathBuf, source: std::io::Error },
    #[error("cannot write {}: {cause}", crate::names::path(path))]
    Write { path: PathBuf, cause: std::io::Error },
    #[error("glTF: {message} in {}", crate::names::path(path))]
    Gltf { message: String, path: PathBuf },
    #[error("glTF: the nodes are not a tree: {} in {}", join(problems), crate::names::path(path))]
    NodeGraph { problems: Vec<character::GraphProblem>, path: PathBuf },
    #[error("glTF: {} in {}", join(problems), crate::names::path(path))]
    Channels { problems: Vec<character::ChannelProblem>, path: PathBuf },
    #[error("glTF: {} in {}", join(problems), crate::names::path(path))]
    Data { problems: Vec<buffers::DataProblem>, path: PathBuf },
    #[error("glTF requires extensions this loader cannot serve (extensionsRequired): {} in {}", names.join(", "), crate::names::path(path))]
    UnsupportedExtension { names: Vec<String>, path: PathBuf },
    #[error("{source} in {}", crate::names::path(path))]
    Naming { source: naming::NamingError, path: PathBuf },
    #[error("several skeletons name a bone {bone:?}, so it is ambiguous which skin holds the hands ({}): give a mapping file, in {}", skins.join(", "), crate::names::path(path))]
    AmbiguousSkins { bone: String, skins: Vec<String>, path: PathBuf },
    #[error("the character has no {side:?} hand bones (it has: {}) in {}", found.join(", "), crate::names::path(path))]
    NoHand { side: Side, found: Vec<String>, path: PathBuf },
    #[error(
        "the character's {side:?} hand cannot be aligned: its rigid points (hand bone {hand}, first finger bones {}) all sit at one place in its rest pose, in {}",
        bones.join(", "),
        path.display()
    )]
    DegenerateHand { side: Side, hand: String, bones: Vec<String>, path: PathBuf },
    // not `#[from]`, which would make the fit error a source too, printed after this message
    #[error("fit: {0}")]
    Fit(fit::FitError),
    #[error("no animation named {name:?} (the file has: {}) in {}", valid.join(", "), crate::names::path(path))]
    NoAnimation { name: String, valid: Vec<String>, path: PathBuf },
    #[error(transparent)]
    OutputRefused(#[from] crate::io::OutputRefused),
    #[error(transparent)]
    Input(#[from] crate::io::InputError),
    #[error(
        "glTF: the URI {uri:?} {why}; a buffer or image must be a file in the character's folder or a data: URI, in {}",
        crate::names::path(path)
    )]
    Uri { uri: String, why: &'static str, path: PathBuf },
    #[error("{cause}, exporting {}", crate::names::path(path))]
    KeyTimes { cause: export::KeyTimesError, path: PathBuf },
    #[error("output must end in .glb or .gltf: {}", crate::names::path(path))]
    OutputKind { path: PathBuf },
    /// The Khronos validator found errors in the export's temp: nothing was replaced.
    #[error(
        "the glTF-Validator found {errors} errors ({first}) in the export, so it was not written: {}",
        crate::names::path(path)
    )]
    Invalid { errors: u64, first: String, path: PathBuf },
    #[error(transparent)]
    Cancelled(#[from] crate::work::Cancelled),
}

impl From<fit::FitError> for RigError {
    fn from(e: fit::FitError) -> Self {
        RigError::Fit(e)
    }
}

fn join<T: std::fmt::Display>(problems: &[T]) -> String {
    problems.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; ")
}
