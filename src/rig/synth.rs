//! A small procedural character written as GLB: a body stub and two hands whose bones are named
//! after any [`Convention`], with a skin, a skinned triangle per hand and a body animation. Used
//! by the tests (naming conventions, fitting against known rotations, export) and as a fallback
//! character for the demo.
//!
//! Geometry (metres, glTF Y-up, character facing +Z, T-pose): the left arm runs along +X, the
//! right along −X, palms down (−Y), thumbs forward (+Z). Every finger bone has an identity rest
//! rotation and points along the finger, so a finger's flexion axis is −Z on the left hand and
//! +Z on the right (positive flexion = towards the palm).

use glam::{Mat4, Quat, Vec3};
use gltf::json::accessor::Type;
use gltf::json::animation::Property;
use gltf::json::buffer::Target;
use serde_json::json;

use super::glb::{self, Attribute, Bounds, Channel, Document, GlbBuilder, Plain};
use super::naming::{Convention, FINGERS, finger_key};
use crate::layout::{Finger, Side};

/// An extra animation: `(name, rate_hz, tracks of (node name, local rotation per frame))`.
pub type SynthAnimation = (String, f64, Vec<(String, Vec<Quat>)>);

/// What to build.
#[derive(Debug, Clone)]
pub struct SynthOptions {
    pub convention: Convention,
    /// Mixamo prefix (`mixamorig:`, `mixamorig9:`, empty for Ready Player Me).
    pub prefix: String,
    /// Add tip bones (Mixamo `…4`; `_end` leaves for the others).
    pub tips: bool,
    /// Two skeletons with the same bone names, each with its own skin.
    pub two_skeletons: bool,
    /// A second skin over the same skeleton (its joints in reverse order) with its own mesh, as
    /// characters whose body parts are separate skinned meshes have.
    pub split_skin: bool,
    /// Leave the fingers out (hands only).
    pub no_fingers: bool,
    pub extensions_required: Vec<String>,
    /// Extra animations: `(name, rate_hz, tracks of (node name, local rotations per frame))`.
    pub animations: Vec<SynthAnimation>,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            convention: Convention::Mixamo,
            prefix: "mixamorig:".into(),
            tips: true,
            two_skeletons: false,
            split_skin: false,
            no_fingers: false,
            extensions_required: Vec::new(),
            animations: Vec::new(),
        }
    }
}

fn side_words(side: Side) -> (&'static str, &'static str, &'static str) {
    match side {
        Side::Left => ("Left", "left", "L"),
        Side::Right => ("Right", "right", "R"),
    }
}

/// The name of the hand bone under a convention.
pub fn hand_name(o: &SynthOptions, side: Side) -> String {
    let (cap, low, one) = side_words(side);
    match o.convention {
        Convention::Mixamo => format!("{}{cap}Hand", o.prefix),
        Convention::Rigify => format!("DEF-hand.{one}"),
        Convention::Vrm => format!("{low}Hand"),
        Convention::Unreal => format!("hand_{}", one.to_ascii_lowercase()),
        Convention::Substring | Convention::MappingFile => format!("{one}_Wrist_Hand"),
    }
}

/// The name of finger bone `seg` (0..3 chain, 3 = tip) under a convention.
pub fn bone_name(o: &SynthOptions, side: Side, finger: Finger, seg: usize) -> String {
    let (cap, low, one) = side_words(side);
    let key = finger_key(finger);
    let cap_f = {
        let mut c = key.to_string();
        c[..1].make_ascii_uppercase();
        c
    };
    match o.convention {
        Convention::Mixamo => format!("{}{cap}Hand{cap_f}{}", o.prefix, seg + 1),
        Convention::Rigify if seg == 3 => format!(
            "DEF-{}.03.{one}_end",
            if finger == Finger::Thumb { "thumb".into() } else { format!("f_{key}") }
        ),
        Convention::Rigify if finger == Finger::Thumb => format!("DEF-thumb.0{}.{one}", seg + 1),
        Convention::Rigify => format!("DEF-f_{key}.0{}.{one}", seg + 1),
        Convention::Vrm => {
            let f = if finger == Finger::Pinky { "Little".to_string() } else { cap_f };
            let segs = if finger == Finger::Thumb {
                ["Metacarpal", "Proximal", "Distal"]
            } else {
                ["Proximal", "Intermediate", "Distal"]
            };
            if seg == 3 { format!("{low}{f}Distal_end") } else { format!("{low}{f}{}", segs[seg]) }
        }
        Convention::Unreal if seg == 3 => format!("{key}_03_{}_end", one.to_ascii_lowercase()),
        Convention::Unreal => format!("{key}_0{}_{}", seg + 1, one.to_ascii_lowercase()),
        Convention::Substring | Convention::MappingFile if seg == 3 => format!("{one}_{cap_f}Finger_Tip"),
        Convention::Substring | Convention::MappingFile => format!("{one}_{cap_f}Finger_0{}", seg + 1),
    }
}

