//! Integration tests: one binary, one module per area.

#[cfg(feature = "gui")]
mod app;
#[cfg(feature = "gui")]
mod app_choices;
#[cfg(feature = "gui")]
mod app_fit;
#[cfg(feature = "gui")]
mod app_habits;
#[cfg(feature = "gui")]
mod app_hands;
#[cfg(feature = "gui")]
mod app_steady;
#[cfg(feature = "gui")]
mod app_views;
mod batch;
mod beyond;
mod cli;
mod common;
mod corpora;
mod device;
mod edits;
mod golden;
#[cfg(feature = "gpu")]
mod gpu;
mod io_bvh;
mod io_c3d;
mod io_text;
mod layers;
mod layouts;
mod method;
mod rig;
mod search_prune;
mod trust_db;
mod trust_db_header;
mod trust_hangs;
#[cfg(unix)] // named pipes, /dev/zero, wait4
mod trust_inputs;
mod trust_messages;
#[cfg(unix)] // hard links, symlinks, /dev/full
mod trust_outputs;
mod trust_rig;
mod trust_sides;
#[cfg(unix)] // signals, /proc
mod trust_temps;
mod trust_usage;
mod two_hands;
mod units;
