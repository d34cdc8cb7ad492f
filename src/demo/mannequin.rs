//! The demo's mannequin: a simple skinned full-body character in T-pose (Mixamo bone names,
//! `mixamorig:` prefix) whose hands are the demo hand, one mesh of boxes (one bone a box, rigid
//! weights) and a looping "Idle" animation, written as GLB bytes.

use std::f32::consts::PI;

use glam::{Mat4, Quat, Vec3};
use gltf::json;
use json::accessor::Type;
use json::animation::Property;
use json::buffer::Target;

use super::hand::{FINGER_NAMES, HandSkeleton};
use crate::rig::glb::{self, Attribute, Bounds, Channel, Document, GlbBuilder};

/// Prefix of the mannequin's bone names.
pub const BONE_PREFIX: &str = "mixamorig:";

/// One bone of the mannequin: name (without prefix), parent, rest translation (m) and rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct Bone {
    pub name: String,
    pub parent: Option<usize>,
    pub translation: Vec3,
    pub rotation: Quat,
}

/// A rotation mirrored across the X = 0 plane: turns a left-hand joint rotation of the demo
/// hand into the matching right-hand one (`mirror_x(q) * (-x, y, z) = mirror of q * (x, y, z)`).
pub fn mirror_x(q: Quat) -> Quat {
    Quat::from_xyzw(q.x, -q.y, -q.z, q.w)
}

/// The mannequin's bones in T-pose, facing +Z, Y up, metres. The hands are the demo hand
/// (`LeftHand*` bones have the demo joints' offsets and rest rotations, mm → m; the right hand
/// is its mirror image, see [`mirror_x`]), so demo joint rotations drive the mannequin's
/// fingers directly.
pub fn mannequin_bones(hand: &HandSkeleton) -> Vec<Bone> {
    let mut bones: Vec<Bone> = Vec::new();
    let add = |bones: &mut Vec<Bone>, name: &str, parent: Option<usize>, t: [f32; 3]| {
        bones.push(Bone {
            name: name.into(),
            parent,
            translation: Vec3::from_array(t),
            rotation: Quat::IDENTITY,
        });
        bones.len() - 1
    };
    let hips = add(&mut bones, "Hips", None, [0.0, 0.95, 0.0]);
    let spine = add(&mut bones, "Spine", Some(hips), [0.0, 0.10, 0.0]);
    let spine1 = add(&mut bones, "Spine1", Some(spine), [0.0, 0.12, 0.0]);
    let spine2 = add(&mut bones, "Spine2", Some(spine1), [0.0, 0.12, 0.0]);
    let neck = add(&mut bones, "Neck", Some(spine2), [0.0, 0.14, 0.0]);
    let head = add(&mut bones, "Head", Some(neck), [0.0, 0.09, 0.0]);
    add(&mut bones, "HeadTop_End", Some(head), [0.0, 0.20, 0.0]);
    for (side, s) in [("Left", 1.0f32), ("Right", -1.0)] {
        let sh = add(&mut bones, &format!("{side}Shoulder"), Some(spine2), [0.06 * s, 0.10, 0.0]);
        let arm = add(&mut bones, &format!("{side}Arm"), Some(sh), [0.12 * s, 0.0, 0.0]);
        let fore = add(&mut bones, &format!("{side}ForeArm"), Some(arm), [0.28 * s, 0.0, 0.0]);
        let hand_bone = add(&mut bones, &format!("{side}Hand"), Some(fore), [0.25 * s, 0.0, 0.0]);
        // fingers: the demo hand, mm -> m, mirrored across X for the right hand
        let base = bones.len();
        for (j, joint) in hand.joints.iter().enumerate().skip(1) {
            let parent = match joint.parent {
                Some(0) | None => hand_bone,
                Some(p) => base + p - 1,
            };
            let o = joint.offset_mm / 1000.0;
            let r = joint.rest;
            let (t, q) = if s > 0.0 { (o, r) } else { (Vec3::new(-o.x, o.y, o.z), mirror_x(r)) };
            let name = hand.joints[j].name.replacen("Left", side, 1);
            bones.push(Bone { name, parent: Some(parent), translation: t, rotation: q });
        }
    }
    for (side, s) in [("Left", 1.0f32), ("Right", -1.0)] {
        let up = add(&mut bones, &format!("{side}UpLeg"), Some(hips), [0.09 * s, -0.05, 0.0]);
        let leg = add(&mut bones, &format!("{side}Leg"), Some(up), [0.0, -0.42, 0.0]);
        let foot = add(&mut bones, &format!("{side}Foot"), Some(leg), [0.0, -0.40, 0.0]);
        let toe = add(&mut bones, &format!("{side}ToeBase"), Some(foot), [0.0, -0.06, 0.12]);
        add(&mut bones, &format!("{side}Toe_End"), Some(toe), [0.0, 0.0, 0.06]);
    }
    bones
}

