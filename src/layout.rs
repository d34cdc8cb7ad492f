//! Hand layouts: which markers align the wrist (3) and which are the candidate hand markers,
//! per hand, recognised from marker names (presets) or given explicitly.
//!
//! # Presets
//!
//! | preset | names | side | alignment `[origin, primary, plane]` | candidates |
//! |---|---|---|---|---|
//! | `guitar` | NOKOV guitar set: `L-A1`..`L-E3` (A thumb..E little; 1 tip, 2 middle joint, 3 proximal knuckle), `L-Wan-1/2` (back of hand), `L-Wan-nei` (radial wrist), `L-Wan-wai` (ulnar wrist) | prefix `L-` / `R-` | `Wan-nei`, `Wan-wai`, `Wan-1` | 15 finger markers + `Wan-2` |
//! | `manipnet` | ManipNet BVH joints `WRIST`, `THUMB_CMC_FE`, ..., `PINKY_DIP_FE` and `*_end` sites | not in the names: [`Side::Left`], override with [`HandLayout::with_side`] (e.g. with [`side_from_name`] of the file name) | `WRIST`, `INDEX_MCP`, `PINKY_MCP` | the other 19 points |
//! | `mixamo` | `LeftHand`, `LeftHandThumb1..4`, `LeftHandIndex1..4`, ... (any `prefix:` such as `mixamorig:`, also `mixamorig` glued, and `_end` sites) | `Left` / `Right` in the name | `Hand`, `HandIndex1`, `HandPinky1` | the other hand joints |
//! | `vicon` | `LWRA`, `LWRB` (wrist bar), `LFIN` (back of hand), fingers `LTHM1..4`/`LTH1..4`, `LIDX`/`LIF`/`LIN`, `LMID`/`LMF`, `LRNG`/`LRF`, `LPNK`/`LLF`/`LPK` + 1..4 counted from the knuckle (1 base joint .. 4 tip) | prefix `L` / `R` | `WRA`, `WRB`, `FIN` | the finger markers |
//! | `vicon_fingers` | Vicon FrontWaist / Production with 3, 5 or 10 finger markers: `LIWR`, `LOWR` (styloids), `LIHAND`, `LOHAND` (back of hand), fingers `LTHM3 LTHM6 LIDX3 LIDX6 LMID0 LMID6 LRNG3 LRNG6 LPNK3 LPNK6` (3 fingers: `THM3 IDX3 PNK3`; 5: `THM6 IDX6 MID6 RNG6 PNK6`), `0` the base knuckle, `3` along the finger, `6` the tip | prefix `L` / `R` | `IWR`, `OWR`, `IHAND` | `OHAND` + the finger markers |
//! | `art` | ART finger tracking: thumb `LTIN LTMI LTOU LTTI`, index `LIFI LIFM LIFO LIFT`, `LMF*`, `LRF*`, `LPI*` likewise (inner, middle, outer joint, tip), hand `LHAN` | prefix `L` / `R` | `HAN`, `IFI`, `PII` (hand and finger bases) | the other 18 |
//! | `optitrack` | OptiTrack Motive: hand `LWristOut` (radial styloid), `LWristIn` (ulnar), `LHandOut` (below the little finger's knuckle), `LHandIn` (below the index finger's); fingers `LThumb1..3`, `LIndex1..3`, `LMiddle1..3`, `LRing1..3`, `LPinky1..3` (`n` the finger's `n`-th joint from the knuckle, 3 the tip) | prefix `L` / `R` | `WristOut`, `WristIn`, `HandOut` | `HandIn` + the finger markers |
//! | `qualisys` | Qualisys Animation Marker Set hands: `LWristOut LWristIn LHandOut` (`LHandIn` optional) as above; tips `LThumbTip LIndexTip LPinkyTip` (fingers), all five tips + `LThumb1 LIndex2 LMiddle2 LRing2 LPinky2` (full fingers: the thumb's MCP, the fingers' middle phalanx) | prefix `L` / `R` | `WristOut`, `WristIn`, `HandOut` | `HandIn` + the finger markers |
//! | `kit` | KIT Whole-Body Human Motion Database: `LWTS` / `LWPS` (wrist thumb / little finger side: the styloids), `LHTS` / `LHPS` (hand thumb / little finger side: base knuckles of the 2nd and 5th finger), `LIFD` (index finger, distal; `LIFP` proximal) | prefix `L` / `R` | `WTS`, `WPS`, `HTS` | `HPS`, `IFD` / `IFP` |
//! | `dfki_glove` | DFKI Qualisys glove: `hand_top`, `hand_left`, `hand_right` (back of hand), `thumb/index/middle/ring/little` + `_tip` / `_middle` | a marker named `right_*` / `left_*` elsewhere in the take, else [`Side::Right`] (the glove is a right-hand glove) | `hand_left`, `hand_right`, `hand_top` | the 10 finger markers |
//!
//! Whether the alignment markers that sit rigidly on the hand are also candidates is the
//! constant [`ALIGN_MARKERS_ARE_CANDIDATES`] (default: no; the ManipNet "21 points in the wrist
//! frame" of the method notes are all points but `WRIST`, i.e. 19 candidates + `INDEX_MCP` and
//! `PINKY_MCP`, which are rigid with the wrist in a BVH hand and carry no information there).
//!
//! Names are matched exactly (case-insensitively for `vicon`, `vicon_fingers`, `art`,
//! `optitrack`, `qualisys`, `kit` and `dfki_glove`) after a subject prefix (`Actor1:`,
//! `Human4:`) is stripped; the layout keeps the take's spelling, prefix included. A preset is
//! reported for a hand only when its three alignment markers and at least one candidate are
//! there. When two presets match the same hand (`optitrack` and `qualisys` share the wrist and
//! hand markers and `LThumb1`, `LIndex2`, ...), the one that recognises more of its markers
//! wins, the first in the table on a tie. [`detect`] lists the left hand before the right.

pub mod discover;

use serde::{Deserialize, Serialize};

