//! The in-app file browser: a path field over a folder listing (up, enter a folder, pick a
//! file, or type a path). It answers a [`DialogRequest`] where the system dialog cannot open,
//! and from the File menu at any time, so opening and exporting never depend on a desktop
//! portal.

use std::path::{Path, PathBuf};

use crate::app::commands::{Command, Commands, DialogRequest};
use crate::app::session::Session;

/// One entry of the listed folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    pub name: String,
    pub is_dir: bool,
}

/// The browser's state while it is open.
#[derive(Debug, Clone)]
pub struct FileBrowser {
    pub request: DialogRequest,
    /// The folder listed.
    pub dir: PathBuf,
    /// The path typed or picked; what "open"/"save" uses.
    pub path: String,
    pub entries: Vec<Entry>,
    /// Why the folder could not be listed, or why the path was refused.
    pub problem: Option<String>,
    /// Why the browser opened instead of the system dialog, if it did.
    pub reason: Option<String>,
}

impl FileBrowser {
    /// A browser for `request` at `start` (a file: its folder is listed and it is the path; a
    /// folder: listed, the path empty).
    pub fn new(request: DialogRequest, start: PathBuf, reason: Option<String>) -> FileBrowser {
        let (dir, path) = if start.is_dir() {
            (start.clone(), String::new())
        } else {
            let dir =
                start.parent().filter(|p| !p.as_os_str().is_empty()).map_or_else(cwd, Path::to_path_buf);
            (dir, start.display().to_string())
        };
        let mut b = FileBrowser { request, dir, path, entries: Vec::new(), problem: None, reason };
        b.list();
        b
    }

    /// Reads the folder: folders first, then files, each by name.
    pub fn list(&mut self) {
        self.entries.clear();
        self.problem = None;
        match std::fs::read_dir(&self.dir) {
            Ok(rd) => {
                for e in rd.flatten() {
                    let name = e.file_name().to_string_lossy().into_owned();
                    if name.starts_with('.') {
                        continue;
                    }
                    let is_dir = e.path().is_dir();
                    self.entries.push(Entry { name, is_dir });
                }
                self.entries.sort_by(|a, b| b.is_dir.cmp(&a.is_dir).then_with(|| a.name.cmp(&b.name)));
            }
            Err(e) => self.problem = Some(format!("cannot list {}: {e}", self.dir.display())),
        }
    }

    /// Lists the parent folder.
    pub fn up(&mut self) {
        if let Some(p) = self.dir.parent() {
            self.dir = p.to_path_buf();
            self.list();
        }
    }

    /// Clicks an entry: a folder is entered, a file becomes the path.
    pub fn pick(&mut self, e: &Entry) {
        let p = self.dir.join(&e.name);
        if e.is_dir {
            self.dir = p;
            self.list();
        } else {
            self.path = p.display().to_string();
        }
    }

    /// The typed path, relative ones taken in the listed folder.
    pub fn chosen(&self) -> PathBuf {
        let p = PathBuf::from(self.path.trim());
        if p.is_absolute() { p } else { self.dir.join(p) }
    }

    /// The command the path answers the request with, or why it cannot: an opened file must
    /// exist and be a file; a saved one needs an existing folder.
    pub fn command(&self) -> Result<Command, String> {
        if self.path.trim().is_empty() {
            return Err("type a path or pick a file".into());
        }
        let p = self.chosen();
        if self.request.saves() {
            if p.is_dir() {
                return Err(format!("{} is a folder: add a file name", p.display()));
            }
            match p.parent() {
                Some(d) if d.is_dir() => {}
                _ => return Err(format!("no folder {}", p.parent().unwrap_or(&p).display())),
            }
        } else if !p.is_file() {
            return Err(format!("no file {}", p.display()));
        }
        self.request.command(vec![p]).ok_or_else(|| "no path".to_string())
    }
}

fn cwd() -> PathBuf {
    std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."))
}

