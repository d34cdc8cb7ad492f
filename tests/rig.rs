//! Integration tests: rig (character loading and naming conventions, finger fitting against
//! known rotations, glTF export checked by re-import and by the Khronos validator).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::{Mat4, Quat, Vec3};
use handover::layout::{Finger, HandLayout, Place, Side};
use handover::rig::RigError;
use handover::rig::character::{ChannelPath, Character, m_to_mm};
use handover::rig::export::{ExportOptions, export};
use handover::rig::fit::{FitOptions, HandFit, TIP_FACTOR, angle_deg, fit_hand};
use handover::rig::naming::{Convention, FINGERS, MappingFile, finger_key};
use handover::rig::synth::{SynthOptions, bone_name, left_finger_geometry, synth_glb};
use handover::take::Take;
use handover::work::Work;

use crate::common::shared_data;

pub(crate) fn load_bytes(bytes: &[u8], name: &str) -> Result<Character, RigError> {
    Character::from_slice(bytes, Path::new("."), Path::new(name))
}

pub(crate) fn write_tmp(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

// ---------------------------------------------------------------- naming conventions

#[test]
fn every_convention_maps_both_hands() {
    let cases: Vec<(Convention, &str, bool)> = vec![
        (Convention::Mixamo, "mixamorig:", true),
        (Convention::Mixamo, "mixamorig9:", true),
        (Convention::Mixamo, "", false), // Ready Player Me: no prefix
        (Convention::Rigify, "", false),
        (Convention::Vrm, "", true),
        (Convention::Unreal, "", false),
        (Convention::Substring, "", true),
    ];
    for (conv, prefix, tips) in cases {
        let o = SynthOptions { convention: conv, prefix: prefix.into(), tips, ..Default::default() };
        let ch = load_bytes(&synth_glb(&o), "synth.glb").unwrap_or_else(|e| panic!("{conv:?} {prefix}: {e}"));
        assert_eq!(ch.hands.len(), 2, "{conv:?}");
        for h in &ch.hands {
            assert_eq!(h.convention, conv, "{conv:?} {prefix:?} detected as {:?}", h.convention);
            for f in FINGERS {
                let fb = h.finger(f);
                for (seg, &b) in fb.bones.iter().enumerate() {
                    assert_eq!(ch.node_name(b), bone_name(&o, h.side, f, seg), "{conv:?}");
                }
                // Rigify/Unreal synth rigs without tips have no leaf: tip extrapolated.
                assert_eq!(fb.tip.map(|t| ch.node_name(t)), tips.then(|| bone_name(&o, h.side, f, 3)));
            }
        }
    }
}

#[test]
fn leaf_end_bones_become_tips() {
    let o = SynthOptions { convention: Convention::Unreal, tips: true, ..Default::default() };
    let ch = load_bytes(&synth_glb(&o), "u.glb").unwrap();
    let h = ch.hand(Side::Right).unwrap();
    assert_eq!(ch.node_name(h.finger(Finger::Ring).tip.unwrap()), "ring_03_r_end");
    assert_eq!(ch.node_name(h.hand), "hand_r");
}

#[test]
fn rigify_palm_bones_sit_between_hand_and_fingers() {
    let o = SynthOptions { convention: Convention::Rigify, tips: false, ..Default::default() };
    let ch = load_bytes(&synth_glb(&o), "r.glb").unwrap();
    let h = ch.hand(Side::Left).unwrap();
    assert_eq!(ch.node_name(h.hand), "DEF-hand.L");
    let b0 = h.finger(Finger::Index).bones[0];
    assert_eq!(ch.node_name(ch.nodes[b0].parent.unwrap()), "DEF-palm.01.L");
}

#[test]
fn no_finger_bones_is_a_clear_error() {
    let o = SynthOptions { no_fingers: true, ..Default::default() };
    let e = load_bytes(&synth_glb(&o), "nofingers.glb").unwrap_err().to_string();
    assert!(e.contains("no finger bones") && e.contains("nofingers.glb"), "{e}");
}

#[test]
fn two_skeletons_name_the_skins() {
    let o = SynthOptions { two_skeletons: true, ..Default::default() };
    let e = load_bytes(&synth_glb(&o), "two.glb").unwrap_err();
    assert!(matches!(e, RigError::AmbiguousSkins { .. }), "{e}");
    let e = e.to_string();
    assert!(e.contains("skin 0 \"skin0\"") && e.contains("skin 1 \"skin1\""), "{e}");
}

#[test]
fn unsupported_required_extension_is_named() {
    let o =
        SynthOptions { extensions_required: vec!["KHR_draco_mesh_compression".into()], ..Default::default() };
    let e = load_bytes(&synth_glb(&o), "draco.glb").unwrap_err().to_string();
    assert!(e.contains("KHR_draco_mesh_compression") && e.contains("extensionsRequired"), "{e}");
    // A material-only extension is served.
    let o = SynthOptions { extensions_required: vec!["KHR_materials_unlit".into()], ..Default::default() };
    assert!(load_bytes(&synth_glb(&o), "unlit.glb").is_ok());
}

#[test]
fn corrupt_files_are_errors_not_panics() {
    let good = synth_glb(&SynthOptions::default());
    for cut in [0, 11, 20, 100, good.len() / 2, good.len() - 3] {
        assert!(load_bytes(&good[..cut], "cut.glb").is_err(), "cut at {cut}");
    }
    let e = load_bytes(b"{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [{\"children\": [5]}]}", "bad.gltf")
        .unwrap_err();
    assert!(e.to_string().contains("bad.gltf"), "{e}");
}

/// `glb` with its JSON chunk edited by `edit`.
fn edit_glb(glb: &[u8], edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let g = gltf::binary::Glb::from_slice(glb).unwrap();
    let mut json: serde_json::Value = serde_json::from_slice(&g.json).unwrap();
    edit(&mut json);
    let out = gltf::binary::Glb {
        header: g.header,
        json: std::borrow::Cow::Owned(serde_json::to_vec(&json).unwrap()),
        bin: g.bin.clone(),
    };
    out.to_vec().unwrap()
}

/// Found by the fuzzer (`tests/fixtures/fuzz/gltf-*.glb`): the gltf crate's readers assert an
/// accessor's element size, hit `unreachable!` on other component types and compute a count's
/// byte span unchecked, so an accessor of the wrong shape for what reads it panicked.
#[test]
fn accessors_of_the_wrong_shape_are_errors_naming_them() {
    let good = synth_glb(&SynthOptions::default());
    let g = gltf::binary::Glb::from_slice(&good).unwrap();
    let json: serde_json::Value = serde_json::from_slice(&g.json).unwrap();
    let ibm = json["skins"][0]["inverseBindMatrices"].as_u64().unwrap();
    let samplers = json["animations"][0]["samplers"].as_array().unwrap();
    let times = samplers[0]["input"].as_u64().unwrap();
    let channels = json["animations"][0]["channels"].as_array().unwrap();
    let (rot_sampler, tr_sampler) = {
        let by_path = |p: &str| {
            channels.iter().find(|c| c["target"]["path"] == p).unwrap()["sampler"].as_u64().unwrap() as usize
        };
        (by_path("rotation"), by_path("translation"))
    };
    let rotations = samplers[rot_sampler]["output"].as_u64().unwrap();
    let joints = json["meshes"][0]["primitives"][0]["attributes"]["JOINTS_0"].as_u64().unwrap();
    type Edit = Box<dyn FnOnce(&mut serde_json::Value)>;
    let cases: Vec<(Edit, String)> = vec![
        (
            Box::new(move |j| j["animations"][0]["samplers"][0]["input"] = ibm.into()),
            format!(
                "accessor {ibm} is MAT4 FLOAT, but the input of animation 0 sampler 0 must be SCALAR FLOAT"
            ),
        ),
        (
            Box::new(move |j| j["animations"][0]["samplers"][tr_sampler]["output"] = rotations.into()),
            format!(
                "accessor {rotations} is VEC4 FLOAT, but the output of animation 0 sampler {tr_sampler} must be VEC3 FLOAT"
            ),
        ),
        (
            Box::new(move |j| j["accessors"][times as usize]["count"] = 0.into()),
            format!("accessor {times} has count 0 (glTF requires at least 1)"),
        ),
        (
            Box::new(move |j| j["accessors"][joints as usize]["componentType"] = 5126.into()),
            format!(
                "accessor {joints} is VEC4 FLOAT, but the JOINTS_0 of mesh 0 primitive 0 must be VEC4 UNSIGNED_BYTE or UNSIGNED_SHORT"
            ),
        ),
        (
            Box::new(move |j| j["accessors"][times as usize]["count"] = u64::MAX.into()),
            format!("accessor {times} has count {}, more than the", u64::MAX),
        ),
        (
            Box::new(|j| j["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 34.into()),
            format!(
                "mesh 0 primitive 0 has POSITION accessor 34, but the file has {} accessors",
                json["accessors"].as_array().unwrap().len()
            ),
        ),
        (
            Box::new(|j| j["bufferViews"][0]["byteOffset"] = u64::MAX.into()),
            format!("buffer view 0 spans bytes {}..", u64::MAX),
        ),
    ];
    for (edit, want) in cases {
        let e = load_bytes(&edit_glb(&good, edit), "bad.glb").unwrap_err();
        let msg = e.to_string();
        // every problem is named in one line, the path last
        assert!(msg.starts_with("glTF: ") && msg.contains(&want), "{msg}\nwanted {want}");
        assert!(msg.ends_with(" in bad.glb") && !msg.contains('\n'), "{msg}");
    }
}

#[test]
fn mapping_file_overrides_detection_json_and_toml() {
    let o = SynthOptions { convention: Convention::Unreal, tips: false, ..Default::default() };
    let bytes = synth_glb(&o);
    let mut ch = load_bytes(&bytes, "u.glb").unwrap();
    let names = |f: &str| (1..=3).map(|i| format!("\"{f}_0{i}_l\"")).collect::<Vec<_>>().join(", ");
    // Swap index and middle on purpose: the file wins over the names.
    let json = format!(
        "{{\"left\": {{\"hand\": \"hand_l\", \"thumb\": [{}], \"index\": [{}], \"middle\": [{}], \"ring\": [{}], \"pinky\": [{}]}}}}",
        names("thumb"),
        names("middle"),
        names("index"),
        names("ring"),
        names("pinky")
    );
    let m = MappingFile::parse(&json, Path::new("map.json")).unwrap();
    ch.apply_mapping(&m, Path::new("map.json")).unwrap();
    assert_eq!(ch.hands.len(), 1);
    let h = ch.hand(Side::Left).unwrap();
    assert_eq!(h.convention, Convention::MappingFile);
    assert_eq!(ch.node_name(h.finger(Finger::Index).bones[0]), "middle_01_l");
    let toml = format!(
        "[left]\nthumb = [{}]\nindex = [{}]\nmiddle = [{}]\nring = [{}]\npinky = [{}]\n",
        names("thumb"),
        names("index"),
        names("middle"),
        names("ring"),
        names("pinky")
    );
    let m = MappingFile::parse(&toml, Path::new("map.toml")).unwrap();
    ch.apply_mapping(&m, Path::new("map.toml")).unwrap();
    let h = ch.hand(Side::Left).unwrap();
    assert_eq!(ch.node_name(h.hand), "hand_l", "hand = common ancestor");
    assert_eq!(ch.node_name(h.finger(Finger::Index).bones[2]), "index_03_l");
    let bad = toml.replace("index_03_l", "nope");
    let e = ch
        .apply_mapping(&MappingFile::parse(&bad, Path::new("m.toml")).unwrap(), Path::new("m.toml"))
        .unwrap_err();
    assert!(e.to_string().contains("\"nope\"") && e.to_string().contains("m.toml"), "{e}");
    let reversed = toml.replace(
        "\"ring_01_l\", \"ring_02_l\", \"ring_03_l\"",
        "\"ring_03_l\", \"ring_02_l\", \"ring_01_l\"",
    );
    assert!(
        ch.apply_mapping(&MappingFile::parse(&reversed, Path::new("m.toml")).unwrap(), Path::new("m.toml"))
            .is_err()
    );
}

#[test]
fn xbot_maps_both_hands_fully() {
    let Some(p) = shared_data("gltf/threejs_Xbot.glb") else { return };
    let ch = Character::load(&p).unwrap();
    assert_eq!(ch.hands.len(), 2);
    for h in &ch.hands {
        assert_eq!(h.convention, Convention::Mixamo);
        let side = if h.side == Side::Left { "Left" } else { "Right" };
        assert_eq!(ch.node_name(h.hand), format!("mixamorig:{side}Hand"));
        for f in FINGERS {
            let fb = h.finger(f);
            let cap = {
                let mut c = finger_key(f).to_string();
                c[..1].make_ascii_uppercase();
                c
            };
            for (i, &b) in fb.bones.iter().enumerate() {
                assert_eq!(ch.node_name(b), format!("mixamorig:{side}Hand{cap}{}", i + 1));
            }
            assert_eq!(ch.node_name(fb.tip.unwrap()), format!("mixamorig:{side}Hand{cap}4"));
        }
    }
    assert_eq!(ch.animations.len(), 7);
    assert_eq!(ch.skins.len(), 1);
    assert_eq!(ch.skins[0].joints.len(), 67);
    assert!(
        ch.meshes
            .iter()
            .flat_map(|m| &m.primitives)
            .all(|p| !p.positions.is_empty() && p.joints.len() == p.positions.len())
    );
    let r = ch.hand_reports();
    assert_eq!(r[0].skins.len(), 1);
}

// ---------------------------------------------------------------- fitting against ground truth

/// World transforms with some local rotations overridden.
fn fk(ch: &Character, over: &HashMap<usize, Quat>, hand_rot: Option<(usize, Quat)>) -> Vec<Mat4> {
    let mut w = vec![Mat4::IDENTITY; ch.nodes.len()];
    let order = topo(ch);
    for i in order {
        let n = &ch.nodes[i];
        let mut r = over.get(&i).copied().unwrap_or(n.rest.rotation);
        if let Some((h, q)) = hand_rot
            && h == i
        {
            r = q * r;
        }
        let local = Mat4::from_scale_rotation_translation(n.rest.scale, r, n.rest.translation);
        w[i] = match n.parent {
            Some(p) => w[p] * local,
            None => local,
        };
    }
    w
}

fn topo(ch: &Character) -> Vec<usize> {
    let mut out = Vec::new();
    let mut stack: Vec<usize> = (0..ch.nodes.len()).filter(|&i| ch.nodes[i].parent.is_none()).collect();
    while let Some(i) = stack.pop() {
        out.push(i);
        stack.extend(&ch.nodes[i].children);
    }
    out
}

/// Which marker set a capture has.
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Markers {
    /// Wrist + every joint + tip (ManipNet style).
    Joints,
    /// Wrist + knuckle, middle joint, tip (guitar style).
    Guitar,
}

/// Virtual markers of `truth[frame]` on `side`, in capture mm after a similarity transform.
pub(crate) fn virtual_take(
    ch: &Character,
    side: Side,
    truth: &[HashMap<usize, Quat>],
    set: Markers,
    capture_scale: f32,
) -> (Take, HandLayout) {
    let h = ch.hand(side).unwrap().clone();
    let mut names = vec!["WRIST".to_string()];
    let mut places = vec![("WRIST".to_string(), Place::Wrist)];
    let joints: &[u8] = if set == Markers::Joints { &[0, 1, 2, 3] } else { &[0, 1, 3] };
    for f in FINGERS {
        for &j in joints {
            let n = format!("{}_{j}", finger_key(f).to_uppercase());
            names.push(n.clone());
            places.push((n, Place::Finger { finger: f, joint: j }));
        }
    }
    let cap_r = Quat::from_euler(glam::EulerRot::YXZ, 0.7, -0.3, 0.2);
    let cap_t = Vec3::new(120.0, -40.0, 900.0);
    let frames: Vec<Vec<Option<Vec3>>> = truth
        .iter()
        .enumerate()
        .map(|(fi, over)| {
            let wobble = Quat::from_rotation_z(0.4 * (fi as f32 * 0.07).sin())
                * Quat::from_rotation_x(0.3 * (fi as f32 * 0.05).cos());
            let w = fk(ch, over, Some((h.hand, wobble)));
            let to_cap = |p: Vec3| capture_scale * (cap_r * m_to_mm(p)) + cap_t;
            let mut row = vec![Some(to_cap(w[h.hand].w_axis.truncate()))];
            for f in FINGERS {
                let fb = h.finger(f);
                for &j in joints {
                    let p = match j {
                        0..=2 => w[fb.bones[j as usize]].w_axis.truncate(),
                        _ => match fb.tip {
                            Some(t) => w[t].w_axis.truncate(),
                            None => {
                                let b1 = &ch.nodes[fb.bones[2]].rest;
                                let tip_local =
                                    b1.rotation.inverse() * b1.translation / b1.scale * TIP_FACTOR as f32;
                                w[fb.bones[2]].transform_point3(tip_local)
                            }
                        },
                    };
                    row.push(Some(to_cap(p)));
                }
            }
            row
        })
        .collect();
    let take = Take::from_mm(names.clone(), 60.0, frames).unwrap();
    let layout = HandLayout {
        side,
        preset: "explicit".into(),
        align: ["WRIST".into(), "INDEX_0".into(), "PINKY_0".into()],
        candidates: names[1..].to_vec(),
        places,
    };
    (take, layout)
}

/// Synthetic finger motion on the synth rig, built from its known axes: flexion about ∓Z
/// (left/right), abduction about Y, thumb MCP/IP about the documented tilted thumb axis.
pub(crate) fn synth_truth(ch: &Character, side: Side, frames: usize) -> Vec<HashMap<usize, Quat>> {
    let h = ch.hand(side).unwrap();
    let s = if side == Side::Left { 1.0 } else { -1.0 };
    let flex = Vec3::new(0.0, 0.0, -s);
    let abd = Vec3::Y;
    let d_thumb = Vec3::new(s, 0.0, 1.0).normalize();
    // radial = pinky MCP -> index MCP, as the fit computes it (documented in rig::fit).
    let mirror = |v: Vec3| Vec3::new(v.x * s, v.y, v.z);
    let radial = (mirror(left_finger_geometry(Finger::Index).0)
        - mirror(left_finger_geometry(Finger::Pinky).0))
    .normalize();
    let volar_thumb = (Vec3::NEG_Y - radial).normalize();
    let thumb_flex = d_thumb.cross(volar_thumb).normalize();
    let thumb_abd = d_thumb.cross(thumb_flex).normalize();
    let bump = |x: f32| 0.5 - 0.5 * (std::f32::consts::TAU * x).cos();
    (0..frames)
        .map(|f| {
            let u = f as f32 / frames as f32;
            let mut m = HashMap::new();
            for (i, fin) in FINGERS.iter().enumerate() {
                let fb = h.finger(*fin);
                let ph = u + 0.13 * i as f32;
                let q = if *fin == Finger::Thumb {
                    [
                        Quat::from_axis_angle(thumb_flex, (5.0 + 25.0 * bump(ph)).to_radians())
                            * Quat::from_axis_angle(thumb_abd, (10.0 * (ph * 6.3).sin()).to_radians()),
                        Quat::from_axis_angle(thumb_flex, (10.0 + 40.0 * bump(ph + 0.2)).to_radians()),
                        Quat::from_axis_angle(thumb_flex, (15.0 + 45.0 * bump(ph + 0.4)).to_radians()),
                    ]
                } else {
                    let pip = 5.0 + 80.0 * bump(ph + 0.1);
                    [
                        Quat::from_axis_angle(flex, (10.0 + 60.0 * bump(ph)).to_radians())
                            * Quat::from_axis_angle(abd, (12.0 * (ph * 6.3).sin()).to_radians()),
                        Quat::from_axis_angle(flex, pip.to_radians()),
                        Quat::from_axis_angle(flex, (0.6 * pip + 3.0).to_radians()),
                    ]
                };
                for (b, q) in fb.bones.iter().zip(q) {
                    m.insert(*b, ch.nodes[*b].rest.rotation * q);
                }
            }
            m
        })
        .collect()
}

fn rotation_errors(fit: &HandFit, truth: &[HashMap<usize, Quat>]) -> (f32, f32) {
    let mut sum = 0.0;
    let mut n = 0;
    let mut max: f32 = 0.0;
    let mut per_bone = Vec::new();
    for (b, rots) in fit.bones.iter().zip(&fit.rotations) {
        let mut bone_sum = 0.0;
        for (f, q) in rots.iter().enumerate() {
            let e = angle_deg(*q, truth[f][b]);
            sum += e;
            bone_sum += e;
            n += 1;
            max = max.max(e);
        }
        let bone_max = rots
            .iter()
            .enumerate()
            .map(|(f, q)| (angle_deg(*q, truth[f][b]), f))
            .fold((0.0f32, 0), |a, x| if x.0 > a.0 { x } else { a });
        per_bone.push(format!("{:.2}/{:.1}@{}", bone_sum / rots.len() as f32, bone_max.0, bone_max.1));
    }
    eprintln!("  rotation error per bone, mean/max@frame (thumb first, deg): {}", per_bone.join(" "));
    (sum / n as f32, max)
}

#[test]
fn fit_recovers_known_rotations_from_joint_markers() {
    let ch = load_bytes(&synth_glb(&SynthOptions::default()), "s.glb").unwrap();
    for side in [Side::Left, Side::Right] {
        let truth = synth_truth(&ch, side, 120);
        let (take, layout) = virtual_take(&ch, side, &truth, Markers::Joints, 1.15);
        let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
        let (mean_rot, max_rot) = rotation_errors(&fit, &truth);
        let (mean_mm, max_mm) = fit.residual_stats();
        eprintln!(
            "synth {side:?} joints: rotation error mean {mean_rot:.3} max {max_rot:.3} deg; residual mean {mean_mm:.4} max {max_mm:.4} mm; scale {}",
            fit.scale_rig_per_mm
        );
        assert!((fit.scale_rig_per_mm - 1.0 / 1150.0).abs() < 1e-6, "scale {}", fit.scale_rig_per_mm);
        assert!(mean_rot < 0.5 && max_rot < 3.0, "{side:?}: rotation error mean {mean_rot} max {max_rot}");
        assert!(mean_mm < 0.2 && max_mm < 1.0, "{side:?}: residual {mean_mm} {max_mm}");
        assert_eq!(fit.rotations.len(), 15);
        assert_eq!(fit.held_frames, 0);
    }
}

#[test]
fn fit_recovers_rotations_from_guitar_markers_with_gaps() {
    let ch = load_bytes(&synth_glb(&SynthOptions { tips: false, ..Default::default() }), "s.glb").unwrap();
    let truth = synth_truth(&ch, Side::Left, 120);
    let (mut take, layout) = virtual_take(&ch, Side::Left, &truth, Markers::Guitar, 0.9);
    // Knock out 10 % of the finger samples and every marker of frames 40..43.
    let mut k = 7u64;
    for f in 0..take.n_frames() {
        for m in 1..take.n_markers() {
            k = k.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            if (k >> 33).is_multiple_of(10) || (40..43).contains(&f) {
                take.set_missing(f, m);
            }
        }
    }
    let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
    let (mean_rot, max_rot) = rotation_errors(&fit, &truth);
    let (mean_mm, _) = fit.residual_stats();
    eprintln!(
        "synth guitar+gaps: rotation error mean {mean_rot:.3} max {max_rot:.3} deg; residual mean {mean_mm:.4} mm; held {}",
        fit.held_frames
    );
    assert_eq!(fit.held_frames, 3);
    assert!(mean_rot < 1.0, "rotation error mean {mean_rot}");
    assert!(mean_mm < 0.5, "residual {mean_mm}");
}

#[test]
fn fit_never_bends_fingers_backwards() {
    // Markers of a hyper-extended finger: the fit stays within the flexion limits.
    let ch = load_bytes(&synth_glb(&SynthOptions::default()), "s.glb").unwrap();
    let mut truth = synth_truth(&ch, Side::Left, 10);
    let h = ch.hand(Side::Left).unwrap();
    let pip = h.finger(Finger::Middle).bones[1];
    for t in truth.iter_mut() {
        t.insert(pip, Quat::from_axis_angle(Vec3::Z, 40f32.to_radians())); // flex axis is −Z
    }
    let (take, layout) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
    let b = fit.bones.iter().position(|&x| x == pip).unwrap();
    for q in &fit.rotations[b] {
        let (axis, angle) = q.to_axis_angle();
        let signed = if axis.z > 0.0 { -angle } else { angle };
        assert!(signed.to_degrees() > -5.5, "PIP bent backwards by {} deg", signed.to_degrees());
    }
    assert!(fit.residual_stats().1 > 1.0, "an unreachable pose must show in the residual");
}

#[test]
fn fit_errors_name_the_problem() {
    let ch = load_bytes(&synth_glb(&SynthOptions::default()), "s.glb").unwrap();
    let truth = synth_truth(&ch, Side::Left, 5);
    let (take, mut layout) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    layout.places.push(("GHOST".into(), Place::Dorsum));
    let e = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap_err().to_string();
    assert!(e.contains("GHOST"), "{e}");
    layout.places.retain(|(_, p)| {
        !matches!(p, Place::Wrist | Place::Dorsum | Place::Finger { joint: 0, .. })
            || matches!(p, Place::Finger { finger: Finger::Index, joint: 0 })
    });
    let e = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap_err().to_string();
    assert!(e.contains("at least 3 rigid"), "{e}");
}

#[test]
fn xbot_run_fingers_fit_from_virtual_markers() {
    let Some(p) = shared_data("gltf/threejs_Xbot.glb") else { return };
    let ch = Character::load(&p).unwrap();
    // Truth: the "run" animation's own finger rotations (real animation, outside our joint model).
    let run = &ch.animations[ch.animation_index("run").unwrap()];
    let h = ch.hand(Side::Left).unwrap();
    let bones = h.chain_bones();
    let n = run.channels.iter().find(|c| c.path == ChannelPath::Rotation).unwrap().times.len();
    let truth: Vec<HashMap<usize, Quat>> = (0..n)
        .map(|f| {
            run.channels
                .iter()
                .filter(|c| c.path == ChannelPath::Rotation && bones.contains(&c.node))
                .map(|c| (c.node, c.rotations()[f.min(c.times.len() - 1)].normalize()))
                .collect()
        })
        .collect();
    assert_eq!(truth[0].len(), 15);
    let (take, layout) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
    let (mean_rot, max_rot) = rotation_errors(&fit, &truth);
    let (mean_mm, max_mm) = fit.residual_stats();
    eprintln!(
        "xbot run: rotation error mean {mean_rot:.3} max {max_rot:.3} deg; residual mean {mean_mm:.3} max {max_mm:.3} mm"
    );
    assert!(mean_mm < 4.0 && max_mm < 8.0, "residual {mean_mm} {max_mm}");
    assert!(mean_rot < 10.0, "rotation error {mean_rot}");
}

// ---------------------------------------------------------------- export

pub(crate) fn validator() -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let script = root.join(".ci/gltf-validate.mjs");
    let have_node = std::process::Command::new("node")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if have_node && root.join(".ci/node_modules/gltf-validator").exists() {
        return Some(script);
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!("CI=true but node or .ci/node_modules/gltf-validator is missing (run: cd .ci && npm ci)");
    }
    eprintln!("skipping the Khronos validator: node or .ci/node_modules/gltf-validator missing");
    None
}

/// `(errors, warnings)` from the Khronos validator.
pub(crate) fn validate(file: &Path) -> Option<(u64, u64, String)> {
    let script = validator()?;
    let out = std::process::Command::new("node").arg(script).arg(file).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}: {text}"));
    let f = &v["files"][0];
    Some((f["errors"].as_u64().unwrap(), f["warnings"].as_u64().unwrap(), text))
}

pub(crate) fn synth_fit(tips: bool) -> (tempfile::TempDir, PathBuf, Character, HandFit) {
    let dir = tempfile::tempdir().unwrap();
    let input = write_tmp(dir.path(), "in.glb", &synth_glb(&SynthOptions { tips, ..Default::default() }));
    let ch = Character::load(&input).unwrap();
    let truth = synth_truth(&ch, Side::Left, 60);
    let (take, layout) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
    (dir, input, ch, fit)
}

fn assert_round_trip(out: &Path, anim: &str, fit: &HandFit, merged: bool) {
    let back = Character::load(out).unwrap();
    let a = &back.animations[back.animation_index(anim).unwrap()];
    for (b, rots) in fit.bones.iter().zip(&fit.rotations) {
        let chans: Vec<_> = a.channels.iter().filter(|c| c.node == *b).collect();
        assert_eq!(chans.len(), 1, "one channel on bone {b}");
        let c = chans[0];
        assert_eq!(c.path, ChannelPath::Rotation);
        assert!(c.times.windows(2).all(|w| w[1] > w[0]), "strictly increasing times");
        let got = c.rotations();
        assert!(got.iter().all(|q| (q.length() - 1.0).abs() < 1e-5));
        assert!(got.windows(2).all(|w| w[0].dot(w[1]) >= 0.0), "sign continuity");
        if !merged {
            assert_eq!(got.len(), rots.len());
            for (g, r) in got.iter().zip(rots) {
                assert!((*g - *r).length() < 1e-5 || (*g + *r).length() < 1e-5, "round trip {g} vs {r}");
            }
        }
    }
}

#[test]
fn export_new_animation_round_trips_and_validates() {
    let (dir, input, ch, fit) = synth_fit(true);
    let out = dir.path().join("out.glb");
    let rep = export(
        &input,
        &ch,
        std::slice::from_ref(&fit),
        &ExportOptions { name: "fingers_fit".into(), ..Default::default() },
        &out,
    )
    .unwrap();
    assert_eq!(rep.channels, 15);
    assert_round_trip(&out, "fingers_fit", &fit, false);
    let back = Character::load(&out).unwrap();
    let wave = &back.animations[back.animation_index("wave").unwrap()];
    assert_eq!(wave.channels.len(), 2, "the body animation keeps its channels");
    assert_eq!(back.nodes.len(), ch.nodes.len());
    assert_eq!(back.meshes[0].primitives[0].positions, ch.meshes[0].primitives[0].positions);
    // The material's extras survive.
    let glb = std::fs::read(&out).unwrap();
    let g = gltf::binary::Glb::from_slice(&glb).unwrap();
    assert!(String::from_utf8_lossy(&g.json).contains("\"kept\":true"));
    if let Some((errors, _, text)) = validate(&out) {
        assert_eq!(errors, 0, "{text}");
    }
    // Only out.glb and in.glb are in the folder: no temporary file left.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn export_merges_into_a_body_animation_and_simplifies() {
    let (dir, input, ch, fit) = synth_fit(false);
    let out = dir.path().join("merged.gltf");
    let opts =
        ExportOptions { merge_into: Some("wave".into()), simplify_deg: Some(0.05), ..Default::default() };
    let rep = export(&input, &ch, std::slice::from_ref(&fit), &opts, &out).unwrap();
    assert!(rep.merged && rep.bin.as_ref().unwrap().exists());
    assert_round_trip(&out, "wave", &fit, true);
    let back = Character::load(&out).unwrap();
    let wave = &back.animations[back.animation_index("wave").unwrap()];
    assert_eq!(wave.channels.len(), 2 + 15);
    let body_times = &ch.animations[ch.animation_index("wave").unwrap()].channels[0].times;
    for c in wave.channels.iter().filter(|c| fit.bones.contains(&c.node)) {
        assert!(c.times.len() <= body_times.len() && c.times.iter().all(|t| body_times.contains(t)));
        assert_eq!(c.times.first(), body_times.first());
        assert_eq!(c.times.last(), body_times.last());
    }
    assert!(rep.keys < 15 * body_times.len(), "simplify dropped keys: {}", rep.keys);
    if let Some((errors, _, text)) = validate(&out) {
        assert_eq!(errors, 0, "{text}");
    }
}

/// The synthetic fit: 60 frames at 60 Hz (0–0.983 s); the character's "wave": 31 keys at 30
/// per second (0–1 s).
#[test]
fn export_time_offset_shifts_the_keys_and_names_the_frames_outside_the_merged_animation() {
    let (dir, input, ch, fit) = synth_fit(false);
    assert_eq!((fit.n_frames(), fit.rate_hz), (60, 60.0));
    // a new animation: every key shifted by the offset exactly
    let out = dir.path().join("late.glb");
    let opts = ExportOptions { name: "late".into(), time_offset_s: Some(2.5), ..Default::default() };
    let rep = export(&input, &ch, std::slice::from_ref(&fit), &opts, &out).unwrap();
    assert_round_trip(&out, "late", &fit, false);
    let back = Character::load(&out).unwrap();
    for c in &back.animations[back.animation_index("late").unwrap()].channels {
        let want: Vec<f32> = (0..60).map(|f| (f as f64 / 60.0 + 2.5) as f32).collect();
        assert_eq!(c.times, want);
    }
    let t = &rep.timing[0];
    assert_eq!((t.offset_s, t.offset_given, t.capture_s), (2.5, true, [2.5, 2.5 + 59.0 / 60.0]));
    assert_eq!(t.to_string(), "timing: capture 60 frames at 2.50–3.48 s (time offset 2.500 s, as given)");

    // merged half a second in: frames 32–60 (at 1.017–1.483 s) fall after the animation's end
    let out = dir.path().join("merged.glb");
    let opts =
        ExportOptions { merge_into: Some("wave".into()), time_offset_s: Some(0.5), ..Default::default() };
    let rep = export(&input, &ch, std::slice::from_ref(&fit), &opts, &out).unwrap();
    assert_round_trip(&out, "wave", &fit, true);
    let m = rep.timing[0].merged.as_ref().unwrap();
    assert_eq!((m.animation.as_str(), m.animation_s, m.overlap_s), ("wave", [0.0, 1.0], Some([0.5, 1.0])));
    assert_eq!((m.outside.as_slice(), m.outside_frames), (&[[32, 60]][..], 29));
    assert_eq!(m.held_keys, 15, "the keys at 0.00–0.47 s hold the capture's first pose");
    assert_eq!(
        rep.timing[0].to_string(),
        "timing: capture 60 frames at 0.50–1.48 s (time offset 0.500 s, as given); overlap with \"wave\" (0.00–1.00 s): 0.50–1.00 s; frames 32–60 (29 frames) fall outside \"wave\" (0.00–1.00 s), kept as finger keys extending it to 0.00–1.48 s; the fingers hold the capture's end poses over 15 of its keys"
    );
    let back = Character::load(&out).unwrap();
    let wave = &back.animations[back.animation_index("wave").unwrap()];
    let body_times = &ch.animations[ch.animation_index("wave").unwrap()].channels[0].times;
    for (b, rots) in fit.bones.iter().zip(&fit.rotations) {
        let c = wave.channels.iter().find(|c| c.node == *b).unwrap();
        assert_eq!(c.times.len(), 31 + 29, "the body's keys and the 29 frames after them");
        assert_eq!(&c.times[..31], &body_times[..]);
        let got = c.rotations();
        for (k, f) in (31..60).zip(31..60usize) {
            assert_eq!(c.times[k], (f as f64 / 60.0 + 0.5) as f32);
            let (g, r) = (got[k], rots[f]);
            assert!((g - r).length() < 1e-5 || (g + r).length() < 1e-5, "frame {f}: {g} vs {r}");
        }
        // the body's key at 0.7 s samples the capture's frame 12 (0.2 s into it)
        let (g, r) = (got[21], rots[12]);
        assert!((g - r).length() < 1e-4 || (g + r).length() < 1e-4, "{g} vs {r}");
    }
    if let Some((errors, _, text)) = validate(&out) {
        assert_eq!(errors, 0, "{text}");
    }

    // merged by default: the capture's first frame at the animation's start, nothing outside
    let opts = ExportOptions { merge_into: Some("wave".into()), ..Default::default() };
    let rep = export(&input, &ch, std::slice::from_ref(&fit), &opts, &out).unwrap();
    let t = &rep.timing[0];
    assert_eq!((t.offset_s, t.offset_given), (0.0, false));
    assert_eq!(t.merged.as_ref().unwrap().outside_frames, 0);
    assert!(t.to_string().contains("assumed: the capture's first frame at the start of \"wave\""), "{t}");

    // keys before 0 s, or an offset that is no number: refused, nothing written
    let before = std::fs::read(&out).unwrap();
    for merge in [None, Some("wave".to_string())] {
        let opts =
            ExportOptions { merge_into: merge.clone(), time_offset_s: Some(-0.1), ..Default::default() };
        let e = export(&input, &ch, std::slice::from_ref(&fit), &opts, &out).unwrap_err();
        assert!(
            e.to_string().starts_with(
                "a time offset of -0.1 s puts frames 1–6 (6 of 60 frames at 60 Hz) before 0 s, where glTF has no key times: the offset must be at least 0, exporting "
            ),
            "{e}"
        );
        let opts = ExportOptions { merge_into: merge, time_offset_s: Some(f64::NAN), ..Default::default() };
        let e = export(&input, &ch, std::slice::from_ref(&fit), &opts, &out).unwrap_err();
        assert!(
            e.to_string().starts_with("the time offset must be a finite number of seconds, got NaN"),
            "{e}"
        );
    }
    assert_eq!(std::fs::read(&out).unwrap(), before, "the refused exports left the output as it was");
}

/// `fit --time-offset` with `--merge-into`: the report's line names the frames outside the
/// animation, `--json` has them, the start of a file numbered from frame 101 is said, and a
/// negative offset is one line.
#[test]
fn cli_fit_time_offset_reports_the_overlap_and_the_frames_outside() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_tmp(dir.path(), "rig.glb", &synth_glb(&SynthOptions::default()));
    let ch = Character::load(&input).unwrap();
    let truth = synth_truth(&ch, Side::Left, 60);
    let (take, _) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let mut take = manipnet_take(&take);
    take.first_frame = 101;
    let trc = dir.path().join("take.trc");
    handover::io::trc::write(&take, &trc).unwrap();
    let out = dir.path().join("out.glb");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let args = |offset: &str, json: bool| {
        let mut v = vec!["fit", "--character", &s(&input), "--markers", &s(&trc), "--hand", "L"]
            .into_iter()
            .map(String::from)
            .collect::<Vec<_>>();
        v.extend(["--merge-into", "wave", "--time-offset", offset, "--out", &s(&out)].map(String::from));
        if json {
            v.push("--json".into());
        }
        v
    };
    let run = |a: Vec<String>| run_cli(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let o = run(args("0.5", false));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("; overlap with \"wave\" (0.00–1.00 s): 0.50–1.00 s; frames 32–60 (29 frames) fall outside \"wave\" (0.00–1.00 s), kept as finger keys extending it to 0.00–1.48 s"),
        "{text}"
    );
    assert!(
        text.contains("timing: the capture's file starts at its frame 101 (1.667 s into its recording at 60 Hz); that frame was taken as the capture's start, at 0.500 s\n"),
        "{text}"
    );
    let o = run(args("0.5", true));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let t = &v["export"]["timing"][0];
    assert_eq!((t["offset_s"].as_f64(), t["offset_given"].as_bool()), (Some(0.5), Some(true)));
    assert_eq!(t["merged"]["outside"], serde_json::json!([[32, 60]]));
    assert_eq!(t["merged"]["outside_frames"], 29);
    assert_eq!(t["merged"]["overlap_s"], serde_json::json!([0.5, 1.0]));
    assert_eq!(v["capture_first_frame"], 101);
    // a key before 0 s: one line naming the frames, nothing written
    let before = std::fs::read(&out).unwrap();
    let o = run(args("-1", false));
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("a time offset of -1 s puts frames 1–60 (60 of 60 frames at 60 Hz) before 0 s"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), before);
    let o = run(args("nan", false));
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--time-offset"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn export_refuses_input_and_leaves_nothing_on_failure() {
    let (dir, input, ch, fit) = synth_fit(true);
    let before = std::fs::read(&input).unwrap();
    let e = export(&input, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &input).unwrap_err();
    assert!(matches!(e, RigError::OutputRefused { .. }), "{e}");
    let same = dir.path().join(".").join("in.glb");
    assert!(export(&input, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &same).is_err());
    assert_eq!(std::fs::read(&input).unwrap(), before);
    let out = dir.path().join("x.glb");
    let e = export(
        &input,
        &ch,
        std::slice::from_ref(&fit),
        &ExportOptions { merge_into: Some("nope".into()), ..Default::default() },
        &out,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("\"nope\"") && e.contains("wave"), "{e}");
    assert!(!out.exists());
    assert!(
        export(&input, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &dir.path().join("x.fbx"))
            .is_err()
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "only the input is left");
}

