//! A glTF's binary data, read and checked before any accessor is: every buffer against the data
//! that holds it (the GLB `BIN` chunk, a file, a `data:` URI), every buffer view against its
//! buffer, every accessor against its view (and its sparse indices and values against theirs),
//! and the accessors the loader reads against the component type and shape it reads them as.
//!
//! The gltf crate slices buffers without these checks: an accessor beyond its view reads as
//! empty, a count of 0 underflows, a component type it does not expect is an `unreachable!`
//! panic, and a count of 10^15 on a sparse accessor is that many items. The export copies the
//! input's views and accessors as they are, so a file that passes here cannot carry one of these
//! faults into the output. Every problem is collected ([`DataProblem`]) and refused at once
//! ([`super::RigError::Data`]).
//!
//! A buffer or image URI that is not `data:` names a file inside the character's folder
//! (`resolve_uri`): a URI with `..`, an absolute path, a scheme (`file:`, `http:`) or a link
//! leading out of the folder is refused, so a character cannot pack a file from elsewhere into
//! the export.

use std::path::{Path, PathBuf};

use gltf::accessor::{DataType, Dimensions};

use super::RigError;

/// One fault in a glTF's binary layout (see the module docs).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DataProblem {
    #[error("buffer {buffer} declares {declared} bytes but {holder} holds {actual}")]
    ShortBuffer { buffer: usize, declared: u64, actual: u64, holder: String },
    #[error("buffer view {view} spans bytes {start}..{end} of buffer {buffer}, which is {length} bytes long")]
    ViewOutsideBuffer { view: usize, buffer: usize, start: u64, end: u128, length: u64 },
    #[error("accessor {accessor} has count 0 (glTF requires at least 1)")]
    ZeroCount { accessor: usize },
    #[error("accessor {accessor} has count {count}, more than the {bytes} bytes of all the file's buffers")]
    CountTooLarge { accessor: usize, count: u64, bytes: u64 },
    #[error(
        "accessor {accessor}{part} ({count} elements of {element} bytes, stride {stride}, from byte {offset}) needs {need} bytes of buffer view {view}, which is {length} bytes long"
    )]
    OutsideView {
        accessor: usize,
        /// `""`, `" sparse indices"` or `" sparse values"`.
        part: &'static str,
        count: u64,
        element: u64,
        stride: u64,
        offset: u64,
        need: u128,
        view: usize,
        length: u64,
    },
    #[error(
        "accessor {accessor}'s elements are {element} bytes, more than the stride {stride} of buffer view {view}"
    )]
    StrideTooSmall { accessor: usize, element: u64, stride: u64, view: usize },
    #[error(
        "accessor {accessor} starts at byte {offset} of its buffer, not a multiple of its {size}-byte components"
    )]
    Misaligned { accessor: usize, offset: u64, size: u64 },
    #[error("accessor {accessor} is {found}, but {role} must be {want}")]
    WrongType { accessor: usize, role: String, found: String, want: &'static str },
    #[error("accessor {accessor} has {count} elements, but {role} needs {want}")]
    WrongCount { accessor: usize, role: String, count: u64, want: String },
}

