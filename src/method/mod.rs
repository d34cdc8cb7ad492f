//! The pipeline: wrist alignment, pose database, marker-set search, reconstruction,
//! evaluation (Kang et al., sections 2–4), and the methods that go beyond the paper.
//!
//! Flow: a [`Take`](crate::take::Take) → [`align::align_take`] (wrist frame) →
//! [`posedb::PoseDb::build`] (k-means, [`kmeans`]) → [`search::search`] (rank marker subsets)
//! and [`reconstruct::reconstruct`] (the full hand from a few markers, every [`Method`]) →
//! [`eval`] (the paper's tables). [`nearest`] is the nearest-pose kernel they share,
//! [`methods`] the registry of methods, [`filter`] the temporal filters, [`keep`] the captured
//! markers' handling. [`beyond`] holds the new methods' estimates, hand-size normalisation,
//! the occlusion model and the comparison. `synth` (feature `testkit`) generates small hands for tests and
//! benchmarks.

pub mod align;
pub mod beyond;
pub mod coverage;
pub mod edits;
pub mod eval;
pub mod filter;
pub mod gaps;
pub mod handsize;
pub mod keep;
pub mod kmeans;
pub mod methods;
pub mod nearest;
pub mod posedb;
pub mod reconstruct;
pub mod search;
#[cfg(any(test, feature = "testkit"))]
pub mod synth;

pub use methods::Method;