/// Which hand (defined with the take, which records the side a marker file states).
pub use crate::take::Side;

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
    /// Preset that recognised it (a preset's id, `data` when found from the data, `explicit`).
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
    #[error("no {side} hand in these markers (found layouts for: {found})")]
    NoSuchHand { side: Side, found: String },
    #[error("unknown marker {name:?} in the layout; the take has: {}", valid.join(", "))]
    UnknownMarker { name: String, valid: Vec<String> },
    #[error("marker {name:?} is used twice among the alignment markers")]
    RepeatedAlignMarker { name: String },
    #[error("marker {name:?} is used twice among the candidate markers")]
    RepeatedCandidate { name: String },
    #[error("the {side} hand layout has no candidate markers")]
    NoCandidates { side: Side },
}

/// Whether alignment markers are also offered as candidates (see the module documentation).
pub const ALIGN_MARKERS_ARE_CANDIDATES: bool = false;

impl HandLayout {
    /// The same layout for the hand the caller knows it is (ManipNet BVH names carry no side).
    pub fn with_side(mut self, side: Side) -> HandLayout {
        self.side = side;
        self
    }

    /// Where a marker of this layout sits, if it is one.
    pub fn place_of(&self, name: &str) -> Option<Place> {
        self.places.iter().find(|(n, _)| n == name).map(|(_, p)| *p)
    }

    /// Alignment markers then candidates.
    pub fn all_markers(&self) -> Vec<String> {
        let mut v: Vec<String> = self.align.to_vec();
        v.extend(self.candidates.iter().filter(|c| !self.align.contains(c)).cloned());
        v
    }
}

/// One marker of a preset: its canonical name (without side) and where it sits.
struct Spec {
    key: String,
    place: Place,
}

fn finger(finger: Finger, joint: u8) -> Place {
    Place::Finger { finger, joint }
}

const FINGERS: [Finger; 5] = [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Pinky];

/// Builds a layout from the markers whose canonical keys (given by `key_of`) match the specs.
fn build(
    markers: &[String],
    side: Side,
    preset: &str,
    specs: &[Spec],
    align_keys: [&str; 3],
    key_of: &dyn Fn(&str) -> Option<String>,
) -> Option<HandLayout> {
    // (take index, name, spec index)
    let mut hits: Vec<(usize, &String, usize)> = Vec::new();
    for (i, m) in markers.iter().enumerate() {
        let Some(k) = key_of(m) else { continue };
        if let Some(s) = specs.iter().position(|s| s.key == k)
            && !hits.iter().any(|h| h.2 == s)
        {
            hits.push((i, m, s));
        }
    }
    let find = |key: &str| hits.iter().find(|h| specs[h.2].key == key).map(|h| h.1.clone());
    let align = [find(align_keys[0])?, find(align_keys[1])?, find(align_keys[2])?];
    let candidates: Vec<String> = hits
        .iter()
        .filter(|h| ALIGN_MARKERS_ARE_CANDIDATES || !align.contains(h.1))
        .map(|h| h.1.clone())
        .collect();
    if candidates.iter().all(|c| align.contains(c)) {
        return None;
    }
    let places = hits.iter().map(|h| (h.1.clone(), specs[h.2].place)).collect();
    Some(HandLayout { side, preset: preset.to_string(), align, candidates, places })
}

fn guitar(markers: &[String]) -> Vec<HandLayout> {
    let mut specs = vec![
        Spec { key: "Wan-1".into(), place: Place::Dorsum },
        Spec { key: "Wan-2".into(), place: Place::Dorsum },
        Spec { key: "Wan-nei".into(), place: Place::Wrist },
        Spec { key: "Wan-wai".into(), place: Place::Wrist },
    ];
    for (letter, f) in ['A', 'B', 'C', 'D', 'E'].into_iter().zip(FINGERS) {
        for n in 1..=3u8 {
            // 1 = tip, 2 = middle joint, 3 = proximal knuckle. The thumb's middle joint is its IP
            // (joint 2) and its knuckle the MCP (joint 1); a finger's are PIP (1) and MCP (0).
            let joint = match (f, n) {
                (_, 1) => 3,
                (Finger::Thumb, 2) => 2,
                (Finger::Thumb, _) => 1,
                (_, 2) => 1,
                _ => 0,
            };
            specs.push(Spec { key: format!("{letter}{n}"), place: finger(f, joint) });
        }
    }
    let mut out = Vec::new();
    for (side, prefix) in [(Side::Left, "L-"), (Side::Right, "R-")] {
        let key_of = |m: &str| strip_subject(m).strip_prefix(prefix).map(str::to_string);
        out.extend(build(markers, side, "guitar", &specs, ["Wan-nei", "Wan-wai", "Wan-1"], &key_of));
    }
    out
}

fn manipnet(markers: &[String]) -> Vec<HandLayout> {
    let mut specs = vec![
        Spec { key: "WRIST".into(), place: Place::Wrist },
        Spec { key: "THUMB_CMC_FE".into(), place: finger(Finger::Thumb, 0) },
        Spec { key: "THUMB_CMC_AA".into(), place: finger(Finger::Thumb, 0) },
        Spec { key: "THUMB_MCP_FE".into(), place: finger(Finger::Thumb, 1) },
        Spec { key: "THUMB_IP_FE".into(), place: finger(Finger::Thumb, 2) },
        Spec { key: "THUMB_IP_FE_end".into(), place: finger(Finger::Thumb, 3) },
    ];
    for (name, f) in ["INDEX", "MIDDLE", "RING", "PINKY"].into_iter().zip(&FINGERS[1..]) {
        specs.push(Spec { key: format!("{name}_MCP"), place: finger(*f, 0) });
        specs.push(Spec { key: format!("{name}_PIP_FE"), place: finger(*f, 1) });
        specs.push(Spec { key: format!("{name}_DIP_FE"), place: finger(*f, 2) });
        specs.push(Spec { key: format!("{name}_DIP_FE_end"), place: finger(*f, 3) });
    }
    let key_of = |m: &str| Some(m.to_string());
    build(markers, Side::Left, "manipnet", &specs, ["WRIST", "INDEX_MCP", "PINKY_MCP"], &key_of)
        .into_iter()
        .collect()
}

/// Strips a subject or namespace prefix (`Actor1:`, `Human4:`, `rig|`): the name matched.
fn strip_subject(m: &str) -> &str {
    m.rsplit([':', '|']).next().unwrap_or(m)
}

