//! Exporting the fitted fingers: a copy of the input glTF/GLB with the finger rotations added.
//!
//! The input JSON document is kept as it is (as a `serde_json::Value`, so every property,
//! extension and extra survives); new objects are built with `gltf::json` types and appended:
//! one buffer view for key times, one for rotations, accessors (with `min`/`max`), and either a
//! new named animation or, with [`ExportOptions::merge_into`], new channels in an existing
//! animation (its channels on the fitted finger bones are replaced; its other channels stay).
//!
//! * All buffers are packed into one binary buffer (the GLB `BIN` chunk, or `<out>.bin` next
//!   to a `.gltf`); external image files are embedded as buffer views. Offsets stay 4-aligned.
//! * Rotation channels only, LINEAR, quaternions normalised and sign-continuous, times strictly
//!   increasing in seconds (frame `f` at `f / rate_hz`, [`key_times_s`], which refuses a take
//!   too long for `f32` seconds at its rate), plus [`ExportOptions::time_offset_s`] (a key
//!   before 0 s is refused). Merged: the body animation's own finite, strictly increasing key
//!   times, the fit sampled at `t - offset` with slerp (default offset: the animation's first
//!   key time), held at its ends; the capture's frames outside the animation's range are added
//!   as keys at their own times, extending it, and counted in the report ([`Timing`]): a
//!   capture longer than the body animation keeps every frame, where dropping them would lose
//!   finger motion without a word, and refusing would leave no way to merge such a take.
//! * [`ExportOptions::simplify_deg`] drops keys that linear interpolation of the kept neighbours
//!   reproduces within the tolerance (degrees).
//! * Files are written to a temporary file in the target folder ([`crate::io::atomic::stage`]),
//!   checked ([`export_checked`]: the read-back and the validator) and only then renamed. No
//!   output may be the input or a file it refers to, nor anything but a regular file
//!   ([`crate::io::refuse_outputs`]), and a `.gltf`'s `.bin` may replace only the buffer of the
//!   glTF file already at the output ([`refuse_foreign_buffer`]).

use std::path::{Path, PathBuf};

use glam::Quat;
use gltf::json;
use json::validation::{Checked, USize64};
use serde::Serialize;
use serde_json::{Value, json};

use super::RigError;
use super::character::Character;
use super::fit::{HandFit, angle_deg, make_continuous};

/// How to add the fitted animation.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// Name of the new animation (ignored with `merge_into`).
    pub name: String,
    /// Merge into this existing animation, resampled onto its timeline.
    pub merge_into: Option<String>,
    /// Drop keys reproduced by interpolation within this many degrees.
    pub simplify_deg: Option<f32>,
    /// Seconds added to the capture's times (its first frame at 0 s) to give a key's time
    /// ([`Timing`]). `None`: 0 for a new animation; with `merge_into`, the animation's first
    /// key time (the capture's first frame at the animation's start).
    pub time_offset_s: Option<f64>,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions { name: "fingers".into(), merge_into: None, simplify_deg: None, time_offset_s: None }
    }
}

/// How one fitted hand's capture lies on the time line of the animation written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Timing {
    pub side: crate::layout::Side,
    pub frames: usize,
    pub rate_hz: f64,
    /// Seconds added to the capture's times: a frame `f` (0-based) has its key at
    /// `f / rate_hz + offset_s`.
    pub offset_s: f64,
    /// Whether the offset was asked for ([`ExportOptions::time_offset_s`]) or assumed.
    pub offset_given: bool,
    /// The key times of the capture's first and last frame (s).
    pub capture_s: [f64; 2],
    /// With a merge: how the capture and the animation overlap.
    pub merged: Option<MergeTiming>,
}

/// The capture against the animation it is merged into.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MergeTiming {
    pub animation: String,
    /// The animation's first and last key time (s).
    pub animation_s: [f64; 2],
    /// Where the capture (after the offset) and the animation overlap; `None` when they do not.
    pub overlap_s: Option<[f64; 2]>,
    /// The capture's frames outside the animation's range, as inclusive 1-based ranges (frame 1
    /// is the capture's first): kept as finger keys at their own times, which extend the
    /// animation, never dropped.
    pub outside: Vec<[usize; 2]>,
    pub outside_frames: usize,
    /// The animation's key times outside the capture, where the fingers hold the capture's
    /// first or last pose.
    pub held_keys: usize,
}

/// `frames 1–30 and 2901–3000`.
fn frame_ranges(ranges: &[[usize; 2]]) -> String {
    let one =
        |r: &[usize; 2]| if r[0] == r[1] { format!("{}", r[0]) } else { format!("{}–{}", r[0], r[1]) };
    let parts: Vec<String> = ranges.iter().map(one).collect();
    let word = if ranges.len() == 1 && ranges[0][0] == ranges[0][1] { "frame" } else { "frames" };
    match parts.as_slice() {
        [] => String::new(),
        [a] => format!("{word} {a}"),
        [init @ .., last] => format!("{word} {} and {last}", init.join(", ")),
    }
}

