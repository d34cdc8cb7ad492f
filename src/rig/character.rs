//! The character: a glTF/GLB loaded into plain data (node hierarchy and rest pose, skins with
//! inverse bind matrices, mesh primitives with skin weights, every animation's sampled channels)
//! and each hand's bones found by naming convention (see [`super::naming`]).
//!
//! # Units (the one glTF ↔ project conversion)
//!
//! glTF is metres, Y-up, right-handed; the project is millimetres, Y-up, right-handed, so the
//! axes agree and only the unit changes: [`MM_PER_M`], [`m_to_mm`], [`mm_to_m`]. Node-local
//! data (rest TRS, animation values) stays in the file's own units; the fit never needs the
//! conversion because it estimates the capture → hand-bone scale from the data.
//!
//! # What the loader refuses and skips
//!
//! - The nodes must form a forest: a node with several parents, or a cycle of nodes (each
//!   with one parent, detached from the scene), is refused with every such node named
//!   ([`GraphProblem`]), so every walk over parents and children (world matrices, chains,
//!   naming) ends.
//! - Animation channels are read from the raw JSON before the gltf crate sees them (it panics
//!   on a target path it does not know): a `KHR_animation_pointer` channel (path `pointer`)
//!   is skipped for the fit and listed in [`Character::skipped_channels`] (the export keeps
//!   it as it is); any other unknown path, or a target node that does not exist, is refused
//!   ([`ChannelProblem`]).
//! - Every accessor the loader reads must have the type and component type its use needs, at
//!   least one element and a byte span that does not overflow, and every buffer view must lie
//!   inside its buffer: the gltf crate's readers assert, hit `unreachable!` or overflow on
//!   anything else. The error names the accessor (or view) and what it holds.

use std::path::{Path, PathBuf};

use glam::{Mat4, Quat, Vec3};
use serde::Serialize;

use super::RigError;
use super::naming::{self, Graph, HandBones, MappingFile, NamingError, finger_key};
use crate::layout::Side;

/// Millimetres per glTF metre.
pub const MM_PER_M: f32 = 1000.0;

/// glTF world (m) → project world (mm). Axes agree (both Y-up, right-handed).
pub fn m_to_mm(v: Vec3) -> Vec3 {
    v * MM_PER_M
}

/// Project world (mm) → glTF world (m).
pub fn mm_to_m(v: Vec3) -> Vec3 {
    v / MM_PER_M
}

/// Required extensions the loader can serve: they only change materials, textures or lights,
/// which the fit and export pass through untouched. Everything else (Draco, meshopt, mesh
/// quantization...) is refused with [`RigError::UnsupportedExtension`].
pub fn extension_servable(name: &str) -> bool {
    name.starts_with("KHR_materials_")
        || matches!(
            name,
            "KHR_texture_transform"
                | "KHR_lights_punctual"
                | "KHR_texture_basisu"
                | "EXT_texture_webp"
                | "MSFT_texture_dds"
        )
}

/// A node's local transform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Trs {
    pub translation: Vec3,
    pub rotation: Quat,
    pub scale: Vec3,
}

