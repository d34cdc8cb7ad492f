//! The UI state the app persists between runs (eframe storage): settings and view choices
//! only. Loaded data and computed results live in [`crate::app::session`] and are never stored.

use serde::{Deserialize, Serialize};

use crate::layout::Side;
use crate::render::OrbitCamera;

/// Presets for the pose-database size p (the paper's Table 1).
pub const P_PRESETS: [usize; 4] = [50, 100, 500, 1000];
/// The range of marker-set sizes m offered.
pub const M_RANGE: std::ops::RangeInclusive<usize> = 1..=8;

/// How the test take is chosen when the data has no separate test file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Split {
    /// Corpus takes are the database, the test take is a take of its own.
    ByTake,
    /// The last `test_fraction` of the (single) corpus take's frames is the test sequence.
    FrameRange { test_fraction: f32 },
}

impl Split {
    /// The split every session starts with.
    pub fn by_take() -> Split {
        Split::ByTake
    }
}

/// Which column the ranked table is sorted by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SortKey {
    Rank,
    Mean,
    Sigma,
    Spread,
}

/// The persisted settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct UiState {
    /// Pose database size.
    pub p: usize,
    /// Marker-set size searched.
    pub m: usize,
    /// Hand to work on.
    pub side: Side,
    /// How the test take is chosen. Not persisted: it depends on the files opened, and a
    /// restored "last part of the corpus" silently changed the next session's test take.
    #[serde(skip, default = "Split::by_take")]
    pub split: Split,
    pub show_data: bool,
    pub show_posedb: bool,
    pub show_search: bool,
    pub show_export: bool,
    pub show_plots: bool,
    pub show_character: bool,
    /// One camera shared by the ground-truth and synthesized views.
    pub camera: OrbitCamera,
    /// Playback speed factor (1 = the take's rate).
    pub speed: f32,
    pub looping: bool,
    /// Draw the synthesized hand over the ground truth in one view.
    pub overlay: bool,
    /// Keep the camera's target on the hand as it moves (panning turns this off).
    pub follow_hand: bool,
    /// Colour synthesized markers by their error.
    pub error_colors: bool,
    /// Rank the top sets by spread (the paper's distance criterion) instead of error.
    pub spread_rerank: bool,
    pub sort: SortKey,
    pub sort_descending: bool,
    /// Build a small database at start when the demo opens.
    pub auto_build_demo: bool,
    /// Reconstruction method (`nn-cone` is the paper's; the default is the product's).
    pub method: crate::method::Method,
    /// Output the captured set markers as captured (the new methods only; the paper's method
    /// always substitutes whole database poses).
    pub keep_captured: bool,
    /// Scale the database hand to the capture's (the new methods only).
    pub scale_hand: bool,
    /// The character view's camera turns and zooms with the marker views'.
    pub sync_cameras: bool,
    /// Draw the other hand's markers (hidden by default: clutter around the hand in use).
    pub show_other_hand: bool,
    /// Draw missing ground-truth markers as ghosts where they were last seen.
    pub ghosts: bool,
    /// Files opened lately, newest first (the File menu), at most [`RECENT_LEN`].
    pub recent: Vec<std::path::PathBuf>,
}

/// How many recent files the File menu keeps.
pub const RECENT_LEN: usize = 10;

impl Default for UiState {
    fn default() -> Self {
        UiState {
            p: 100,
            m: 3,
            side: Side::Right,
            split: Split::ByTake,
            show_data: true,
            show_posedb: true,
            show_search: true,
            show_export: true,
            show_plots: true,
            show_character: true,
            camera: OrbitCamera::default(),
            speed: 1.0,
            looping: true,
            overlay: false,
            follow_hand: true,
            error_colors: true,
            spread_rerank: false,
            sort: SortKey::Rank,
            sort_descending: false,
            auto_build_demo: true,
            method: crate::method::reconstruct::Options::default().method,
            keep_captured: crate::method::reconstruct::Options::default().keep_observed,
            scale_hand: false,
            sync_cameras: false,
            show_other_hand: false,
            ghosts: true,
            recent: Vec::new(),
        }
    }
}

impl UiState {
    /// The eframe storage key.
    pub const KEY: &'static str = "handover.ui";

    /// Puts `path` first in the recent files (once), dropping the oldest beyond
    /// [`RECENT_LEN`].
    pub fn remember(&mut self, path: &std::path::Path) {
        let path = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        self.recent.retain(|p| *p != path);
        self.recent.insert(0, path);
        self.recent.truncate(RECENT_LEN);
    }

    /// The restored choices that change results and differ from a fresh start's, each as
    /// "method nn-cone (the default is lwr)": what the app says when it restores them, so a
    /// result never changes without a word (issue 24: a persisted `nn-cone` made the next
    /// demo's error red).
    pub fn restored_choices(&self) -> Vec<String> {
        let d = UiState::default();
        let on_off = |b: bool| if b { "on" } else { "off" };
        let mut v = Vec::new();
        if self.method != d.method {
            v.push(format!("method {} (the default is {})", self.method.id(), d.method.id()));
        }
        if self.keep_captured != d.keep_captured && !self.method.is_paper() {
            v.push(format!(
                "keep captured markers {} (the default is {})",
                on_off(self.keep_captured),
                on_off(d.keep_captured)
            ));
        }
        if self.scale_hand != d.scale_hand && !self.method.is_paper() {
            v.push(format!(
                "hand-size normalisation {} (the default is {})",
                on_off(self.scale_hand),
                on_off(d.scale_hand)
            ));
        }
        v
    }