/// Rest geometry of a left hand in its own frame (metres): per finger the MCP / CMC head, the
/// unit direction and the three segment lengths (the tip is at the end of the third).
pub fn left_finger_geometry(f: Finger) -> (Vec3, Vec3, [f32; 3]) {
    match f {
        Finger::Thumb => {
            (Vec3::new(0.025, -0.01, 0.025), Vec3::new(1.0, 0.0, 1.0).normalize(), [0.045, 0.035, 0.028])
        }
        Finger::Index => (Vec3::new(0.095, 0.0, 0.03), Vec3::X, [0.045, 0.027, 0.022]),
        Finger::Middle => (Vec3::new(0.1, 0.0, 0.01), Vec3::X, [0.05, 0.031, 0.024]),
        Finger::Ring => (Vec3::new(0.095, 0.0, -0.01), Vec3::X, [0.046, 0.029, 0.023]),
        Finger::Pinky => (Vec3::new(0.085, 0.0, -0.03), Vec3::X, [0.036, 0.022, 0.02]),
    }
}

/// The skeleton as it is built: per node its name, rest translation (parent frame), rest
/// transform in the world and parent.
struct Builder {
    names: Vec<String>,
    translation: Vec<Vec3>,
    rest: Vec<Mat4>,
    parent: Vec<Option<usize>>,
}

impl Builder {
    fn add(&mut self, parent: Option<usize>, name: String, t: Vec3) -> usize {
        let i = self.names.len();
        self.names.push(name);
        self.translation.push(t);
        let local = Mat4::from_translation(t);
        self.rest.push(match parent {
            Some(p) => self.rest[p] * local,
            None => local,
        });
        self.parent.push(parent);
        i
    }

    /// The nodes, children in the order they were added.
    fn nodes(&self) -> Vec<glb::Node> {
        (0..self.names.len())
            .map(|i| glb::Node {
                name: self.names[i].clone(),
                translation: Some(self.translation[i].to_array()),
                children: (0..self.names.len()).filter(|&c| self.parent[c] == Some(i)).collect(),
                ..Default::default()
            })
            .collect()
    }
}

fn skeleton(b: &mut Builder, o: &SynthOptions, root: usize, x_offset: f32) -> (Vec<usize>, Vec<usize>) {
    let hips = b.add(
        Some(root),
        if o.convention == Convention::Mixamo { format!("{}Hips", o.prefix) } else { "Hips".into() },
        Vec3::new(x_offset, 1.0, 0.0),
    );
    let mut joints = vec![hips];
    let mut hands = Vec::new();
    for side in [Side::Left, Side::Right] {
        let sx = if side == Side::Left { 1.0 } else { -1.0 };
        let arm_name = match (o.convention, side) {
            (Convention::Unreal, Side::Left) => "upperarm_l".to_string(),
            (Convention::Unreal, Side::Right) => "upperarm_r".to_string(),
            (Convention::Vrm, _) => format!("{}UpperArm", side_words(side).1),
            _ => format!(
                "{}{}Arm",
                if o.convention == Convention::Mixamo { o.prefix.as_str() } else { "" },
                side_words(side).0
            ),
        };
        let arm = b.add(Some(hips), arm_name, Vec3::new(0.2 * sx, 0.45, 0.0));
        let hand = b.add(Some(arm), hand_name(o, side), Vec3::new(0.5 * sx, 0.0, 0.0));
        joints.extend([arm, hand]);
        hands.push(hand);
        if o.no_fingers {
            continue;
        }
        for f in FINGERS {
            let (head, dir, len) = left_finger_geometry(f);
            let head = Vec3::new(head.x * sx, head.y, head.z);
            let dir = Vec3::new(dir.x * sx, dir.y, dir.z);
            let mut parent = hand;
            let mut at = head;
            if o.convention == Convention::Rigify && f != Finger::Thumb {
                // Rigify's palm bones sit between the hand and the fingers.
                let palm = b.add(
                    Some(hand),
                    format!("DEF-palm.0{}.{}", f as usize, side_words(side).2),
                    Vec3::new(0.01 * sx, 0.0, head.z),
                );
                joints.push(palm);
                parent = palm;
                at = head - Vec3::new(0.01 * sx, 0.0, head.z);
            }
            for seg in 0..4 {
                if seg == 3 && !o.tips {
                    break;
                }
                let n = b.add(Some(parent), bone_name(o, side, f, seg), at);
                joints.push(n);
                parent = n;
                at = dir * len[seg.min(2)];
            }
        }
    }
    (joints, hands)
}