#[test]
fn export_never_writes_over_a_file_the_character_refers_to() {
    // a .gltf character whose buffer is a.bin: exporting to a.gltf would write a.bin over it
    let (dir, input, ch, fit) = synth_fit(true);
    let first = dir.path().join("a.gltf");
    export(&input, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &first).unwrap();
    let character = dir.path().join("c.gltf");
    std::fs::rename(&first, &character).unwrap();
    let bin = dir.path().join("a.bin");
    let before = std::fs::read(&bin).unwrap();
    let ch = Character::load(&character).unwrap();
    let e =
        export(&character, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &first).unwrap_err();
    assert!(matches!(e, RigError::OutputRefused(_)), "{e}");
    assert_eq!(
        e.to_string(),
        format!("refusing to write {}: it is the input {}", bin.display(), bin.display())
    );
    assert_eq!(std::fs::read(&bin).unwrap(), before);
    assert!(!first.exists());
}

#[test]
fn xbot_export_keeps_body_animations_and_validates() {
    let Some(p) = shared_data("gltf/threejs_Xbot.glb") else { return };
    let ch = Character::load(&p).unwrap();
    let truth = {
        // Curl the left fingers over 30 frames about each bone's rest X axis.
        let h = ch.hand(Side::Left).unwrap();
        (0..30)
            .map(|f| {
                h.chain_bones()
                    .iter()
                    .map(|&b| (b, ch.nodes[b].rest.rotation * Quat::from_rotation_z(f as f32 * 0.02)))
                    .collect()
            })
            .collect::<Vec<HashMap<usize, Quat>>>()
    };
    let (take, layout) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("xbot_fingers.glb");
    export(&p, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &out).unwrap();
    assert_round_trip(&out, "fingers", &fit, false);
    let back = Character::load(&out).unwrap();
    assert_eq!(back.animations.len(), 8);
    for a in &ch.animations {
        let b = &back.animations[back.animation_index(a.name.as_deref().unwrap()).unwrap()];
        assert_eq!(a.channels.len(), b.channels.len());
    }
    if let Some((errors, _, text)) = validate(&out) {
        assert_eq!(errors, 0, "{text}");
    }
    let merged = dir.path().join("xbot_merged.glb");
    export(
        &p,
        &ch,
        std::slice::from_ref(&fit),
        &ExportOptions { merge_into: Some("idle".into()), ..Default::default() },
        &merged,
    )
    .unwrap();
    if let Some((errors, _, text)) = validate(&merged) {
        assert_eq!(errors, 0, "{text}");
    }
}