impl std::fmt::Display for Timing {
    /// One line: the capture's span, the offset and where it came from; merged, the overlap and
    /// the frames outside the animation.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [c0, c1] = self.capture_s;
        let from = match (&self.merged, self.offset_given) {
            (_, true) => "as given".to_string(),
            (Some(m), false) => {
                format!("assumed: the capture's first frame at the start of {:?}", m.animation)
            }
            (None, false) => "assumed: the capture's first frame at 0 s".to_string(),
        };
        write!(
            f,
            "timing: capture {} frames at {:.2}–{:.2} s (time offset {:.3} s, {from})",
            self.frames, c0, c1, self.offset_s
        )?;
        let Some(m) = &self.merged else { return Ok(()) };
        let [a0, a1] = m.animation_s;
        match m.overlap_s {
            Some([o0, o1]) => {
                write!(f, "; overlap with {:?} ({a0:.2}–{a1:.2} s): {o0:.2}–{o1:.2} s", m.animation)?
            }
            None => write!(f, "; no overlap with {:?} ({a0:.2}–{a1:.2} s)", m.animation)?,
        }
        if m.outside_frames > 0 {
            write!(
                f,
                "; {} ({} frames) fall outside {:?} ({a0:.2}–{a1:.2} s), kept as finger keys extending it to {:.2}–{:.2} s",
                frame_ranges(&m.outside),
                m.outside_frames,
                m.animation,
                c0.min(a0),
                c1.max(a1)
            )?;
        }
        if m.held_keys > 0 {
            write!(f, "; the fingers hold the capture's end poses over {} of its keys", m.held_keys)?;
        }
        Ok(())
    }
}

/// What was written.
#[derive(Debug, Clone, Serialize)]
pub struct ExportReport {
    pub out: PathBuf,
    /// `.bin` written beside a `.gltf`.
    pub bin: Option<PathBuf>,
    pub animation: String,
    pub merged: bool,
    /// Rotation channels added.
    pub channels: usize,
    /// Keys written over all channels.
    pub keys: usize,
    /// Channels of the merged animation that were replaced (all paths on the finger bones).
    pub replaced_channels: usize,
    /// Per fitted hand: where its capture lies on the animation's time line.
    pub timing: Vec<Timing>,
}

/// An I/O error of writing `path` as a [`RigError::Write`] on it.
fn write_error(path: &Path, e: crate::io::IoError) -> RigError {
    match e {
        crate::io::IoError::Write { path, cause } => RigError::Write { path, cause },
        other => {
            RigError::Write { path: path.to_path_buf(), cause: std::io::Error::other(other.to_string()) }
        }
    }
}

/// Writes the temp of `path` ([`crate::io::atomic::stage`]: a temporary file unique per call in
/// the same folder, renamed by its `commit`).
fn stage_file(path: &Path, bytes: &[u8]) -> Result<crate::io::atomic::Staged, RigError> {
    crate::io::atomic::stage(path, |w| w.write_all(bytes)).map_err(|e| write_error(path, e))
}

fn commit(staged: crate::io::atomic::Staged, path: &Path) -> Result<(), RigError> {
    staged.commit().map_err(|e| write_error(path, e))
}

/// [`stage_file`] and [`commit`] at once.
#[cfg(test)]
fn write_file(path: &Path, bytes: &[u8]) -> Result<(), RigError> {
    commit(stage_file(path, bytes)?, path)
}

/// Refuses a `.gltf` output whose `.bin` exists and is not its own: a file that no buffer of
/// the glTF file already at `out` names. Rewriting an export replaces its buffer; a user's
/// unrelated `.bin` stays. Other outputs pass.
pub fn refuse_foreign_buffer(out: &Path) -> Result<(), crate::io::OutputRefused> {
    let files = written_files(out);
    let [_, bin] = &files[..] else { return Ok(()) };
    if std::fs::symlink_metadata(bin).is_err() {
        return Ok(());
    }
    let bin_name = bin.file_name().map(|n| n.to_string_lossy().into_owned());
    // only a regular file is read (a FIFO would never end): anything else is refused anyway
    let regular = std::fs::symlink_metadata(out).is_ok_and(|m| m.is_file());
    let doc: Option<Value> = regular
        .then(|| crate::io::read_input(out, crate::io::input::CHARACTER).ok())
        .flatten()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let names = doc
        .as_ref()
        .and_then(|d| d.get("buffers")?.as_array().cloned())
        .unwrap_or_default()
        .into_iter()
        .filter_map(|b| Some(super::buffers::percent_decode(b.get("uri")?.as_str()?)));
    if names.into_iter().any(|n| Some(n) == bin_name) {
        return Ok(());
    }
    Err(crate::io::OutputRefused::ForeignBuffer { bin: bin.clone(), path: out.to_path_buf() })
}

/// The files [`export`] writes for `out`: the file itself, and beside a `.gltf` its `.bin`.
pub fn written_files(out: &Path) -> Vec<PathBuf> {
    let gltf = out.extension().is_some_and(|e| e.eq_ignore_ascii_case("gltf"));
    let mut v = vec![out.to_path_buf()];
    if gltf {
        v.push(out.with_extension("bin"));
    }
    v
}

