//! Hand-bone naming conventions: which glTF nodes are each hand's hand bone and finger chains
//! (Mixamo / Ready Player Me, Blender Rigify, VRM humanoid, Unreal mannequin, a plain substring
//! fallback), and the small mapping file that overrides the detection.
//!
//! Every convention parses a node name into `(side, part, ordinal)`; the bones of one finger are
//! then sorted by ordinal: the first three form the chain (proximal → distal), a fourth (Mixamo's
//! `…4`) is the tip bone. The ordinals must run without a hole from the first (1, or 0 for a
//! metacarpal): a finger lacking a middle bone is an error naming it, never a chain shifted up
//! (a missing last bone is allowed: the tip is then a leaf or extrapolated). Conventions are tried in the order of [`Convention::ALL`]; the first
//! one that finds a complete hand (5 fingers × 3 bones) wins.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::layout::{Finger, Side};

/// The five fingers in [`Finger`] order.
pub const FINGERS: [Finger; 5] = [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Pinky];

/// Lower-case finger name used in mapping files and reports.
pub fn finger_key(f: Finger) -> &'static str {
    match f {
        Finger::Thumb => "thumb",
        Finger::Index => "index",
        Finger::Middle => "middle",
        Finger::Ring => "ring",
        Finger::Pinky => "pinky",
    }
}

/// A naming convention for hand bones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Convention {
    /// `mixamorig:LeftHandIndex1` (any `prefix:`, e.g. `mixamorig9:`, or none as Ready Player Me writes it).
    Mixamo,
    /// Blender Rigify: `f_index.01.L`, `thumb.01.L`, `hand.L` (also `DEF-`/`ORG-` prefixed).
    Rigify,
    /// VRM humanoid: `leftIndexProximal`, `leftThumbMetacarpal` (1.0) / `leftThumbIntermediate` (0.x).
    Vrm,
    /// Unreal mannequin: `index_01_l`, `thumb_01_l`, `hand_l`.
    Unreal,
    /// Any name with a side token, a finger token and an ordinal (`Hand_L_Index_2`).
    Substring,
    /// Given by a mapping file.
    MappingFile,
}

impl Convention {
    /// Detection order.
    pub const ALL: [Convention; 5] =
        [Convention::Mixamo, Convention::Rigify, Convention::Vrm, Convention::Unreal, Convention::Substring];

    pub fn label(self) -> &'static str {
        match self {
            Convention::Mixamo => "mixamo",
            Convention::Rigify => "rigify",
            Convention::Vrm => "vrm",
            Convention::Unreal => "unreal",
            Convention::Substring => "substring",
            Convention::MappingFile => "mapping-file",
        }
    }

    /// What a node name means in this convention.
    pub fn parse(self, name: &str) -> Option<(Side, Part)> {
        match self {
            Convention::Mixamo => parse_mixamo(name),
            Convention::Rigify => parse_rigify(name),
            Convention::Vrm => parse_vrm(name),
            Convention::Unreal => parse_unreal(name),
            Convention::Substring => parse_substring(name),
            Convention::MappingFile => None,
        }
    }
}

/// What a bone is on a hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    Hand,
    /// A finger bone; the ordinal orders the bones of one finger (only its order matters).
    Finger(Finger, u8),
}

fn finger_word(s: &str) -> Option<Finger> {
    Some(match s.to_ascii_lowercase().as_str() {
        "thumb" => Finger::Thumb,
        "index" | "pointer" => Finger::Index,
        "middle" | "mid" => Finger::Middle,
        "ring" => Finger::Ring,
        "pinky" | "little" | "small" | "pinkie" => Finger::Pinky,
        _ => return None,
    })
}

fn parse_mixamo(name: &str) -> Option<(Side, Part)> {
    let n = name.rsplit(':').next()?;
    let (side, rest) = if let Some(r) = n.strip_prefix("Left") {
        (Side::Left, r)
    } else if let Some(r) = n.strip_prefix("Right") {
        (Side::Right, r)
    } else {
        return None;
    };
    let rest = rest.strip_prefix("Hand")?;
    if rest.is_empty() {
        return Some((side, Part::Hand));
    }
    let digits = rest.trim_start_matches(|c: char| c.is_ascii_alphabetic());
    let word = &rest[..rest.len() - digits.len()];
    let finger = finger_word(word)?;
    let ord: u8 = digits.parse().ok()?;
    Some((side, Part::Finger(finger, ord)))
}

