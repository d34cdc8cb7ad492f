//! The top bar's menus: File (open, the in-app browser, recent files, databases, export) and
//! View (cameras, playback, help), each item with its key beside it (from [`crate::app::help`]).

use crate::app::commands::{Command, Commands, DialogRequest, ExportKind};
use crate::app::help::key_for;
use crate::app::session::Session;

/// The File and View menus (inside the top bar's `egui::MenuBar`).
pub fn menus_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    ui.menu_button("File", |ui| file_menu_ui(ui, s, cmds));
    ui.menu_button("View", |ui| view_menu_ui(ui, s, cmds));
}

fn item(ui: &mut egui::Ui, label: &str, key: &str) -> bool {
    ui.add(egui::Button::new(label).shortcut_text(key)).clicked()
}

fn file_menu_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    let mut push = |c: Command| cmds.push(c);
    if item(ui, "Open files…", "") {
        push(Command::Dialog(DialogRequest::OpenFiles));
    }
    if ui
        .button("Open a path (in-app browser)…")
        .on_hover_text("works without a system file dialog")
        .clicked()
    {
        push(Command::Browse(DialogRequest::OpenFiles));
    }
    if ui.button("Open the demo").clicked() {
        push(Command::OpenDemo);
    }
    ui.separator();
    ui.weak("Recent files");
    if s.ui.recent.is_empty() {
        ui.weak("  (none yet)");
    }
    for p in s.ui.recent.clone() {
        let name =
            p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned());
        let exists = p.exists();
        ui.horizontal(|ui| {
            if ui.small_button("×").on_hover_text("forget this file").clicked() {
                push(Command::ForgetRecent(p.clone()));
            }
            let label = if exists { name } else { format!("{name} (missing)") };
            let r = ui.add_enabled(exists, egui::Button::new(label)).on_hover_text(p.display().to_string());
            let r = r.on_disabled_hover_text(format!("{} no longer exists", p.display()));
            if r.clicked() {
                push(Command::OpenFiles(vec![p.clone()]));
            }
        });
    }
    ui.separator();
    if ui.button("Load database…").clicked() {
        push(Command::Dialog(DialogRequest::LoadDb));
    }
    if ui.add_enabled(s.db.is_some(), egui::Button::new("Save database…")).clicked() {
        push(Command::Dialog(DialogRequest::SaveDb));
    }
    ui.separator();
    let ready = s.recon.is_some() || s.custom.result.is_some();
    for (kind, label) in [
        (ExportKind::CharacterGlb, "Export character GLB…"),
        (ExportKind::MarkersTrc, "Export markers TRC…"),
        (ExportKind::MarkersC3d, "Export markers C3D…"),
    ] {
        let ok = ready && (kind != ExportKind::CharacterGlb || s.data.character.is_some());
        if ui.add_enabled(ok, egui::Button::new(label)).clicked() {
            push(Command::Dialog(DialogRequest::Export(kind)));
        }
    }
}

fn view_menu_ui(ui: &mut egui::Ui, s: &mut Session, cmds: &mut Commands) {
    let play = if s.timeline.playing { "Pause" } else { "Play" };
    let items: [(&str, &str, Option<Command>); 6] = [
        (play, key_for("play"), Some(Command::TogglePlay)),
        ("First frame", "Home", Some(Command::Seek(0))),
        ("Last frame", "End", Some(Command::Seek(usize::MAX))),
        ("Frame hand", key_for("frame every view"), Some(Command::FrameCamera)),
        ("Reset view", key_for("reset"), Some(Command::ResetCamera)),
        ("Keyboard and mouse help", key_for("this help"), None),
    ];
    for (label, key, command) in items {
        if item(ui, label, key) {
            match command {
                Some(c) => cmds.push(c),
                None => s.show_help = true,
            }
        }
    }
    ui.separator();
    ui.checkbox(&mut s.ui.sync_cameras, "Sync character camera");
    ui.checkbox(&mut s.ui.show_other_hand, "Show the other hand");
    ui.checkbox(&mut s.ui.ghosts, "Ghosts for missing markers");
}