impl Trs {
    pub fn matrix(&self) -> Mat4 {
        Mat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

/// One node of the hierarchy.
#[derive(Debug, Clone, Serialize)]
pub struct Node {
    pub name: Option<String>,
    pub parent: Option<usize>,
    pub children: Vec<usize>,
    /// Rest pose (the node's TRS in the file).
    pub rest: Trs,
    pub mesh: Option<usize>,
    pub skin: Option<usize>,
}

/// A skin: joints and inverse bind matrices.
#[derive(Debug, Clone, Serialize)]
pub struct Skin {
    pub name: Option<String>,
    pub joints: Vec<usize>,
    pub inverse_bind: Vec<Mat4>,
    pub skeleton: Option<usize>,
}

/// One primitive's vertex data, for drawing.
#[derive(Debug, Clone, Default)]
pub struct Primitive {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub indices: Vec<u32>,
    pub joints: Vec<[u16; 4]>,
    pub weights: Vec<[f32; 4]>,
    pub material: Option<usize>,
}

#[derive(Debug, Clone)]
pub struct Mesh {
    pub name: Option<String>,
    pub primitives: Vec<Primitive>,
}

/// What a channel animates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChannelPath {
    Translation,
    Rotation,
    Scale,
    Weights,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Interpolation {
    Linear,
    Step,
    CubicSpline,
}

/// One animation channel with its sampled keys.
#[derive(Debug, Clone)]
pub struct Channel {
    pub node: usize,
    pub path: ChannelPath,
    pub interpolation: Interpolation,
    /// Key times in seconds.
    pub times: Vec<f32>,
    /// Key values, flattened (3 a key for translation/scale, 4 for rotation `[x, y, z, w]`;
    /// ×3 for CUBICSPLINE tangents).
    pub values: Vec<f32>,
}

impl Channel {
    /// Rotation keys (LINEAR/STEP channels).
    pub fn rotations(&self) -> Vec<Quat> {
        self.values.chunks_exact(4).map(|c| Quat::from_xyzw(c[0], c[1], c[2], c[3])).collect()
    }
}

#[derive(Debug, Clone)]
pub struct Animation {
    pub name: Option<String>,
    pub channels: Vec<Channel>,
}

impl Animation {
    /// Last key time over all channels (s).
    pub fn duration_s(&self) -> f32 {
        self.channels.iter().filter_map(|c| c.times.last().copied()).fold(0.0, f32::max)
    }
}

/// One problem with the node hierarchy (see the module docs).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphProblem {
    #[error("{node} is a child of {}", parents.join(" and "))]
    SeveralParents { node: String, parents: Vec<String> },
    #[error("the nodes {} form a cycle (each the parent of the next) that no scene reaches", nodes.join(" → "))]
    Cycle { nodes: Vec<String> },
}

/// One animation channel the loader cannot read (see the module docs).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChannelProblem {
    #[error(
        "animation {} channel {channel} targets path {path:?}, which glTF does not define (translation, rotation, scale, weights; pointer with KHR_animation_pointer)",
        animation_label(*animation, name)
    )]
    UnknownPath { animation: usize, name: Option<String>, channel: usize, path: String },
    #[error("animation {} channel {channel} targets node {node}, but the file has {nodes} nodes", animation_label(*animation, name))]
    NoSuchNode { animation: usize, name: Option<String>, channel: usize, node: u64, nodes: usize },
}

fn animation_label(i: usize, name: &Option<String>) -> String {
    match name {
        Some(n) => format!("{n:?} ({i})"),
        None => format!("{i}"),
    }
}

/// A channel the fit does not read: a `KHR_animation_pointer` channel (`path: "pointer"`),
/// which animates a property through a JSON pointer rather than a node's TRS.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkippedChannel {
    /// Index of the animation in the file, and its name.
    pub animation: usize,
    pub name: Option<String>,
    /// Index of the channel in the animation's `channels`.
    pub channel: usize,
    /// The target's `path`.
    pub path: String,
}

/// Every primitive's `POSITION` names an accessor of the file: gltf-json's validation reads it
/// without checking the index (and panics), so this runs before it.
fn check_position_indices(root: &gltf::json::Root) -> Result<(), String> {
    use gltf::json::validation::Checked;
    let n = root.accessors.len();
    for (mi, m) in root.meshes.iter().enumerate() {
        for (pi, p) in m.primitives.iter().enumerate() {
            if let Some(i) = p.attributes.get(&Checked::Valid(gltf::json::mesh::Semantic::Positions))
                && i.value() >= n
            {
                return Err(format!(
                    "mesh {mi} primitive {pi} has POSITION accessor {}, but the file has {n} accessors",
                    i.value()
                ));
            }
        }
    }
    Ok(())
}