fn parse_rigify(name: &str) -> Option<(Side, Part)> {
    let n = name.strip_prefix("DEF-").or_else(|| name.strip_prefix("ORG-")).unwrap_or(name);
    let (stem, side) = if let Some(s) = n.strip_suffix(".L") {
        (s, Side::Left)
    } else if let Some(s) = n.strip_suffix(".R") {
        (s, Side::Right)
    } else {
        return None;
    };
    if stem == "hand" {
        return Some((side, Part::Hand));
    }
    let (word, ord) = stem.split_once('.')?;
    let ord: u8 = ord.parse().ok()?;
    let word = word.strip_prefix("f_").unwrap_or(word);
    if word == "thumb" || stem.starts_with("f_") {
        return Some((side, Part::Finger(finger_word(word)?, ord)));
    }
    None
}

fn parse_vrm(name: &str) -> Option<(Side, Part)> {
    let (side, rest) = if let Some(r) = name.strip_prefix("left") {
        (Side::Left, r)
    } else if let Some(r) = name.strip_prefix("right") {
        (Side::Right, r)
    } else {
        return None;
    };
    if rest == "Hand" {
        return Some((side, Part::Hand));
    }
    for seg in ["Metacarpal", "Proximal", "Intermediate", "Distal"] {
        if let Some(word) = rest.strip_suffix(seg) {
            let ord = match seg {
                "Metacarpal" => 0,
                "Proximal" => 1,
                "Intermediate" => 2,
                _ => 3,
            };
            return Some((side, Part::Finger(finger_word(word)?, ord)));
        }
    }
    None
}

fn parse_unreal(name: &str) -> Option<(Side, Part)> {
    let n = name.to_ascii_lowercase();
    let (stem, side) = if let Some(s) = n.strip_suffix("_l") {
        (s, Side::Left)
    } else if let Some(s) = n.strip_suffix("_r") {
        (s, Side::Right)
    } else {
        return None;
    };
    if stem == "hand" {
        return Some((side, Part::Hand));
    }
    let (word, ord) = stem.split_once('_')?;
    let ord: u8 = ord.parse().ok()?;
    Some((side, Part::Finger(finger_word(word)?, ord)))
}

/// Splits `LeftHand_Index.02` into lower-case tokens `left hand index 02` (camel case, letter /
/// digit boundaries and punctuation).
fn tokens(name: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut cur = String::new();
    let mut prev: Option<char> = None;
    for c in name.chars() {
        if !c.is_ascii_alphanumeric() {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            prev = None;
            continue;
        }
        if let Some(p) = prev {
            let boundary = (p.is_ascii_lowercase() && c.is_ascii_uppercase())
                || (p.is_ascii_digit() != c.is_ascii_digit());
            if boundary && !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
        }
        cur.push(c.to_ascii_lowercase());
        prev = Some(c);
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn parse_substring(name: &str) -> Option<(Side, Part)> {
    let n = name.rsplit(':').next()?;
    let t = tokens(n);
    let mut side = None;
    for tok in &t {
        match tok.as_str() {
            "left" | "l" | "lf" | "lft" => side = Some(Side::Left),
            "right" | "r" | "rt" | "rgt" => side = Some(Side::Right),
            _ => {}
        }
    }
    let side = side?;
    let finger = t.iter().find_map(|w| finger_word(w));
    let ord = t.iter().rev().find_map(|w| w.parse::<u8>().ok());
    match (finger, ord) {
        (Some(f), Some(o)) => Some((side, Part::Finger(f, o))),
        (None, _) if t.iter().any(|w| w == "hand") && t.iter().all(|w| w.parse::<u8>().is_err()) => {
            Some((side, Part::Hand))
        }
        _ => None,
    }
}

/// The bones of one finger: three chain bones (proximal → distal) and an optional tip bone.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FingerBones {
    pub finger: Finger,
    /// Node indices, proximal first.
    pub bones: [usize; 3],
    /// A node at the fingertip (Mixamo `…4`, a `_end` leaf), if the rig has one.
    pub tip: Option<usize>,
}

/// One hand's bones.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandBones {
    pub side: Side,
    /// The hand (wrist) bone: the fingers are solved in its frame.
    pub hand: usize,
    /// Thumb, index, middle, ring, pinky.
    pub fingers: Vec<FingerBones>,
    pub convention: Convention,
}

