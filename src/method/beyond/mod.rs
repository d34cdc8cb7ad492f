//! Beyond the paper: the methods that blend poses, stay coherent in time and survive missing
//! markers, the hand-size normalisation, the occlusion model and the comparison against the
//! paper. Every method runs through the one pipeline in [`crate::method::reconstruct`]; this
//! module holds their estimates and the tools to measure them.
//!
//! | name | per frame | over time |
//! |---|---|---|
//! | `nn` | nearest pose by the observed markers' ED | none (the paper before filtering) |
//! | `nn-cone` | nearest pose | the paper's cone filter, 15 samples at 120 Hz |
//! | `blend` | inverse-distance blend of the k nearest ([`blend::blend`]) | Savitzky–Golay |
//! | `lwr` | locally weighted ridge regression over the k nearest ([`blend::lwr`]) | Savitzky–Golay |
//! | `coherent` | the k nearest whole poses | Viterbi path through them ([`coherent::viterbi`]), then Savitzky–Golay |
//!
//! The neighbours come from a [`Source`](crate::method::reconstruct::Source): the p-pose
//! database or every complete frame of the aligned corpus
//! ([`Reference`](crate::method::nearest::Reference)). The default is `lwr` over the p-pose
//! database with k = 64, a ridge of 0.01 that grows with the query's distance outside its
//! neighbours (`ridge_adapt` = 3), a 9-sample (at 120 Hz) Savitzky–Golay, and the captured set
//! markers kept ([`crate::method::keep`]); docs/method.md has the measurements behind that
//! choice.

pub mod blend;
pub mod coherent;
pub mod compare;
pub mod occlusion;
