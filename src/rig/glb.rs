//! The crate's one GLB writer: a glTF document built object by object (accessors over a binary
//! buffer, nodes, meshes, skins, animations, a scene) and the GLB container around it. The demo
//! mannequin ([`crate::demo::character_glb`]) and the test characters of [`super::synth`] are
//! written with it; [`super::export`] uses its [`container`].
//!
//! * Every buffer view starts 4-byte aligned in the one buffer, and the `BIN` chunk is padded to
//!   a multiple of 4 (glTF requires both).
//! * Accessor `min`/`max` are optional per accessor ([`Bounds`]); integer components get integer
//!   bounds.
//! * Animations are LINEAR, one sampler per channel.
//!
//! The JSON comes in two flavours ([`Document`]) that hold the same content and differ only in
//! formatting: [`json::Root`] (gltf-json's typed document: keys in its structs' order, `f32`
//! numbers in their shortest form) and [`Plain`] (a `serde_json` tree: keys sorted, `f32`
//! numbers widened to `f64` and printed with all of their digits). Each caller keeps one so
//! that its bytes stay fixed: the demo character is part of the seeded demo data, which must
//! not change by a single bit. The tests check that both flavours read back alike.

use std::borrow::Cow;
use std::collections::BTreeMap;

use gltf::json;
use json::accessor::{ComponentType, Type};
use json::animation::Property;
use json::buffer::Target;
use json::validation::{Checked::Valid, USize64};
use serde_json::Value;
#[cfg(any(test, feature = "testkit"))]
use serde_json::{Map, json};

/// Wraps a JSON chunk and a `BIN` chunk in the GLB container (12-byte header, chunk headers,
/// each chunk padded to 4 bytes).
pub fn container(json: Vec<u8>, bin: Vec<u8>) -> Vec<u8> {
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(bin)),
    };
    glb.to_vec().expect("writing GLB to memory cannot fail")
}

/// A component type of accessor data.
pub trait Component: Copy {
    const TYPE: ComponentType;
    /// Appends the little-endian bytes.
    fn put(self, out: &mut Vec<u8>);
    fn as_f64(self) -> f64;
}

impl Component for f32 {
    const TYPE: ComponentType = ComponentType::F32;
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
}

impl Component for u16 {
    const TYPE: ComponentType = ComponentType::U16;
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
}

impl Component for u8 {
    const TYPE: ComponentType = ComponentType::U8;
    fn put(self, out: &mut Vec<u8>) {
        out.push(self);
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
}

/// The `min` and `max` of an accessor.
#[cfg_attr(not(any(test, feature = "testkit")), allow(dead_code))] // used by the test characters
#[derive(Debug, Clone, PartialEq)]
pub enum Bounds {
    /// Left out (glTF requires them only on `POSITION` and animation inputs).
    None,
    /// Per component over the data.
    OfData,
    /// As given, per component.
    Given(Vec<f64>, Vec<f64>),
}

/// A buffer view over `[offset, offset + length)` of the one buffer, with one accessor on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Accessor {
    pub offset: usize,
    pub length: usize,
    pub target: Option<Target>,
    pub count: usize,
    pub component: ComponentType,
    pub type_: Type,
    /// `(min, max)`, already as JSON numbers.
    pub bounds: Option<(Value, Value)>,
}

/// A node; indices refer to the document's nodes, meshes and skins.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Node {
    pub name: String,
    pub translation: Option<[f32; 3]>,
    /// `[x, y, z, w]`.
    pub rotation: Option<[f32; 4]>,
    /// Left out of the JSON when empty.
    pub children: Vec<usize>,
    pub mesh: Option<usize>,
    pub skin: Option<usize>,
}

/// A vertex attribute of a mesh primitive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attribute {
    Position,
    Normal,
    Joints0,
    Weights0,
}