impl HandBones {
    pub fn finger(&self, f: Finger) -> &FingerBones {
        self.fingers.iter().find(|b| b.finger == f).expect("all five fingers are present")
    }

    /// The 15 chain bones (thumb first).
    pub fn chain_bones(&self) -> Vec<usize> {
        self.fingers.iter().flat_map(|f| f.bones).collect()
    }
}

/// Problems with hand naming (reported through `RigError`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NamingError {
    #[error("no finger bones found by any naming convention (mixamo, rigify, vrm, unreal, substring); node names start: {}", sample.join(", "))]
    NoFingerBones { sample: Vec<String> },
    #[error("the {side:?} hand lacks {}", missing.join(", "))]
    Incomplete { side: Side, missing: Vec<String> },
    #[error("bone {name:?} appears on {count} nodes: several skeletons use the same names")]
    DuplicateName { name: String, count: usize },
    #[error("mapping file: {message}")]
    Mapping { message: String },
    #[error("mapping file: no node named {name:?}")]
    UnknownNode { name: String },
    #[error("mapping file: bone {name:?} is named twice (each finger bone and hand is one bone of its own)")]
    RepeatedBone { name: String },
    #[error("the {side:?} {finger} finger has no bone {missing:?} (it has {}): its bones must run without a gap from the first; a mapping file can name the chain", present.join(", "))]
    Gap { side: Side, finger: &'static str, missing: String, present: Vec<String> },
    #[error("{child:?} is not a descendant of {parent:?}: the chain must run from the palm to the tip")]
    NotAChain { parent: String, child: String },
}

/// The node graph naming needs: names and parents.
pub struct Graph<'a> {
    pub names: &'a [Option<String>],
    pub parent: &'a [Option<usize>],
    pub children: &'a [Vec<usize>],
}

impl Graph<'_> {
    fn name(&self, i: usize) -> String {
        self.names[i].clone().unwrap_or_else(|| format!("node {i}"))
    }

    fn is_ancestor(&self, a: usize, mut b: usize) -> bool {
        while let Some(p) = self.parent[b] {
            if p == a {
                return true;
            }
            b = p;
        }
        false
    }

    fn ancestors(&self, mut b: usize) -> Vec<usize> {
        let mut v = vec![b];
        while let Some(p) = self.parent[b] {
            v.push(p);
            b = p;
        }
        v
    }

    /// Lowest common ancestor of the given nodes (strict ancestor of each).
    fn common_ancestor(&self, nodes: &[usize]) -> Option<usize> {
        let first = self.ancestors(*nodes.first()?);
        first.into_iter().skip(1).find(|&a| nodes.iter().all(|&n| self.is_ancestor(a, n)))
    }

    /// A single leaf child (a `_end` bone) below `b`, used as a tip.
    fn leaf_child(&self, b: usize) -> Option<usize> {
        match self.children[b].as_slice() {
            [c] if self.children[*c].is_empty() => Some(*c),
            _ => None,
        }
    }
}

