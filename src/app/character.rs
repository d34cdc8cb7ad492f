//! The character as the app draws it: every skin's meshes as one skinned mesh with its node
//! hierarchy, and the finger rotations fitted to the shown reconstruction (the character view;
//! the export goes through [`crate::ops::character`]).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::app::engine::{CharacterFile, EngineError, Reconstruction};
use crate::layout::{HandLayout, Side};
use crate::work::Work;

/// The character as the character view draws it: every skin's meshes as one skinned mesh,
/// the node hierarchy with its rest pose, and the hand bone to look at.
#[derive(Debug, Clone)]
pub struct CharacterModel {
    pub mesh: Arc<crate::render::SkinnedMesh>,
    pub parents: Vec<Option<usize>>,
    pub rest: Vec<crate::rig::character::Trs>,
    pub joints: Vec<usize>,
    pub inverse_bind: Vec<glam::Mat4>,
    /// The hand bone of each side found, for framing the view.
    pub hands: Vec<(Side, usize)>,
    /// Per hand: the mesh vertices bound mostly to the hand bone or a bone below it (its
    /// fingers), what "frame hand" frames.
    pub hand_vertices: Vec<(Side, Vec<u32>)>,
}

/// Fitted finger rotations: per bone (node index), its local rotation per frame.
#[derive(Debug, Clone)]
pub struct FingerAnimation {
    pub set: Vec<String>,
    pub bones: Vec<(usize, Vec<glam::Quat>)>,
    /// Mean fit residual, mm.
    pub residual_mm: f32,
    /// The fit's warnings (frame ranges with coincident or collinear alignment markers).
    pub warnings: Vec<String>,
}

/// Loads a character for drawing.
pub fn character_model(c: &CharacterFile) -> Result<CharacterModel, EngineError> {
    use crate::render::{SkinVertex, SkinnedMesh};
    let source = c.path.clone().unwrap_or_else(|| PathBuf::from(&c.name));
    let base = source.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    let ch = crate::rig::Character::from_slice(&c.bytes, &base, &source).map_err(EngineError::failed)?;
    // every skin used by a node, in node order; their joint lists are concatenated so that all
    // skinned meshes draw as one mesh with one joint-matrix buffer
    let mut skins: Vec<usize> = Vec::new();
    for n in &ch.nodes {
        if let Some(s) = n.skin
            && !skins.contains(&s)
        {
            skins.push(s);
        }
    }
    if skins.is_empty() {
        return Err(EngineError::Failed(format!("{} has no skinned mesh", c.name)));
    }
    let (mut joints, mut inverse_bind) = (Vec::new(), Vec::new());
    let mut mesh = SkinnedMesh::default();
    for &si in &skins {
        let skin = &ch.skins[si];
        let joint_base = joints.len() as u32;
        joints.extend(skin.joints.iter().copied());
        // a missing inverse bind matrix is the identity (glTF's default)
        inverse_bind
            .extend((0..skin.joints.len()).map(|k| skin.inverse_bind.get(k).copied().unwrap_or_default()));
        for n in ch.nodes.iter().filter(|n| n.skin == Some(si)) {
            let Some(mi) = n.mesh else { continue };
            for p in &ch.meshes[mi].primitives {
                if p.joints.len() != p.positions.len() || p.weights.len() != p.positions.len() {
                    continue;
                }
                // a weighted joint index outside this skin would bind to another skin's joint
                let n_skin = skin.joints.len();
                if p.joints
                    .iter()
                    .zip(&p.weights)
                    .any(|(j, w)| (0..4).any(|k| w[k] != 0.0 && j[k] as usize >= n_skin))
                {
                    continue;
                }
                let base = mesh.vertices.len() as u32;
                for (i, pos) in p.positions.iter().enumerate() {
                    let j = p.joints[i].map(|x| joint_base + x as u32);
                    mesh.vertices.push(SkinVertex {
                        pos: *pos,
                        normal: p.normals.get(i).copied().unwrap_or([0.0, 1.0, 0.0]),
                        joints: j,
                        weights: p.weights[i],
                    });
                }
                if p.indices.is_empty() {
                    mesh.indices.extend(base..base + p.positions.len() as u32);
                } else {
                    mesh.indices.extend(p.indices.iter().map(|i| base + i));
                }
            }
        }
    }
    mesh.n_joints = joints.len();
    if mesh.indices.is_empty() {
        return Err(EngineError::Failed(format!("{} has no skinned triangles", c.name)));
    }
    let parents: Vec<Option<usize>> = ch.nodes.iter().map(|n| n.parent).collect();
    let hands: Vec<(Side, usize)> = ch.hands.iter().map(|h| (h.side, h.hand)).collect();
    let hand_vertices =
        hands.iter().map(|&(side, hand)| (side, hand_vertices(&mesh, &joints, &parents, hand))).collect();
    Ok(CharacterModel {
        mesh: Arc::new(mesh),
        parents,
        rest: ch.nodes.iter().map(|n| n.rest).collect(),
        joints,
        inverse_bind,
        hands,
        hand_vertices,
    })
}

