//! The C3D parameter section: a tolerant walker over groups and parameters, and typed access.

use std::collections::HashMap;
use std::ops::Range;

use super::{ParamProblem, Processor};

/// One parameter as found in the file; `data` indexes the byte slice the section was read from.
#[derive(Debug, Clone)]
pub(super) struct Param {
    /// Byte offset of the entry (its name-length byte) in the file.
    pub offset: usize,
    /// -1 char, 1 byte, 2 int16, 4 float.
    pub kind: i8,
    pub dims: Vec<u8>,
    pub data: Range<usize>,
}

/// Every parameter found, keyed by `(GROUP, NAME)` in upper case, and the problems met.
#[derive(Debug, Default)]
pub(super) struct Params {
    map: HashMap<(String, String), Param>,
    pub problems: Vec<ParamProblem>,
}

fn printable(name: &[u8]) -> bool {
    name.iter().all(|b| b.is_ascii_graphic())
}

impl Params {
    /// Walks the entries from `start` (the section's first byte; its 4-byte header is skipped)
    /// up to `end`. Never fails: a corrupt entry ends the walk and is recorded in `problems`.
    pub fn parse(bytes: &[u8], start: usize, end: usize, proc: Processor) -> Params {
        let end = end.min(bytes.len());
        let mut out = Params::default();
        let mut groups: HashMap<u8, String> = HashMap::new();
        let mut found: Vec<(u8, String, Param)> = Vec::new();
        let mut pos = start + 4;
        let problem = |offset: usize, message: String| ParamProblem { offset: offset as u64, message };
        loop {
            if pos + 2 > end {
                // Ran off the section without an end marker: keep what was read.
                if pos < end || found.is_empty() {
                    out.problems.push(problem(pos, "parameter section ends without an end marker".into()));
                }
                break;
            }
            let name_len = bytes[pos] as i8;
            if name_len == 0 {
                break;
            }
            let id = bytes[pos + 1] as i8;
            let n = name_len.unsigned_abs() as usize;
            let off_at = pos + 2 + n;
            if off_at + 2 > end {
                out.problems.push(problem(
                    pos,
                    format!("entry with a {n}-byte name runs past the parameter section"),
                ));
                break;
            }
            let name = &bytes[pos + 2..off_at];
            if id == 0 || !printable(name) {
                out.problems.push(problem(
                    pos,
                    format!("entry (name length {n}, group id {id}) has no valid name; parameter section read up to here"),
                ));
                break;
            }
            let name = String::from_utf8_lossy(name).to_ascii_uppercase();
            let off = proc.i16([bytes[off_at], bytes[off_at + 1]]);
            let next = if off == 0 { None } else { Some(off_at as i64 + off as i64) };
            if let Some(nx) = next
                && nx <= pos as i64
            {
                out.problems.push(problem(pos, format!("entry {name} points backwards (offset {off})")));
                break;
            }
            let body = off_at + 2;
            let body_end = next.map(|nx| (nx as usize).min(end)).unwrap_or(end);
            if id < 0 {
                groups.entry(id.unsigned_abs()).or_insert(name);
            } else if let Some(p) = Self::param_body(bytes, pos, body, body_end) {
                found.push((id as u8, name, p));
            } else {
                out.problems
                    .push(problem(pos, format!("parameter {name} has a bad type or runs past its entry")));
            }
            match next {
                None => break,
                Some(nx) => pos = nx as usize,
            }
        }
        for (gid, name, p) in found {
            if let Some(g) = groups.get(&gid) {
                out.map.entry((g.clone(), name)).or_insert(p);
            }
        }
        out
    }

    fn param_body(bytes: &[u8], offset: usize, body: usize, body_end: usize) -> Option<Param> {
        if body + 2 > body_end {
            return None;
        }
        let kind = bytes[body] as i8;
        let elem = match kind {
            -1 | 1 => 1usize,
            2 => 2,
            4 => 4,
            _ => return None,
        };
        let nd = bytes[body + 1] as usize;
        let dims_end = body + 2 + nd;
        if dims_end > body_end {
            return None;
        }
        let dims = bytes[body + 2..dims_end].to_vec();
        let size = dims.iter().try_fold(elem, |acc, &d| acc.checked_mul(d as usize))?;
        let data_end = dims_end.checked_add(size)?;
        if data_end > body_end {
            return None;
        }
        Some(Param { offset, kind, dims, data: dims_end..data_end })
    }

    pub fn get(&self, group: &str, name: &str) -> Option<&Param> {
        self.map.get(&(group.to_string(), name.to_string()))
    }

    /// Numbers of an int16, byte or float parameter, as f64.
    pub fn numbers(&self, bytes: &[u8], proc: Processor, group: &str, name: &str) -> Option<Vec<f64>> {
        let p = self.get(group, name)?;
        let d = &bytes[p.data.clone()];
        Some(match p.kind {
            1 => d.iter().map(|&b| b as f64).collect(),
            2 => d.chunks_exact(2).map(|c| proc.i16([c[0], c[1]]) as f64).collect(),
            4 => d.chunks_exact(4).map(|c| proc.f32([c[0], c[1], c[2], c[3]]) as f64).collect(),
            _ => return None,
        })
    }

    /// Raw unsigned 16-bit words of an int16 parameter (C3D counts above 32767 wrap negative).
    pub fn words(&self, bytes: &[u8], proc: Processor, group: &str, name: &str) -> Option<Vec<u16>> {
        let p = self.get(group, name)?;
        if p.kind != 2 {
            return None;
        }
        Some(bytes[p.data.clone()].chunks_exact(2).map(|c| proc.i16([c[0], c[1]]) as u16).collect())
    }

    /// The strings of a character parameter: `dims[0]` bytes each, trailing blanks trimmed.
    pub fn strings(&self, bytes: &[u8], group: &str, name: &str) -> Option<Vec<String>> {
        let p = self.get(group, name)?;
        if p.kind != -1 {
            return None;
        }
        let d = &bytes[p.data.clone()];
        if p.dims.is_empty() {
            return Some(vec![decode_text(d)]);
        }
        let len = p.dims[0] as usize;
        if len == 0 {
            let count: usize = p.dims[1..].iter().map(|&x| x as usize).product();
            return Some(vec![String::new(); count]);
        }
        Some(d.chunks_exact(len).map(decode_text).collect())
    }
}

/// Text of a label: UTF-8 when valid, else Latin-1; trailing spaces and NULs are padding.
pub(super) fn decode_text(b: &[u8]) -> String {
    let end = b.iter().rposition(|&c| c != b' ' && c != 0).map_or(0, |i| i + 1);
    let b = &b[..end];
    match std::str::from_utf8(b) {
        Ok(s) => s.to_string(),
        Err(_) => b.iter().map(|&c| c as char).collect(),
    }
}