/// The browser window; closes it (`*open = None`) when a path is taken or it is cancelled.
pub fn browser_window(ctx: &egui::Context, open: &mut Option<FileBrowser>, cmds: &mut Commands) {
    let Some(b) = open.as_mut() else { return };
    let mut close = false;
    let action = if b.request.saves() { "Save" } else { "Open" };
    egui::Window::new(format!("{} (in-app file browser)", b.request.what()))
        .collapsible(false)
        .default_width(460.0)
        .show(ctx, |ui| {
            if let Some(r) = &b.reason {
                ui.add(egui::Label::new(egui::RichText::new(r).color(ui.visuals().warn_fg_color)).wrap());
            }
            ui.horizontal(|ui| {
                if ui.button("up").on_hover_text("the parent folder").clicked() {
                    b.up();
                }
                ui.add(egui::Label::new(b.dir.display().to_string()).truncate());
            });
            let mut picked = None;
            egui::ScrollArea::vertical().max_height(260.0).id_salt("browser_entries").show(ui, |ui| {
                for e in &b.entries {
                    let label = if e.is_dir { format!("{}/", e.name) } else { e.name.clone() };
                    if ui.selectable_label(false, label).clicked() {
                        picked = Some(e.clone());
                    }
                }
                if b.entries.is_empty() {
                    ui.weak("(empty folder)");
                }
            });
            if let Some(e) = picked {
                b.pick(&e);
            }
            ui.horizontal(|ui| {
                ui.label("path:");
                let field = ui.add(egui::TextEdit::singleline(&mut b.path).desired_width(320.0));
                let enter = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                let go = ui.button(action).clicked() || enter;
                if go {
                    match b.command() {
                        Ok(c) => {
                            cmds.push(c);
                            close = true;
                        }
                        Err(e) => b.problem = Some(e),
                    }
                }
                if ui.button("Cancel").clicked() {
                    close = true;
                }
            });
            if let Some(p) = &b.problem {
                ui.add(egui::Label::new(egui::RichText::new(p).color(ui.visuals().error_fg_color)).wrap());
            }
        });
    if close {
        *open = None;
    }
}

/// The export path field with its one-click "Export now" (the default beside the take when
/// the field is empty: `<take>_fingers.glb` with a character, `<take>_synth.trc` without), and
/// "…" to pick the path in the in-app browser.
pub fn export_path_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands, ready: bool) {
    ui.horizontal(|ui| {
        let default = s.default_export_path(s.default_export_kind());
        ui.add(
            egui::TextEdit::singleline(&mut s.export_path)
                .hint_text(default.display().to_string())
                .desired_width(200.0),
        )
        .on_hover_text(
            "Where \"Export now\" writes: .glb the fitted character, .trc or .c3d the synthesized \
             markers. Empty: beside the take.",
        );
        if ui.add_enabled(ready, egui::Button::new("Export now")).clicked() {
            match s.export_target() {
                Ok((kind, path)) => cmds.push(Command::Export { kind, path }),
                Err(e) => s.error(crate::app::session::JobKind::Export, e),
            }
        }
        if ui.button("…").on_hover_text("choose the export file in the in-app browser").clicked() {
            let kind = s.export_target().map_or(s.default_export_kind(), |(k, _)| k);
            cmds.push(Command::Browse(DialogRequest::Export(kind)));
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::commands::ExportKind;

    #[test]
    fn lists_folders_first_goes_up_and_checks_the_path() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("takes")).unwrap();
        std::fs::write(dir.path().join("b.trc"), "x").unwrap();
        std::fs::write(dir.path().join("a.trc"), "x").unwrap();
        std::fs::write(dir.path().join(".hidden"), "x").unwrap();
        let mut b = FileBrowser::new(DialogRequest::OpenFiles, dir.path().to_path_buf(), None);
        let names: Vec<&str> = b.entries.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, ["takes", "a.trc", "b.trc"]);
        b.pick(&b.entries[2].clone());
        assert_eq!(b.command(), Ok(Command::OpenFiles(vec![dir.path().join("b.trc")])));
        b.pick(&b.entries[0].clone());
        assert_eq!(b.dir, dir.path().join("takes"));
        assert!(b.entries.is_empty());
        b.path = "missing.trc".into();
        assert_eq!(b.command(), Err(format!("no file {}", dir.path().join("takes/missing.trc").display())));
        b.up();
        assert_eq!(b.dir, dir.path());
        // saving: a new file in an existing folder, typed relative to the listed folder
        let mut s = FileBrowser::new(
            DialogRequest::Export(ExportKind::CharacterGlb),
            dir.path().join("take_fingers.glb"),
            None,
        );
        assert_eq!(s.dir, dir.path());
        assert_eq!(
            s.command(),
            Ok(Command::Export { kind: ExportKind::CharacterGlb, path: dir.path().join("take_fingers.glb") })
        );
        s.path = "nowhere/x.glb".into();
        assert!(s.command().unwrap_err().starts_with("no folder"), "{:?}", s.command());
        s.path = "takes".into();
        assert!(s.command().unwrap_err().contains("is a folder"));
    }
}