fn world_matrices(bones: &[Bone]) -> Vec<Mat4> {
    let mut out: Vec<Mat4> = Vec::with_capacity(bones.len());
    for b in bones {
        let local = Mat4::from_rotation_translation(b.rotation, b.translation);
        out.push(match b.parent {
            Some(p) => out[p] * local,
            None => local,
        });
    }
    out
}

/// Box segments of the body: (bone, to-bone, half width, half depth).
fn body_boxes(bones: &[Bone]) -> Vec<(usize, Option<usize>, f32, f32)> {
    let idx = |n: &str| bones.iter().position(|b| b.name == n);
    let mut v = Vec::new();
    let mut seg = |from: &str, to: &str, a: f32, b: f32| {
        if let (Some(f), Some(t)) = (idx(from), idx(to)) {
            v.push((f, Some(t), a, b));
        }
    };
    seg("Spine", "Spine1", 0.13, 0.09);
    seg("Spine1", "Spine2", 0.14, 0.09);
    seg("Spine2", "Neck", 0.15, 0.09);
    seg("Neck", "Head", 0.035, 0.035);
    seg("Head", "HeadTop_End", 0.08, 0.09);
    for s in ["Left", "Right"] {
        seg(&format!("{s}Shoulder"), &format!("{s}Arm"), 0.04, 0.04);
        seg(&format!("{s}Arm"), &format!("{s}ForeArm"), 0.045, 0.045);
        seg(&format!("{s}ForeArm"), &format!("{s}Hand"), 0.035, 0.035);
        seg(&format!("{s}Hand"), &format!("{s}HandMiddle1"), 0.045, 0.014);
        for f in FINGER_NAMES {
            for k in 1..=3 {
                let w = if f == "Thumb" { 0.01 } else { 0.008 };
                seg(&format!("{s}Hand{f}{k}"), &format!("{s}Hand{f}{}", k + 1), w, w);
            }
        }
        seg(&format!("{s}UpLeg"), &format!("{s}Leg"), 0.07, 0.07);
        seg(&format!("{s}Leg"), &format!("{s}Foot"), 0.055, 0.055);
        seg(&format!("{s}Foot"), &format!("{s}ToeBase"), 0.045, 0.04);
        seg(&format!("{s}ToeBase"), &format!("{s}Toe_End"), 0.045, 0.02);
    }
    if let Some(h) = idx("Hips") {
        v.push((h, None, 0.15, 0.09)); // pelvis block around the hips
    }
    v
}

struct MeshData {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    joints: Vec<[u16; 4]>,
    weights: Vec<[f32; 4]>,
    indices: Vec<u16>,
}

fn push_box(m: &mut MeshData, bone: u16, from: Vec3, to: Vec3, a: f32, b: f32) {
    let d = (to - from).normalize_or(Vec3::Y);
    let mut u = Vec3::Z - d * Vec3::Z.dot(d);
    if u.length() < 0.3 {
        u = Vec3::X - d * Vec3::X.dot(d);
    }
    let u = u.normalize();
    let v = d.cross(u);
    // corners: along d from `from` to `to`, ±a along u, ±b along v
    let corner = |i: usize, j: f32, k: f32| (if i == 0 { from } else { to }) + u * (a * j) + v * (b * k);
    let faces: [(Vec3, [Vec3; 4]); 6] = [
        (u, [corner(0, 1., -1.), corner(1, 1., -1.), corner(1, 1., 1.), corner(0, 1., 1.)]),
        (-u, [corner(0, -1., 1.), corner(1, -1., 1.), corner(1, -1., -1.), corner(0, -1., -1.)]),
        (v, [corner(0, 1., 1.), corner(1, 1., 1.), corner(1, -1., 1.), corner(0, -1., 1.)]),
        (-v, [corner(0, -1., -1.), corner(1, -1., -1.), corner(1, 1., -1.), corner(0, 1., -1.)]),
        (d, [corner(1, 1., -1.), corner(1, -1., -1.), corner(1, -1., 1.), corner(1, 1., 1.)]),
        (-d, [corner(0, 1., 1.), corner(0, -1., 1.), corner(0, -1., -1.), corner(0, 1., -1.)]),
    ];
    for (n, quad) in faces {
        let base = m.positions.len() as u16;
        // wind counter-clockwise seen from outside
        let ccw = (quad[1] - quad[0]).cross(quad[2] - quad[0]).dot(n) > 0.0;
        for p in quad {
            m.positions.push(p.to_array());
            m.normals.push(n.to_array());
            m.joints.push([bone, 0, 0, 0]);
            m.weights.push([1.0, 0.0, 0.0, 0.0]);
        }
        let tri: [u16; 6] = if ccw { [0, 1, 2, 0, 2, 3] } else { [0, 2, 1, 0, 3, 2] };
        m.indices.extend(tri.iter().map(|i| base + i));
    }
}