/// The files a glTF document refers to (buffers and images not embedded as `data:` URIs),
/// resolved inside the document's folder `base` (a URI leading elsewhere is refused,
/// [`super::buffers::resolve_uri`]); `source` is the document, named in errors.
fn referenced_files(doc: &Value, base: &Path, source: &Path) -> Result<Vec<PathBuf>, RigError> {
    ["buffers", "images"]
        .iter()
        .filter_map(|k| doc.get(*k).and_then(Value::as_array))
        .flatten()
        .filter_map(|o| o.get("uri").and_then(Value::as_str))
        .filter(|u| !u.starts_with("data:"))
        .map(|u| super::buffers::resolve_uri(base, u, source))
        .collect()
}

/// Why a take's frames have no strictly increasing `f32` key times ([`key_times_s`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KeyTimesError {
    #[error(
        "frame {frame} at {rate_hz} Hz ({time_s} s) rounds to the key time of frame {} ({previous_s} s): glTF key times are f32 seconds, which keep at most {frame} frames apart at this rate, and the take has {frames}",
        frame - 1
    )]
    Repeated { frame: usize, frames: usize, rate_hz: f64, time_s: f64, previous_s: f32 },
    #[error(
        "frame {frame} at {rate_hz} Hz is at {time_s:e} s, beyond the largest f32 (glTF key times are f32 seconds): at most {frame} frames fit at this rate, and the take has {frames}"
    )]
    Overflow { frame: usize, frames: usize, rate_hz: f64, time_s: f64 },
    #[error(
        "a time offset of {offset_s} s puts {} ({before} of {frames} frames at {rate_hz} Hz) before 0 s, where glTF has no key times: the offset must be at least 0",
        frame_ranges(&[[1, *before]])
    )]
    BeforeZero { offset_s: f64, before: usize, frames: usize, rate_hz: f64 },
    #[error("the time offset must be a finite number of seconds, got {offset_s}")]
    OffsetNotFinite { offset_s: f64 },
}

/// The key time of every frame of a take of `frames` frames at `rate_hz`: frame `f` at the
/// `f32` nearest to `f / rate_hz` seconds (glTF key times are `f32`).
///
/// Rounding is monotonic, so the times never decrease; they are strictly increasing as long as
/// the `f32` spacing at the take's end is finer than a frame, and then each is within half a
/// frame of its true time. Past that (1024 s at 10 kHz, 36 h at 120 Hz) or where a time
/// overflows `f32` (a rate below 3e-39 Hz), two frames would share a key time or one would be
/// infinite. Nudging them apart would play the take at the wrong speed, so the take is
/// refused, naming the first frame without a time of its own.
pub fn key_times_s(frames: usize, rate_hz: f64) -> Result<Vec<f32>, KeyTimesError> {
    offset_key_times_s(frames, rate_hz, 0.0)
}

/// [`key_times_s`] shifted by `offset_s` seconds: frame `f` at the `f32` nearest to
/// `f / rate_hz + offset_s`. A frame before 0 s is refused (glTF key times are at least 0), as
/// is an offset that is not finite.
pub fn offset_key_times_s(frames: usize, rate_hz: f64, offset_s: f64) -> Result<Vec<f32>, KeyTimesError> {
    if !offset_s.is_finite() {
        return Err(KeyTimesError::OffsetNotFinite { offset_s });
    }
    let before = (0..frames).take_while(|&f| f as f64 / rate_hz + offset_s < 0.0).count();
    if before > 0 {
        return Err(KeyTimesError::BeforeZero { offset_s, before, frames, rate_hz });
    }
    let mut times = Vec::with_capacity(frames);
    for f in 0..frames {
        let exact = f as f64 / rate_hz + offset_s;
        let t = exact as f32;
        if !t.is_finite() {
            return Err(KeyTimesError::Overflow { frame: f, frames, rate_hz, time_s: exact });
        }
        if let Some(&previous_s) = times.last()
            && t <= previous_s
        {
            return Err(KeyTimesError::Repeated { frame: f, frames, rate_hz, time_s: exact, previous_s });
        }
        times.push(t);
    }
    Ok(times)
}

/// Keys of one channel.
struct Keys {
    times: Vec<f32>,
    rots: Vec<Quat>,
}

fn sample(rots: &[Quat], rate_hz: f64, t: f64) -> Quat {
    let x = (t * rate_hz).clamp(0.0, (rots.len() - 1) as f64);
    let i = x.floor() as usize;
    let j = (i + 1).min(rots.len() - 1);
    let a = (x - i as f64) as f32;
    rots[i].slerp(rots[j], a).normalize()
}

/// Greedy key reduction: a key is dropped when slerp between the last kept key and the next
/// key reproduces it and every key dropped since within `tol_deg` (segments capped at 256).
fn simplify(k: Keys, tol_deg: f32) -> Keys {
    let n = k.times.len();
    if n <= 2 {
        return k;
    }
    let mut keep = vec![0usize];
    let mut i = 1;
    while i < n - 1 {
        let a = *keep.last().expect("starts with one");
        let next = i + 1;
        let ok = next - a <= 256
            && (a + 1..next).all(|m| {
                let u = (k.times[m] - k.times[a]) / (k.times[next] - k.times[a]);
                angle_deg(k.rots[a].slerp(k.rots[next], u), k.rots[m]) <= tol_deg
            });
        if !ok {
            keep.push(i);
        }
        i += 1;
    }
    keep.push(n - 1);
    Keys {
        times: keep.iter().map(|&i| k.times[i]).collect(),
        rots: keep.iter().map(|&i| k.rots[i]).collect(),
    }
}

