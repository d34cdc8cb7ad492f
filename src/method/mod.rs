//! The paper's pipeline: wrist alignment, pose database, marker-set search, reconstruction,
//! evaluation (Kang et al., sections 2–4), plus the methods that go beyond it.

pub mod align;
pub mod eval;
pub mod posedb;
pub mod reconstruct;
pub mod search;