impl Attribute {
    fn semantic(self) -> json::mesh::Semantic {
        match self {
            Attribute::Position => json::mesh::Semantic::Positions,
            Attribute::Normal => json::mesh::Semantic::Normals,
            Attribute::Joints0 => json::mesh::Semantic::Joints(0),
            Attribute::Weights0 => json::mesh::Semantic::Weights(0),
        }
    }

    #[cfg_attr(not(any(test, feature = "testkit")), allow(dead_code))] // used by the test characters
    fn key(self) -> &'static str {
        match self {
            Attribute::Position => "POSITION",
            Attribute::Normal => "NORMAL",
            Attribute::Joints0 => "JOINTS_0",
            Attribute::Weights0 => "WEIGHTS_0",
        }
    }
}

/// A mesh of one triangle-list primitive.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub name: String,
    /// `(attribute, accessor)`.
    pub attributes: Vec<(Attribute, usize)>,
    pub indices: Option<usize>,
    pub material: Option<usize>,
}

/// A skin: joint nodes, the accessor of their inverse bind matrices, the skeleton root.
#[derive(Debug, Clone, PartialEq)]
pub struct Skin {
    pub name: String,
    pub joints: Vec<usize>,
    pub inverse_bind_matrices: usize,
    pub skeleton: usize,
}

/// One LINEAR channel: key times (`input` accessor) and values (`output`) driving `node`'s `path`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Channel {
    pub node: usize,
    pub path: Property,
    pub input: usize,
    pub output: usize,
}

/// A named animation.
#[derive(Debug, Clone, PartialEq)]
pub struct Animation {
    pub name: String,
    pub channels: Vec<Channel>,
}

/// A glTF document the builder fills: each method appends one object and returns its index.
pub trait Document {
    /// An empty document whose asset names `generator`.
    fn new(generator: &str) -> Self;
    /// Appends a buffer view and its accessor; returns the accessor's index.
    fn accessor(&mut self, a: Accessor) -> usize;
    fn node(&mut self, n: Node) -> usize;
    fn mesh(&mut self, m: Mesh) -> usize;
    fn skin(&mut self, s: Skin) -> usize;
    fn animation(&mut self, a: Animation) -> usize;
    /// Appends a scene and makes it the default one.
    fn scene(&mut self, name: &str, nodes: Vec<usize>) -> usize;
    /// Lists `names` as used and required.
    #[cfg_attr(not(any(test, feature = "testkit")), allow(dead_code))] // used by the test characters
    fn require_extensions(&mut self, names: &[String]);
    /// The JSON text, with the one buffer of `byte_length` bytes (the `BIN` chunk).
    fn to_json(self, byte_length: usize) -> Vec<u8>;
}

/// Builds a document and its binary buffer as it goes.
pub struct GlbBuilder<D: Document> {
    /// Objects go in through [`Document`]'s methods, or the flavour's own where the two
    /// flavours have no common method (materials).
    pub doc: D,
    bin: Vec<u8>,
}

impl<D: Document> GlbBuilder<D> {
    pub fn new(generator: &str) -> Self {
        GlbBuilder { doc: D::new(generator), bin: Vec::new() }
    }

    fn pad(&mut self) {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
    }

    /// Appends `data` as a new buffer view (4-byte aligned) with an accessor on it; `type_`
    /// must have `N` components.
    pub fn accessor<T: Component, const N: usize>(
        &mut self,
        data: &[[T; N]],
        type_: Type,
        target: Option<Target>,
        bounds: Bounds,
    ) -> usize {
        self.pad();
        let offset = self.bin.len();
        let mut lo = vec![f64::INFINITY; N];
        let mut hi = vec![f64::NEG_INFINITY; N];
        for e in data {
            for (c, x) in e.iter().enumerate() {
                lo[c] = lo[c].min(x.as_f64());
                hi[c] = hi[c].max(x.as_f64());
                x.put(&mut self.bin);
            }
        }
        let int = matches!(T::TYPE, ComponentType::U8 | ComponentType::U16);
        let numbers = |v: Vec<f64>| {
            Value::Array(
                v.into_iter()
                    .map(|x| {
                        if int {
                            Value::from(x as u64)
                        } else {
                            serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
                        }
                    })
                    .collect(),
            )
        };
        let bounds = match bounds {
            Bounds::None => None,
            Bounds::OfData => Some((numbers(lo), numbers(hi))),
            Bounds::Given(lo, hi) => Some((numbers(lo), numbers(hi))),
        };
        self.doc.accessor(Accessor {
            offset,
            length: self.bin.len() - offset,
            target,
            count: data.len(),
            component: T::TYPE,
            type_,
            bounds,
        })
    }