#[test]
fn manipnet_take_fits_xbot_and_exports() {
    let (Some(bvh), Some(xbot)) =
        (shared_data("bvh/manipnet_hands/cup1_leftHand.bvh"), shared_data("gltf/threejs_Xbot.glb"))
    else {
        return;
    };
    let (_, take) = handover::io::load(&bvh).unwrap();
    let take = take.select_frames(0..600).unwrap();
    let layout = handover::layout::detect_side(&take.markers, Some(Side::Left)).unwrap();
    let ch = Character::load(&xbot).unwrap();
    let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
    let (mean, max) = fit.residual_stats();
    eprintln!(
        "manipnet cup1 -> xbot: residual mean {mean:.2} max {max:.2} mm, mirrored {}, chirality {:?}",
        fit.mirrored, fit.chirality_mm
    );
    // ManipNet's BVH is a left-handed (Unity) capture: detected and mirrored.
    assert!(fit.mirrored && fit.chirality_mm.unwrap() < -20.0);
    // Its End Sites coincide with the DIP joints: not used.
    assert_eq!(fit.dropped.len(), 5);
    assert!(mean < 10.0 && max < 25.0, "residual {mean} {max}");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cup1.glb");
    export(&xbot, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &out).unwrap();
    assert_round_trip(&out, "fingers", &fit, false);
    if let Some((errors, _, text)) = validate(&out) {
        assert_eq!(errors, 0, "{text}");
    }
}

