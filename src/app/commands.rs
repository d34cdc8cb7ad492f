//! Commands panels push during a frame and the app applies after it (rerun's
//! `SystemCommand` pattern): panels stay free of side effects and borrow nothing mutably.

use std::path::PathBuf;

use crate::layout::Side;

/// What a marker is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Role {
    /// One of the three wrist-alignment markers.
    Alignment,
    /// A candidate hand marker (part of the paper's M).
    Candidate,
    /// Not used.
    Ignored,
}

/// What is exported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportKind {
    /// The fitted character, glTF binary.
    CharacterGlb,
    /// Synthesized markers, TRC.
    MarkersTrc,
    /// Synthesized markers, C3D.
    MarkersC3d,
}

/// One thing the user asked for.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Open capture/character files (dialog, drop or command line).
    OpenFiles(Vec<PathBuf>),
    /// Replace the data with the built-in demo.
    OpenDemo,
    SetRole {
        marker: String,
        role: Role,
    },
    SetSide(Side),
    /// Mark corpus take `index` as the test take (or back).
    SetTestTake(Option<usize>),
    BuildDb,
    CancelDb,
    SaveDb(PathBuf),
    LoadDb(PathBuf),
    RunSearch,
    CancelSearch,
    /// Start the p × m sweep for the heat map.
    RunSweep,
    CancelSweep,
    /// Select a row of the ranked table (index into the search result rows).
    SelectRow(usize),
    /// Add or remove a marker of the custom (picked) set.
    TogglePick(String),
    ClearPicks,
    TogglePlay,
    /// Step the timeline by frames.
    Step(i64),
    /// Move the timeline to a frame.
    Seek(usize),
    /// Frame the camera on the current hand.
    FrameCamera,
    Export {
        kind: ExportKind,
        path: PathBuf,
    },
    DismissMessage(usize),
}

/// The queue of one frame's commands.
#[derive(Debug, Default)]
pub struct Commands(Vec<Command>);

impl Commands {
    pub fn push(&mut self, c: Command) {
        self.0.push(c);
    }

    pub fn take(&mut self) -> Vec<Command> {
        std::mem::take(&mut self.0)
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}
