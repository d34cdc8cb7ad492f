//! A small procedural character written as GLB: a body stub and two hands whose bones are named
//! after any [`Convention`], with a skin, a skinned triangle per hand and a body animation. Used
//! by the tests (naming conventions, fitting against known rotations, export) and as a fallback
//! character for the demo.
//!
//! Geometry (metres, glTF Y-up, character facing +Z, T-pose): the left arm runs along +X, the
//! right along −X, palms down (−Y), thumbs forward (+Z). Every finger bone has an identity rest
//! rotation and points along the finger, so a finger's flexion axis is −Z on the left hand and
//! +Z on the right (positive flexion = towards the palm).

use std::borrow::Cow;

use glam::{Mat4, Quat, Vec3};
use serde_json::{Value, json};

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

struct Builder {
    nodes: Vec<Value>,
    names: Vec<String>,
    rest: Vec<Mat4>,
    parent: Vec<Option<usize>>,
}

impl Builder {
    fn add(&mut self, parent: Option<usize>, name: String, t: Vec3) -> usize {
        let i = self.nodes.len();
        self.nodes.push(json!({"name": name, "translation": t.to_array()}));
        self.names.push(name);
        let local = Mat4::from_translation(t);
        self.rest.push(match parent {
            Some(p) => self.rest[p] * local,
            None => local,
        });
        self.parent.push(parent);
        if let Some(p) = parent {
            let c =
                self.nodes[p].as_object_mut().expect("object").entry("children").or_insert_with(|| json!([]));
            c.as_array_mut().expect("array").push(json!(i));
        }
        i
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
    let mut b = Builder { nodes: Vec::new(), names: Vec::new(), rest: Vec::new(), parent: Vec::new() };
    let root = b.add(None, "Armature".into(), Vec3::ZERO);
    let mut skeletons = vec![skeleton(&mut b, o, root, 0.0)];
    if o.two_skeletons {
        skeletons.push(skeleton(&mut b, o, root, 2.0));
    }
    let mut bin: Vec<u8> = Vec::new();
    let mut views: Vec<Value> = Vec::new();
    let mut accessors: Vec<Value> = Vec::new();
    let mut push = |bin: &mut Vec<u8>, bytes: &[u8], acc: Value, target: Option<u32>| -> usize {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        views.push(v);
        bin.extend_from_slice(bytes);
        let mut a = acc;
        a["bufferView"] = json!(views.len() - 1);
        accessors.push(a);
        accessors.len() - 1
    };
    let f32s = |v: &[f32]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };

    let mut skin_list = skeletons.clone();
    if o.split_skin {
        let (joints, hands) = skeletons[0].clone();
        skin_list.push((joints.into_iter().rev().collect(), hands));
    }
    let mut skins = Vec::new();
    let mut meshes = Vec::new();
    for (si, (joints, hands)) in skin_list.iter().enumerate() {
        let ibm: Vec<f32> = joints.iter().flat_map(|&j| b.rest[j].inverse().to_cols_array()).collect();
        let ibm_acc = push(
            &mut bin,
            &f32s(&ibm),
            json!({"componentType": 5126, "count": joints.len(), "type": "MAT4"}),
            None,
        );
        skins.push(json!({"name": format!("skin{si}"), "joints": joints, "inverseBindMatrices": ibm_acc, "skeleton": joints[0]}));
        // One skinned triangle at each hand.
        let mut pos = Vec::new();
        let mut jts: Vec<u8> = Vec::new();
        for &h in hands.iter() {
            let c = b.rest[h].w_axis.truncate();
            for d in [Vec3::ZERO, Vec3::new(0.05, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.05)] {
                pos.extend((c + d).to_array());
                let ji = joints.iter().position(|&j| j == h).expect("hand is a joint") as u8;
                jts.extend([ji, 0, 0, 0]);
            }
        }
        let mn =
            pos.chunks(3).fold([f32::INFINITY; 3], |m, p| [m[0].min(p[0]), m[1].min(p[1]), m[2].min(p[2])]);
        let mx = pos
            .chunks(3)
            .fold([f32::NEG_INFINITY; 3], |m, p| [m[0].max(p[0]), m[1].max(p[1]), m[2].max(p[2])]);
        let n = pos.len() / 3;
        let pa = push(
            &mut bin,
            &f32s(&pos),
            json!({"componentType": 5126, "count": n, "type": "VEC3", "min": mn, "max": mx}),
            Some(34962),
        );
        let ja =
            push(&mut bin, &jts, json!({"componentType": 5121, "count": n, "type": "VEC4"}), Some(34962));
        let w: Vec<f32> = (0..n).flat_map(|_| [1.0, 0.0, 0.0, 0.0]).collect();
        let wa = push(
            &mut bin,
            &f32s(&w),
            json!({"componentType": 5126, "count": n, "type": "VEC4"}),
            Some(34962),
        );
        meshes.push(json!({"name": format!("hands{si}"), "primitives": [{"attributes": {"POSITION": pa, "JOINTS_0": ja, "WEIGHTS_0": wa}, "material": 0}]}));
    }
    let mut nodes = b.nodes.clone();
    let mut scene_nodes = vec![json!(root)];
    for (si, _) in skin_list.iter().enumerate() {
        nodes.push(json!({"name": format!("body{si}"), "mesh": si, "skin": si}));
        scene_nodes.push(json!(nodes.len() - 1));
    }