/// Names, parents and children of every node (what naming needs).
type GraphParts = (Vec<Option<String>>, Vec<Option<usize>>, Vec<Vec<usize>>);

/// A loaded character.
#[derive(Debug, Clone)]
pub struct Character {
    pub source: PathBuf,
    pub nodes: Vec<Node>,
    /// Root nodes of the default scene (or all parentless nodes).
    pub roots: Vec<usize>,
    pub skins: Vec<Skin>,
    pub meshes: Vec<Mesh>,
    pub animations: Vec<Animation>,
    /// Hands found (by naming convention or a mapping file), left first.
    pub hands: Vec<HandBones>,
    /// Animation channels not read (not in [`Character::animations`]); the export keeps them.
    pub skipped_channels: Vec<SkippedChannel>,
}

/// The detected mapping, by names, for reports (`--json`).
#[derive(Debug, Clone, Serialize)]
pub struct HandReport {
    pub side: Side,
    pub convention: &'static str,
    pub hand: String,
    /// Skins whose joints include the hand's finger bones.
    pub skins: Vec<String>,
    pub fingers: Vec<FingerReport>,
}

#[derive(Debug, Clone, Serialize)]
pub struct FingerReport {
    pub finger: &'static str,
    pub bones: Vec<String>,
    /// Tip bone name, or `null` where the tip is extrapolated.
    pub tip: Option<String>,
}

/// Whether a file's first bytes open a GLB (its magic) or a glTF's JSON object (after a
/// byte-order mark and whitespace).
pub fn looks_like_gltf(head: &[u8]) -> bool {
    let json = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
    head.starts_with(b"glTF") || json.trim_ascii_start().starts_with(b"{")
}

/// A character file's bytes: a regular file within [`crate::io::input::CHARACTER`]'s limit whose
/// first bytes are a GLB's or a glTF's ([`looks_like_gltf`]), checked before the rest is read.
pub fn read_character(path: &Path) -> Result<Vec<u8>, RigError> {
    let mut input = crate::io::Input::open(path, crate::io::input::CHARACTER)?;
    if !looks_like_gltf(&input.head(256)?) {
        return Err(RigError::Gltf {
            message: "not a glTF or GLB file (it opens with neither the GLB magic nor a JSON object)".into(),
            path: path.to_path_buf(),
        });
    }
    Ok(input.read_all()?)
}

impl Character {
    /// Loads a `.gltf` or `.glb` (sniffed by content) and detects the hands.
    pub fn load(path: &Path) -> Result<Character, RigError> {
        let bytes = read_character(path)?;
        let base = path.parent().unwrap_or(Path::new("."));
        Character::from_slice(&bytes, base, path)
    }

    /// Loads a character whose hands a mapping file gives, when one is given: the file replaces
    /// the detection entirely, so the detection's verdict (a finger with a gap, no bones found)
    /// must not stop a rig that the file maps. Without a mapping, [`Character::load`].
    pub fn load_mapped(path: &Path, mapping: Option<&Path>) -> Result<Character, RigError> {
        let Some(mp) = mapping else { return Character::load(path) };
        let m = naming::read_mapping(mp)?;
        let bytes = read_character(path)?;
        let base = path.parent().unwrap_or(Path::new("."));
        let mut c = Character::without_hands(&bytes, base, path)?;
        c.apply_mapping(&m, mp)?;
        Ok(c)
    }

    /// Loads from bytes; `base` resolves relative buffer URIs; `source` is named in errors.
    pub fn from_slice(bytes: &[u8], base: &Path, source: &Path) -> Result<Character, RigError> {
        let mut c = Character::without_hands(bytes, base, source)?;
        c.hands = c.detect_hands()?;
        Ok(c)
    }