/// The vertices whose largest weight is on `hand` or a node below it.
fn hand_vertices(
    mesh: &crate::render::SkinnedMesh,
    joints: &[usize],
    parents: &[Option<usize>],
    hand: usize,
) -> Vec<u32> {
    let below = |mut n: usize| {
        for _ in 0..parents.len() {
            if n == hand {
                return true;
            }
            match parents.get(n).copied().flatten() {
                Some(p) => n = p,
                None => return false,
            }
        }
        false
    };
    let in_hand: Vec<bool> = joints.iter().map(|&j| below(j)).collect();
    (0..mesh.vertices.len() as u32)
        .filter(|&i| {
            let v = &mesh.vertices[i as usize];
            let k = (0..4).max_by(|&a, &b| v.weights[a].total_cmp(&v.weights[b])).unwrap_or(0);
            in_hand.get(v.joints[k] as usize).copied().unwrap_or(false)
        })
        .collect()
}

impl CharacterModel {
    /// World matrices of every node at frame `f` of `anim` (rest pose where it has no key).
    pub fn world(&self, anim: Option<&FingerAnimation>, f: usize) -> Vec<glam::Mat4> {
        self.world_of(anim.as_slice(), f)
    }

    /// World matrices at frame `f` of several animations (each hand's fitted fingers): a bone
    /// takes the first one's keys that has some, else its rest pose.
    pub fn world_of(&self, anims: &[&FingerAnimation], f: usize) -> Vec<glam::Mat4> {
        let local: Vec<glam::Mat4> = self
            .rest
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let rot = anims
                    .iter()
                    .find_map(|a| a.bones.iter().find(|(b, _)| *b == i))
                    .and_then(|(_, r)| r.get(f.min(r.len().saturating_sub(1))).copied())
                    .unwrap_or(t.rotation);
                glam::Mat4::from_scale_rotation_translation(t.scale, rot, t.translation)
            })
            .collect();
        crate::render::scene::world_matrices(&self.parents, &local)
    }

    /// Centre and radius (mm) of the hand's posed mesh on `side` (the first hand found when
    /// the character has none on that side): the skinned positions of its vertices, or the
    /// bone's origin where no vertex is bound to the hand.
    pub fn hand_bounds(&self, world: &[glam::Mat4], side: Side) -> Option<(glam::Vec3, f32)> {
        let (_, hand) = *self.hands.iter().find(|(s, _)| *s == side).or(self.hands.first())?;
        let verts = self.hand_vertices.iter().find(|(s, _)| *s == side).or(self.hand_vertices.first());
        let joints = self.joint_matrices(world);
        let pts: Vec<glam::Vec3> = verts
            .map(|(_, v)| v.as_slice())
            .unwrap_or_default()
            .iter()
            .map(|&i| {
                let v = &self.mesh.vertices[i as usize];
                let p = glam::Vec3::from_array(v.pos);
                (0..4)
                    .map(|k| {
                        let m = joints.get(v.joints[k] as usize).copied().unwrap_or_default();
                        m.transform_point3(p) * v.weights[k]
                    })
                    .sum::<glam::Vec3>()
                    * 1000.0
            })
            .collect();
        crate::app::camera::bounds_of(&pts)
            .or_else(|| world.get(hand).map(|m| (m.w_axis.truncate() * 1000.0, 100.0)))
    }

    /// The mean of every joint's position (mm): where the body is, to look at a hand from
    /// outside it.
    pub fn body_center(&self, world: &[glam::Mat4]) -> glam::Vec3 {
        let pts: Vec<glam::Vec3> =
            self.joints.iter().filter_map(|&j| world.get(j)).map(|m| m.w_axis.truncate() * 1000.0).collect();
        pts.iter().sum::<glam::Vec3>() / pts.len().max(1) as f32
    }

    /// Joint matrices of the skin from world matrices.
    pub fn joint_matrices(&self, world: &[glam::Mat4]) -> Vec<glam::Mat4> {
        self.joints
            .iter()
            .enumerate()
            .map(|(k, &j)| {
                world.get(j).copied().unwrap_or_default()
                    * self.inverse_bind.get(k).copied().unwrap_or_default()
            })
            .collect()
    }
}