/// Reads every buffer of `doc` (`blob` is the GLB `BIN` chunk, `base` resolves relative URIs) and
/// checks the layout ([`check`]); `source` is named in errors.
pub(crate) fn read_checked(
    doc: &gltf::Document,
    base: &Path,
    mut blob: Option<Vec<u8>>,
    source: &Path,
) -> Result<Vec<gltf::buffer::Data>, RigError> {
    let gerr = |message: String| RigError::Gltf { message, path: source.to_path_buf() };
    let mut problems = Vec::new();
    let mut buffers = Vec::new();
    for b in doc.buffers() {
        let (holder, raw_len) = match b.source() {
            gltf::buffer::Source::Bin => ("the GLB BIN chunk".to_string(), blob.as_ref().map(Vec::len)),
            gltf::buffer::Source::Uri(u) if u.starts_with("data:") => ("its data: URI".to_string(), None),
            gltf::buffer::Source::Uri(u) => (format!("the file {u}"), None),
        };
        let data = match b.source() {
            gltf::buffer::Source::Uri(u) if !u.starts_with("data:") => {
                let mut bytes = read_uri(base, u, source)?;
                // as the crate pads what it reads
                bytes.resize(bytes.len().next_multiple_of(4), 0);
                gltf::buffer::Data(bytes)
            }
            s => gltf::buffer::Data::from_source_and_blob(s, Some(base), &mut blob)
                .map_err(|e| gerr(format!("buffer {}: {e}", b.index())))?,
        };
        // the crate pads the data to 4 bytes; the chunk itself is what the file holds
        let actual = raw_len.unwrap_or(data.len()) as u64;
        if actual < b.length() as u64 {
            problems.push(DataProblem::ShortBuffer {
                buffer: b.index(),
                declared: b.length() as u64,
                actual,
                holder,
            });
        }
        buffers.push(data);
    }
    problems.extend(check(doc));
    if problems.is_empty() {
        Ok(buffers)
    } else {
        Err(RigError::Data { problems, path: source.to_path_buf() })
    }
}

/// Why a URI is not a file inside the character's folder.
fn refusal(decoded: &str) -> Option<&'static str> {
    let parts = || decoded.split(['/', '\\']);
    if let Some((scheme, _)) = decoded.split_once(':')
        && !scheme.contains(['/', '\\'])
    {
        return Some(match scheme.to_ascii_lowercase().as_str() {
            "file" => "uses the file: scheme",
            "http" | "https" => "names a web address",
            s if s.len() == 1 => "is an absolute path",
            _ => "uses a scheme other than data:",
        });
    }
    if decoded.starts_with(['/', '\\']) {
        return Some("is an absolute path");
    }
    if parts().any(|p| p == "..") {
        return Some("leads out of the character's folder (..)");
    }
    None
}