// ---------------------------------------------------------------- command line

fn manipnet_name(f: Finger, j: u8) -> String {
    match (f, j) {
        (Finger::Thumb, 0) => "THUMB_CMC_FE".into(),
        (Finger::Thumb, 1) => "THUMB_MCP_FE".into(),
        (Finger::Thumb, 2) => "THUMB_IP_FE".into(),
        (Finger::Thumb, _) => "THUMB_IP_FE_end".into(),
        (f, 0) => format!("{}_MCP", finger_key(f).to_uppercase()),
        (f, 1) => format!("{}_PIP_FE", finger_key(f).to_uppercase()),
        (f, 2) => format!("{}_DIP_FE", finger_key(f).to_uppercase()),
        (f, _) => format!("{}_DIP_FE_end", finger_key(f).to_uppercase()),
    }
}

/// The virtual joint markers renamed as a ManipNet BVH names them (plus `THUMB_CMC_AA`).
pub(crate) fn manipnet_take(take: &Take) -> Take {
    let mut names: Vec<String> = take
        .markers
        .iter()
        .map(|n| {
            if n == "WRIST" {
                return n.clone();
            }
            let (f, j) = n.split_once('_').unwrap();
            let f = FINGERS.iter().copied().find(|x| finger_key(*x).to_uppercase() == f).unwrap();
            manipnet_name(f, j.parse().unwrap())
        })
        .collect();
    names.push("THUMB_CMC_AA".into());
    let cmc = take.marker_index("THUMB_0").unwrap();
    let frames = (0..take.n_frames())
        .map(|f| {
            let mut row: Vec<Option<Vec3>> = (0..take.n_markers()).map(|m| take.get(f, m)).collect();
            row.push(take.get(f, cmc));
            row
        })
        .collect();
    Take::from_mm(names, take.rate_hz, frames).unwrap()
}