/// Strips a namespace (`mixamorig:`, `mixamorig1:`, `rig|`...) or a glued `mixamorig`.
fn strip_namespace(m: &str) -> &str {
    let m = strip_subject(m);
    let lower = m.to_ascii_lowercase();
    if lower.starts_with("mixamorig") {
        let rest = &m["mixamorig".len()..];
        rest.trim_start_matches(|c: char| c.is_ascii_digit() || c == '_')
    } else {
        m
    }
}

fn mixamo(markers: &[String]) -> Vec<HandLayout> {
    let mut specs = vec![Spec { key: "Hand".into(), place: Place::Wrist }];
    for (name, f) in ["Thumb", "Index", "Middle", "Ring", "Pinky"].into_iter().zip(FINGERS) {
        for n in 1..=4u8 {
            specs.push(Spec { key: format!("Hand{name}{n}"), place: finger(f, n - 1) });
        }
        specs.push(Spec { key: format!("Hand{name}4_end"), place: finger(f, 3) });
    }
    let mut out = Vec::new();
    for (side, word) in [(Side::Left, "Left"), (Side::Right, "Right")] {
        let key_of = |m: &str| strip_namespace(m).strip_prefix(word).map(str::to_string);
        out.extend(build(markers, side, "mixamo", &specs, ["Hand", "HandIndex1", "HandPinky1"], &key_of));
    }
    out
}

fn vicon(markers: &[String]) -> Vec<HandLayout> {
    let mut specs = vec![
        Spec { key: "WRA".into(), place: Place::Wrist },
        Spec { key: "WRB".into(), place: Place::Wrist },
        Spec { key: "FIN".into(), place: Place::Dorsum },
    ];
    let spellings: [(&[&str], Finger); 5] = [
        (&["THM", "TH"], Finger::Thumb),
        (&["IDX", "IF", "IN"], Finger::Index),
        (&["MID", "MF"], Finger::Middle),
        (&["RNG", "RF"], Finger::Ring),
        (&["PNK", "LF", "PK"], Finger::Pinky),
    ];
    for (names, f) in spellings {
        for n in 1..=4u8 {
            for name in names {
                specs.push(Spec { key: format!("{name}{n}"), place: finger(f, n - 1) });
            }
        }
    }
    let mut out = Vec::new();
    for (side, prefix) in [(Side::Left, 'L'), (Side::Right, 'R')] {
        let key_of = |m: &str| side_key(m, prefix);
        out.extend(build(markers, side, "vicon", &specs, ["WRA", "WRB", "FIN"], &key_of));
    }
    out
}

/// A name without its subject prefix, upper case, less its side letter `prefix`.
fn side_key(m: &str, prefix: char) -> Option<String> {
    let u = strip_subject(m).trim().to_ascii_uppercase();
    u.strip_prefix(prefix).map(str::to_string)
}

/// Vicon's FrontWaist and Production marker sets with 3, 5 or 10 finger markers a hand
/// (Shogun): styloid markers `IWR`/`OWR`, back-of-hand markers `IHAND`/`OHAND`, and per
/// finger `0` (base knuckle), `3` (along the finger) and `6` (on the nail).
fn vicon_fingers(markers: &[String]) -> Vec<HandLayout> {
    let mut specs = vec![
        Spec { key: "IWR".into(), place: Place::Wrist },
        Spec { key: "OWR".into(), place: Place::Wrist },
        Spec { key: "IHAND".into(), place: Place::Dorsum },
        Spec { key: "OHAND".into(), place: Place::Dorsum },
    ];
    // only the markers these sets name; `3` counts as the second joint (thumb MCP, finger
    // PIP), `6` as the tip
    let named: [(&str, Finger, &[(u8, u8)]); 5] = [
        ("THM", Finger::Thumb, &[(3, 1), (6, 3)]),
        ("IDX", Finger::Index, &[(3, 1), (6, 3)]),
        ("MID", Finger::Middle, &[(0, 0), (6, 3)]),
        ("RNG", Finger::Ring, &[(3, 1), (6, 3)]),
        ("PNK", Finger::Pinky, &[(3, 1), (6, 3)]),
    ];
    for (name, f, numbers) in named {
        for &(n, joint) in numbers {
            specs.push(Spec { key: format!("{name}{n}"), place: finger(f, joint) });
        }
    }
    let mut out = Vec::new();
    for (side, prefix) in [(Side::Left, 'L'), (Side::Right, 'R')] {
        let key_of = |m: &str| side_key(m, prefix);
        out.extend(build(markers, side, "vicon_fingers", &specs, ["IWR", "OWR", "IHAND"], &key_of));
    }
    out
}

/// ART finger tracking: per finger an inner, middle and outer joint and the tip (thumb `TIN`
/// `TMI` `TOU` `TTI`, then `IF`, `MF`, `RF`, `PI` + `I`/`M`/`O`/`T`), and the hand marker `HAN`.
fn art(markers: &[String]) -> Vec<HandLayout> {
    let mut specs = vec![Spec { key: "HAN".into(), place: Place::Dorsum }];
    for (j, end) in ["IN", "MI", "OU", "TI"].into_iter().enumerate() {
        specs.push(Spec { key: format!("T{end}"), place: finger(Finger::Thumb, j as u8) });
    }
    for (name, f) in ["IF", "MF", "RF", "PI"].into_iter().zip(&FINGERS[1..]) {
        for (j, end) in ['I', 'M', 'O', 'T'].into_iter().enumerate() {
            specs.push(Spec { key: format!("{name}{end}"), place: finger(*f, j as u8) });
        }
    }
    let mut out = Vec::new();
    for (side, prefix) in [(Side::Left, 'L'), (Side::Right, 'R')] {
        let key_of = |m: &str| side_key(m, prefix);
        out.extend(build(markers, side, "art", &specs, ["HAN", "IFI", "PII"], &key_of));
    }
    out
}

/// The wrist and hand markers OptiTrack Motive's hand marker sets and Qualisys's Animation
/// Marker Set share (upper case, as [`side_key`] gives them): `WristOut` on the radial styloid,
/// `WristIn` on the ulnar one, `HandOut` below the little finger's knuckle, `HandIn` below the
/// index finger's.
fn wrist_out_in_specs() -> Vec<Spec> {
    vec![
        Spec { key: "WRISTOUT".into(), place: Place::Wrist },
        Spec { key: "WRISTIN".into(), place: Place::Wrist },
        Spec { key: "HANDOUT".into(), place: Place::Dorsum },
        Spec { key: "HANDIN".into(), place: Place::Dorsum },
    ]
}

