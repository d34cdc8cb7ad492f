//! File dialogs: what the session runs on a worker when a panel asks for a file (the system
//! dialog in the app; tests answer for the user through [`FileDialog`]).

use std::path::PathBuf;
use std::sync::Arc;

use crate::app::commands::DialogRequest;

/// Shows a file dialog and returns the chosen paths, `None` when none was chosen. The app uses
/// the system dialog ([`system_file_dialog`]); tests answer for the user.
pub type FileDialog = Arc<dyn Fn(DialogRequest) -> Option<Vec<PathBuf>> + Send + Sync>;

/// The system file dialog (rfd), with the filter and suggested name of each request.
pub fn system_file_dialog(req: DialogRequest) -> Option<Vec<PathBuf>> {
    let save = |name: &str, ext: &str| {
        rfd::FileDialog::new().set_file_name(name).add_filter(ext, &[ext]).save_file().map(|p| vec![p])
    };
    match req {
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
    }
}
