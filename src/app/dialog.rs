//! File dialogs: what the session runs on a worker when a panel asks for a file (the system
//! dialog in the app; tests answer for the user through [`FileDialog`]). Where no system dialog
//! can open, the answer is a [`DialogError`] saying why, and the session opens the in-app file
//! browser ([`crate::app::file_browser`]) instead.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::app::commands::DialogRequest;

/// Why no file dialog could be shown.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DialogError {
    /// No dialog backend is reachable (no desktop portal, no zenity, ...).
    #[error("the system file dialog cannot open: {why}")]
    Unavailable { why: String },
}

/// A dialog's answer: the chosen paths, `None` when the user chose none, or why no dialog
/// could open.
pub type DialogAnswer = Result<Option<Vec<PathBuf>>, DialogError>;

/// Shows a file dialog and returns its answer. The app uses the system dialog
/// ([`system_file_dialog`]); tests answer for the user.
pub type FileDialog = Arc<dyn Fn(DialogRequest) -> DialogAnswer + Send + Sync>;

/// The system file dialog (rfd), with the filter and suggested name of each request. rfd
/// answers `None` both when the user cancels and when no backend could open, so the backends
/// are probed first ([`probe_backends`]) and a missing one is an error, not a silent no-op.
pub fn system_file_dialog(req: DialogRequest) -> DialogAnswer {
    probe_backends(|k| std::env::var_os(k), |p| p.exists())?;
    let save = |name: &str, ext: &str| {
        rfd::FileDialog::new().set_file_name(name).add_filter(ext, &[ext]).save_file().map(|p| vec![p])
    };
    Ok(match req {
        DialogRequest::OpenFiles => {
            // every extension a registered capture format uses, and the character's
            let mut exts: Vec<&str> =
                crate::io::Format::ALL.iter().flat_map(|f| f.extensions()).copied().collect();
            exts.extend(["glb", "gltf"]);
            exts.dedup();
            rfd::FileDialog::new().add_filter("capture or character", &exts).pick_files()
        }
        DialogRequest::LoadDb => {
            rfd::FileDialog::new().add_filter("posedb", &["posedb"]).pick_file().map(|p| vec![p])
        }
        DialogRequest::SaveDb => save("hand.posedb", "posedb"),
        DialogRequest::Export(kind) => {
            let (name, ext) = kind.suggested_file();
            save(name, ext)
        }
    })
}

/// Whether one of rfd's Linux backends can open: the desktop portal (a D-Bus session bus and
/// an installed `org.freedesktop.portal.Desktop` service) or its fallback, `zenity` on the
/// `PATH`. `env` reads an environment variable, `exists` tests a path (tests pass their own).
/// Other systems have a native dialog and always pass.
pub fn probe_backends(
    env: impl Fn(&str) -> Option<OsString>,
    exists: impl Fn(&Path) -> bool,
) -> Result<(), DialogError> {
    if !cfg!(target_os = "linux") {
        return Ok(());
    }
    let paths = |var: &str, default: &str| -> Vec<PathBuf> {
        let v = env(var).filter(|v| !v.is_empty()).unwrap_or_else(|| default.into());
        std::env::split_paths(&v).collect()
    };
    if paths("PATH", "/usr/bin:/bin").iter().any(|d| exists(&d.join("zenity"))) {
        return Ok(());
    }
    let bus = env("DBUS_SESSION_BUS_ADDRESS").is_some_and(|v| !v.is_empty())
        || env("XDG_RUNTIME_DIR").is_some_and(|d| exists(&Path::new(&d).join("bus")));
    let portal = paths("XDG_DATA_DIRS", "/usr/local/share:/usr/share")
        .iter()
        .any(|d| exists(&d.join("dbus-1/services/org.freedesktop.portal.Desktop.service")));
    let why = match (bus, portal) {
        (true, true) => return Ok(()),
        (false, true) => "no D-Bus session bus for the desktop portal, and no zenity on PATH",
        (true, false) => "no desktop portal (xdg-desktop-portal) installed, and no zenity on PATH",
        (false, false) => "no desktop portal or D-Bus session bus, and no zenity on PATH",
    };
    Err(DialogError::Unavailable { why: why.into() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn probe(vars: &[(&str, &str)], files: &[&str]) -> Result<(), DialogError> {
        let env = |k: &str| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| OsString::from(v));
        let exists = |p: &Path| files.iter().any(|f| Path::new(f) == p);
        probe_backends(env, exists)
    }

    #[test]
    #[cfg(target_os = "linux")]
    fn a_missing_backend_is_an_error_that_says_what_is_missing() {
        let portal = "/usr/share/dbus-1/services/org.freedesktop.portal.Desktop.service";
        let path = ("PATH", "/opt/bin:/usr/bin");
        assert_eq!(probe(&[path], &["/opt/bin/zenity"]), Ok(()));
        assert_eq!(probe(&[path, ("DBUS_SESSION_BUS_ADDRESS", "unix:path=/x")], &[portal]), Ok(()));
        assert_eq!(probe(&[path, ("XDG_RUNTIME_DIR", "/run/user/5")], &["/run/user/5/bus", portal]), Ok(()));
        let err = |why: &str| Err(DialogError::Unavailable { why: why.into() });
        assert_eq!(
            probe(&[path], &[portal]),
            err("no D-Bus session bus for the desktop portal, and no zenity on PATH")
        );
        assert_eq!(
            probe(&[path, ("DBUS_SESSION_BUS_ADDRESS", "unix:path=/x")], &[]),
            err("no desktop portal (xdg-desktop-portal) installed, and no zenity on PATH")
        );
        let e = probe(&[path], &[]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the system file dialog cannot open: no desktop portal or D-Bus session bus, and no zenity on PATH"
        );
    }
}