/// The alignment of the `WristOut` family: both styloids and the hand marker every set has.
const WRIST_OUT_IN_ALIGN: [&str; 3] = ["WRISTOUT", "WRISTIN", "HANDOUT"];

const FINGER_WORDS: [&str; 5] = ["THUMB", "INDEX", "MIDDLE", "RING", "PINKY"];

/// OptiTrack Motive's hand markers (`LWristOut LWristIn LHandOut LHandIn`) and its finger
/// markers `LThumb1..3`, `LIndex1..3`, `LMiddle1..3`, `LRing1..3`, `LPinky1..3`: `n` at the
/// finger's `n`-th joint from the knuckle, 3 the tip.
fn optitrack(markers: &[String]) -> Vec<HandLayout> {
    let mut specs = wrist_out_in_specs();
    for (word, f) in FINGER_WORDS.into_iter().zip(FINGERS) {
        for n in 1..=3u8 {
            specs.push(Spec { key: format!("{word}{n}"), place: finger(f, n) });
        }
    }
    let mut out = Vec::new();
    for (side, prefix) in [(Side::Left, 'L'), (Side::Right, 'R')] {
        let key_of = |m: &str| side_key(m, prefix);
        out.extend(build(markers, side, "optitrack", &specs, WRIST_OUT_IN_ALIGN, &key_of));
    }
    out
}

/// Qualisys's Animation Marker Set hands (`LWristOut LWristIn LHandOut`, `LHandIn` optional),
/// its finger tips (`LThumbTip LIndexTip LPinkyTip`, all five in the full-finger set) and the
/// full-finger set's second markers `LThumb1 LIndex2 LMiddle2 LRing2 LPinky2` (the thumb's on
/// its MCP, the fingers' on the middle phalanx, by the PIP).
fn qualisys(markers: &[String]) -> Vec<HandLayout> {
    let mut specs = wrist_out_in_specs();
    for (word, f) in FINGER_WORDS.into_iter().zip(FINGERS) {
        specs.push(Spec { key: format!("{word}TIP"), place: finger(f, 3) });
        let second = if f == Finger::Thumb { "1" } else { "2" };
        specs.push(Spec { key: format!("{word}{second}"), place: finger(f, 1) });
    }
    let mut out = Vec::new();
    for (side, prefix) in [(Side::Left, 'L'), (Side::Right, 'R')] {
        let key_of = |m: &str| side_key(m, prefix);
        out.extend(build(markers, side, "qualisys", &specs, WRIST_OUT_IN_ALIGN, &key_of));
    }
    out
}

/// The KIT Whole-Body Human Motion Database's hands: `LWTS` / `LWPS` (wrist, thumb and little
/// finger side: the styloids), `LHTS` / `LHPS` (hand, thumb and little finger side: the base
/// knuckles of the 2nd and 5th finger) and the index finger's `LIFD` (distal; `LIFP`, proximal,
/// in its place on some subjects).
fn kit(markers: &[String]) -> Vec<HandLayout> {
    let specs = vec![
        Spec { key: "WTS".into(), place: Place::Wrist },
        Spec { key: "WPS".into(), place: Place::Wrist },
        Spec { key: "HTS".into(), place: finger(Finger::Index, 0) },
        Spec { key: "HPS".into(), place: finger(Finger::Pinky, 0) },
        Spec { key: "IFD".into(), place: finger(Finger::Index, 3) },
        Spec { key: "IFP".into(), place: finger(Finger::Index, 1) },
    ];
    let mut out = Vec::new();
    for (side, prefix) in [(Side::Left, 'L'), (Side::Right, 'R')] {
        let key_of = |m: &str| side_key(m, prefix);
        out.extend(build(markers, side, "kit", &specs, ["WTS", "WPS", "HTS"], &key_of));
    }
    out
}

fn dfki_glove(markers: &[String]) -> Vec<HandLayout> {
    let mut specs = vec![
        Spec { key: "hand_top".into(), place: Place::Dorsum },
        Spec { key: "hand_left".into(), place: Place::Dorsum },
        Spec { key: "hand_right".into(), place: Place::Dorsum },
        Spec { key: "thumb_tip".into(), place: finger(Finger::Thumb, 3) },
        // on the glove the thumb's middle marker sits on the proximal phalanx, by the MCP
        Spec { key: "thumb_middle".into(), place: finger(Finger::Thumb, 1) },
    ];
    for (name, f) in ["index", "middle", "ring", "little"].into_iter().zip(&FINGERS[1..]) {
        specs.push(Spec { key: format!("{name}_tip"), place: finger(*f, 3) });
        specs.push(Spec { key: format!("{name}_middle"), place: finger(*f, 1) });
    }
    let lower: Vec<String> = markers.iter().map(|m| m.trim().to_ascii_lowercase()).collect();
    let has = |p: &str| lower.iter().any(|m| m.starts_with(p));
    let side = if has("left_") && !has("right_") { Side::Left } else { Side::Right };
    let key_of = |m: &str| Some(m.trim().to_ascii_lowercase());
    build(markers, side, "dfki_glove", &specs, ["hand_left", "hand_right", "hand_top"], &key_of)
        .into_iter()
        .collect()
}

type Preset = fn(&[String]) -> Vec<HandLayout>;

/// The side a file or take name spells out (`cup1_leftHand.bvh` is [`Side::Left`]), for
/// presets whose marker names carry none (`manipnet`): `None` when it names neither or both.
pub fn side_from_name(name: &str) -> Option<Side> {
    let n = name.to_ascii_lowercase();
    match (n.contains("left"), n.contains("right")) {
        (true, false) => Some(Side::Left),
        (false, true) => Some(Side::Right),
        _ => None,
    }
}

/// Every hand layout recognised in `markers` (both hands when both are there), left first.
pub fn detect(markers: &[String]) -> Vec<HandLayout> {
    let presets: [Preset; 10] =
        [guitar, manipnet, mixamo, vicon, vicon_fingers, art, optitrack, qualisys, kit, dfki_glove];
    let mut out: Vec<HandLayout> = Vec::new();
    for p in presets {
        for l in p(markers) {
            // presets that share names (OptiTrack's and Qualisys's wrist and hand markers):
            // the one that knows more of the hand's markers wins, the first on a tie
            match out.iter_mut().find(|o| o.side == l.side) {
                Some(o) if l.places.len() > o.places.len() => *o = l,
                Some(_) => {}
                None => out.push(l),
            }
        }
    }
    out.sort_by_key(|l| l.side == Side::Right);
    out
}