    /// The GLB bytes.
    pub fn finish(mut self) -> Vec<u8> {
        self.pad();
        let text = self.doc.to_json(self.bin.len());
        container(text, self.bin)
    }
}

impl Document for json::Root {
    fn new(generator: &str) -> Self {
        json::Root {
            asset: json::Asset {
                generator: Some(generator.into()),
                version: "2.0".into(),
                copyright: None,
                extensions: None,
                extras: Default::default(),
                min_version: None,
            },
            ..Default::default()
        }
    }

    fn accessor(&mut self, a: Accessor) -> usize {
        let view = self.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64(a.length as u64),
            byte_offset: Some(USize64(a.offset as u64)),
            byte_stride: None,
            name: None,
            target: a.target.map(Valid),
            extensions: None,
            extras: Default::default(),
        });
        let (min, max) = a.bounds.unzip();
        self.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(a.count as u64),
            component_type: Valid(json::accessor::GenericComponentType(a.component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(a.type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
        .value()
    }

    fn node(&mut self, n: Node) -> usize {
        let children: Vec<json::Index<json::Node>> =
            n.children.iter().map(|&c| json::Index::new(c as u32)).collect();
        self.push(json::Node {
            name: Some(n.name),
            translation: n.translation,
            rotation: n.rotation.map(json::scene::UnitQuaternion),
            children: (!children.is_empty()).then_some(children),
            mesh: n.mesh.map(|m| json::Index::new(m as u32)),
            skin: n.skin.map(|s| json::Index::new(s as u32)),
            ..Default::default()
        })
        .value()
    }

    fn mesh(&mut self, m: Mesh) -> usize {
        let attributes: BTreeMap<_, _> =
            m.attributes.iter().map(|&(a, i)| (Valid(a.semantic()), json::Index::new(i as u32))).collect();
        self.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: Some(m.name),
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: m.indices.map(|i| json::Index::new(i as u32)),
                material: m.material.map(|i| json::Index::new(i as u32)),
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        })
        .value()
    }

    fn skin(&mut self, s: Skin) -> usize {
        self.push(json::Skin {
            extensions: None,
            extras: Default::default(),
            inverse_bind_matrices: Some(json::Index::new(s.inverse_bind_matrices as u32)),
            joints: s.joints.iter().map(|&j| json::Index::new(j as u32)).collect(),
            name: Some(s.name),
            skeleton: Some(json::Index::new(s.skeleton as u32)),
        })
        .value()
    }

    fn animation(&mut self, a: Animation) -> usize {
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        for c in &a.channels {
            samplers.push(json::animation::Sampler {
                extensions: None,
                extras: Default::default(),
                input: json::Index::new(c.input as u32),
                interpolation: Valid(json::animation::Interpolation::Linear),
                output: json::Index::new(c.output as u32),
            });
            channels.push(json::animation::Channel {
                sampler: json::Index::new(samplers.len() as u32 - 1),
                target: json::animation::Target {
                    extensions: None,
                    extras: Default::default(),
                    node: json::Index::new(c.node as u32),
                    path: Valid(c.path),
                },
                extensions: None,
                extras: Default::default(),
            });
        }
        self.push(json::Animation {
            extensions: None,
            extras: Default::default(),
            channels,
            name: Some(a.name),
            samplers,
        })
        .value()
    }

    fn scene(&mut self, name: &str, nodes: Vec<usize>) -> usize {
        let scene = self.push(json::Scene {
            extensions: None,
            extras: Default::default(),
            name: Some(name.into()),
            nodes: nodes.iter().map(|&n| json::Index::new(n as u32)).collect(),
        });
        self.scene = Some(scene);
        scene.value()
    }

    fn require_extensions(&mut self, names: &[String]) {
        self.extensions_used = names.to_vec();
        self.extensions_required = names.to_vec();
    }

    fn to_json(mut self, byte_length: usize) -> Vec<u8> {
        self.push(json::Buffer {
            byte_length: USize64(byte_length as u64),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        });
        json::serialize::to_vec(&self).expect("glTF JSON serialises")
    }
}