    // Body animation: the left hand waves, the hips move.
    let mut animations = Vec::new();
    let keys = 31;
    let times: Vec<f32> = (0..keys).map(|i| i as f32 / 30.0).collect();
    let ta = push(
        &mut bin,
        &f32s(&times),
        json!({"componentType": 5126, "count": keys, "type": "SCALAR", "min": [0.0], "max": [1.0]}),
        None,
    );
    let (lhand, hips) = (skeletons[0].1[0], skeletons[0].0[0]);
    let rots: Vec<f32> =
        times.iter().flat_map(|t| Quat::from_rotation_x((t * 6.0).sin() * 0.5).to_array()).collect();
    let ra =
        push(&mut bin, &f32s(&rots), json!({"componentType": 5126, "count": keys, "type": "VEC4"}), None);
    let trans: Vec<f32> = times.iter().flat_map(|t| [0.0, 1.0 + 0.05 * (t * 6.0).sin(), *t * 0.5]).collect();
    let tra =
        push(&mut bin, &f32s(&trans), json!({"componentType": 5126, "count": keys, "type": "VEC3"}), None);
    animations.push(json!({"name": "wave", "samplers": [
        {"input": ta, "output": ra, "interpolation": "LINEAR"}, {"input": ta, "output": tra, "interpolation": "LINEAR"}],
        "channels": [{"sampler": 0, "target": {"node": lhand, "path": "rotation"}}, {"sampler": 1, "target": {"node": hips, "path": "translation"}}]}));
    for (name, rate, tracks) in &o.animations {
        let n = tracks.first().map_or(0, |t| t.1.len());
        let times: Vec<f32> = (0..n).map(|i| (i as f64 / rate) as f32).collect();
        let ta = push(
            &mut bin,
            &f32s(&times),
            json!({"componentType": 5126, "count": n, "type": "SCALAR", "min": [times[0]], "max": [times[n - 1]]}),
            None,
        );
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        for (node, q) in tracks {
            let Some(ni) = b.names.iter().position(|x| x == node) else { continue };
            let v: Vec<f32> = q.iter().flat_map(|q| q.to_array()).collect();
            let oa = push(
                &mut bin,
                &f32s(&v),
                json!({"componentType": 5126, "count": q.len(), "type": "VEC4"}),
                None,
            );
            samplers.push(json!({"input": ta, "output": oa, "interpolation": "LINEAR"}));
            channels.push(json!({"sampler": samplers.len() - 1, "target": {"node": ni, "path": "rotation"}}));
        }
        animations.push(json!({"name": name, "samplers": samplers, "channels": channels}));
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "handover rig::synth"},
        "scene": 0,
        "scenes": [{"name": "Scene", "nodes": scene_nodes}],
        "nodes": nodes,
        "skins": skins,
        "meshes": meshes,
        "materials": [{"name": "skin", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.5, 1.0]}, "extras": {"kept": true}}],
        "animations": animations,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    if !o.extensions_required.is_empty() {
        doc["extensionsUsed"] = json!(o.extensions_required);
        doc["extensionsRequired"] = json!(o.extensions_required);
    }
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: Cow::Owned(serde_json::to_vec(&doc).expect("JSON serialises")),
        bin: Some(Cow::Owned(bin)),
    };
    glb.to_vec().expect("GLB writes to memory")
}