/// Where a key's rotation comes from: a capture frame, or the capture sampled at a time (s,
/// the capture's own clock, its first frame at 0), held at its ends.
enum At {
    Frame(usize),
    Capture(f64),
}

/// One fit's key times and what each samples.
struct Line {
    times: Vec<f32>,
    at: Vec<At>,
}

/// The key times of `fit`: its frames at their times plus `offset_s` (default 0), or merged
/// into `merge`, the animation's own finite, strictly increasing key times (the capture sampled
/// at `t - offset_s`, default offset the animation's first key time) with the capture's frames
/// outside the animation's range added at their own times, before and after it.
fn timeline(
    fit: &HandFit,
    merge: Option<&super::character::Animation>,
    offset_s: Option<f64>,
) -> Result<(Line, Timing), KeyTimesError> {
    let n = fit.n_frames();
    let span = |o: f64| [o, o + n.saturating_sub(1) as f64 / fit.rate_hz];
    let Some(a) = merge else {
        let o = offset_s.unwrap_or(0.0);
        let times = offset_key_times_s(n, fit.rate_hz, o)?;
        let timing = Timing {
            side: fit.side,
            frames: n,
            rate_hz: fit.rate_hz,
            offset_s: o,
            offset_given: offset_s.is_some(),
            capture_s: span(o),
            merged: None,
        };
        return Ok((Line { times, at: (0..n).map(At::Frame).collect() }, timing));
    };
    let mut body: Vec<f32> =
        a.channels.iter().max_by_key(|c| c.times.len()).map(|c| c.times.clone()).unwrap_or_default();
    // the body's times as they are where valid: finite, strictly increasing
    body.retain(|t| t.is_finite());
    body.dedup_by(|x, y| *x <= *y);
    if body.is_empty() {
        body.push(0.0);
    }
    let (first, last) = (body[0], *body.last().expect("not empty"));
    let o = offset_s.unwrap_or((first as f64).max(0.0));
    let own = offset_key_times_s(n, fit.rate_hz, o)?;
    let before: Vec<usize> = (0..n).filter(|&f| own[f] < first).collect();
    let after: Vec<usize> = (0..n).filter(|&f| own[f] > last).collect();
    let mut times: Vec<f32> = before.iter().map(|&f| own[f]).collect();
    let mut at: Vec<At> = before.iter().map(|&f| At::Frame(f)).collect();
    times.extend(&body);
    at.extend(body.iter().map(|&t| At::Capture(t as f64 - o)));
    times.extend(after.iter().map(|&f| own[f]));
    at.extend(after.iter().map(|&f| At::Frame(f)));
    let capture_s = span(o);
    let (a0, a1) = (first as f64, last as f64);
    let overlap_s =
        (capture_s[0] <= a1 && capture_s[1] >= a0).then(|| [capture_s[0].max(a0), capture_s[1].min(a1)]);
    let mut outside = Vec::new();
    if let (Some(&f0), Some(&f1)) = (before.first(), before.last()) {
        outside.push([f0 + 1, f1 + 1]);
    }
    if let (Some(&f0), Some(&f1)) = (after.first(), after.last()) {
        outside.push([f0 + 1, f1 + 1]);
    }
    let held_keys = body.iter().filter(|&&t| (t as f64) < capture_s[0] || (t as f64) > capture_s[1]).count();
    let timing = Timing {
        side: fit.side,
        frames: n,
        rate_hz: fit.rate_hz,
        offset_s: o,
        offset_given: offset_s.is_some(),
        capture_s,
        merged: Some(MergeTiming {
            animation: a.name.clone().unwrap_or_default(),
            animation_s: [a0, a1],
            overlap_s,
            outside,
            outside_frames: before.len() + after.len(),
            held_keys,
        }),
    };
    Ok((Line { times, at }, timing))
}

fn mime_of(uri: &str) -> &'static str {
    let l = uri.to_ascii_lowercase();
    if l.ends_with(".png") {
        "image/png"
    } else if l.ends_with(".jpg") || l.ends_with(".jpeg") {
        "image/jpeg"
    } else if l.ends_with(".ktx2") {
        "image/ktx2"
    } else if l.ends_with(".webp") {
        "image/webp"
    } else {
        "application/octet-stream"
    }
}

fn pad4(v: &mut Vec<u8>) {
    while !v.len().is_multiple_of(4) {
        v.push(0);
    }
}

fn f32_json(v: f32) -> Value {
    json!(v as f64)
}

/// Exports `ch` (read from `input`) with the fitted hands to `out` (`.glb` or `.gltf`).
pub fn export(
    input: &Path,
    ch: &Character,
    fits: &[HandFit],
    opts: &ExportOptions,
    out: &Path,
) -> Result<ExportReport, RigError> {
    export_checked(input, ch, fits, opts, out, |_| Ok(()))
}