/// A document as `serde_json` values (see the module documentation for how it formats); the
/// test characters of [`crate::rig::synth`] use it.
#[cfg(any(test, feature = "testkit"))]
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plain {
    asset: Value,
    accessors: Vec<Value>,
    views: Vec<Value>,
    nodes: Vec<Value>,
    meshes: Vec<Value>,
    skins: Vec<Value>,
    animations: Vec<Value>,
    scenes: Vec<Value>,
    scene: Option<usize>,
    extensions: Vec<String>,
    /// Objects without a builder method, appended as they come.
    pub materials: Vec<Value>,
}

#[cfg(any(test, feature = "testkit"))]
fn push(v: &mut Vec<Value>, x: Value) -> usize {
    v.push(x);
    v.len() - 1
}

#[cfg(any(test, feature = "testkit"))]
impl Document for Plain {
    fn new(generator: &str) -> Self {
        Plain { asset: json!({"version": "2.0", "generator": generator}), ..Default::default() }
    }

    fn accessor(&mut self, a: Accessor) -> usize {
        let mut view = json!({"buffer": 0, "byteOffset": a.offset, "byteLength": a.length});
        if let Some(t) = a.target {
            view["target"] = json!(t);
        }
        let view = push(&mut self.views, view);
        let mut acc = json!({
            "bufferView": view,
            "componentType": a.component.as_gl_enum(),
            "count": a.count,
            "type": a.type_,
        });
        if let Some((min, max)) = a.bounds {
            acc["min"] = min;
            acc["max"] = max;
        }
        push(&mut self.accessors, acc)
    }

    fn node(&mut self, n: Node) -> usize {
        let mut v = json!({"name": n.name});
        if let Some(t) = n.translation {
            v["translation"] = json!(t);
        }
        if let Some(r) = n.rotation {
            v["rotation"] = json!(r);
        }
        if !n.children.is_empty() {
            v["children"] = json!(n.children);
        }
        if let Some(m) = n.mesh {
            v["mesh"] = json!(m);
        }
        if let Some(s) = n.skin {
            v["skin"] = json!(s);
        }
        push(&mut self.nodes, v)
    }

    fn mesh(&mut self, m: Mesh) -> usize {
        let attributes: Map<String, Value> =
            m.attributes.iter().map(|&(a, i)| (a.key().to_string(), json!(i))).collect();
        let mut primitive = json!({"attributes": attributes});
        if let Some(i) = m.indices {
            primitive["indices"] = json!(i);
        }
        if let Some(i) = m.material {
            primitive["material"] = json!(i);
        }
        push(&mut self.meshes, json!({"name": m.name, "primitives": [primitive]}))
    }

    fn skin(&mut self, s: Skin) -> usize {
        let v = json!({
            "name": s.name,
            "joints": s.joints,
            "inverseBindMatrices": s.inverse_bind_matrices,
            "skeleton": s.skeleton,
        });
        push(&mut self.skins, v)
    }

    fn animation(&mut self, a: Animation) -> usize {
        let samplers: Vec<Value> = a
            .channels
            .iter()
            .map(|c| json!({"input": c.input, "output": c.output, "interpolation": "LINEAR"}))
            .collect();
        let channels: Vec<Value> = a
            .channels
            .iter()
            .enumerate()
            .map(|(s, c)| json!({"sampler": s, "target": {"node": c.node, "path": c.path}}))
            .collect();
        push(&mut self.animations, json!({"name": a.name, "samplers": samplers, "channels": channels}))
    }