/// Builds the GLB bytes.
pub fn synth_glb(o: &SynthOptions) -> Vec<u8> {
    let mut b = Builder { names: Vec::new(), translation: Vec::new(), rest: Vec::new(), parent: Vec::new() };
    let root = b.add(None, "Armature".into(), Vec3::ZERO);
    let mut skeletons = vec![skeleton(&mut b, o, root, 0.0)];
    if o.two_skeletons {
        skeletons.push(skeleton(&mut b, o, root, 2.0));
    }
    let mut g = GlbBuilder::<Plain>::new("handover rig::synth");
    for node in b.nodes() {
        g.doc.node(node);
    }

    let mut skin_list = skeletons.clone();
    if o.split_skin {
        let (joints, hands) = skeletons[0].clone();
        skin_list.push((joints.into_iter().rev().collect(), hands));
    }
    let mut scene_nodes = vec![root];
    for (si, (joints, hands)) in skin_list.iter().enumerate() {
        let ibm: Vec<[f32; 16]> = joints.iter().map(|&j| b.rest[j].inverse().to_cols_array()).collect();
        let ibm_acc = g.accessor(&ibm, Type::Mat4, None, Bounds::None);
        let skin = g.doc.skin(glb::Skin {
            name: format!("skin{si}"),
            joints: joints.clone(),
            inverse_bind_matrices: ibm_acc,
            skeleton: joints[0],
        });
        // One skinned triangle at each hand.
        let mut pos: Vec<[f32; 3]> = Vec::new();
        let mut jts: Vec<[u8; 4]> = Vec::new();
        for &h in hands.iter() {
            let c = b.rest[h].w_axis.truncate();
            for d in [Vec3::ZERO, Vec3::new(0.05, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.05)] {
                pos.push((c + d).to_array());
                let ji = joints.iter().position(|&j| j == h).expect("hand is a joint") as u8;
                jts.push([ji, 0, 0, 0]);
            }
        }
        let array = Some(Target::ArrayBuffer);
        let pa = g.accessor(&pos, Type::Vec3, array, Bounds::OfData);
        let ja = g.accessor(&jts, Type::Vec4, array, Bounds::None);
        let w = vec![[1.0f32, 0.0, 0.0, 0.0]; pos.len()];
        let wa = g.accessor(&w, Type::Vec4, array, Bounds::None);
        let mesh = g.doc.mesh(glb::Mesh {
            name: format!("hands{si}"),
            attributes: vec![(Attribute::Position, pa), (Attribute::Joints0, ja), (Attribute::Weights0, wa)],
            indices: None,
            material: Some(0),
        });
        scene_nodes.push(g.doc.node(glb::Node {
            name: format!("body{si}"),
            mesh: Some(mesh),
            skin: Some(skin),
            ..Default::default()
        }));
    }
    g.doc.materials.push(json!({
        "name": "skin",
        "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.5, 1.0]},
        "extras": {"kept": true},
    }));

    // Body animation: the left hand waves, the hips move.
    let keys = 31;
    let times: Vec<[f32; 1]> = (0..keys).map(|i| [i as f32 / 30.0]).collect();
    let ta = g.accessor(&times, Type::Scalar, None, Bounds::OfData);
    let (lhand, hips) = (skeletons[0].1[0], skeletons[0].0[0]);
    let rots: Vec<[f32; 4]> =
        times.iter().map(|t| Quat::from_rotation_x((t[0] * 6.0).sin() * 0.5).to_array()).collect();
    let ra = g.accessor(&rots, Type::Vec4, None, Bounds::None);
    let trans: Vec<[f32; 3]> =
        times.iter().map(|t| [0.0, 1.0 + 0.05 * (t[0] * 6.0).sin(), t[0] * 0.5]).collect();
    let tra = g.accessor(&trans, Type::Vec3, None, Bounds::None);
    g.doc.animation(glb::Animation {
        name: "wave".into(),
        channels: vec![
            Channel { node: lhand, path: Property::Rotation, input: ta, output: ra },
            Channel { node: hips, path: Property::Translation, input: ta, output: tra },
        ],
    });
    for (name, rate, tracks) in &o.animations {
        let n = tracks.first().map_or(0, |t| t.1.len());
        let times: Vec<[f32; 1]> = (0..n).map(|i| [(i as f64 / rate) as f32]).collect();
        let span = Bounds::Given(vec![times[0][0] as f64], vec![times[n - 1][0] as f64]);
        let ta = g.accessor(&times, Type::Scalar, None, span);
        let mut channels = Vec::new();
        for (node, q) in tracks {
            let Some(ni) = b.names.iter().position(|x| x == node) else { continue };
            let v: Vec<[f32; 4]> = q.iter().map(|q| q.to_array()).collect();
            let oa = g.accessor(&v, Type::Vec4, None, Bounds::None);
            channels.push(Channel { node: ni, path: Property::Rotation, input: ta, output: oa });
        }
        g.doc.animation(glb::Animation { name: name.clone(), channels });
    }
    g.doc.scene("Scene", scene_nodes);
    if !o.extensions_required.is_empty() {
        g.doc.require_extensions(&o.extensions_required);
    }
    g.finish()
}
