//! handover: finger animation for full-body motion capture from a few hand markers, after
//! Kang, Wheatland, Neff and Zordan, "Automatic hand-over animation for free-hand motions from
//! low resolution input".
//!
//! # Layer map (layers point down only; nothing below imports anything above it)
//!
//! | floor | modules | what they hold |
//! |---|---|---|
//! | faces | `main.rs`, [`cli`], `app` (feature `gui`) | the command line and the egui app: thin, they call [`ops`] and never each other |
//! | drawing | `render` (feature `gui`) | wgpu pipelines and WGSL; CPU draw lists are testable without a GPU |
//! | orchestration | [`ops`] | every job both faces do: load a corpus, build a database, search, reconstruct, fit + export + validate |
//! | compute | `gpu` (feature `gpu`, on with `gui`) | the marker-set search's blocks scored on the GPU (wgpu compute, `shaders/search.wgsl`) |
//! | method | [`method`], [`demo`] | alignment, pose database, search, the one reconstruction pipeline and its method registry; the built-in demo |
//! | data | [`layout`], [`io`], [`rig`] | files in and out (one reader per format, registered in [`io::Format::info`]); hand layouts; the character and its fit |
//! | ground | [`take`], [`work`], [`jobs`], [`names`] | the take model; cancel/progress; the one place that owns threads; paths on one line in messages, repeated names |
//!
//! Data flows one way: files → [`io`] → [`take::Take`] → `align` → `posedb` → `search` /
//! `reconstruct` → [`rig::fit`] → [`rig::export`] → file. Domain modules never import egui,
//! eframe, wgpu or rfd (the compute floor `gpu`, behind its own feature, is the one that uses
//! wgpu, reached only through [`method::search::BlockScorer`]); they build with
//! `--no-default-features`. ARCHITECTURE.md has the
//! steps to add a format, a method or a panel.

// Numeric kernels index several parallel arrays by one loop variable, use `!(a < b)` on purpose
// so that NaN takes the safe branch, and pass small tuple types around: these style lints fight
// that code rather than help it.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord, clippy::type_complexity)]

pub mod cli;
pub mod demo;
pub mod geom;
pub mod io;
pub mod jobs;
pub mod layout;
pub mod method;
pub mod names;
pub mod ops;
pub mod rig;
pub mod take;
pub mod work;

#[cfg(feature = "gui")]
pub mod app;
#[cfg(feature = "gpu")]
pub mod gpu;
#[cfg(feature = "gui")]
pub mod render;