    fn scene(&mut self, name: &str, nodes: Vec<usize>) -> usize {
        let i = push(&mut self.scenes, json!({"name": name, "nodes": nodes}));
        self.scene = Some(i);
        i
    }

    fn require_extensions(&mut self, names: &[String]) {
        self.extensions = names.to_vec();
    }

    fn to_json(self, byte_length: usize) -> Vec<u8> {
        let mut doc = Map::new();
        doc.insert("asset".into(), self.asset);
        for (key, list) in [
            ("accessors", self.accessors),
            ("bufferViews", self.views),
            ("nodes", self.nodes),
            ("meshes", self.meshes),
            ("materials", self.materials),
            ("skins", self.skins),
            ("animations", self.animations),
            ("scenes", self.scenes),
        ] {
            if !list.is_empty() {
                doc.insert(key.into(), Value::Array(list));
            }
        }
        if let Some(s) = self.scene {
            doc.insert("scene".into(), json!(s));
        }
        if !self.extensions.is_empty() {
            doc.insert("extensionsUsed".into(), json!(self.extensions));
            doc.insert("extensionsRequired".into(), json!(self.extensions));
        }
        doc.insert("buffers".into(), json!([{"byteLength": byte_length}]));
        serde_json::to_vec(&doc).expect("JSON serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same small skinned, animated character in the given flavour.
    fn sample<D: Document>() -> Vec<u8> {
        let mut b = GlbBuilder::<D>::new("glb test");
        let root = b.doc.node(Node {
            name: "root".into(),
            translation: Some([0.0, 1.0, 0.0]),
            children: vec![1],
            ..Default::default()
        });
        let tip = b.doc.node(Node {
            name: "tip".into(),
            translation: Some([0.1, 0.2, 0.3]),
            rotation: Some([0.0, 0.0, 0.38268343, 0.9238795]),
            ..Default::default()
        });
        let positions = [[0.0f32, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.1]];
        let pos = b.accessor(&positions, Type::Vec3, Some(Target::ArrayBuffer), Bounds::OfData);
        let nrm = b.accessor(&[[0.0f32, 1.0, 0.0]; 3], Type::Vec3, Some(Target::ArrayBuffer), Bounds::None);
        let jnt = b.accessor(&[[1u8, 0, 0, 0]; 3], Type::Vec4, Some(Target::ArrayBuffer), Bounds::None);
        let wgt =
            b.accessor(&[[1.0f32, 0.0, 0.0, 0.0]; 3], Type::Vec4, Some(Target::ArrayBuffer), Bounds::None);
        let idx =
            b.accessor(&[[0u16], [1], [2]], Type::Scalar, Some(Target::ElementArrayBuffer), Bounds::OfData);
        let ibm = b.accessor(&[glam::Mat4::IDENTITY.to_cols_array(); 2], Type::Mat4, None, Bounds::None);
        let skin = b.doc.skin(Skin {
            name: "skin".into(),
            joints: vec![root, tip],
            inverse_bind_matrices: ibm,
            skeleton: root,
        });
        let mesh = b.doc.mesh(Mesh {
            name: "mesh".into(),
            attributes: vec![
                (Attribute::Position, pos),
                (Attribute::Normal, nrm),
                (Attribute::Joints0, jnt),
                (Attribute::Weights0, wgt),
            ],
            indices: Some(idx),
            material: None,
        });
        let body = b.doc.node(Node {
            name: "body".into(),
            mesh: Some(mesh),
            skin: Some(skin),
            ..Default::default()
        });
        let times = b.accessor(&[[0.0f32], [0.5]], Type::Scalar, None, Bounds::Given(vec![0.0], vec![0.5]));
        let rot = b.accessor(&[[0.0f32, 0.0, 0.0, 1.0]; 2], Type::Vec4, None, Bounds::None);
        let shift = b.accessor(&[[0.0f32, 1.0, 0.0], [0.0, 1.1, 0.0]], Type::Vec3, None, Bounds::None);
        b.doc.animation(Animation {
            name: "move".into(),
            channels: vec![
                Channel { node: tip, path: Property::Rotation, input: times, output: rot },
                Channel { node: root, path: Property::Translation, input: times, output: shift },
            ],
        });
        b.doc.scene("Scene", vec![root, body]);
        b.finish()
    }

    /// Whether two JSON values hold the same content, numbers compared as `f32`.
    fn same(a: &Value, b: &Value) -> bool {
        match (a, b) {
            (Value::Number(x), Value::Number(y)) => {
                x.as_f64().map(|v| v as f32) == y.as_f64().map(|v| v as f32)
            }
            (Value::Array(x), Value::Array(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same(x, y))
            }
            (Value::Object(x), Value::Object(y)) => {
                x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
            }
            _ => a == b,
        }
    }

    #[test]
    fn both_flavours_write_the_same_document() {
        let (typed, plain) = (sample::<json::Root>(), sample::<Plain>());
        let (t, p) = (gltf::Glb::from_slice(&typed).unwrap(), gltf::Glb::from_slice(&plain).unwrap());
        assert_eq!(t.bin, p.bin);
        assert_eq!(t.bin.as_ref().unwrap().len() % 4, 0);
        let (tj, pj): (Value, Value) =
            (serde_json::from_slice(&t.json).unwrap(), serde_json::from_slice(&p.json).unwrap());
        assert!(same(&tj, &pj), "typed {tj}\nplain {pj}");
        // the formatting differs as documented
        assert_ne!(t.json, p.json);
        for bytes in [&typed, &plain] {
            let (doc, buffers, _) = gltf::import_slice(bytes).unwrap();
            let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
            let reader = prim.reader(|b| Some(&buffers[b.index()]));
            assert_eq!(reader.read_positions().unwrap().nth(1), Some([0.1, 0.0, 0.0]));
            assert_eq!(reader.read_indices().unwrap().into_u32().collect::<Vec<_>>(), [0, 1, 2]);
            let anim = doc.animations().next().unwrap();
            assert_eq!(anim.channels().count(), 2);
            assert_eq!(doc.default_scene().unwrap().nodes().count(), 2);
        }
    }

    #[test]
    fn both_flavours_list_required_extensions() {
        fn json_of<D: Document>() -> Value {
            let mut b = GlbBuilder::<D>::new("t");
            b.doc.require_extensions(&["KHR_x".into()]);
            serde_json::from_slice(&gltf::Glb::from_slice(&b.finish()).unwrap().json).unwrap()
        }
        let (t, p) = (json_of::<json::Root>(), json_of::<Plain>());
        assert!(same(&t, &p), "typed {t}\nplain {p}");
        assert_eq!(t["extensionsRequired"], json!(["KHR_x"]));
        assert_eq!(t["extensionsUsed"], json!(["KHR_x"]));
    }

    #[test]
    fn views_are_aligned_and_bounds_follow_the_component() {
        let mut b = GlbBuilder::<Plain>::new("t");
        let a = b.accessor(&[[1u8], [2], [3]], Type::Scalar, None, Bounds::OfData);
        let c = b.accessor(&[[-1.5f32], [2.0]], Type::Scalar, None, Bounds::OfData);
        assert_eq!((a, c), (0, 1));
        assert_eq!(b.doc.views[1]["byteOffset"], json!(4));
        assert_eq!(b.doc.accessors[0]["max"], json!([3]));
        assert_eq!(b.doc.accessors[1]["min"], json!([-1.5]));
        let glb = b.finish();
        let g = gltf::Glb::from_slice(&glb).unwrap();
        assert_eq!(g.bin.unwrap().len(), 12);
    }
}