/// [`export`], with `check` run on the written file before it replaces `out`: on its error
/// no output is replaced and no temp is left. The file checked is the temp of `out`; a
/// `.gltf`'s buffer there is the temp of its `.bin` (the document renamed into place names
/// the `.bin` itself and is otherwise the same).
pub fn export_checked(
    input: &Path,
    ch: &Character,
    fits: &[HandFit],
    opts: &ExportOptions,
    out: &Path,
    check: impl FnOnce(&Path) -> Result<(), RigError>,
) -> Result<ExportReport, RigError> {
    let ext = out.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    let glb_out = match ext.as_str() {
        "glb" => true,
        "gltf" => false,
        _ => return Err(RigError::OutputKind { path: out.to_path_buf() }),
    };
    let bin_path = (!glb_out).then(|| out.with_extension("bin"));
    let gerr = |message: String| RigError::Gltf { message, path: input.to_path_buf() };
    let bytes = super::character::read_character(input)?;
    let (json_bytes, blob) = if bytes.starts_with(b"glTF") {
        let glb = gltf::binary::Glb::from_slice(&bytes).map_err(|e| gerr(e.to_string()))?;
        (glb.json.into_owned(), glb.bin.map(|b| b.into_owned()))
    } else {
        (bytes.clone(), None)
    };
    let mut doc: Value = serde_json::from_slice(&json_bytes).map_err(|e| gerr(e.to_string()))?;
    let base = input.parent().unwrap_or(Path::new("."));
    // the character and every file it refers to are read: no output may replace one of them
    let mut read = vec![input.to_path_buf()];
    read.extend(referenced_files(&doc, base, input)?);
    crate::io::refuse_outputs(&written_files(out), &read)?;
    refuse_foreign_buffer(out)?;
    let buffers = {
        // the loader's reading, which takes out the channels the crate cannot hold
        let (mut root, _) = super::character::parse_root(&json_bytes, input)?;
        root.extensions_required.clear();
        let d = gltf::Document::from_json(root).map_err(|e| gerr(format!("invalid glTF: {e}")))?;
        super::buffers::read_checked(&d, base, blob, input)?
    };

    // Pack every buffer into one.
    let mut bin: Vec<u8> = Vec::new();
    let mut offsets = Vec::new();
    for b in &buffers {
        pad4(&mut bin);
        offsets.push(bin.len() as u64);
        bin.extend_from_slice(&b.0);
    }
    let obj = doc.as_object_mut().ok_or_else(|| gerr("the JSON document is not an object".into()))?;
    if let Some(views) = obj.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for v in views {
            let b = v.get("buffer").and_then(Value::as_u64).unwrap_or(0) as usize;
            let off = v.get("byteOffset").and_then(Value::as_u64).unwrap_or(0);
            let base_off =
                *offsets.get(b).ok_or_else(|| gerr(format!("buffer view refers to missing buffer {b}")))?;
            v["buffer"] = json!(0);
            v["byteOffset"] = json!(off + base_off);
        }
    }
    // Embed external images.
    let mut new_views: Vec<Value> = Vec::new();
    let n_views0 = obj.get("bufferViews").and_then(Value::as_array).map_or(0, Vec::len);
    if let Some(images) = obj.get_mut("images").and_then(Value::as_array_mut) {
        for img in images {
            let Some(uri) = img.get("uri").and_then(Value::as_str).map(str::to_string) else { continue };
            if uri.starts_with("data:") {
                continue;
            }
            let data = super::buffers::read_uri(base, &uri, input)?;
            pad4(&mut bin);
            new_views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()}));
            bin.extend_from_slice(&data);
            let m = img.as_object_mut().expect("image is an object");
            m.remove("uri");
            m.insert("bufferView".into(), json!(n_views0 + new_views.len() - 1));
            if !m.contains_key("mimeType") {
                m.insert("mimeType".into(), json!(mime_of(&uri)));
            }
        }
    }

    // The channels to write.
    let merge_idx = match &opts.merge_into {
        Some(name) => Some(ch.animation_index(name).ok_or_else(|| {
            RigError::NoAnimation {
                name: name.clone(),
                valid: ch
                    .animations
                    .iter()
                    .enumerate()
                    .map(|(i, a)| a.name.clone().unwrap_or_else(|| format!("#{i}")))
                    .collect(),
                path: input.to_path_buf(),
            }
        })?),
        None => None,
    };
    let mut channels: Vec<(usize, Keys)> = Vec::new();
    let mut timing = Vec::new();
    for fit in fits {
        let merge = merge_idx.map(|ai| &ch.animations[ai]);
        let (line, t) = timeline(fit, merge, opts.time_offset_s)
            .map_err(|cause| RigError::KeyTimes { cause, path: out.to_path_buf() })?;
        timing.push(t);
        for (b, rots) in fit.bones.iter().zip(&fit.rotations) {
            let mut keys = Keys {
                times: line.times.clone(),
                rots: line
                    .at
                    .iter()
                    .map(|a| match *a {
                        At::Frame(f) => rots[f],
                        At::Capture(t) => sample(rots, fit.rate_hz, t),
                    })
                    .collect(),
            };
            for q in keys.rots.iter_mut() {
                *q = q.normalize();
            }
            make_continuous(&mut keys.rots);
            if let Some(tol) = opts.simplify_deg {
                keys = simplify(keys, tol);
            }
            channels.push((*b, keys));
        }
    }

    // Binary data and accessors for the keys.
    let accessors_len = obj.get("accessors").and_then(Value::as_array).map_or(0, Vec::len);
    let mut new_accessors: Vec<json::Accessor> = Vec::new();
    let mut times_data: Vec<u8> = Vec::new();
    let mut rot_data: Vec<u8> = Vec::new();
    let mut shared_times: Vec<(Vec<f32>, usize)> = Vec::new();
    let mut sampler_io: Vec<(usize, usize)> = Vec::new();
    let view_times = n_views0 + new_views.len();
    let view_rots = view_times + 1;
    let accessor =
        |view: usize, offset: usize, count: usize, ty: json::accessor::Type, min: Value, max: Value| {
            json::Accessor {
                buffer_view: Some(json::Index::new(view as u32)),
                byte_offset: Some(USize64(offset as u64)),
                count: USize64(count as u64),
                component_type: Checked::Valid(json::accessor::GenericComponentType(
                    json::accessor::ComponentType::F32,
                )),
                extensions: None,
                extras: Default::default(),
                type_: Checked::Valid(ty),
                min: Some(min),
                max: Some(max),
                name: None,
                normalized: false,
                sparse: None,
            }
        };
    let mut total_keys = 0;
    for (_, k) in &channels {
        let input_acc = match shared_times.iter().find(|(t, _)| *t == k.times) {
            Some((_, a)) => *a,
            None => {
                let off = times_data.len();
                for t in &k.times {
                    times_data.extend_from_slice(&t.to_le_bytes());
                }
                let a = accessors_len + new_accessors.len();
                new_accessors.push(accessor(
                    view_times,
                    off,
                    k.times.len(),
                    json::accessor::Type::Scalar,
                    json!([f32_json(k.times[0])]),
                    json!([f32_json(*k.times.last().expect("non-empty"))]),
                ));
                shared_times.push((k.times.clone(), a));
                a
            }
        };
        let off = rot_data.len();
        let mut mn = [f32::INFINITY; 4];
        let mut mx = [f32::NEG_INFINITY; 4];
        for q in &k.rots {
            let v = q.to_array();
            for c in 0..4 {
                rot_data.extend_from_slice(&v[c].to_le_bytes());
                mn[c] = mn[c].min(v[c]);
                mx[c] = mx[c].max(v[c]);
            }
        }
        let out_acc = accessors_len + new_accessors.len();
        new_accessors.push(accessor(
            view_rots,
            off,
            k.rots.len(),
            json::accessor::Type::Vec4,
            Value::Array(mn.iter().map(|v| f32_json(*v)).collect()),
            Value::Array(mx.iter().map(|v| f32_json(*v)).collect()),
        ));
        sampler_io.push((input_acc, out_acc));
        total_keys += k.times.len();
    }
    for (data, _) in [(&times_data, 0), (&rot_data, 1)] {
        pad4(&mut bin);
        new_views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()}));
        bin.extend_from_slice(data);
    }
    pad4(&mut bin);

    // Finger nodes that carry a matrix get TRS (a matrix node cannot be animated).
    if let Some(nodes) = obj.get_mut("nodes").and_then(Value::as_array_mut) {
        for (b, _) in &channels {
            let node = nodes[*b].as_object_mut().expect("node is an object");
            if node.remove("matrix").is_some() {
                let r = ch.nodes[*b].rest;
                node.insert("translation".into(), json!(r.translation.to_array()));
                node.insert("rotation".into(), json!(r.rotation.to_array()));
                node.insert("scale".into(), json!(r.scale.to_array()));
            }
        }
    }

    let new_channels: Vec<(usize, usize, usize)> =
        channels.iter().zip(&sampler_io).map(|((b, _), (i, o))| (*b, *i, *o)).collect();
    let finger_nodes: Vec<usize> = fits.iter().flat_map(|f| f.bones.iter().copied()).collect();
    let mut replaced = 0;
    let anim_name;
    let anims = obj.entry("animations").or_insert_with(|| json!([]));
    let anims = anims.as_array_mut().ok_or_else(|| gerr("animations is not an array".into()))?;
    match merge_idx {
        Some(ai) => {
            // Drop the finger channels and their samplers, re-index the rest. The channels are
            // edited as JSON, so the ones the loader skipped (a KHR_animation_pointer channel,
            // which the gltf crate cannot hold) and every unknown member stay as they were.
            let a = anims
                .get_mut(ai)
                .and_then(Value::as_object_mut)
                .ok_or_else(|| gerr(format!("animation {ai} is not an object")))?;
            let list = |a: &serde_json::Map<String, Value>, key: &str| {
                a.get(key).and_then(Value::as_array).cloned().unwrap_or_default()
            };
            let (old_channels, old_samplers) = (list(a, "channels"), list(a, "samplers"));
            let n_samplers = old_samplers.len();
            let sampler_of = |c: &Value| -> Result<usize, RigError> {
                c.get("sampler")
                    .and_then(Value::as_u64)
                    .map(|s| s as usize)
                    .filter(|&s| s < n_samplers)
                    .ok_or_else(|| gerr(format!("animation {ai}: a channel has no valid sampler")))
            };
            let on_finger = |c: &Value| {
                c["target"]["node"].as_u64().is_some_and(|n| finger_nodes.contains(&(n as usize)))
            };
            let keep: Vec<bool> = old_channels.iter().map(|c| !on_finger(c)).collect();
            replaced = keep.iter().filter(|k| !**k).count();
            let used: Vec<usize> = old_channels
                .iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(c, _)| sampler_of(c))
                .collect::<Result<_, _>>()?;
            let mut remap = vec![None; n_samplers];
            let mut samplers = Vec::new();
            for (i, s) in old_samplers.into_iter().enumerate() {
                if used.contains(&i) {
                    remap[i] = Some(samplers.len());
                    samplers.push(s);
                }
            }
            let mut chans = Vec::new();
            for (mut c, k) in old_channels.into_iter().zip(keep) {
                if k {
                    let s = remap[sampler_of(&c)?].expect("used sampler");
                    c["sampler"] = json!(s);
                    chans.push(c);
                }
            }
            let mut fresh = json::Animation {
                extensions: None,
                extras: Default::default(),
                channels: Vec::new(),
                name: None,
                samplers: Vec::new(),
            };
            push_channels(&mut fresh, &new_channels);
            let v = serde_json::to_value(&fresh).map_err(|e| gerr(e.to_string()))?;
            let first = samplers.len();
            for mut c in v["channels"].as_array().cloned().unwrap_or_default() {
                let s = c["sampler"].as_u64().expect("written above") as usize;
                c["sampler"] = json!(first + s);
                chans.push(c);
            }
            samplers.extend(v["samplers"].as_array().cloned().unwrap_or_default());
            anim_name = a.get("name").and_then(Value::as_str).unwrap_or_default().to_string();
            a.insert("channels".into(), Value::Array(chans));
            a.insert("samplers".into(), Value::Array(samplers));
        }
        None => {
            let mut a = json::Animation {
                extensions: None,
                extras: Default::default(),
                channels: Vec::new(),
                name: Some(opts.name.clone()),
                samplers: Vec::new(),
            };
            push_channels(&mut a, &new_channels);
            anim_name = opts.name.clone();
            anims.push(serde_json::to_value(&a).map_err(|e| gerr(e.to_string()))?);
        }
    }
    let acc = obj.entry("accessors").or_insert_with(|| json!([]));
    for a in &new_accessors {
        acc.as_array_mut()
            .expect("accessors is an array")
            .push(serde_json::to_value(a).map_err(|e| gerr(e.to_string()))?);
    }
    let views = obj.entry("bufferViews").or_insert_with(|| json!([]));
    views.as_array_mut().ok_or_else(|| gerr("bufferViews is not an array".into()))?.extend(new_views);
    let byte_length = bin.len();
    // the document with its one buffer, named `uri` beside a .gltf
    let mut text = |uri: Option<&Path>| {
        let mut buffer = json!({"byteLength": byte_length});
        if let Some(u) = uri {
            buffer["uri"] =
                json!(u.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
        }
        doc["buffers"] = json!([buffer]);
        serde_json::to_vec(&doc).map_err(|e| gerr(e.to_string()))
    };
    match &bin_path {
        None => {
            let staged = stage_file(out, &super::glb::container(text(None)?, bin))?;
            check(staged.temp())?;
            commit(staged, out)?;
        }
        Some(b) => {
            let staged_bin = stage_file(b, &bin)?;
            let probe = stage_file(out, &text(Some(staged_bin.temp()))?)?;
            check(probe.temp())?;
            drop(probe);
            let staged = stage_file(out, &text(Some(b))?)?;
            commit(staged_bin, b)?;
            commit(staged, out)?;
        }
    }
    Ok(ExportReport {
        out: out.to_path_buf(),
        bin: bin_path,
        animation: anim_name,
        merged: merge_idx.is_some(),
        channels: channels.len(),
        keys: total_keys,
        replaced_channels: replaced,
        timing,
    })
}