    /// Everything but the hands.
    fn without_hands(bytes: &[u8], base: &Path, source: &Path) -> Result<Character, RigError> {
        let gerr = |message: String| RigError::Gltf { message, path: source.to_path_buf() };
        let (json_bytes, blob) = if bytes.starts_with(b"glTF") {
            let glb = gltf::binary::Glb::from_slice(bytes).map_err(|e| gerr(e.to_string()))?;
            (glb.json.into_owned(), glb.bin.map(|b| b.into_owned()))
        } else {
            (bytes.to_vec(), None)
        };
        let (mut root, skipped_channels) = parse_root(&json_bytes, source)?;
        let unsupported: Vec<String> =
            root.extensions_required.iter().filter(|e| !extension_servable(e)).cloned().collect();
        if !unsupported.is_empty() {
            return Err(RigError::UnsupportedExtension { names: unsupported, path: source.to_path_buf() });
        }
        // Servable required extensions are checked above; the crate would refuse them.
        root.extensions_required.clear();
        check_position_indices(&root).map_err(gerr)?;
        let doc = gltf::Document::from_json(root).map_err(|e| gerr(format!("invalid glTF: {e}")))?;
        let buffers = super::buffers::read_checked(&doc, base, blob, source)?;
        let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d.0[..]);

        let n = doc.nodes().len();
        let mut nodes: Vec<Node> = Vec::with_capacity(n);
        for node in doc.nodes() {
            let (t, r, s) = node.transform().decomposed();
            let rot = Quat::from_array(r);
            let rest = Trs {
                translation: Vec3::from_array(t),
                rotation: if rot.length_squared() > 0.0 { rot.normalize() } else { Quat::IDENTITY },
                scale: Vec3::from_array(s),
            };
            if !(rest.translation.is_finite() && rest.rotation.is_finite() && rest.scale.is_finite()) {
                return Err(gerr(format!("node {} has a non-finite transform", node.index())));
            }
            nodes.push(Node {
                name: node.name().map(str::to_string),
                parent: None,
                children: node.children().map(|c| c.index()).collect(),
                rest,
                mesh: node.mesh().map(|m| m.index()),
                skin: node.skin().map(|s| s.index()),
            });
        }
        let problems = link_parents(&mut nodes);
        if !problems.is_empty() {
            return Err(RigError::NodeGraph { problems, path: source.to_path_buf() });
        }
        let roots = match doc.default_scene().or_else(|| doc.scenes().next()) {
            Some(s) => s.nodes().map(|n| n.index()).collect(),
            None => (0..n).filter(|&i| nodes[i].parent.is_none()).collect(),
        };

        let mut skins = Vec::new();
        for skin in doc.skins() {
            let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
            let inverse_bind = match skin.reader(get).read_inverse_bind_matrices() {
                Some(it) => it.map(|m| Mat4::from_cols_array_2d(&m)).collect(),
                None => vec![Mat4::IDENTITY; joints.len()],
            };
            skins.push(Skin {
                name: skin.name().map(str::to_string),
                joints,
                inverse_bind,
                skeleton: skin.skeleton().map(|s| s.index()),
            });
        }

        let mut meshes = Vec::new();
        for mesh in doc.meshes() {
            let mut prims = Vec::new();
            for p in mesh.primitives() {
                let r = p.reader(get);
                prims.push(Primitive {
                    positions: r.read_positions().map(|i| i.collect()).unwrap_or_default(),
                    normals: r.read_normals().map(|i| i.collect()).unwrap_or_default(),
                    indices: r.read_indices().map(|i| i.into_u32().collect()).unwrap_or_default(),
                    joints: r.read_joints(0).map(|i| i.into_u16().collect()).unwrap_or_default(),
                    weights: r.read_weights(0).map(|i| i.into_f32().collect()).unwrap_or_default(),
                    material: p.material().index(),
                });
            }
            meshes.push(Mesh { name: mesh.name().map(str::to_string), primitives: prims });
        }