/// Length of the mannequin's "Idle" animation.
pub const IDLE_SECONDS: f32 = 4.0;

/// The idle animation: per animated bone, (bone name without prefix, rotation at time t).
fn idle_rotation(name: &str, t: f32) -> Option<Quat> {
    let w = 2.0 * PI / IDLE_SECONDS;
    let deg = |d: f32| d.to_radians();
    let curl = |sign: f32, phase: f32| Quat::from_rotation_z(sign * -deg(12.0 + 6.0 * (w * t + phase).sin()));
    Some(match name {
        "Spine" => Quat::from_rotation_z(deg(2.5 * (w * t).sin())),
        "Spine2" => Quat::from_rotation_y(deg(4.0 * (w * t + 0.5).sin())),
        "Head" => {
            Quat::from_rotation_y(deg(8.0 * (w * t).sin()))
                * Quat::from_rotation_x(deg(3.0 * (2.0 * w * t).sin()))
        }
        "LeftArm" => {
            Quat::from_rotation_y(deg(10.0 * (w * t).sin()))
                * Quat::from_rotation_z(-deg(70.0 + 5.0 * (w * t).cos()))
        }
        "RightArm" => {
            Quat::from_rotation_y(deg(10.0 * (w * t).sin()))
                * Quat::from_rotation_z(deg(70.0 + 5.0 * (w * t).cos()))
        }
        "LeftForeArm" => Quat::from_rotation_y(-deg(20.0 + 10.0 * (w * t).sin())),
        "RightForeArm" => Quat::from_rotation_y(deg(20.0 + 10.0 * (w * t).sin())),
        n => {
            let (side, rest) = if let Some(r) = n.strip_prefix("LeftHand") {
                (1.0, r)
            } else if let Some(r) = n.strip_prefix("RightHand") {
                (-1.0, r)
            } else {
                return None;
            };
            let f = ["Index", "Middle", "Ring", "Pinky"].iter().position(|f| rest.starts_with(f))?;
            let k: u32 = rest[rest.len() - 1..].parse().ok()?;
            if !(1..=3).contains(&k) {
                return None;
            }
            curl(side, 0.4 * f as f32 + 0.2 * k as f32)
        }
    })
}