fn push_channels(a: &mut json::Animation, new: &[(usize, usize, usize)]) {
    for &(node, input, output) in new {
        let s = a.samplers.len();
        a.samplers.push(json::animation::Sampler {
            extensions: None,
            extras: Default::default(),
            input: json::Index::new(input as u32),
            interpolation: Checked::Valid(json::animation::Interpolation::Linear),
            output: json::Index::new(output as u32),
        });
        a.channels.push(json::animation::Channel {
            sampler: json::Index::new(s as u32),
            target: json::animation::Target {
                extensions: None,
                extras: Default::default(),
                node: json::Index::new(node as u32),
                path: Checked::Valid(json::animation::Property::Rotation),
            },
            extensions: None,
            extras: Default::default(),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fit of `frames` frames at 10 Hz (the rotations do not matter here).
    fn fit(frames: usize) -> HandFit {
        HandFit {
            side: crate::layout::Side::Right,
            rate_hz: 10.0,
            bones: vec![0],
            rotations: vec![vec![Quat::IDENTITY; frames]],
            residual_mm: vec![Some(0.0); frames],
            scale_rig_per_mm: 1.0,
            attachments: Vec::new(),
            held_frames: 0,
            marker_residual_mm: Vec::new(),
            mirrored: false,
            chirality_mm: None,
            dropped: Vec::new(),
            alignment_warnings: Vec::new(),
        }
    }

    /// A body animation keyed at 2.0, 2.1, ... 3.0 s.
    fn body() -> super::super::character::Animation {
        use super::super::character::{Animation, Channel, ChannelPath, Interpolation};
        let times: Vec<f32> = (0..=10).map(|i| 2.0 + i as f32 / 10.0).collect();
        let values = vec![0.0; 3 * times.len()];
        let c = Channel {
            node: 1,
            path: ChannelPath::Translation,
            interpolation: Interpolation::Linear,
            times,
            values,
        };
        Animation { name: Some("body".into()), channels: vec![c] }
    }

    #[test]
    fn a_capture_around_the_merged_animation_keeps_its_frames_before_and_after_it() {
        // 40 frames at 10 Hz from 1.5 s: frames 1-5 (1.5-1.9 s) before the body, 17-40 after
        let (line, t) = timeline(&fit(40), Some(&body()), Some(1.5)).unwrap();
        assert_eq!(line.times.len(), 5 + 11 + 24);
        assert!(line.times.windows(2).all(|w| w[0] < w[1]), "{:?}", line.times);
        assert_eq!(&line.times[..6], &[1.5, 1.6, 1.7, 1.8, 1.9, 2.0]);
        assert!(matches!(line.at[4], At::Frame(4)) && matches!(line.at[39], At::Frame(39)));
        assert!(matches!(line.at[5], At::Capture(c) if (c - 0.5).abs() < 1e-9));
        let m = t.merged.as_ref().unwrap();
        assert_eq!((m.outside.as_slice(), m.outside_frames, m.held_keys), (&[[1, 5], [17, 40]][..], 29, 0));
        assert_eq!(m.overlap_s, Some([2.0, 3.0]));
        assert_eq!(
            t.to_string(),
            "timing: capture 40 frames at 1.50–5.40 s (time offset 1.500 s, as given); overlap with \"body\" (2.00–3.00 s): 2.00–3.00 s; frames 1–5 and 17–40 (29 frames) fall outside \"body\" (2.00–3.00 s), kept as finger keys extending it to 1.50–5.40 s"
        );
        // by default the capture starts with the animation, at 2 s
        let (_, t) = timeline(&fit(40), Some(&body()), None).unwrap();
        assert_eq!((t.offset_s, t.offset_given), (2.0, false));
        assert_eq!(t.merged.unwrap().outside, [[12, 40]]);
        // a capture after the animation's end: no overlap, all its frames kept after it
        let (line, t) = timeline(&fit(3), Some(&body()), Some(10.0)).unwrap();
        assert_eq!(&line.times[11..], &[10.0, 10.1, 10.2]);
        let m = t.merged.unwrap();
        assert_eq!((m.overlap_s, m.outside.as_slice(), m.held_keys), (None, &[[1, 3]][..], 11));
        // a new animation: the frames at their times plus the offset, one frame named alone
        let (line, t) = timeline(&fit(2), None, Some(0.25)).unwrap();
        assert_eq!((line.times.as_slice(), t.capture_s), (&[0.25, 0.35][..], [0.25, 0.35]));
        assert_eq!(frame_ranges(&[[7, 7]]), "frame 7");
        assert_eq!(frame_ranges(&[[1, 30], [2901, 3000]]), "frames 1–30 and 2901–3000");
        let e = timeline(&fit(2), None, Some(-0.05)).err().unwrap();
        assert_eq!(e, KeyTimesError::BeforeZero { offset_s: -0.05, before: 1, frames: 2, rate_hz: 10.0 });
        assert!(e.to_string().starts_with("a time offset of -0.05 s puts frame 1 (1 of 2 frames"), "{e}");
    }

    #[test]
    fn simplify_drops_only_reproducible_keys() {
        let times: Vec<f32> = (0..11).map(|i| i as f32 * 0.1).collect();
        // Constant rotation, then a linear ramp, then a jump.
        let mut rots: Vec<Quat> =
            (0..11).map(|i| Quat::from_rotation_x(if i < 5 { 0.0 } else { 0.1 * (i - 4) as f32 })).collect();
        rots[10] = Quat::from_rotation_x(1.5);
        let k = simplify(Keys { times: times.clone(), rots: rots.clone() }, 0.01);
        assert!(k.times.len() < 11 && k.times.len() >= 4, "{:?}", k.times);
        for (t, q) in times.iter().zip(&rots) {
            let j = k.times.iter().position(|x| x >= t).unwrap();
            let p = if k.times[j] == *t {
                k.rots[j]
            } else {
                let u = (t - k.times[j - 1]) / (k.times[j] - k.times[j - 1]);
                k.rots[j - 1].slerp(k.rots[j], u)
            };
            assert!(angle_deg(p, *q) <= 0.011, "t={t}");
        }
    }

    #[test]
    fn atomic_write_leaves_no_temp_and_names_the_path() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.bin");
        write_file(&p, b"abc").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"abc");
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
        let bad = d.path().join("missing_dir").join("x.glb");
        let e = write_file(&bad, b"abc").unwrap_err();
        assert!(matches!(&e, RigError::Write { path, .. } if *path == bad), "{e:?}");
        assert!(e.to_string().contains("missing_dir"), "{e}");
    }

    #[test]
    fn percent_decoding() {
        use super::super::buffers::percent_decode;
        assert_eq!(percent_decode("a%20b.png"), "a b.png");
        assert_eq!(percent_decode("100%"), "100%");
        // at the end, and beside a character of several bytes (no slicing inside it)
        assert_eq!(percent_decode("a%2e"), "a.");
        assert_eq!(percent_decode("%é%2"), "%é%2");
    }
}