        let mut animations = Vec::new();
        for anim in doc.animations() {
            let mut channels = Vec::new();
            for ch in anim.channels() {
                let r = ch.reader(get);
                let times: Vec<f32> = r.read_inputs().map(|i| i.collect()).unwrap_or_default();
                use gltf::animation::util::ReadOutputs;
                let (path, values): (ChannelPath, Vec<f32>) = match r.read_outputs() {
                    Some(ReadOutputs::Translations(t)) => (ChannelPath::Translation, t.flatten().collect()),
                    Some(ReadOutputs::Rotations(q)) => {
                        (ChannelPath::Rotation, q.into_f32().flatten().collect())
                    }
                    Some(ReadOutputs::Scales(s)) => (ChannelPath::Scale, s.flatten().collect()),
                    Some(ReadOutputs::MorphTargetWeights(w)) => {
                        (ChannelPath::Weights, w.into_f32().collect())
                    }
                    None => {
                        return Err(gerr(format!(
                            "animation {} has a channel without output data",
                            anim.index()
                        )));
                    }
                };
                let interpolation = match ch.sampler().interpolation() {
                    gltf::animation::Interpolation::Linear => Interpolation::Linear,
                    gltf::animation::Interpolation::Step => Interpolation::Step,
                    gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
                };
                channels.push(Channel {
                    node: ch.target().node().index(),
                    path,
                    interpolation,
                    times,
                    values,
                });
            }
            animations.push(Animation { name: anim.name().map(str::to_string), channels });
        }

        Ok(Character {
            source: source.to_path_buf(),
            nodes,
            roots,
            skins,
            meshes,
            animations,
            hands: Vec::new(),
            skipped_channels,
        })
    }

    fn graph_parts(&self) -> GraphParts {
        (
            self.nodes.iter().map(|n| n.name.clone()).collect(),
            self.nodes.iter().map(|n| n.parent).collect(),
            self.nodes.iter().map(|n| n.children.clone()).collect(),
        )
    }

    fn detect_hands(&self) -> Result<Vec<HandBones>, RigError> {
        let (names, parent, children) = self.graph_parts();
        let g = Graph { names: &names, parent: &parent, children: &children };
        match naming::detect_hands(&g) {
            Ok(h) => Ok(h),
            Err(NamingError::DuplicateName { name, count }) if self.skins.len() > 1 => {
                let skins = self
                    .skins
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| {
                        s.joints.iter().any(|&j| self.nodes[j].name.as_deref() == Some(name.as_str()))
                    })
                    .map(|(i, s)| self.skin_label(i, s))
                    .collect();
                let _ = count;
                Err(RigError::AmbiguousSkins { bone: name, skins, path: self.source.clone() })
            }
            Err(source) => Err(RigError::Naming { source, path: self.source.clone() }),
        }
    }

    fn skin_label(&self, i: usize, s: &Skin) -> String {
        match &s.name {
            Some(n) => format!("skin {i} {n:?}"),
            None => format!("skin {i}"),
        }
    }

    /// Replaces the detected hands with those of a mapping file.
    pub fn apply_mapping(&mut self, m: &MappingFile, mapping_path: &Path) -> Result<(), RigError> {
        let (names, parent, children) = self.graph_parts();
        let g = Graph { names: &names, parent: &parent, children: &children };
        self.hands =
            m.resolve(&g).map_err(|source| RigError::Naming { source, path: mapping_path.to_path_buf() })?;
        Ok(())
    }

    pub fn hand(&self, side: Side) -> Option<&HandBones> {
        self.hands.iter().find(|h| h.side == side)
    }

    /// A node's name, or `node N`.
    pub fn node_name(&self, i: usize) -> String {
        self.nodes[i].name.clone().unwrap_or_else(|| format!("node {i}"))
    }

    pub fn animation_index(&self, name: &str) -> Option<usize> {
        self.animations.iter().position(|a| a.name.as_deref() == Some(name))
    }

    /// Global (world) rest transforms of every node, in the file's units.
    pub fn world_rest(&self) -> Vec<Mat4> {
        let mut w = vec![Mat4::IDENTITY; self.nodes.len()];
        let mut stack: Vec<(usize, Mat4)> = (0..self.nodes.len())
            .filter(|&i| self.nodes[i].parent.is_none())
            .map(|i| (i, Mat4::IDENTITY))
            .collect();
        while let Some((i, parent)) = stack.pop() {
            w[i] = parent * self.nodes[i].rest.matrix();
            for &c in &self.nodes[i].children {
                stack.push((c, w[i]));
            }
        }
        w
    }

    /// Transform of `node` in the frame of its ancestor `anc` at rest (`anc` excluded).
    pub fn rest_relative(&self, anc: usize, node: usize) -> Mat4 {
        let mut m = Mat4::IDENTITY;
        let mut b = node;
        while b != anc {
            m = self.nodes[b].rest.matrix() * m;
            match self.nodes[b].parent {
                Some(p) => b = p,
                None => break,
            }
        }
        m
    }

    /// The mapping as names, for reports.
    pub fn hand_reports(&self) -> Vec<HandReport> {
        self.hands
            .iter()
            .map(|h| {
                let bones = h.chain_bones();
                HandReport {
                    side: h.side,
                    convention: h.convention.label(),
                    hand: self.node_name(h.hand),
                    skins: self
                        .skins
                        .iter()
                        .enumerate()
                        .filter(|(_, s)| bones.iter().all(|b| s.joints.contains(b)))
                        .map(|(i, s)| self.skin_label(i, s))
                        .collect(),
                    fingers: h
                        .fingers
                        .iter()
                        .map(|f| FingerReport {
                            finger: finger_key(f.finger),
                            bones: f.bones.iter().map(|&b| self.node_name(b)).collect(),
                            tip: f.tip.map(|t| self.node_name(t)),
                        })
                        .collect(),
                }
            })
            .collect()
    }
}

