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

impl ExportKind {
    /// The file name the save dialog suggests, and its extension.
    pub fn suggested_file(self) -> (&'static str, &'static str) {
        match self {
            ExportKind::CharacterGlb => ("hand.glb", "glb"),
            ExportKind::MarkersTrc => ("synth.trc", "trc"),
            ExportKind::MarkersC3d => ("synth.c3d", "c3d"),
        }
    }

    /// The suffix of the default export file beside the take (`<take>_fingers.glb`).
    pub fn default_suffix(self) -> &'static str {
        match self {
            ExportKind::CharacterGlb => "_fingers.glb",
            ExportKind::MarkersTrc => "_synth.trc",
            ExportKind::MarkersC3d => "_synth.c3d",
        }
    }

    /// What a path's extension exports (`.glb`, `.trc`, `.c3d`, any case).
    pub fn for_path(path: &std::path::Path) -> Option<ExportKind> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        [ExportKind::CharacterGlb, ExportKind::MarkersTrc, ExportKind::MarkersC3d]
            .into_iter()
            .find(|k| k.suggested_file().1 == ext)
    }
}

/// A file dialog to show; the path the user chooses becomes the command of the same name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DialogRequest {
    /// Capture or character files to open ([`Command::OpenFiles`]).
    OpenFiles,
    /// A pose database to load ([`Command::LoadDb`]).
    LoadDb,
    /// Where to save the pose database ([`Command::SaveDb`]).
    SaveDb,
    /// Where to export ([`Command::Export`]).
    Export(ExportKind),
}

impl DialogRequest {
    /// What the messages call the dialog's action.
    pub fn what(self) -> &'static str {
        match self {
            DialogRequest::OpenFiles => "open files",
            DialogRequest::LoadDb => "load database",
            DialogRequest::SaveDb => "save database",
            DialogRequest::Export(_) => "export",
        }
    }

    /// Whether the dialog names a file to write (a save dialog).
    pub fn saves(self) -> bool {
        matches!(self, DialogRequest::SaveDb | DialogRequest::Export(_))
    }

    /// The command the chosen paths become; `None` when no path was chosen.
    pub fn command(self, mut paths: Vec<PathBuf>) -> Option<Command> {
        if paths.is_empty() {
            return None;
        }
        Some(match self {
            DialogRequest::OpenFiles => Command::OpenFiles(paths),
            DialogRequest::LoadDb => Command::LoadDb(paths.swap_remove(0)),
            DialogRequest::SaveDb => Command::SaveDb(paths.swap_remove(0)),
            DialogRequest::Export(kind) => Command::Export { kind, path: paths.swap_remove(0) },
        })
    }
}

/// One thing the user asked for.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Show a file dialog (on a worker: the UI keeps drawing); the chosen path is then
    /// applied as the request's command.
    Dialog(DialogRequest),
    /// Answer a file request in the in-app file browser instead of the system dialog.
    Browse(DialogRequest),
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
    /// Remove corpus take `index`, or the test take (`None`), from the session.
    RemoveTake(Option<usize>),
    BuildDb,
    CancelDb,
    SaveDb(PathBuf),
    LoadDb(PathBuf),
    RunSearch,
    CancelSearch,
    /// Start the p × m sweep for the heat map.
    RunSweep,
    CancelSweep,
    /// Take the p and m of a heat map cell (clicked) as the selected p and m.
    UseSweepCell {
        p: usize,
        m: usize,
    },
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
    /// Frame every view's camera on the current hand (and follow it again).
    FrameCamera,
    /// Every view's camera back to its starting orientation, framed on the hand.
    ResetCamera,
    /// Forget a file of the recent-files list.
    ForgetRecent(PathBuf),
    Export {
        kind: ExportKind,
        path: PathBuf,
    },
    DismissMessage(usize),
    /// Select frames, add, remove or reorder an edit, save or load the sidecar.
    Edit(crate::app::edits_ui::EditCommand),
    /// Step back or forward through the undoable changes ([`crate::app::undo`]).
    Undo,
    Redo,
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

    pub fn extend(&mut self, c: impl IntoIterator<Item = Command>) {
        self.0.extend(c);
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}