pub(crate) fn run_cli(args: &[&str]) -> std::process::Output {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".ci/gltf-validate.mjs");
    std::process::Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(args)
        .env("HANDOVER_GLTF_VALIDATOR", script)
        .output()
        .expect("the handover binary runs")
}

#[test]
fn cli_fit_json_reports_mapping_residuals_and_validator() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_tmp(dir.path(), "rig.glb", &synth_glb(&SynthOptions::default()));
    let ch = Character::load(&input).unwrap();
    let truth = synth_truth(&ch, Side::Left, 40);
    let (take, _) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let trc = dir.path().join("take.trc");
    handover::io::trc::write(&manipnet_take(&take), &trc).unwrap();
    let out = dir.path().join("out.glb");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let o = run_cli(&[
        "fit",
        "--character",
        &s(&input),
        "--markers",
        &s(&trc),
        "--hand",
        "L",
        "--name",
        "hands",
        "--out",
        &s(&out),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["mapping"][0]["convention"], "mixamo");
    assert_eq!(v["mapping"][0]["fingers"][1]["bones"][0], "mixamorig:LeftHandIndex1");
    let h = &v["hands"][0];
    assert_eq!(h["layout"], "manipnet");
    assert_eq!(h["mirrored"], false);
    assert!(h["residual_mm_mean"].as_f64().unwrap() < 0.5, "{h}");
    assert_eq!(v["export"]["channels"], 15);
    assert_eq!(v["export"]["animation"], "hands");
    if validator().is_some() {
        assert_eq!(v["validator"]["errors"], 0, "{}", v["validator"]);
    }
    let back = Character::load(&out).unwrap();
    assert_eq!(back.animations[back.animation_index("hands").unwrap()].channels.len(), 15);
    // Refusing to write over the input: one line, non-zero exit.
    let o = run_cli(&["fit", "--character", &s(&input), "--markers", &s(&trc), "--out", &s(&input)]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("refusing to write") && err.trim().lines().count() == 1, "{err}");
}