/// The mannequin as GLB bytes: nodes named `mixamorig:<Bone>`, one skinned mesh of boxes
/// (rigid weights, one bone a box), inverse bind matrices, and the "Idle" animation.
/// The mannequin as GLB bytes: nodes named `mixamorig:<Bone>`, one skinned mesh of boxes
/// (rigid weights, one bone a box), inverse bind matrices, and the "Idle" animation.
pub fn character_glb(hand: &HandSkeleton) -> Vec<u8> {
    let bones = mannequin_bones(hand);
    let world = world_matrices(&bones);
    let mut b = GlbBuilder::<json::Root>::new(&format!("handover {} demo", env!("CARGO_PKG_VERSION")));
    // nodes
    for (i, bone) in bones.iter().enumerate() {
        let q = bone.rotation.normalize();
        b.doc.node(glb::Node {
            name: format!("{BONE_PREFIX}{}", bone.name),
            translation: Some(bone.translation.to_array()),
            rotation: (q != Quat::IDENTITY).then_some(q.to_array()),
            children: (0..bones.len()).filter(|&c| bones[c].parent == Some(i)).collect(),
            ..Default::default()
        });
    }
    // mesh
    let mut m =
        MeshData { positions: vec![], normals: vec![], joints: vec![], weights: vec![], indices: vec![] };
    for (from, to, a, bb) in body_boxes(&bones) {
        let p0 = world[from].w_axis.truncate();
        match to {
            Some(t) => push_box(&mut m, from as u16, p0, world[t].w_axis.truncate(), a, bb),
            None => push_box(&mut m, from as u16, p0 - Vec3::Y * 0.06, p0 + Vec3::Y * 0.1, a, bb),
        }
    }
    let array = Some(Target::ArrayBuffer);
    let pos = b.accessor(&m.positions, Type::Vec3, array, Bounds::OfData);
    let nrm = b.accessor(&m.normals, Type::Vec3, array, Bounds::OfData);
    let jnt = b.accessor(&m.joints, Type::Vec4, array, Bounds::OfData);
    let wgt = b.accessor(&m.weights, Type::Vec4, array, Bounds::OfData);
    let idx_data: Vec<[u16; 1]> = m.indices.iter().map(|&i| [i]).collect();
    let idx = b.accessor(&idx_data, Type::Scalar, Some(Target::ElementArrayBuffer), Bounds::OfData);
    let material = b.doc.push(json::Material {
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor([0.72, 0.74, 0.78, 1.0]),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(0.7),
            ..Default::default()
        },
        name: Some("Mannequin".into()),
        ..Default::default()
    });
    let mesh = b.doc.mesh(glb::Mesh {
        name: "Mannequin".into(),
        attributes: vec![
            (Attribute::Position, pos),
            (Attribute::Normal, nrm),
            (Attribute::Joints0, jnt),
            (Attribute::Weights0, wgt),
        ],
        indices: Some(idx),
        material: Some(material.value()),
    });
    // skin
    let ibm: Vec<[f32; 16]> = world.iter().map(|w| w.inverse().to_cols_array()).collect();
    let ibm = b.accessor(&ibm, Type::Mat4, None, Bounds::OfData);
    let skin = b.doc.skin(glb::Skin {
        name: "Mannequin".into(),
        joints: (0..bones.len()).collect(),
        inverse_bind_matrices: ibm,
        skeleton: 0,
    });
    let body = b.doc.node(glb::Node {
        name: "Mannequin".into(),
        mesh: Some(mesh),
        skin: Some(skin),
        ..Default::default()
    });
    // animation
    let n_keys = (IDLE_SECONDS * 30.0) as usize + 1;
    let times: Vec<[f32; 1]> = (0..n_keys).map(|i| [i as f32 * IDLE_SECONDS / (n_keys - 1) as f32]).collect();
    let input = b.accessor(&times, Type::Scalar, None, Bounds::OfData);
    let mut channels = Vec::new();
    for (i, bone) in bones.iter().enumerate() {
        if idle_rotation(&bone.name, 0.0).is_none() {
            continue;
        }
        let q: Vec<[f32; 4]> = times
            .iter()
            .map(|t| {
                (bone.rotation * idle_rotation(&bone.name, t[0]).unwrap_or(Quat::IDENTITY))
                    .normalize()
                    .to_array()
            })
            .collect();
        let output = b.accessor(&q, Type::Vec4, None, Bounds::OfData);
        channels.push(Channel { node: i, path: Property::Rotation, input, output });
    }
    // a slight bob of the hips
    let hips_t: Vec<[f32; 3]> = times
        .iter()
        .map(|t| {
            let y = bones[0].translation.y + 0.006 * (4.0 * PI * t[0] / IDLE_SECONDS).sin();
            [bones[0].translation.x, y, bones[0].translation.z]
        })
        .collect();
    let output = b.accessor(&hips_t, Type::Vec3, None, Bounds::OfData);
    channels.push(Channel { node: 0, path: Property::Translation, input, output });
    b.doc.animation(glb::Animation { name: "Idle".into(), channels });
    b.doc.scene("Scene", vec![0, body]);
    b.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::generate;
    use crate::layout;

    #[test]
    fn glb_parses_with_bones_skin_and_idle() {
        let d = generate(0);
        let g = gltf::Gltf::from_slice(&d.character_glb).unwrap();
        let names: Vec<String> = g.nodes().filter_map(|n| n.name().map(str::to_string)).collect();
        for want in [
            "mixamorig:Hips",
            "mixamorig:Spine",
            "mixamorig:Neck",
            "mixamorig:Head",
            "mixamorig:LeftShoulder",
            "mixamorig:LeftArm",
            "mixamorig:LeftForeArm",
            "mixamorig:LeftHand",
            "mixamorig:LeftHandThumb1",
            "mixamorig:LeftHandIndex4",
            "mixamorig:RightHandPinky3",
            "mixamorig:RightUpLeg",
            "mixamorig:LeftFoot",
        ] {
            assert!(names.iter().any(|n| n == want), "{want} missing");
        }
        let skin = g.skins().next().expect("a skin");
        assert_eq!(skin.joints().count(), mannequin_bones(&d.hand).len());
        assert!(skin.inverse_bind_matrices().is_some());
        let anim = g.animations().next().expect("an animation");
        assert_eq!(anim.name(), Some("Idle"));
        // every hand bone of the skin is found by the mixamo preset, both hands
        let found = layout::detect(&names);
        assert_eq!(found.len(), 2);
        assert!(found.iter().all(|l| l.preset == "mixamo" && l.candidates.len() == 18));

        // the data round-trips: positions, skin weights sum to 1, joints in range
        let (doc, buffers, _) = gltf::import_slice(&d.character_glb).unwrap();
        let mesh = doc.meshes().next().unwrap();
        let prim = mesh.primitives().next().unwrap();
        let reader = prim.reader(|b| Some(&buffers[b.index()]));
        let n = reader.read_positions().unwrap().count();
        assert!(n > 1000);
        let joints: Vec<[u16; 4]> = reader.read_joints(0).unwrap().into_u16().collect();
        assert!(joints.iter().all(|j| (j[0] as usize) < skin.joints().count()));
        let weights: Vec<[f32; 4]> = reader.read_weights(0).unwrap().into_f32().collect();
        assert!(weights.iter().all(|w| (w.iter().sum::<f32>() - 1.0).abs() < 1e-6));
        // inverse bind matrices undo the bind pose: the left hand's IBM maps its world position to 0
        let ibm: Vec<[[f32; 4]; 4]> =
            skin.reader(|b| Some(&buffers[b.index()])).read_inverse_bind_matrices().unwrap().collect();
        let bones = mannequin_bones(&d.hand);
        let li = bones.iter().position(|b| b.name == "LeftHand").unwrap();
        let w = world_matrices(&bones)[li];
        let back = Mat4::from_cols_array_2d(&ibm[li]) * w;
        assert!(back.abs_diff_eq(Mat4::IDENTITY, 1e-5));
        assert!((w.w_axis.x - 0.71).abs() < 1e-5, "left wrist at x = {}", w.w_axis.x);
    }

    #[test]
    fn mannequin_hands_are_the_demo_hand() {
        let hand = HandSkeleton::left();
        let bones = mannequin_bones(&hand);
        let world = world_matrices(&bones);
        let mut angles = [[30.0f32, 10.0]; 21];
        angles[0] = [0.0, 0.0]; // the wrist joint is the hand bone itself, not posed here
        let local = hand.positions((Quat::IDENTITY, Vec3::ZERO), &angles);
        for (side, sx) in [("Left", 1.0f32), ("Right", -1.0)] {
            let wrist = bones.iter().position(|b| b.name == format!("{side}Hand")).unwrap();
            // pose the mannequin's fingers with the demo angles (mirrored for the right hand)
            let mut posed = bones.clone();
            for (j, joint) in hand.joints.iter().enumerate().skip(1) {
                let name = joint.name.replacen("Left", side, 1);
                let b = posed.iter_mut().find(|b| b.name == name).unwrap();
                let q = hand.local_rotation(j, angles[j]);
                b.rotation = if sx > 0.0 { q } else { mirror_x(q) };
            }
            let pw = world_matrices(&posed);
            for (j, joint) in hand.joints.iter().enumerate().skip(1) {
                let name = joint.name.replacen("Left", side, 1);
                let b = bones.iter().position(|b| b.name == name).unwrap();
                let rel = (pw[b].w_axis - world[wrist].w_axis).truncate() * 1000.0;
                let want = Vec3::new(sx * local[j].x, local[j].y, local[j].z);
                assert!((rel - want).length() < 1e-3, "{name}: {rel} vs {want}");
            }
        }
    }
}