/// Percent-decoding of a URI's path (`%20` is a space); a `%` not followed by two hex digits
/// stays as it is.
pub(crate) fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && let (Some(h), Some(l)) =
                (b.get(i + 1).and_then(|&c| hex(c)), b.get(i + 2).and_then(|&c| hex(c)))
        {
            out.push(h << 4 | l);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The file a buffer or image URI (not `data:`) names inside the character's folder `base`, or
/// the refusal naming the URI: `..`, an absolute path, a scheme, or a path that leaves the folder
/// through a link. `source` is the character, named in the error.
pub(crate) fn resolve_uri(base: &Path, uri: &str, source: &Path) -> Result<PathBuf, RigError> {
    let refused = |why: &'static str| RigError::Uri { uri: uri.to_string(), why, path: source.to_path_buf() };
    let decoded = percent_decode(uri);
    if let Some(why) = refusal(&decoded) {
        return Err(refused(why));
    }
    let p = base.join(&decoded);
    // a link inside the folder may still lead out of it; a file that does not exist is the
    // read's error, named as such
    if let (Ok(real), Ok(root)) = (p.canonicalize(), base.canonicalize())
        && !real.starts_with(&root)
    {
        return Err(refused("leads out of the character's folder through a link"));
    }
    Ok(p)
}

/// Reads the file a buffer or image URI names ([`resolve_uri`], [`crate::io::input::CHARACTER_PART`]).
pub(crate) fn read_uri(base: &Path, uri: &str, source: &Path) -> Result<Vec<u8>, RigError> {
    let p = resolve_uri(base, uri, source)?;
    Ok(crate::io::read_input(&p, crate::io::input::CHARACTER_PART)?)
}

fn component_size(t: DataType) -> u64 {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

fn type_label(t: DataType, d: Dimensions) -> String {
    let c = match t {
        DataType::I8 => "BYTE",
        DataType::U8 => "UNSIGNED_BYTE",
        DataType::I16 => "SHORT",
        DataType::U16 => "UNSIGNED_SHORT",
        DataType::U32 => "UNSIGNED_INT",
        DataType::F32 => "FLOAT",
    };
    let d = match d {
        Dimensions::Scalar => "SCALAR",
        Dimensions::Vec2 => "VEC2",
        Dimensions::Vec3 => "VEC3",
        Dimensions::Vec4 => "VEC4",
        Dimensions::Mat2 => "MAT2",
        Dimensions::Mat3 => "MAT3",
        Dimensions::Mat4 => "MAT4",
    };
    format!("{d} {c}")
}

/// The layout problems of `doc` whose buffers are the declared lengths (see the module docs).
fn check(doc: &gltf::Document) -> Vec<DataProblem> {
    let mut problems = Vec::new();
    for v in doc.views() {
        let (start, len) = (v.offset() as u64, v.length() as u64);
        let end = start as u128 + len as u128;
        let buffer_len = v.buffer().length() as u64;
        if end > buffer_len as u128 {
            problems.push(DataProblem::ViewOutsideBuffer {
                view: v.index(),
                buffer: v.buffer().index(),
                start,
                end,
                length: buffer_len,
            });
        }
    }
    let total_bytes: u64 = doc.buffers().map(|b| b.length() as u64).sum();
    for a in doc.accessors() {
        let i = a.index();
        let (count, element) = (a.count() as u64, a.size() as u64);
        if count == 0 {
            problems.push(DataProblem::ZeroCount { accessor: i });
            continue;
        }
        if count > total_bytes {
            problems.push(DataProblem::CountTooLarge { accessor: i, count, bytes: total_bytes });
            continue;
        }
        let size = component_size(a.data_type());
        if let Some(v) = a.view() {
            let offset = a.offset() as u64;
            let stride = v.stride().map_or(element, |s| s as u64);
            if stride < element {
                problems.push(DataProblem::StrideTooSmall { accessor: i, element, stride, view: v.index() });
            } else if let Some(p) = outside(i, "", &v, offset, count, element, stride) {
                problems.push(p);
            }
            let start = v.offset() as u64 + offset;
            if !offset.is_multiple_of(size) || !start.is_multiple_of(size) {
                problems.push(DataProblem::Misaligned { accessor: i, offset: start, size });
            }
        }
        if let Some(s) = a.sparse() {
            let n = s.count() as u64;
            if n == 0 || n > count {
                problems.push(DataProblem::WrongCount {
                    accessor: i,
                    role: format!("its sparse part of {count} elements"),
                    count: n,
                    want: format!("1 to {count}"),
                });
                continue;
            }
            let index_size = s.indices().index_type().size() as u64;
            let parts = [
                (" sparse indices", s.indices().view(), s.indices().offset() as u64, index_size),
                (" sparse values", s.values().view(), s.values().offset() as u64, element),
            ];
            for (part, v, offset, el) in parts {
                if let Some(p) = outside(i, part, &v, offset, n, el, el) {
                    problems.push(p);
                }
            }
        }
    }
    problems.extend(check_roles(doc));
    problems
}

/// The problem of an accessor part of `count` elements of `element` bytes, `stride` apart, from
/// `offset` in `view`, when it does not fit.
fn outside(
    accessor: usize,
    part: &'static str,
    view: &gltf::buffer::View,
    offset: u64,
    count: u64,
    element: u64,
    stride: u64,
) -> Option<DataProblem> {
    let need = offset as u128 + stride as u128 * (count as u128 - 1) + element as u128;
    let length = view.length() as u64;
    (need > length as u128).then_some(DataProblem::OutsideView {
        accessor,
        part,
        count,
        element,
        stride,
        offset,
        need,
        view: view.index(),
        length,
    })
}

const FLOAT_OR_NORMALISED: &[DataType] =
    &[DataType::F32, DataType::I8, DataType::U8, DataType::I16, DataType::U16];

/// The accessors the loader reads, as the type it reads them as.
fn check_roles(doc: &gltf::Document) -> Vec<DataProblem> {
    let mut problems = Vec::new();
    let mut want = |a: gltf::Accessor, role: String, dims: Dimensions, types: &[DataType], label| {
        if a.dimensions() != dims || !types.contains(&a.data_type()) {
            problems.push(DataProblem::WrongType {
                accessor: a.index(),
                role,
                found: type_label(a.data_type(), a.dimensions()),
                want: label,
            });
            return false;
        }
        true
    };
    let mut counts = Vec::new();
    for anim in doc.animations() {
        for ch in anim.channels() {
            let s = ch.sampler();
            let role = |what: &str| format!("the {what} of animation {} sampler {}", anim.index(), s.index());
            let input_ok =
                want(s.input(), role("input"), Dimensions::Scalar, &[DataType::F32], "SCALAR FLOAT");
            use gltf::animation::Property;
            let (dims, types, label) = match ch.target().property() {
                Property::Translation | Property::Scale => {
                    (Dimensions::Vec3, &[DataType::F32][..], "VEC3 FLOAT")
                }
                Property::Rotation => {
                    (Dimensions::Vec4, FLOAT_OR_NORMALISED, "VEC4 FLOAT or normalised integers")
                }
                Property::MorphTargetWeights => {
                    (Dimensions::Scalar, FLOAT_OR_NORMALISED, "SCALAR FLOAT or normalised integers")
                }
            };
            let output_ok = want(s.output(), role("output"), dims, types, label);
            if input_ok && output_ok {
                let per_key = match s.interpolation() {
                    gltf::animation::Interpolation::CubicSpline => 3,
                    _ => 1,
                };
                let (n_in, n_out) = (s.input().count() as u64, s.output().count() as u64);
                let weights = ch.target().property() == Property::MorphTargetWeights;
                let ok = if weights { n_out.is_multiple_of(per_key * n_in) } else { n_out == per_key * n_in };
                if !ok {
                    counts.push(DataProblem::WrongCount {
                        accessor: s.output().index(),
                        role: role("output"),
                        count: n_out,
                        want: if weights {
                            format!("a multiple of {}", per_key * n_in)
                        } else {
                            format!("{} (its input's {n_in} keys)", per_key * n_in)
                        },
                    });
                }
            }
        }
    }
    for skin in doc.skins() {
        if let Some(a) = skin.inverse_bind_matrices() {
            let role = format!("the inverseBindMatrices of skin {}", skin.index());
            let (n, joints) = (a.count() as u64, skin.joints().len() as u64);
            if want(a.clone(), role.clone(), Dimensions::Mat4, &[DataType::F32], "MAT4 FLOAT") && n < joints {
                counts.push(DataProblem::WrongCount {
                    accessor: a.index(),
                    role,
                    count: n,
                    want: format!("one a joint ({joints})"),
                });
            }
        }
    }
    for mesh in doc.meshes() {
        for p in mesh.primitives() {
            let role = |what: &str| format!("the {what} of mesh {} primitive {}", mesh.index(), p.index());
            use gltf::Semantic;
            for (sem, a) in p.attributes() {
                match sem {
                    Semantic::Positions => {
                        want(a, role("POSITION"), Dimensions::Vec3, &[DataType::F32], "VEC3 FLOAT");
                    }
                    Semantic::Normals => {
                        want(a, role("NORMAL"), Dimensions::Vec3, &[DataType::F32], "VEC3 FLOAT");
                    }
                    Semantic::Joints(0) => {
                        let t = [DataType::U8, DataType::U16];
                        want(
                            a,
                            role("JOINTS_0"),
                            Dimensions::Vec4,
                            &t,
                            "VEC4 UNSIGNED_BYTE or UNSIGNED_SHORT",
                        );
                    }
                    Semantic::Weights(0) => {
                        let t = [DataType::F32, DataType::U8, DataType::U16];
                        want(
                            a,
                            role("WEIGHTS_0"),
                            Dimensions::Vec4,
                            &t,
                            "VEC4 FLOAT or normalised unsigned integers",
                        );
                    }
                    _ => {}
                }
            }
            if let Some(a) = p.indices() {
                let t = [DataType::U8, DataType::U16, DataType::U32];
                want(
                    a,
                    role("indices"),
                    Dimensions::Scalar,
                    &t,
                    "SCALAR UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT",
                );
            }
        }
    }
    problems.extend(counts);
    problems
}