    /// The message that names [`UiState::restored_choices`], `None` when there is none.
    pub fn restored_note(&self) -> Option<String> {
        let v = self.restored_choices();
        (!v.is_empty()).then(|| {
            format!("restored from the last session: {} (change it under Marker search)", v.join(", "))
        })
    }

    /// Clamps values a hand-edited or older storage could hold out of range.
    pub fn sanitized(mut self) -> UiState {
        self.p = self.p.clamp(1, 100_000);
        self.m = self.m.clamp(*M_RANGE.start(), *M_RANGE.end());
        if !(self.speed.is_finite() && self.speed > 0.0) {
            self.speed = 1.0;
        }
        self.speed = self.speed.clamp(0.05, 8.0);
        let c = &mut self.camera;
        let camera_ok = c.distance_mm.is_finite()
            && c.distance_mm > 0.0
            && c.target_mm.iter().all(|v| v.is_finite())
            && c.fov_y > 0.05
            && c.fov_y < 3.0;
        if !camera_ok {
            *c = OrbitCamera::default();
        }
        self.recent.truncate(RECENT_LEN);
        if let Split::FrameRange { test_fraction } = &mut self.split {
            if !test_fraction.is_finite() {
                *test_fraction = 0.2;
            }
            *test_fraction = test_fraction.clamp(0.05, 0.9);
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_json_and_fills_missing_fields() {
        let mut s = UiState { p: 500, m: 6, side: Side::Left, overlay: true, ..Default::default() };
        s.camera.yaw = 1.25;
        let json = serde_json::to_string(&s).unwrap();
        let back: UiState = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        let partial: UiState = serde_json::from_str(r#"{"p": 50}"#).unwrap();
        assert_eq!(partial.p, 50);
        assert_eq!(partial.m, UiState::default().m);
    }

    /// The split depends on the files: a session never restores it, so the next files open
    /// with their own test take.
    #[test]
    fn the_split_is_not_persisted() {
        let s = UiState { split: Split::FrameRange { test_fraction: 0.2 }, p: 500, ..Default::default() };
        let json = serde_json::to_string(&s).unwrap();
        assert!(!json.contains("split") && !json.contains("test_fraction"), "{json}");
        let back: UiState = serde_json::from_str(&json).unwrap();
        assert_eq!(back.split, Split::ByTake);
        assert_eq!(back.p, 500, "preferences are still restored");
        // and a storage written before this change does not bring it back
        let old = r#"{"p": 500, "split": {"FrameRange": {"test_fraction": 0.2}}}"#;
        let back: UiState = serde_json::from_str(old).unwrap();
        assert_eq!(back.split, Split::ByTake);
    }

    #[test]
    fn recent_files_are_newest_first_once_each_and_persisted() {
        let mut s = UiState::default();
        for i in 0..12 {
            s.remember(std::path::Path::new(&format!("/no/such/take{i}.trc")));
        }
        s.remember(std::path::Path::new("/no/such/take5.trc"));
        assert_eq!(s.recent.len(), RECENT_LEN);
        assert_eq!(s.recent[0], std::path::PathBuf::from("/no/such/take5.trc"));
        assert_eq!(s.recent[1], std::path::PathBuf::from("/no/such/take11.trc"));
        assert_eq!(s.recent.iter().filter(|p| p.ends_with("take5.trc")).count(), 1);
        assert!(!s.recent.iter().any(|p| p.ends_with("take1.trc")), "the oldest went first");
        let back: UiState = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back.recent, s.recent);
    }

    /// Issue 24: a persisted method other than the default changed the next session's results
    /// with no word; the app now names what it restored.
    #[test]
    fn restored_choices_that_change_results_are_named() {
        assert_eq!(UiState::default().restored_note(), None, "a fresh start restores nothing to tell");
        let s = UiState { method: crate::method::Method::NnCone, p: 500, ..Default::default() };
        let note = s.restored_note().unwrap();
        let d = crate::method::Method::DEFAULT.id();
        assert!(
            note.starts_with("restored from the last session: method nn-cone (the default is "),
            "{note}"
        );
        assert!(note.contains(&format!("(the default is {d})")), "{note}");
        // preferences that change no result are not named
        let s = UiState { p: 500, overlay: true, ..Default::default() };
        assert_eq!(s.restored_note(), None);
        let s = UiState { scale_hand: true, ..Default::default() };
        assert!(s.restored_note().unwrap().contains("hand-size normalisation on (the default is off)"));
    }

    #[test]
    fn sanitizes_out_of_range_values() {
        let mut s = UiState { p: 0, m: 40, speed: f32::NAN, ..Default::default() };
        s.camera.distance_mm = -3.0;
        s.split = Split::FrameRange { test_fraction: 7.0 };
        let s = s.sanitized();
        assert_eq!((s.p, s.m, s.speed), (1, 8, 1.0));
        assert_eq!(s.camera, OrbitCamera::default());
        assert_eq!(s.split, Split::FrameRange { test_fraction: 0.9 });
    }
}