/// Finds both hands under one convention. `Ok(map)` holds the complete hands found (may be
/// empty); an error means the convention matched names but a hand is broken.
fn detect_with(g: &Graph, conv: Convention) -> Result<BTreeMap<u8, HandBones>, NamingError> {
    let mut hands: BTreeMap<u8, Vec<usize>> = BTreeMap::new();
    let mut fingers: BTreeMap<(u8, usize), Vec<(u8, usize)>> = BTreeMap::new();
    let mut by_name: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, n) in g.names.iter().enumerate() {
        let Some(n) = n else { continue };
        match conv.parse(n) {
            Some((side, Part::Hand)) => hands.entry(side_key(side)).or_default().push(i),
            Some((side, Part::Finger(f, o))) => {
                fingers.entry((side_key(side), finger_index(f))).or_default().push((o, i))
            }
            None => continue,
        }
        *by_name.entry(n.as_str()).or_default() += 1;
    }
    if let Some((name, count)) = by_name.iter().find(|(_, c)| **c > 1) {
        return Err(NamingError::DuplicateName { name: name.to_string(), count: *count });
    }
    let mut out = BTreeMap::new();
    for side in [Side::Left, Side::Right] {
        let key = side_key(side);
        let present: Vec<usize> = (0..5).filter(|f| fingers.contains_key(&(key, *f))).collect();
        if present.is_empty() {
            continue;
        }
        let mut missing = Vec::new();
        let mut gap = None;
        let mut fb = Vec::new();
        for (fi, finger) in FINGERS.iter().enumerate() {
            let mut list = fingers.get(&(key, fi)).cloned().unwrap_or_default();
            list.sort();
            // Before counting: a finger with a hole (`Ring1, Ring3, Ring4`) would otherwise map its
            // next bones one segment up and fit a wrong chain without a word.
            if let Some(missing) = segment_gap(conv, *finger, &list) {
                let name_of = |o: u8| {
                    list.iter()
                        .find_map(|&(lo, i)| g.names[i].as_deref().and_then(|n| segment_name(conv, n, lo, o)))
                        .unwrap_or_else(|| format!("segment {o}"))
                };
                gap.get_or_insert(NamingError::Gap {
                    side,
                    finger: finger_key(*finger),
                    missing: name_of(missing),
                    present: list.iter().map(|&(_, i)| g.name(i)).collect(),
                });
                continue;
            }
            if list.len() < 3 {
                missing.push(format!("{} ({} of 3 bones)", finger_key(*finger), list.len()));
                continue;
            }
            // Rigify / VRM 1.0 / Unreal may name a metacarpal bone with ordinal 0 or "metacarpal":
            // for non-thumb fingers with 4+ bones and no tip ordinal, drop leading metacarpals.
            if list.len() > 3 && list[0].0 == 0 && *finger != Finger::Thumb {
                list.remove(0);
            }
            let bones = [list[0].1, list[1].1, list[2].1];
            for w in bones.windows(2) {
                if !g.is_ancestor(w[0], w[1]) {
                    return Err(NamingError::NotAChain { parent: g.name(w[0]), child: g.name(w[1]) });
                }
            }
            let tip = list.get(3).map(|x| x.1).or_else(|| g.leaf_child(bones[2]));
            fb.push(FingerBones { finger: *finger, bones, tip });
        }
        if !missing.is_empty() || gap.is_some() {
            if present.len() < 5 && fb.is_empty() {
                continue;
            }
            return Err(gap.unwrap_or(NamingError::Incomplete { side, missing }));
        }
        let roots: Vec<usize> = fb.iter().map(|f| f.bones[0]).collect();
        let named = hands
            .get(&key)
            .and_then(|h| h.iter().copied().find(|&h| roots.iter().all(|&r| g.is_ancestor(h, r))));
        let Some(hand) = named.or_else(|| g.common_ancestor(&roots)) else {
            return Err(NamingError::Incomplete {
                side,
                missing: vec!["a hand bone above the fingers".into()],
            });
        };
        out.insert(key, HandBones { side, hand, fingers: fb, convention: conv });
    }
    Ok(out)
}

/// The segment ordinals of a finger under `conv`, from the first: VRM 1.0 names the thumb
/// Metacarpal (0), Proximal (1), Distal (3), with no Intermediate; VRM 0.x names it Proximal,
/// Intermediate, Distal like the other fingers.
fn segment_sequence(conv: Convention, finger: Finger, first: u8) -> Vec<u8> {
    match conv {
        Convention::Vrm if finger == Finger::Thumb && first == 0 => vec![0, 1, 3],
        Convention::Vrm => vec![first, 1, 2, 3].into_iter().filter(|&o| o >= first).collect(),
        _ => (first..=first.saturating_add(4)).collect(),
    }
}

/// The first segment missing from a finger's sorted `(ordinal, node)` list, if the bones that are
/// there do not run without a hole from the convention's first segment (0, a metacarpal, or 1).
/// A missing last bone is no hole: the tip is then a leaf child or extrapolated.
fn segment_gap(conv: Convention, finger: Finger, list: &[(u8, usize)]) -> Option<u8> {
    let (&(first, _), &(last, _)) = (list.first()?, list.last()?);
    if first > 1 {
        // Conventions number from 1 (0 only for a metacarpal): a list starting at 2 lacks the
        // proximal bone, and mapping `…2` as proximal is the silent remap this refuses.
        return Some(1);
    }
    let seq = segment_sequence(conv, finger, first);
    seq.into_iter().take_while(|&o| o <= last).find(|o| !list.iter().any(|(lo, _)| lo == o))
}

