//! The paper's pipeline: wrist alignment, pose database, marker-set search, reconstruction,
//! evaluation (Kang et al., sections 2–4), plus the methods that go beyond it.
//!
//! Flow: a [`Take`](crate::take::Take) → [`align::align_take`] (wrist frame) →
//! [`posedb::PoseDb::build`] (k-means, [`kmeans`]) → [`search::search`] (rank marker subsets)
//! and [`reconstruct::reconstruct`] (full hand from a few markers) → [`eval`] (the paper's
//! tables). [`synth`] generates small hands for tests and benchmarks. [`beyond`] adds blended,
//! time-coherent and occlusion-proof reconstruction and the comparison against the paper.

pub mod align;
pub mod beyond;
pub mod eval;
pub mod kmeans;
pub mod posedb;
pub mod reconstruct;
pub mod search;
pub mod synth;