/// A node's name and index for messages: `"name" (node 3)` or `node 3`.
fn node_label(nodes: &[Node], i: usize) -> String {
    match &nodes[i].name {
        Some(n) => format!("{n:?} (node {i})"),
        None => format!("node {i}"),
    }
}

/// Sets every node's parent from the children lists and checks that the nodes form a forest:
/// each node has at most one parent (the first is kept, the others reported) and following
/// parents always ends at a root (a cycle, a node its own child included, is reported once,
/// starting at its lowest index).
fn link_parents(nodes: &mut [Node]) -> Vec<GraphProblem> {
    let n = nodes.len();
    let mut parents: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, node) in nodes.iter().enumerate() {
        for &c in &node.children {
            parents[c].push(i);
        }
    }
    let mut problems = Vec::new();
    for (c, ps) in parents.iter().enumerate() {
        nodes[c].parent = ps.first().copied();
        if ps.len() > 1 {
            problems.push(GraphProblem::SeveralParents {
                node: node_label(nodes, c),
                parents: ps.iter().map(|&p| node_label(nodes, p)).collect(),
            });
        }
    }
    // 0 = not seen, 1 = on the walk from the current start, 2 = known to end at a root
    let mut state = vec![0u8; n];
    for start in 0..n {
        let mut walk = Vec::new();
        let mut b = Some(start);
        while let Some(i) = b {
            match state[i] {
                2 => break,
                1 => {
                    // the walk came back to `i`: the cycle is the walk from `i` on (child to
                    // parent); reported parent to child from its lowest index
                    let at = walk.iter().position(|&w| w == i).expect("on the walk");
                    let mut cycle: Vec<usize> = walk[at..].iter().rev().copied().collect();
                    let low = (0..cycle.len()).min_by_key(|&k| cycle[k]).expect("not empty");
                    cycle.rotate_left(low);
                    cycle.push(cycle[0]);
                    problems.push(GraphProblem::Cycle {
                        nodes: cycle.iter().map(|&k| node_label(nodes, k)).collect(),
                    });
                    break;
                }
                _ => {
                    state[i] = 1;
                    walk.push(i);
                    b = nodes[i].parent;
                }
            }
        }
        for w in walk {
            state[w] = 2;
        }
    }
    problems
}