#[test]
fn cli_handover_one_shot_on_manipnet_and_xbot() {
    let (Some(a), Some(b), Some(test), Some(xbot)) = (
        shared_data("bvh/manipnet_hands/cube_med2_leftHand.bvh"),
        shared_data("bvh/manipnet_hands/mug1_leftHand.bvh"),
        shared_data("bvh/manipnet_hands/cup1_leftHand.bvh"),
        shared_data("gltf/threejs_Xbot.glb"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let db = dir.path().join("left.db");
    let o = run_cli(&["build-db", "--corpus", &s(&a), &s(&b), "--p", "200", "--out", &s(&db), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(crate::common::read_back_db(&db).p(), 200);
    let out = dir.path().join("out.glb");
    let o = run_cli(&[
        "handover",
        "--db",
        &s(&db),
        "--input",
        &s(&test),
        "--set",
        "THUMB_IP_FE,INDEX_DIP_FE,RING_DIP_FE",
        "--character",
        &s(&xbot),
        "--out",
        &s(&out),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    eprintln!(
        "handover one-shot: reconstruct {} ; fit residual mean {} max {} mm",
        v["reconstruct"], v["hands"][0]["residual_mm_mean"], v["hands"][0]["residual_mm_max"]
    );
    assert!(v["hands"][0]["residual_mm_mean"].as_f64().unwrap() < 12.0);
    if validator().is_some() {
        assert_eq!(v["validator"]["errors"], 0, "{}", v["validator"]);
    }
    let ch = Character::load(&xbot).unwrap();
    let back = Character::load(&out).unwrap();
    let fingers = back.animations.iter().find(|a| a.name.as_deref() == Some("fingers")).unwrap();
    let left = back.hand(Side::Left).unwrap().chain_bones();
    assert_eq!(fingers.channels.len(), 15);
    assert!(
        left.iter().all(|b| fingers.channels.iter().any(|c| c.node == *b && c.path == ChannelPath::Rotation))
    );
    for a in &ch.animations {
        let b = back.animations.iter().find(|x| x.name == a.name).unwrap();
        assert_eq!(a.channels.len(), b.channels.len(), "{:?} keeps its channels", a.name);
    }
}

/// A 1×1 RGB PNG.
const PNG_1X1: [u8; 69] = [
    137, 80, 78, 71, 13, 10, 26, 10, 0, 0, 0, 13, 73, 72, 68, 82, 0, 0, 0, 1, 0, 0, 0, 1, 8, 2, 0, 0, 0, 144,
    119, 83, 222, 0, 0, 0, 12, 73, 68, 65, 84, 120, 156, 99, 248, 207, 192, 0, 0, 3, 1, 1, 0, 201, 254, 146,
    239, 0, 0, 0, 0, 73, 69, 78, 68, 174, 66, 96, 130,
];

#[test]
fn export_from_gltf_with_external_buffer_and_image_embeds_them() {
    let (dir, input, ch, fit) = synth_fit(true);
    // A .gltf + .bin input (written by our own exporter), plus an external texture.
    let gltf_in = dir.path().join("sub").join("in.gltf");
    std::fs::create_dir_all(gltf_in.parent().unwrap()).unwrap();
    export(&input, &ch, std::slice::from_ref(&fit), &ExportOptions::default(), &gltf_in).unwrap();
    std::fs::write(dir.path().join("sub/tex 1.png"), PNG_1X1).unwrap();
    let mut doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&gltf_in).unwrap()).unwrap();
    doc["images"] = serde_json::json!([{"uri": "tex%201.png"}]);
    doc["textures"] = serde_json::json!([{"source": 0}]);
    std::fs::write(&gltf_in, serde_json::to_vec(&doc).unwrap()).unwrap();
    let ch2 = Character::load(&gltf_in).unwrap();
    assert_eq!(ch2.animations.len(), 2);
    // Export to another folder: the buffer and the image must travel inside the GLB.
    let out = dir.path().join("out2.glb");
    export(
        &gltf_in,
        &ch2,
        std::slice::from_ref(&fit),
        &ExportOptions { name: "again".into(), ..Default::default() },
        &out,
    )
    .unwrap();
    let g = gltf::Gltf::open(&out).unwrap();
    let img = g.images().next().unwrap();
    assert!(matches!(img.source(), gltf::image::Source::View { mime_type: "image/png", .. }));
    assert_eq!(g.buffers().len(), 1);
    let back = Character::load(&out).unwrap();
    assert_eq!(back.animations.len(), 3);
    assert_round_trip(&out, "again", &fit, false);
    if let Some((errors, _, text)) = validate(&out) {
        assert_eq!(errors, 0, "{text}");
    }
}

// ---------------------------------------------------------------- channels the crate cannot read

/// The synth GLB with its JSON changed by `edit`.
pub(crate) fn patched_glb(o: &SynthOptions, edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let glb = synth_glb(o);
    let g = gltf::binary::Glb::from_slice(&glb).unwrap();
    let mut doc: serde_json::Value = serde_json::from_slice(&g.json).unwrap();
    edit(&mut doc);
    let json = serde_json::to_vec(&doc).unwrap();
    let out = gltf::binary::Glb { header: g.header, json: json.into(), bin: g.bin.clone() };
    out.to_vec().unwrap()
}

/// The JSON chunk of a GLB file.
pub(crate) fn glb_json(path: &Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap();
    let g = gltf::binary::Glb::from_slice(&bytes).unwrap();
    serde_json::from_slice(&g.json).unwrap()
}

/// Adds to "wave" (animation 0) a channel on `target` driven by the hips' translation sampler
/// (sampler 1), declaring KHR_animation_pointer.
fn with_channel(target: serde_json::Value) -> impl FnOnce(&mut serde_json::Value) {
    move |doc| {
        doc["extensionsUsed"] = serde_json::json!(["KHR_animation_pointer"]);
        let chans = doc["animations"][0]["channels"].as_array_mut().unwrap();
        chans.push(serde_json::json!({"sampler": 1, "target": target}));
    }
}

#[test]
fn pointer_channels_are_skipped_for_the_fit_and_kept_by_the_export() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions::default();
    // KHR_animation_pointer as written (no node), and with a node (which some writers add)
    let pointer = serde_json::json!({"path": "pointer",
        "extensions": {"KHR_animation_pointer": {"pointer": "/nodes/1/translation"}}});
    let mut with_node = pointer.clone();
    with_node["node"] = serde_json::json!(1);
    for (name, target) in [("pointer.glb", pointer), ("pointer_node.glb", with_node)] {
        let input = write_tmp(dir.path(), name, &patched_glb(&o, with_channel(target)));
        let hips_translation = glb_json(&input)["animations"][0]["samplers"][1]["output"].clone();
        let ch = Character::load(&input).unwrap();
        let wave = &ch.animations[ch.animation_index("wave").unwrap()];
        assert_eq!(wave.channels.len(), 2, "{name}: the pointer channel is not read");
        assert_eq!(ch.skipped_channels.len(), 1, "{name}");
        let sk = &ch.skipped_channels[0];
        assert_eq!(
            (sk.animation, sk.name.as_deref(), sk.channel, sk.path.as_str()),
            (0, Some("wave"), 2, "pointer")
        );
        let truth = synth_truth(&ch, Side::Left, 20);
        let (take, layout) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
        let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
        for merge in [None, Some("wave".to_string())] {
            let out = dir.path().join(format!("out_{}_{name}", merge.is_some()));
            let opts = ExportOptions { merge_into: merge.clone(), ..Default::default() };
            export(&input, &ch, std::slice::from_ref(&fit), &opts, &out).unwrap();
            let back = Character::load(&out).unwrap();
            assert_eq!(back.skipped_channels.len(), 1, "{name}: the export keeps the pointer channel");
            let doc = glb_json(&out);
            let ch0 = &doc["animations"][0]["channels"];
            let kept: Vec<_> =
                ch0.as_array().unwrap().iter().filter(|c| c["target"]["path"] == "pointer").collect();
            assert_eq!(kept.len(), 1, "{name} merge {merge:?}");
            // its sampler still drives the hips' translation
            let s = kept[0]["sampler"].as_u64().unwrap() as usize;
            let sampler = &doc["animations"][0]["samplers"][s];
            assert_eq!(sampler["output"], hips_translation, "{name}: {sampler}");
            if merge.is_some() {
                assert_eq!(ch0.as_array().unwrap().len(), 3 + 15, "{name}");
            }
            // the export adds no error of its own: the pointer channel with a node is already
            // one in the input (the extension wants the node left out), copied as it is
            if let (Some((errors, _, text)), Some((before, _, _))) = (validate(&out), validate(&input)) {
                assert_eq!(before, if name == "pointer_node.glb" { 1 } else { 0 }, "{name}");
                assert_eq!(errors, before, "{text}");
            }
        }
    }
}

#[test]
fn unknown_channel_paths_are_one_line_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions::default();
    let garbage = patched_glb(&o, with_channel(serde_json::json!({"node": 1, "path": "wobble"})));
    let e = load_bytes(&garbage, "garbage.glb").unwrap_err().to_string();
    for want in ["\"wave\"", "channel 2", "\"wobble\"", "garbage.glb"] {
        assert!(e.contains(want), "{want} missing from: {e}");
    }
    let far = patched_glb(&o, with_channel(serde_json::json!({"node": 9999, "path": "rotation"})));
    let e = load_bytes(&far, "far.glb").unwrap_err().to_string();
    assert!(e.contains("channel 2") && e.contains("9999") && e.contains("far.glb"), "{e}");
    // the command line: one line, exit status 1
    let input = write_tmp(dir.path(), "garbage.glb", &garbage);
    let ch = Character::load(&write_tmp(dir.path(), "rig.glb", &synth_glb(&o))).unwrap();
    let truth = synth_truth(&ch, Side::Left, 10);
    let (take, _) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let trc = dir.path().join("take.trc");
    handover::io::trc::write(&manipnet_take(&take), &trc).unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let out = dir.path().join("out.glb");
    let o =
        run_cli(&["fit", "--character", &s(&input), "--markers", &s(&trc), "--hand", "L", "--out", &s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("wobble") && err.trim().lines().count() == 1, "{err}");
    assert!(!out.exists());
}

// ---------------------------------------------------------------- a finger with a missing bone

/// `glb` with the node named `from` renamed to `to`.
fn renamed(glb: &[u8], from: &str, to: &str) -> Vec<u8> {
    let g = gltf::binary::Glb::from_slice(glb).unwrap();
    let mut doc: serde_json::Value = serde_json::from_slice(&g.json).unwrap();
    let node = doc["nodes"].as_array_mut().unwrap().iter_mut().find(|n| n["name"] == from);
    node.unwrap_or_else(|| panic!("no node {from}"))["name"] = to.into();
    let json = serde_json::to_vec(&doc).unwrap();
    gltf::binary::Glb { header: g.header, json: json.into(), bin: g.bin.clone() }.to_vec().unwrap()
}

#[test]
fn a_finger_with_a_missing_bone_is_an_error_naming_it_in_every_convention() {
    let cases: Vec<(Convention, &str, bool)> = vec![
        (Convention::Mixamo, "mixamorig:", true),
        (Convention::Mixamo, "", false),
        (Convention::Rigify, "", false),
        (Convention::Vrm, "", true),
        (Convention::Unreal, "", true),
        (Convention::Substring, "", true),
    ];
    for (conv, prefix, tips) in cases {
        let o = SynthOptions { convention: conv, prefix: prefix.into(), tips, ..Default::default() };
        // The middle bone, and the first one: both would shift the rest of the chain up a segment.
        for (finger, seg) in [(Finger::Ring, 1), (Finger::Ring, 0), (Finger::Thumb, 1), (Finger::Index, 2)] {
            if seg == 2 && !(tips && conv == Convention::Mixamo) {
                // Only Mixamo numbers its tip bone: elsewhere the third bone is the last one
                // named, and its loss is an incomplete finger, not a gap.
                continue;
            }
            let gone = bone_name(&o, Side::Left, finger, seg);
            let Err(e) = load_bytes(&renamed(&synth_glb(&o), &gone, "Foo"), "gap.glb") else {
                panic!("{conv:?} {prefix:?} without {gone} loaded");
            };
            let msg = e.to_string();
            assert!(msg.contains(&format!("{gone:?}")) && msg.ends_with("gap.glb"), "{conv:?}: {msg}");
            assert_eq!(msg.lines().count(), 1, "{msg}");
        }
        // A missing tip bone is allowed: the tip is then extrapolated (or the renamed leaf).
        if tips && conv == Convention::Mixamo {
            let gone = bone_name(&o, Side::Left, Finger::Ring, 3);
            assert!(load_bytes(&renamed(&synth_glb(&o), &gone, "Foo"), "tip.glb").is_ok());
        }
    }
}

#[test]
fn xbot_without_a_middle_ring_bone_names_it() {
    let Some(p) = shared_data("gltf/threejs_Xbot.glb") else { return };
    let bytes = renamed(&std::fs::read(&p).unwrap(), "mixamorig:LeftHandRing2", "Foo");
    let Err(e) = load_bytes(&bytes, "xbot-gap.glb") else { panic!("loaded with the ring remapped") };
    let e = e.to_string();
    assert!(e.contains("\"mixamorig:LeftHandRing2\"") && e.ends_with("xbot-gap.glb"), "{e}");
}

#[test]
fn cli_fit_refuses_a_gap_and_honours_a_mapping_over_it() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions::default();
    let ch = load_bytes(&synth_glb(&o), "rig.glb").unwrap();
    let truth = synth_truth(&ch, Side::Left, 20);
    let (take, _) = virtual_take(&ch, Side::Left, &truth, Markers::Joints, 1.0);
    let trc = dir.path().join("take.trc");
    handover::io::trc::write(&manipnet_take(&take), &trc).unwrap();
    let ring2 = bone_name(&o, Side::Left, Finger::Ring, 1);
    let input = write_tmp(dir.path(), "gap.glb", &renamed(&synth_glb(&o), &ring2, "Foo"));
    let out = dir.path().join("out.glb");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (input_s, trc_s, out_s) = (s(&input), s(&trc), s(&out));
    let fit = |extra: &[&str]| {
        let mut a = vec!["fit", "--character", &input_s, "--markers", &trc_s, "--hand", "L", "--out", &out_s];
        a.extend_from_slice(extra);
        run_cli(&a)
    };
    let r = fit(&[]);
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains(&format!("{ring2:?}")) && err.contains("gap.glb"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!out.exists());

    // A mapping file that lists the remaining bones is the author's word: honoured.
    let names = |f: Finger, segs: &[usize]| {
        segs.iter().map(|&i| format!("{:?}", bone_name(&o, Side::Left, f, i))).collect::<Vec<_>>().join(", ")
    };
    let mut sides = vec![format!("\"hand\": {:?}", handover::rig::synth::hand_name(&o, Side::Left))];
    for f in FINGERS {
        let segs: &[usize] = if f == Finger::Ring { &[0, 2, 3] } else { &[0, 1, 2, 3] };
        sides.push(format!("{:?}: [{}]", finger_key(f), names(f, segs)));
    }
    let map = write_tmp(dir.path(), "map.json", format!("{{\"left\": {{{}}}}}", sides.join(", ")).as_bytes());
    let r = fit(&["--mapping", &s(&map), "--json"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["mapping"][0]["convention"], "mapping-file");
    assert_eq!(v["mapping"][0]["fingers"][3]["bones"][1], bone_name(&o, Side::Left, Finger::Ring, 2));
    assert!(out.exists());
}

/// Guitar markers on skin and nails: each tip marker 25 % farther from the middle-joint marker
/// than the rig's tip, so the chord across the DIP is longer than the rig's straight finger in
/// every frame. Matched raw, that chord pinned the DIP straight (the guitar takes onto Xbot:
/// most DIPs did not move); in the rig's proportions the DIP follows the truth.
#[test]
fn a_tip_chord_longer_than_the_rigs_finger_still_bends_the_dip() {
    let ch = load_bytes(&synth_glb(&SynthOptions { tips: false, ..Default::default() }), "s.glb").unwrap();
    let truth = synth_truth(&ch, Side::Left, 120);
    let (take, layout) = virtual_take(&ch, Side::Left, &truth, Markers::Guitar, 1.0);
    let frames: Vec<Vec<Option<Vec3>>> = (0..take.n_frames())
        .map(|f| {
            (0..take.n_markers())
                .map(|m| {
                    let name = &take.markers[m];
                    let p = take.get(f, m)?;
                    let Some(stem) = name.strip_suffix("_3").filter(|s| *s != "THUMB") else {
                        return Some(p);
                    };
                    let mid = take.get(f, take.marker_index(&format!("{stem}_1")).unwrap())?;
                    Some(mid + (p - mid) * 1.25)
                })
                .collect()
        })
        .collect();
    let long = Take::from_mm(take.markers.clone(), take.rate_hz, frames).unwrap();
    let fit = fit_hand(&ch, &long, &layout, &FitOptions::default(), Work::none()).unwrap();
    let h = ch.hand(Side::Left).unwrap();
    for finger in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Pinky] {
        let dip = h.finger(finger).bones[2];
        let k = fit.bones.iter().position(|b| *b == dip).unwrap();
        let err: f32 =
            fit.rotations[k].iter().enumerate().map(|(f, q)| angle_deg(*q, truth[f][&dip])).sum::<f32>()
                / truth.len() as f32;
        let range =
            fit.rotations[k].iter().map(|q| angle_deg(*q, fit.rotations[k][0])).fold(0.0f32, f32::max);
        eprintln!("{finger:?} DIP: mean error {err:.2} deg, range {range:.1} deg");
        assert!(range > 5.0, "{finger:?}: the DIP does not move ({range:.2} deg)");
        assert!(err < 4.0, "{finger:?}: DIP error {err:.2} deg");
    }
}

/// A finger with no marker beyond its middle joint (a guitar take's missing fingertip): its PIP
/// flexes with its knuckle instead of staying where the first frame left it.
#[test]
fn a_finger_without_a_tip_marker_flexes_its_pip_with_its_knuckle() {
    let ch = load_bytes(&synth_glb(&SynthOptions { tips: false, ..Default::default() }), "s.glb").unwrap();
    let truth = synth_truth(&ch, Side::Left, 120);
    let (take, layout) = virtual_take(&ch, Side::Left, &truth, Markers::Guitar, 1.0);
    let keep: Vec<String> = take.markers.iter().filter(|m| *m != "MIDDLE_3").cloned().collect();
    let take = take.select_markers(&keep).unwrap();
    let layout = HandLayout {
        candidates: layout.candidates.iter().filter(|m| *m != "MIDDLE_3").cloned().collect(),
        places: layout.places.iter().filter(|(m, _)| m != "MIDDLE_3").cloned().collect(),
        ..layout
    };
    let fit = fit_hand(&ch, &take, &layout, &FitOptions::default(), Work::none()).unwrap();
    let h = ch.hand(Side::Left).unwrap();
    let range = |bone: usize| {
        let k = fit.bones.iter().position(|b| *b == bone).unwrap();
        fit.rotations[k].iter().map(|q| angle_deg(*q, fit.rotations[k][0])).fold(0.0f32, f32::max)
    };
    let (mcp, pip) = (range(h.finger(Finger::Middle).bones[0]), range(h.finger(Finger::Middle).bones[1]));
    eprintln!("middle without its tip: MCP range {mcp:.1} deg, PIP range {pip:.1} deg");
    assert!(mcp > 10.0, "{mcp}");
    assert!(pip > 0.5 * mcp, "the PIP stays put: {pip:.2} deg against the MCP's {mcp:.1}");
}