/// Presets whose marker names carry no side; [`detect_named`] takes it from the file name.
const SIDELESS_PRESETS: [&str; 1] = ["manipnet"];

/// Presets whose side a marker file's recorded side ([`crate::take::Take::side`]) sets: those
/// whose names carry none, and the glove, whose side is a default unless a `left_` / `right_`
/// marker names it (a reconstruction holds only the glove's markers).
const RECORDED_SIDE_PRESETS: [&str; 2] = ["manipnet", "dfki_glove"];

/// Like [`detect`], for markers read from a file called `file_name` that records the side
/// `recorded` ([`crate::take::Take::side`]): a layout of a preset whose names carry no side
/// (`manipnet`) gets the recorded side, else the side the file name spells out
/// ([`side_from_name`]: `cup1_rightHand.bvh` is a right hand), and keeps the preset's default
/// when neither says; the glove's layout gets the recorded side too.
pub fn detect_named(markers: &[String], file_name: &str, recorded: Option<Side>) -> Vec<HandLayout> {
    let named = side_from_name(file_name);
    let mut out: Vec<HandLayout> = detect(markers)
        .into_iter()
        .map(|l| {
            let preset = l.preset.as_str();
            match (recorded, named) {
                (Some(s), _) if RECORDED_SIDE_PRESETS.contains(&preset) => l.with_side(s),
                (_, Some(s)) if SIDELESS_PRESETS.contains(&preset) => l.with_side(s),
                _ => l,
            }
        })
        .collect();
    out.sort_by_key(|l| l.side == Side::Right);
    out
}

/// The one hand a take holds, by its markers (and, for a preset whose names carry no side, the
/// side its file records, `recorded`, else its file name `file_name`): `None` when it holds
/// both, or a sideless preset's hand under a name that spells out no side (such a take could be
/// of either hand). Markers no preset knows are of the `recorded` side.
pub fn take_side(markers: &[String], file_name: &str, recorded: Option<Side>) -> Option<Side> {
    match detect(markers).as_slice() {
        [] => recorded,
        [one] if recorded.is_some() && RECORDED_SIDE_PRESETS.contains(&one.preset.as_str()) => recorded,
        [one] if SIDELESS_PRESETS.contains(&one.preset.as_str()) => side_from_name(file_name),
        [one] => Some(one.side),
        _ => None,
    }
}

/// The layouts found, for messages: `left (guitar), right (guitar)`, or `none`.
pub fn describe(found: &[HandLayout]) -> String {
    if found.is_empty() {
        return "none".into();
    }
    found.iter().map(|l| format!("{} ({})", l.side, l.preset)).collect::<Vec<_>>().join(", ")
}

/// The layout of one hand. `side = None` takes the only hand there is, or the **left** hand
/// when both are there. Nothing recognised is an error listing the marker names found.
pub fn detect_side(markers: &[String], side: Option<Side>) -> Result<HandLayout, LayoutError> {
    let found = detect(markers);
    if found.is_empty() {
        return Err(LayoutError::Unknown { found: markers.to_vec() });
    }
    match side {
        None => Ok(found[0].clone()),
        Some(s) => found
            .iter()
            .find(|l| l.side == s)
            .cloned()
            .ok_or_else(|| LayoutError::NoSuchHand { side: s, found: describe(&found) }),
    }
}

/// Candidate markers the user names, checked against the take's `markers`: each must be one
/// of them and named once (a repeated name would put one marker twice in the pose database,
/// which reconstruction later refuses, far from the mistake).
pub fn chosen_candidates<S: AsRef<str>>(
    markers: &[String],
    chosen: &[S],
) -> Result<Vec<String>, LayoutError> {
    let mut v: Vec<String> = Vec::with_capacity(chosen.len());
    for n in chosen.iter().map(AsRef::as_ref) {
        if !markers.iter().any(|m| m == n) {
            return Err(LayoutError::UnknownMarker { name: n.to_string(), valid: markers.to_vec() });
        }
        v.push(n.to_string());
    }
    if let Some(n) = crate::names::first_repeated(&v) {
        return Err(LayoutError::RepeatedCandidate { name: n.clone() });
    }
    Ok(v)
}

