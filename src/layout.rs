//! Hand layouts: which markers align the wrist (3) and which are the candidate hand markers,
//! per hand, recognised from marker names (presets) or given explicitly.

use serde::{Deserialize, Serialize};

/// Which hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Side {
    Left,
    Right,
}

/// A finger, thumb first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Finger {
    Thumb,
    Index,
    Middle,
    Ring,
    Pinky,
}

/// Where on the hand a marker sits, so the rig can attach it to a bone.
///
/// `joint` counts along the finger chain from the palm: 0 = base joint (finger MCP knuckle,
/// thumb CMC), 1 = second joint (PIP, thumb MCP), 2 = third joint (DIP, thumb IP), 3 = tip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Place {
    /// On the wrist or lower arm (alignment markers usually are).
    Wrist,
    /// On the back of the hand (rigid with the hand bone).
    Dorsum,
    Finger {
        finger: Finger,
        joint: u8,
    },
    /// Not known: the rig cannot attach it.
    Other,
}

/// One hand's markers: 3 alignment markers and the candidate hand markers (the paper's M).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct HandLayout {
    pub side: Side,
    /// Preset that recognised it (`guitar`, `manipnet`, `mixamo`, `vicon`, `explicit`).
    pub preset: String,
    /// Alignment markers: `[origin, primary, plane]`, see `method::align` for the frame built.
    pub align: [String; 3],
    /// Candidate hand markers, in take order.
    pub candidates: Vec<String>,
    /// Where each alignment and candidate marker sits on the hand.
    pub places: Vec<(String, Place)>,
}

/// Errors of layout detection.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutError {
    #[error("no known hand layout in these markers: {}", found.join(", "))]
    Unknown { found: Vec<String> },
    #[error("no {side:?} hand in these markers (found layouts for: {found})")]
    NoSuchHand { side: Side, found: String },
    #[error("unknown marker {name:?} in the layout; the take has: {}", valid.join(", "))]
    UnknownMarker { name: String, valid: Vec<String> },
}

/// Every hand layout recognised in `markers` (both hands when both are there).
/// (Presets are being written; until then nothing is recognised.)
pub fn detect(markers: &[String]) -> Vec<HandLayout> {
    let _ = markers;
    Vec::new()
}