/// The gltf crate's document of a glTF's JSON, the channels it cannot hold taken out first
/// ([`strip_unreadable_channels`]) and returned; `source` is named in errors.
pub(crate) fn parse_root(
    json_bytes: &[u8],
    source: &Path,
) -> Result<(gltf::json::Root, Vec<SkippedChannel>), RigError> {
    let gerr = |e: serde_json::Error| RigError::Gltf { message: e.to_string(), path: source.to_path_buf() };
    let mut doc: serde_json::Value = serde_json::from_slice(json_bytes).map_err(gerr)?;
    let skipped = strip_unreadable_channels(&mut doc)
        .map_err(|problems| RigError::Channels { problems, path: source.to_path_buf() })?;
    // the crate reads the bytes as written unless channels were taken out
    let root = if skipped.is_empty() {
        serde_json::from_slice(json_bytes).map_err(gerr)?
    } else {
        serde_json::from_slice(&serde_json::to_vec(&doc).map_err(gerr)?).map_err(gerr)?
    };
    Ok((root, skipped))
}

/// Takes the channels the fit does not read out of the raw JSON `doc` (a
/// `KHR_animation_pointer` channel, path `pointer`) and returns them; a channel the gltf crate
/// would panic on (an unknown path, a target node out of range) is an error, every one found.
fn strip_unreadable_channels(
    doc: &mut serde_json::Value,
) -> Result<Vec<SkippedChannel>, Vec<ChannelProblem>> {
    const PATHS: [&str; 4] = ["translation", "rotation", "scale", "weights"];
    let n_nodes = doc.get("nodes").and_then(|v| v.as_array()).map_or(0, Vec::len);
    let Some(anims) = doc.get_mut("animations").and_then(|v| v.as_array_mut()) else { return Ok(Vec::new()) };
    let (mut skipped, mut problems) = (Vec::new(), Vec::new());
    for (a, anim) in anims.iter_mut().enumerate() {
        let name = anim.get("name").and_then(|v| v.as_str()).map(str::to_string);
        let Some(channels) = anim.get_mut("channels").and_then(|v| v.as_array_mut()) else { continue };
        let mut keep = Vec::with_capacity(channels.len());
        for (c, ch) in channels.iter().enumerate() {
            let target = ch.get("target");
            // a path that is not a string, or a missing node, the crate reports as an error
            let path = target.and_then(|t| t.get("path")).and_then(|p| p.as_str());
            let node = target.and_then(|t| t.get("node")).and_then(|v| v.as_u64());
            match path {
                Some("pointer") => {
                    skipped.push(SkippedChannel {
                        animation: a,
                        name: name.clone(),
                        channel: c,
                        path: "pointer".into(),
                    });
                    keep.push(false);
                    continue;
                }
                Some(p) if !PATHS.contains(&p) => problems.push(ChannelProblem::UnknownPath {
                    animation: a,
                    name: name.clone(),
                    channel: c,
                    path: p.to_string(),
                }),
                _ => {}
            }
            if let Some(node) = node.filter(|&i| i >= n_nodes as u64) {
                problems.push(ChannelProblem::NoSuchNode {
                    animation: a,
                    name: name.clone(),
                    channel: c,
                    node,
                    nodes: n_nodes,
                });
            }
            keep.push(true);
        }
        let mut k = keep.into_iter();
        channels.retain(|_| k.next().unwrap_or(true));
    }
    if problems.is_empty() { Ok(skipped) } else { Err(problems) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_conversion_is_one_factor() {
        let v = Vec3::new(0.1, -0.2, 1.5);
        assert!((m_to_mm(v) - Vec3::new(100.0, -200.0, 1500.0)).length() < 1e-4);
        assert!((mm_to_m(m_to_mm(v)) - v).length() < 1e-6);
    }

    fn bare(children: &[&[usize]]) -> Vec<Node> {
        let rest = Trs { translation: Vec3::ZERO, rotation: Quat::IDENTITY, scale: Vec3::ONE };
        (0..children.len())
            .map(|i| Node {
                name: (i != 2).then(|| format!("n{i}")),
                parent: None,
                children: children[i].to_vec(),
                rest,
                mesh: None,
                skin: None,
            })
            .collect()
    }

    #[test]
    fn node_graphs_must_be_forests() {
        // 0 → 1 → 2; 3 → 4 → 5 → 3 detached; 6 its own child
        let mut nodes = bare(&[&[1], &[2], &[], &[4], &[5], &[3], &[6]]);
        let p = link_parents(&mut nodes);
        assert_eq!(
            p,
            vec![
                GraphProblem::Cycle {
                    nodes: ["\"n3\" (node 3)", "\"n4\" (node 4)", "\"n5\" (node 5)", "\"n3\" (node 3)"]
                        .map(String::from)
                        .to_vec()
                },
                GraphProblem::Cycle { nodes: vec!["\"n6\" (node 6)".into(), "\"n6\" (node 6)".into()] },
            ]
        );
        assert_eq!(nodes[2].parent, Some(1));
        // several parents are named, the unnamed node by its index
        let mut nodes = bare(&[&[2], &[2], &[]]);
        let p = link_parents(&mut nodes);
        assert_eq!(
            p,
            vec![GraphProblem::SeveralParents {
                node: "node 2".into(),
                parents: vec!["\"n0\" (node 0)".into(), "\"n1\" (node 1)".into()]
            }]
        );
        assert!(link_parents(&mut bare(&[&[1, 2], &[], &[3], &[]])).is_empty());
    }

    #[test]
    fn unreadable_channels_are_skipped_or_named() {
        let mut doc = serde_json::json!({"nodes": [{}, {}], "animations": [
            {"name": "a", "channels": [
                {"sampler": 0, "target": {"node": 0, "path": "rotation"}},
                {"sampler": 0, "target": {"path": "pointer"}},
                {"sampler": 0, "target": {"node": 1, "path": "scale"}}]},
            {"channels": [{"sampler": 0, "target": {"node": 1, "path": "weights"}}]}]});
        let skipped = strip_unreadable_channels(&mut doc).unwrap();
        assert_eq!(
            skipped,
            vec![SkippedChannel { animation: 0, name: Some("a".into()), channel: 1, path: "pointer".into() }]
        );
        assert_eq!(doc["animations"][0]["channels"].as_array().unwrap().len(), 2);
        assert_eq!(doc["animations"][0]["channels"][1]["target"]["path"], "scale");
        let mut bad = serde_json::json!({"nodes": [{}], "animations": [{"channels": [
            {"sampler": 0, "target": {"node": 0, "path": "Rotation"}},
            {"sampler": 0, "target": {"node": 7, "path": "rotation"}}]}]});
        let p = strip_unreadable_channels(&mut bad).unwrap_err();
        assert_eq!(p.len(), 2);
        assert_eq!(
            p[0].to_string().split(',').next().unwrap(),
            "animation 0 channel 0 targets path \"Rotation\""
        );
        assert_eq!(p[1].to_string(), "animation 0 channel 1 targets node 7, but the file has 1 nodes");
    }

    #[test]
    fn geometry_extensions_are_refused() {
        assert!(extension_servable("KHR_materials_unlit"));
        assert!(!extension_servable("KHR_draco_mesh_compression"));
        assert!(!extension_servable("KHR_mesh_quantization"));
    }
}