/// A layout given by hand: three alignment markers `[origin, primary, plane]` and optional
/// candidates ([`chosen_candidates`]). Unknown names are errors listing the take's markers, a
/// repeated name an error naming it. Default candidates: the other markers of that hand when a
/// preset recognises the hand, else every other marker of the take. Places come from the preset
/// where it knows the marker, else [`Place::Other`].
pub fn explicit<S: AsRef<str>>(
    markers: &[String],
    side: Side,
    align: [S; 3],
    candidates: Option<&[S]>,
) -> Result<HandLayout, LayoutError> {
    let check = |n: &str| -> Result<String, LayoutError> {
        if markers.iter().any(|m| m == n) {
            Ok(n.to_string())
        } else {
            Err(LayoutError::UnknownMarker { name: n.to_string(), valid: markers.to_vec() })
        }
    };
    let align = [check(align[0].as_ref())?, check(align[1].as_ref())?, check(align[2].as_ref())?];
    if let Some(n) = crate::names::first_repeated(&align) {
        return Err(LayoutError::RepeatedAlignMarker { name: n.clone() });
    }
    let preset = detect(markers).into_iter().find(|l| l.side == side);
    let candidates: Vec<String> = match candidates {
        Some(c) => chosen_candidates(markers, c)?,
        None => {
            let hand: Vec<&String> = match &preset {
                Some(p) => markers.iter().filter(|m| p.place_of(m).is_some()).collect(),
                None => markers.iter().collect(),
            };
            hand.into_iter().filter(|m| ALIGN_MARKERS_ARE_CANDIDATES || !align.contains(m)).cloned().collect()
        }
    };
    if candidates.is_empty() {
        return Err(LayoutError::NoCandidates { side });
    }
    let places = markers
        .iter()
        .filter(|m| align.contains(m) || candidates.contains(m))
        .map(|m| (m.clone(), preset.as_ref().and_then(|p| p.place_of(m)).unwrap_or(Place::Other)))
        .collect();
    Ok(HandLayout { side, preset: "explicit".into(), align, candidates, places })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn guitar_names() -> Vec<String> {
        let mut v = names(&["Marker1", "Marker2", "Marker3", "Marker4"]);
        for side in ["L", "R"] {
            for l in ["A", "B", "C", "D", "E"] {
                for n in 1..=3 {
                    v.push(format!("{side}-{l}{n}"));
                }
            }
            for w in ["Wan-1", "Wan-2", "Wan-nei", "Wan-wai"] {
                v.push(format!("{side}-{w}"));
            }
        }
        v
    }

    fn manipnet_names() -> Vec<String> {
        let mut v = names(&[
            "WRIST",
            "THUMB_CMC_FE",
            "THUMB_CMC_AA",
            "THUMB_MCP_FE",
            "THUMB_IP_FE",
            "THUMB_IP_FE_end",
        ]);
        for f in ["INDEX", "MIDDLE", "RING", "PINKY"] {
            for j in ["MCP", "PIP_FE", "DIP_FE", "DIP_FE_end"] {
                v.push(format!("{f}_{j}"));
            }
        }
        v
    }

    fn mixamo_names(prefix: &str, sides: &[&str]) -> Vec<String> {
        let mut v = vec![format!("{prefix}Hips")];
        for s in sides {
            v.push(format!("{prefix}{s}Hand"));
            for f in ["Thumb", "Index", "Middle", "Ring", "Pinky"] {
                for n in 1..=4 {
                    v.push(format!("{prefix}{s}Hand{f}{n}"));
                }
            }
        }
        v
    }

    #[test]
    fn guitar_both_hands() {
        let m = guitar_names();
        let found = detect(&m);
        assert_eq!(found.len(), 2);
        let l = &found[0];
        assert_eq!((l.side, l.preset.as_str()), (Side::Left, "guitar"));
        assert_eq!(l.align, ["L-Wan-nei", "L-Wan-wai", "L-Wan-1"]);
        assert_eq!(l.candidates.len(), 16);
        assert!(l.candidates.contains(&"L-Wan-2".to_string()));
        assert!(l.candidates.iter().all(|c| c.starts_with("L-")));
        assert_eq!(l.place_of("L-A1"), Some(Place::Finger { finger: Finger::Thumb, joint: 3 }));
        assert_eq!(l.place_of("L-A3"), Some(Place::Finger { finger: Finger::Thumb, joint: 1 }));
        assert_eq!(l.place_of("L-C2"), Some(Place::Finger { finger: Finger::Middle, joint: 1 }));
        assert_eq!(l.place_of("L-E3"), Some(Place::Finger { finger: Finger::Pinky, joint: 0 }));
        assert_eq!(l.place_of("L-Wan-2"), Some(Place::Dorsum));
        assert_eq!(l.place_of("L-Wan-wai"), Some(Place::Wrist));
        assert_eq!(l.places.len(), 19);
        let r = detect_side(&m, Some(Side::Right)).unwrap();
        assert_eq!(r.align, ["R-Wan-nei", "R-Wan-wai", "R-Wan-1"]);
        assert!(r.candidates.iter().all(|c| c.starts_with("R-")));
        // both hands, no side asked: the left one
        assert_eq!(detect_side(&m, None).unwrap().side, Side::Left);
    }

    #[test]
    fn guitar_hand_missing_a_finger_column() {
        let m: Vec<String> = guitar_names().into_iter().filter(|n| n != "L-B2").collect();
        let found = detect(&m);
        assert_eq!(found.iter().map(|l| l.side).collect::<Vec<_>>(), vec![Side::Left, Side::Right]);
        let l = &found[0];
        assert_eq!(l.candidates.len(), 15);
        assert!(!l.candidates.contains(&"L-B2".to_string()));
        assert_eq!((l.places.len(), l.place_of("L-B2")), (18, None));
        assert_eq!(found[1].candidates.len(), 16, "the other hand is untouched");
        // an explicit layout on the partial hand defaults to that hand's markers
        let e = explicit(&m, Side::Left, ["L-Wan-nei", "L-Wan-wai", "L-Wan-1"], None).unwrap();
        assert_eq!(e.candidates, l.candidates);
    }

    #[test]
    fn guitar_one_hand_only() {
        let m: Vec<String> = guitar_names().into_iter().filter(|n| !n.starts_with("L-")).collect();
        let found = detect(&m);
        assert_eq!(found.len(), 1);
        assert_eq!(found[0].side, Side::Right);
        let e = detect_side(&m, Some(Side::Left)).unwrap_err();
        assert_eq!(e.to_string(), "no left hand in these markers (found layouts for: right (guitar))");
        // without its alignment markers a hand is not reported
        let m: Vec<String> = m.into_iter().filter(|n| n != "R-Wan-nei").collect();
        assert!(detect(&m).is_empty());
    }

    #[test]
    fn manipnet_19_candidates_default_left() {
        let m = manipnet_names();
        let l = detect_side(&m, None).unwrap();
        assert_eq!((l.side, l.preset.as_str()), (Side::Left, "manipnet"));
        assert_eq!(l.align, ["WRIST", "INDEX_MCP", "PINKY_MCP"]);
        assert_eq!(l.candidates.len(), 19);
        assert!(!l.candidates.contains(&"INDEX_MCP".to_string()));
        assert_eq!(l.candidates[0], "THUMB_CMC_FE");
        assert_eq!(l.places.len(), 22);
        assert_eq!(l.place_of("RING_PIP_FE"), Some(Place::Finger { finger: Finger::Ring, joint: 1 }));
        assert_eq!(l.place_of("PINKY_DIP_FE_end"), Some(Place::Finger { finger: Finger::Pinky, joint: 3 }));
        assert_eq!(l.place_of("WRIST"), Some(Place::Wrist));
        assert_eq!(l.with_side(Side::Right).side, Side::Right);
    }

    #[test]
    fn mixamo_prefixes_and_sides() {
        for prefix in ["", "mixamorig:", "mixamorig", "mixamorig1:"] {
            let m = mixamo_names(prefix, &["Left", "Right"]);
            let found = detect(&m);
            assert_eq!(found.len(), 2, "{prefix}");
            assert_eq!(found[0].preset, "mixamo");
            assert_eq!(
                found[0].align,
                [
                    format!("{prefix}LeftHand"),
                    format!("{prefix}LeftHandIndex1"),
                    format!("{prefix}LeftHandPinky1")
                ]
            );
            assert_eq!(found[1].side, Side::Right);
            assert_eq!(found[1].align[0], format!("{prefix}RightHand"));
            assert_eq!(found[1].candidates.len(), 18);
            let t4 = format!("{prefix}RightHandThumb4");
            assert_eq!(found[1].place_of(&t4), Some(Place::Finger { finger: Finger::Thumb, joint: 3 }));
            let i1 = format!("{prefix}LeftHandIndex2");
            assert_eq!(found[0].place_of(&i1), Some(Place::Finger { finger: Finger::Index, joint: 1 }));
        }
        let mut m = mixamo_names("", &["Right"]);
        m.push("RightHandIndex4_end".into());
        let r = detect_side(&m, None).unwrap();
        assert_eq!(r.side, Side::Right);
        assert_eq!(r.candidates.len(), 19);
    }

    #[test]
    fn vicon_both_sides() {
        let mut m = Vec::new();
        for s in ["L", "R"] {
            for n in ["WRA", "WRB", "FIN", "THM1", "THM2", "IDX3", "MID4", "RNG2", "PNK4"] {
                m.push(format!("{s}{n}"));
            }
        }
        m.push("LFHD".into());
        let found = detect(&m);
        assert_eq!(found.len(), 2);
        assert_eq!(found[0].preset, "vicon");
        assert_eq!(found[0].align, ["LWRA", "LWRB", "LFIN"]);
        assert_eq!(found[0].candidates, ["LTHM1", "LTHM2", "LIDX3", "LMID4", "LRNG2", "LPNK4"]);
        assert_eq!(found[1].align, ["RWRA", "RWRB", "RFIN"]);
        assert_eq!(found[1].place_of("RMID4"), Some(Place::Finger { finger: Finger::Middle, joint: 3 }));
        // other common spellings
        let m = names(&["LWRA", "LWRB", "LFIN", "LIF1", "LLF3", "LTH2"]);
        let l = detect_side(&m, Some(Side::Left)).unwrap();
        assert_eq!(l.place_of("LLF3"), Some(Place::Finger { finger: Finger::Pinky, joint: 2 }));
        assert_eq!(l.place_of("LIF1"), Some(Place::Finger { finger: Finger::Index, joint: 0 }));
    }

    #[test]
    fn subject_prefixes_are_stripped_for_matching_and_kept_in_the_layout() {
        let m: Vec<String> = guitar_names().iter().map(|n| format!("Actor1:{n}")).collect();
        let found = detect(&m);
        assert_eq!(found.len(), 2);
        assert_eq!(found[0].align, ["Actor1:L-Wan-nei", "Actor1:L-Wan-wai", "Actor1:L-Wan-1"]);
        let m = names(&["Human4:LWRA", "Human4:LWRB", "Human4:LFIN", "Human4:LIDX3"]);
        let l = detect_side(&m, None).unwrap();
        assert_eq!((l.side, l.preset.as_str()), (Side::Left, "vicon"));
        assert_eq!(l.candidates, ["Human4:LIDX3"]);
    }

    #[test]
    fn optitrack_and_qualisys_share_names_and_the_preset_knowing_more_markers_wins() {
        let wrist = ["RWristOut", "RWristIn", "RHandOut", "RHandIn"];
        let with = |fingers: &[&str]| names(&[&wrist[..], fingers].concat());
        // Qualisys full fingers: half of its finger names are also OptiTrack's
        let q = with(&[
            "RThumb1",
            "RThumbTip",
            "RIndex2",
            "RIndexTip",
            "RMiddle2",
            "RMiddleTip",
            "RRing2",
            "RRingTip",
            "RPinky2",
            "RPinkyTip",
        ]);
        let l = detect_side(&q, None).unwrap();
        assert_eq!((l.side, l.preset.as_str(), l.candidates.len()), (Side::Right, "qualisys", 11));
        assert_eq!(l.align, ["RWristOut", "RWristIn", "RHandOut"]);
        assert_eq!(l.place_of("RIndex2"), Some(Place::Finger { finger: Finger::Index, joint: 1 }));
        assert_eq!(l.place_of("RPinkyTip"), Some(Place::Finger { finger: Finger::Pinky, joint: 3 }));
        // OptiTrack's three markers a finger
        let mut fingers = Vec::new();
        for f in ["Thumb", "Index", "Middle", "Ring", "Pinky"] {
            for n in 1..=3 {
                fingers.push(format!("R{f}{n}"));
            }
        }
        let o = with(&fingers.iter().map(String::as_str).collect::<Vec<_>>());
        let l = detect_side(&o, None).unwrap();
        assert_eq!((l.preset.as_str(), l.candidates.len()), ("optitrack", 16));
        assert_eq!(l.place_of("RIndex2"), Some(Place::Finger { finger: Finger::Index, joint: 2 }));
        assert_eq!(l.place_of("RHandIn"), Some(Place::Dorsum));
        // a tie (the wrist and hand markers alone): the first in the table
        let l = detect_side(&with(&[]), None).unwrap();
        assert_eq!((l.preset.as_str(), l.candidates.as_slice()), ("optitrack", &["RHandIn".to_string()][..]));
        // without its alignment markers (`HandOut`) no hand is reported
        let q: Vec<String> = q.into_iter().filter(|n| n != "RHandOut").collect();
        assert!(detect(&q).is_empty());
    }

    #[test]
    fn kit_hands_with_the_distal_or_the_proximal_index_marker() {
        let m =
            names(&["LWTS", "LWPS", "LHTS", "LHPS", "LIFD", "RWTS", "RWPS", "RHTS", "RHPS", "RIFP", "RAEL"]);
        let found = detect(&m);
        assert_eq!(describe(&found), "left (kit), right (kit)");
        assert_eq!(found[0].candidates, ["LHPS", "LIFD"]);
        assert_eq!(found[1].candidates, ["RHPS", "RIFP"]);
        assert_eq!(found[1].place_of("RIFP"), Some(Place::Finger { finger: Finger::Index, joint: 1 }));
        assert_eq!(found[1].place_of("RHTS"), Some(Place::Finger { finger: Finger::Index, joint: 0 }));
        assert_eq!(found[1].place_of("RWPS"), Some(Place::Wrist));
    }

    #[test]
    fn dfki_glove_right_hand() {
        let m = names(&[
            "hand_top",
            "hand_left",
            "hand_right",
            "thumb_tip",
            "thumb_middle",
            "little_tip",
            "little_middle",
            "ring_tip",
            "ring_middle",
            "middle_middle",
            "middle_tip",
            "index_tip",
            "index_middle",
            "right_elbow",
            "back_top",
            "pillow_top",
        ]);
        let l = detect_side(&m, None).unwrap();
        assert_eq!((l.side, l.preset.as_str()), (Side::Right, "dfki_glove"));
        assert_eq!(l.align, ["hand_left", "hand_right", "hand_top"]);
        assert_eq!(l.candidates.len(), 10);
        assert_eq!(l.candidates[0], "thumb_tip");
        assert_eq!(l.place_of("little_middle"), Some(Place::Finger { finger: Finger::Pinky, joint: 1 }));
        assert_eq!(l.place_of("back_top"), None);
        let m: Vec<String> = m.iter().map(|n| n.replace("right_", "left_")).collect();
        assert_eq!(detect_side(&m, None).unwrap().side, Side::Left);
    }

    #[test]
    fn sideless_presets_take_the_side_from_the_file_name() {
        let m = manipnet_names();
        let sides = |name: &str| detect_named(&m, name, None).iter().map(|l| l.side).collect::<Vec<_>>();
        assert_eq!(sides("cup1_rightHand.bvh"), vec![Side::Right]);
        assert_eq!(sides("cup1_leftHand.bvh"), vec![Side::Left]);
        assert_eq!(sides("hand.bvh"), vec![Side::Left]);
        // names that carry a side are not overridden by the file name
        let g = guitar_names();
        let sides: Vec<Side> = detect_named(&g, "left_take.csv", None).iter().map(|l| l.side).collect();
        assert_eq!(sides, vec![Side::Left, Side::Right]);
    }

    #[test]
    fn errors_print_the_side_as_a_word() {
        let m = manipnet_names();
        let e = detect_side(&m, Some(Side::Right)).unwrap_err().to_string();
        assert_eq!(e, "no right hand in these markers (found layouts for: left (manipnet))");
        assert_eq!(
            LayoutError::NoCandidates { side: Side::Left }.to_string(),
            "the left hand layout has no candidate markers"
        );
    }

    #[test]
    fn side_from_file_names() {
        assert_eq!(side_from_name("cup1_leftHand.bvh"), Some(Side::Left));
        assert_eq!(side_from_name("/data/MUG1_RIGHTHAND.bvh"), Some(Side::Right));
        assert_eq!(side_from_name("take.bvh"), None);
        assert_eq!(side_from_name("left_right.bvh"), None);
    }

    #[test]
    fn unknown_layout_lists_names() {
        let m = names(&["foo", "bar", "LWRA"]);
        assert!(detect(&m).is_empty());
        let e = detect_side(&m, None).unwrap_err();
        assert_eq!(e, LayoutError::Unknown { found: m.clone() });
        assert_eq!(e.to_string(), "no known hand layout in these markers: foo, bar, LWRA");
    }

    #[test]
    fn explicit_override() {
        let m = guitar_names();
        let l = explicit(&m, Side::Left, ["L-Wan-1", "L-Wan-2", "L-Wan-wai"], None).unwrap();
        assert_eq!(l.preset, "explicit");
        assert_eq!(l.align, ["L-Wan-1", "L-Wan-2", "L-Wan-wai"]);
        // default candidates: the other markers of the left hand (15 fingers + Wan-nei)
        assert_eq!(l.candidates.len(), 16);
        assert!(l.candidates.contains(&"L-Wan-nei".to_string()));
        assert!(!l.candidates.iter().any(|c| c.starts_with("R-") || c.starts_with("Marker")));
        assert_eq!(l.place_of("L-B1"), Some(Place::Finger { finger: Finger::Index, joint: 3 }));
        let c = ["L-A1", "L-B1"];
        let l = explicit(&m, Side::Left, ["L-Wan-1", "L-Wan-2", "L-Wan-wai"], Some(&c[..])).unwrap();
        assert_eq!(l.candidates, ["L-A1", "L-B1"]);
        assert_eq!(l.places.len(), 5);
        let e = explicit(&m, Side::Left, ["L-Wan-1", "L-Wan-9", "L-Wan-wai"], None).unwrap_err();
        assert!(matches!(&e, LayoutError::UnknownMarker { name, .. } if name == "L-Wan-9"));
        assert!(e.to_string().contains("L-Wan-nei, L-Wan-wai"), "{e}");
        let e = explicit(&m, Side::Left, ["L-Wan-1", "L-Wan-1", "L-Wan-wai"], None).unwrap_err();
        assert_eq!(e, LayoutError::RepeatedAlignMarker { name: "L-Wan-1".into() });
        let bad = ["L-A1", "nope"];
        assert!(explicit(&m, Side::Left, ["L-Wan-1", "L-Wan-2", "L-Wan-wai"], Some(&bad[..])).is_err());
        // a repeated candidate is refused, not silently dropped
        let dup = ["L-A1", "L-B1", "L-A1"];
        let e = explicit(&m, Side::Left, ["L-Wan-1", "L-Wan-2", "L-Wan-wai"], Some(&dup[..])).unwrap_err();
        assert_eq!(e, LayoutError::RepeatedCandidate { name: "L-A1".into() });
        assert_eq!(e.to_string(), "marker \"L-A1\" is used twice among the candidate markers");
        assert_eq!(chosen_candidates(&m, &["L-B1", "L-A1"]).unwrap(), ["L-B1", "L-A1"]);
        // no preset: every other marker is a candidate, places unknown
        let m = names(&["a", "b", "c", "d"]);
        let l = explicit(&m, Side::Right, ["a", "b", "c"], None).unwrap();
        assert_eq!(l.candidates, ["d"]);
        assert_eq!(l.place_of("d"), Some(Place::Other));
        let m = names(&["a", "b", "c"]);
        assert_eq!(
            explicit(&m, Side::Right, ["a", "b", "c"], None).unwrap_err(),
            LayoutError::NoCandidates { side: Side::Right }
        );
    }
}
