//! The keyboard and mouse help: one table the help overlay (`?` or F1) and the menus' key hints
//! read, so what the app lists is what its shortcut handler does.

/// Every key and mouse input with what it does.
pub const KEYS: &[(&str, &str)] = &[
    ("space", "play / pause"),
    ("Left / Right arrow", "step one frame (shift: 10)"),
    ("Home / End", "first / last frame"),
    ("F", "frame every view on the hand in use"),
    ("R", "reset every view's camera (Home is the first frame)"),
    ("Ctrl+Z / Ctrl+Shift+Z or Ctrl+Y", "undo / redo (roles, side, picked set, method, edits)"),
    ("? / F1", "this help (Esc closes it)"),
    ("drag", "orbit"),
    ("right, middle or shift drag", "pan (turns \"follow\" off)"),
    ("scroll", "zoom towards the cursor (stops outside the hand)"),
    ("drag on the range bar or the error plot", "select frames to edit"),
    ("click a marker", "add it to / remove it from the picked set"),
    ("drop files on the window", "open them"),
];

/// The key of the [`KEYS`] entry whose action starts with `action`, for a menu's hint.
pub fn key_for(action: &str) -> &'static str {
    KEYS.iter().find(|(_, a)| a.starts_with(action)).map_or("", |(k, _)| k)
}

/// The help overlay, while `open`.
pub fn help_window(ctx: &egui::Context, open: &mut bool) {
    if !*open {
        return;
    }
    egui::Window::new("Keyboard and mouse")
        .collapsible(false)
        .resizable(false)
        .open(open)
        .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
        .show(ctx, |ui| {
            egui::Grid::new("help_keys").striped(true).num_columns(2).show(ui, |ui| {
                for (key, what) in KEYS {
                    ui.strong(*key);
                    ui.label(*what);
                    ui.end_row();
                }
            });
        });
}