/// The name of segment `want` of the finger that has a bone named `name` at segment `have`:
/// what the missing bone would be called, so the error names it as the rig's author would look
/// for it (`mixamorig:LeftHandRing2`).
fn segment_name(conv: Convention, name: &str, have: u8, want: u8) -> Option<String> {
    let out = if conv == Convention::Vrm {
        const SEGS: [&str; 4] = ["Metacarpal", "Proximal", "Intermediate", "Distal"];
        let stem = name.strip_suffix(SEGS[usize::from(have)])?;
        format!("{stem}{}", SEGS.get(usize::from(want))?)
    } else {
        // Every other convention numbers the segment with the last run of digits in the name.
        let end = name.rfind(|c: char| c.is_ascii_digit())? + 1;
        let start = name[..end].rfind(|c: char| !c.is_ascii_digit()).map_or(0, |i| i + 1);
        if name[start..end].parse::<u8>().ok()? != have {
            return None;
        }
        let width = end - start;
        format!("{}{want:0width$}{}", &name[..start], &name[end..])
    };
    // Only a name the convention reads back as the wanted segment is worth naming.
    matches!(conv.parse(&out), Some((_, Part::Finger(_, o))) if o == want).then_some(out)
}

fn finger_index(f: Finger) -> usize {
    FINGERS.iter().position(|x| *x == f).unwrap_or(0)
}

fn side_key(s: Side) -> u8 {
    match s {
        Side::Left => 0,
        Side::Right => 1,
    }
}