/// Fits the character's fingers to a reconstruction (the character view's animation).
pub fn fit_fingers(
    character: &CharacterFile,
    r: &Reconstruction,
    layout: &HandLayout,
    work: Work<'_>,
) -> Result<FingerAnimation, EngineError> {
    let source = character.path.clone().unwrap_or_else(|| PathBuf::from(&character.name));
    let base = source.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    let ch =
        crate::rig::Character::from_slice(&character.bytes, &base, &source).map_err(EngineError::failed)?;
    let f = crate::rig::fit::fit_hand(&ch, &r.synth, layout, &crate::rig::fit::FitOptions::default(), work)
        .map_err(EngineError::failed)?;
    let (mean, _) = f.residual_stats();
    Ok(FingerAnimation {
        set: r.set.clone(),
        bones: f.bones.iter().copied().zip(f.rotations).collect(),
        residual_mm: mean,
        warnings: f.alignment_warnings.iter().map(|w| w.to_string()).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// "Frame hand" looks at the hand's mesh: on the generated character and on Xbot, its
    /// centre is within the hand's reach of the wrist, and the body's centre is outside it.
    #[test]
    fn the_hand_bounds_hold_the_hand_mesh_not_the_body() {
        use crate::rig::synth::{SynthOptions, synth_glb};
        let mut models = vec![(
            "synth".to_string(),
            CharacterFile {
                name: "x.glb".into(),
                path: None,
                bytes: Arc::new(synth_glb(&SynthOptions::default())),
            },
        )];
        let xbot =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/gltf/threejs_Xbot.glb");
        // real data, as tests/common.rs's shared_data: skipped where missing, except under CI
        match std::fs::read(&xbot) {
            Ok(bytes) => models.push((
                "xbot".into(),
                CharacterFile { name: "Xbot.glb".into(), path: Some(xbot), bytes: Arc::new(bytes) },
            )),
            Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
                panic!("CI=true and {}: {e}", xbot.display())
            }
            Err(_) => eprintln!("skipping Xbot: {} is missing", xbot.display()),
        }
        for (what, c) in models {
            let m = character_model(&c).unwrap();
            let world = m.world(None, 0);
            for &(side, hand) in &m.hands {
                let (c, r) = m.hand_bounds(&world, side).unwrap();
                let wrist = world[hand].w_axis.truncate() * 1000.0;
                let body = m.body_center(&world);
                eprintln!(
                    "{what} {side:?}: hand centre {c:.0} mm, wrist {wrist:.0}, radius {r:.0}, body {body:.0}"
                );
                // a hand is 10-30 cm long: its box's half-diagonal is a few cm to 20 cm
                assert!(r > 20.0 && r < 250.0, "{what} {side:?}: radius {r} mm");
                assert!(c.distance(wrist) < r + 1.0, "{what} {side:?}: centre {c} vs wrist {wrist}, r {r}");
                // the body's centre lies outside the framed sphere
                assert!(
                    c.distance(body) > r,
                    "{what} {side:?}: the hand {c} (r {r}) is framed on the body {body}"
                );
            }
        }
    }

    #[test]
    fn every_skin_of_a_character_is_drawn() {
        use crate::rig::synth::{SynthOptions, synth_glb};
        let model = |o: &SynthOptions| {
            let c = CharacterFile { name: "x.glb".into(), path: None, bytes: Arc::new(synth_glb(o)) };
            character_model(&c).unwrap()
        };
        let one = model(&SynthOptions::default());
        let two = model(&SynthOptions { split_skin: true, ..Default::default() });
        assert_eq!(two.mesh.indices.len(), 2 * one.mesh.indices.len());
        assert_eq!(two.joints.len(), 2 * one.joints.len());
        assert_eq!(two.mesh.n_joints, two.joints.len());
        assert_eq!(two.inverse_bind.len(), two.joints.len());
        // each vertex of the second skin's mesh is bound to the same node, with that node's
        // inverse bind matrix, as its copy in the first skin's mesh
        let rest_world = two.world(None, 0);
        let n = one.mesh.vertices.len();
        for i in 0..n {
            let (a, b) =
                (two.mesh.vertices[i].joints[0] as usize, two.mesh.vertices[n + i].joints[0] as usize);
            assert_ne!(a, b);
            assert_eq!(two.joints[a], two.joints[b]);
            let m = rest_world[two.joints[b]] * two.inverse_bind[b];
            assert!(m.abs_diff_eq(glam::Mat4::IDENTITY, 1e-4), "{m}");
        }
    }
}