/// Detects the hands by trying every convention in order; the first convention that yields at
/// least one complete hand wins (its errors are reported if none does).
pub fn detect_hands(g: &Graph) -> Result<Vec<HandBones>, NamingError> {
    let mut first_err = None;
    for conv in Convention::ALL {
        match detect_with(g, conv) {
            Ok(m) if !m.is_empty() => return Ok(m.into_values().collect()),
            Ok(_) => {}
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    Err(first_err.unwrap_or_else(|| NamingError::NoFingerBones {
        sample: g.names.iter().flatten().take(12).cloned().collect(),
    }))
}

/// A mapping file: `{"left": {"hand": "L_wrist", "index": ["b1","b2","b3"], "index_tip": "b4", ...}, "right": {...}}`.
///
/// Per side: `hand` (optional: else the common ancestor of the fingers), each of `thumb index
/// middle ring pinky` as 3 bone names (proximal first, 4 names = the last is the tip bone).
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
pub struct MappingFile {
    #[serde(default)]
    pub left: Option<SideMapping>,
    #[serde(default)]
    pub right: Option<SideMapping>,
}

/// One side of a [`MappingFile`].
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SideMapping {
    #[serde(default)]
    pub hand: Option<String>,
    pub thumb: Vec<String>,
    pub index: Vec<String>,
    pub middle: Vec<String>,
    pub ring: Vec<String>,
    pub pinky: Vec<String>,
}

impl MappingFile {
    /// Reads JSON (`.json`) or TOML (anything else that parses as TOML).
    pub fn parse(text: &str, path: &Path) -> Result<MappingFile, NamingError> {
        let is_json = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"))
            || text.trim_start().starts_with('{');
        if is_json {
            serde_json::from_str(text).map_err(|e| NamingError::Mapping { message: e.to_string() })
        } else {
            toml::from_str(text).map_err(|e| NamingError::Mapping { message: toml_message(&e, text) })
        }
    }

    /// Every bone name the file gives, both sides, hands and fingers, in file order.
    fn bone_names(&self) -> Vec<&str> {
        let mut v = Vec::new();
        for m in [&self.left, &self.right].into_iter().flatten() {
            v.extend(m.hand.as_deref());
            for f in [&m.thumb, &m.index, &m.middle, &m.ring, &m.pinky] {
                v.extend(f.iter().map(String::as_str));
            }
        }
        v
    }

    /// Resolves the names against the node graph. A bone named twice is refused: it would be
    /// animated twice (two channels on one node, an invalid glTF).
    pub fn resolve(&self, g: &Graph) -> Result<Vec<HandBones>, NamingError> {
        if let Some(n) = crate::names::first_repeated(&self.bone_names()) {
            return Err(NamingError::RepeatedBone { name: n.to_string() });
        }
        let find = |n: &str| -> Result<usize, NamingError> {
            g.names
                .iter()
                .position(|x| x.as_deref() == Some(n))
                .ok_or_else(|| NamingError::UnknownNode { name: n.to_string() })
        };
        let mut out = Vec::new();
        for (side, m) in [(Side::Left, &self.left), (Side::Right, &self.right)] {
            let Some(m) = m else { continue };
            let mut fingers = Vec::new();
            for (f, names) in FINGERS.iter().zip([&m.thumb, &m.index, &m.middle, &m.ring, &m.pinky]) {
                if !(3..=4).contains(&names.len()) {
                    return Err(NamingError::Mapping {
                        message: format!(
                            "{side:?} {} needs 3 bone names (or 4 with a tip), got {}",
                            finger_key(*f),
                            names.len()
                        ),
                    });
                }
                let idx = names.iter().map(|n| find(n)).collect::<Result<Vec<_>, _>>()?;
                for w in idx.windows(2) {
                    if !g.is_ancestor(w[0], w[1]) {
                        return Err(NamingError::NotAChain { parent: g.name(w[0]), child: g.name(w[1]) });
                    }
                }
                let bones = [idx[0], idx[1], idx[2]];
                let tip = idx.get(3).copied().or_else(|| g.leaf_child(bones[2]));
                fingers.push(FingerBones { finger: *f, bones, tip });
            }
            let roots: Vec<usize> = fingers.iter().map(|f| f.bones[0]).collect();
            let hand = match &m.hand {
                Some(h) => find(h)?,
                None => g.common_ancestor(&roots).ok_or_else(|| NamingError::Mapping {
                    message: format!("{side:?} fingers have no common ancestor: name the hand bone"),
                })?,
            };
            if let Some(&r) = roots.iter().find(|&&r| !g.is_ancestor(hand, r)) {
                return Err(NamingError::NotAChain { parent: g.name(hand), child: g.name(r) });
            }
            out.push(HandBones { side, hand, fingers, convention: Convention::MappingFile });
        }
        if out.is_empty() {
            return Err(NamingError::Mapping { message: "neither \"left\" nor \"right\" is given".into() });
        }
        Ok(out)
    }
}

/// A TOML error on one line: where, then what. The crate's `Display` quotes the line under a
/// caret over several lines, and an error is one line.
fn toml_message(e: &toml::de::Error, text: &str) -> String {
    let what = e.message().split_whitespace().collect::<Vec<_>>().join(" ");
    match e.span() {
        Some(span) => {
            let before = text.get(..span.start).unwrap_or(text);
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().unwrap_or("").chars().count() + 1;
            format!("TOML parse error at line {line}, column {column}: {what}")
        }
        None => format!("TOML parse error: {what}"),
    }
}

/// Reads a mapping file from disk: a regular file within [`crate::io::input::MAPPING`]'s limit,
/// UTF-8 (a byte-order mark dropped) or UTF-16 with its byte-order mark.
pub fn read_mapping(path: &Path) -> Result<MappingFile, super::RigError> {
    let bytes = crate::io::read_input(path, crate::io::input::MAPPING)?;
    let text = crate::io::text::decode(&bytes);
    MappingFile::parse(&text, path)
        .map_err(|source| super::RigError::Naming { source, path: path.to_path_buf() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_toml_mapping_error_is_one_line_saying_where() {
        let e = MappingFile::parse("[left]\nindex = [\"a\"\n", Path::new("m.toml")).unwrap_err().to_string();
        assert!(
            e.starts_with("mapping file: TOML parse error at line 2, column ") && !e.contains('\n'),
            "{e}"
        );
    }

    #[test]
    fn conventions_parse_their_names() {
        use Convention::*;
        let l = Side::Left;
        let r = Side::Right;
        type Case = (Convention, &'static str, Option<(Side, Part)>);
        let cases: &[Case] = &[
            (Mixamo, "mixamorig:LeftHandIndex1", Some((l, Part::Finger(Finger::Index, 1)))),
            (Mixamo, "mixamorig9:RightHandPinky4", Some((r, Part::Finger(Finger::Pinky, 4)))),
            (Mixamo, "LeftHandThumb2", Some((l, Part::Finger(Finger::Thumb, 2)))),
            (Mixamo, "mixamorig:LeftHand", Some((l, Part::Hand))),
            (Mixamo, "mixamorig:LeftForeArm", None),
            (Rigify, "DEF-f_index.01.L", Some((l, Part::Finger(Finger::Index, 1)))),
            (Rigify, "thumb.03.R", Some((r, Part::Finger(Finger::Thumb, 3)))),
            (Rigify, "palm.01.L", None),
            (Rigify, "hand.L", Some((l, Part::Hand))),
            (Vrm, "leftThumbMetacarpal", Some((l, Part::Finger(Finger::Thumb, 0)))),
            (Vrm, "rightLittleDistal", Some((r, Part::Finger(Finger::Pinky, 3)))),
            (Vrm, "leftHand", Some((l, Part::Hand))),
            (Vrm, "leftUpperArm", None),
            (Unreal, "index_01_l", Some((l, Part::Finger(Finger::Index, 1)))),
            (Unreal, "hand_r", Some((r, Part::Hand))),
            (Unreal, "lowerarm_l", None),
            (Substring, "Hand_L_Middle_02", Some((l, Part::Finger(Finger::Middle, 2)))),
            (Substring, "RightRing3", Some((r, Part::Finger(Finger::Ring, 3)))),
            (Substring, "Spine2", None),
        ];
        for (c, n, want) in cases {
            assert_eq!(c.parse(n), *want, "{c:?} {n}");
        }
    }

    #[test]
    fn segments_must_run_without_a_gap_from_the_first() {
        use Convention::*;
        let l = |o: &[u8]| o.iter().map(|&o| (o, 0)).collect::<Vec<_>>();
        let (ring, thumb) = (Finger::Ring, Finger::Thumb);
        assert_eq!(segment_gap(Mixamo, ring, &l(&[1, 2, 3, 4])), None);
        assert_eq!(segment_gap(Mixamo, ring, &l(&[1, 2, 3])), None, "a missing tip bone is no gap");
        assert_eq!(segment_gap(Mixamo, ring, &l(&[1, 3, 4])), Some(2));
        assert_eq!(segment_gap(Mixamo, ring, &l(&[1, 2, 4])), Some(3));
        assert_eq!(segment_gap(Mixamo, ring, &l(&[2, 3, 4])), Some(1));
        assert_eq!(segment_gap(Rigify, ring, &l(&[0, 1, 2, 3])), None, "a metacarpal first");
        assert_eq!(segment_gap(Vrm, thumb, &l(&[0, 1, 3])), None, "VRM 1.0 has no thumb Intermediate");
        assert_eq!(segment_gap(Vrm, thumb, &l(&[1, 2, 3])), None, "VRM 0.x");
        assert_eq!(segment_gap(Vrm, thumb, &l(&[0, 3])), Some(1));
        assert_eq!(segment_gap(Vrm, ring, &l(&[1, 3])), Some(2));
        assert_eq!(
            segment_name(Mixamo, "mixamorig9:LeftHandRing1", 1, 2).as_deref(),
            Some("mixamorig9:LeftHandRing2")
        );
        assert_eq!(segment_name(Rigify, "DEF-f_ring.03.L", 3, 2).as_deref(), Some("DEF-f_ring.02.L"));
        assert_eq!(segment_name(Vrm, "leftThumbMetacarpal", 0, 1).as_deref(), Some("leftThumbProximal"));
        assert_eq!(segment_name(Unreal, "ring_01_l", 1, 2).as_deref(), Some("ring_02_l"));
        assert_eq!(segment_name(Substring, "L_RingFinger_03", 3, 1).as_deref(), Some("L_RingFinger_01"));
    }

    #[test]
    fn tokens_split_case_and_digits() {
        assert_eq!(tokens("LeftHand_Index.02"), ["left", "hand", "index", "02"]);
    }
}
