//! `handover batch`: a manifest of takes (TOML) run through the one shot
//! ([`super::handover::run_one`]) in parallel, resumable and sharded for a farm's scheduler.
//!
//! [`Manifest::load`] reads and checks the whole manifest before any work (every problem with
//! its line: unknown keys, wrong types, missing files, two takes with one output);
//! [`run`] runs the takes of a [`Shard`] on a few workers, skips those whose output is up to
//! date with their inputs ([`take_digest`], the state file [`state_path`]) and reports each take.
//! The schema and the state file are documented in docs/cli.md (`handover batch`).

use std::collections::{BTreeSet, HashMap};
use std::fmt;
use std::io::Read;
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::character::ExportJob;
use super::handover::{HandOptions, HandoverOptions, run_one};
use super::reconstruct::MethodChoice;
use crate::io::InputError;
use crate::io::input::{CAPTURE, CHARACTER, DATABASE, EDITS, Input, InputKind, MANIFEST, MAPPING};
use crate::layout::Side;
use crate::method::Method;
use crate::take::Units;

/// The folder, inside each output's folder, that holds the state files of its outputs
/// ([`state_path`]).
pub const STATE_DIR: &str = ".handover-batch";
/// The most takes a manifest may list.
pub const MAX_TAKES: usize = 100_000;
/// The state file's format; a state file of another version is not trusted (the take is redone).
const STATE_VERSION: u32 = 1;
/// A state file (a digest, the outputs' hashes and a few figures).
const STATE: InputKind = InputKind { what: "a batch state file", max_bytes: 1 << 20 };

/// One problem of a manifest, on its line (1-based) where it has one.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Problem {
    pub line: Option<usize>,
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "line {l}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

/// Errors of a batch: a manifest refused before any work, a bad `--shard`, a take the one shot
/// cannot run yet (an edits sidecar on both hands), a state file that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error(
        "{} in the batch manifest: {}: {}",
        if problems.len() == 1 { "1 problem".to_string() } else { format!("{} problems", problems.len()) },
        problems.iter().map(Problem::to_string).collect::<Vec<_>>().join("; "),
        crate::names::path(path)
    )]
    Manifest { problems: Vec<Problem>, path: PathBuf },
    #[error(transparent)]
    Read(#[from] InputError),
    #[error("--shard wants I/N, whole numbers with 1 <= I <= N (such as 2/8), got {spec:?}")]
    Shard { spec: String },
    #[error(
        "the output was written, but its state for a rerun was not: {cause}: {}",
        crate::names::path(path)
    )]
    State { cause: String, path: PathBuf },
    #[error("internal error (a panic) while running the take: {message}")]
    Panic { message: String },
}

/// One hand's database and reduced marker set.
#[derive(Debug, Clone, PartialEq)]
pub struct HandPlan {
    pub db: PathBuf,
    pub set: Vec<String>,
}

/// The hands a take reconstructs.
#[derive(Debug, Clone, PartialEq)]
pub enum Hands {
    /// One database: top-level `db`/`set` (`side` `None`: the database's hand), or one
    /// `[left]`/`[right]` table (`side` that hand).
    One { side: Option<Side>, hand: HandPlan },
    /// A `[left]` and a `[right]` table.
    Both { left: HandPlan, right: HandPlan },
}

/// One take of a manifest, its paths resolved against the manifest's folder.
#[derive(Debug, Clone, PartialEq)]
pub struct TakePlan {
    /// Position in the manifest (0-based): the shard rule's index.
    pub index: usize,
    /// The input's file stem: the prefix of the take's lines.
    pub name: String,
    /// Line of the take's `[[take]]`.
    pub line: usize,
    pub input: PathBuf,
    pub out: PathBuf,
    pub hands: Hands,
    pub character: PathBuf,
    pub mapping: Option<PathBuf>,
    pub method: Method,
    pub units: Option<Units>,
    pub merge_into: Option<String>,
    /// The new animation's name (without `merge_into`).
    pub animation: String,
    /// Seconds added to the capture's times (`None`: 0, or merged, the animation's start).
    pub time_offset_s: Option<f64>,
}

impl TakePlan {
    /// The edits sidecar of each hand, in the one shot's order (left, right), where it is a
    /// file: `<input stem>.edits.json` for a take of one hand; for a take of both, the app's
    /// per-hand `<input stem>.left.edits.json` and `.right.edits.json`
    /// ([`crate::method::edits::hand_sidecar_path`]).
    pub fn edits(&self) -> Vec<Option<PathBuf>> {
        let file = |p: PathBuf| p.is_file().then_some(p);
        match &self.hands {
            Hands::One { .. } => vec![file(crate::method::edits::sidecar_path(&self.input))],
            Hands::Both { .. } => [crate::layout::Side::Left, crate::layout::Side::Right]
                .map(|s| file(crate::method::edits::hand_sidecar_path(&self.input, s)))
                .to_vec(),
        }
    }
}

/// A checked manifest.
#[derive(Debug, Clone, PartialEq)]
pub struct Manifest {
    pub path: PathBuf,
    pub takes: Vec<TakePlan>,
}

impl Manifest {
    /// Reads `path` (a regular file within [`MANIFEST`]'s limit, UTF-8 or UTF-16 with its
    /// byte-order mark) and checks it ([`Manifest::parse`]).
    pub fn load(path: &Path) -> Result<Manifest, BatchError> {
        let bytes = crate::io::read_input(path, MANIFEST)?;
        Manifest::parse(&crate::io::text::decode(&bytes), path)
    }

    /// Parses and checks a manifest's text; its paths are relative to `path`'s folder. Every
    /// problem found is in the one error, with its line, before any take runs.
    pub fn parse(text: &str, path: &Path) -> Result<Manifest, BatchError> {
        let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
        let lines = Lines::new(text);
        let mut problems = BTreeSet::new();
        let takes = parse_document(text, &dir, &lines, &mut problems);
        if !problems.is_empty() {
            return Err(BatchError::Manifest {
                problems: problems.into_iter().collect(),
                path: path.to_path_buf(),
            });
        }
        Ok(Manifest { path: path.to_path_buf(), takes })
    }
}

/// Byte offsets of line starts, for a span's line.
struct Lines(Vec<usize>);

impl Lines {
    fn new(text: &str) -> Lines {
        Lines(std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect())
    }

    fn at(&self, offset: usize) -> usize {
        self.0.partition_point(|&s| s <= offset).max(1)
    }
}

/// A value and the line it was given on.
#[derive(Debug, Clone)]
struct At<T> {
    v: T,
    line: usize,
}

#[derive(Debug, Clone, Default)]
struct RawHand {
    db: Option<At<PathBuf>>,
    set: Option<At<Vec<String>>>,
    /// `db` or `set` given with a bad value (a problem already): not also "missing".
    bad: bool,
}

impl RawHand {
    fn given(&self) -> bool {
        self.db.is_some() || self.set.is_some() || self.bad
    }

    /// `self`'s keys over `under`'s.
    fn over(&self, under: &RawHand) -> RawHand {
        RawHand {
            db: self.db.clone().or(under.db.clone()),
            set: self.set.clone().or(under.set.clone()),
            bad: self.bad || under.bad,
        }
    }
}

/// The keys of `[defaults]` or of a `[[take]]` (a take's `input` and `out` too).
#[derive(Debug, Clone, Default)]
struct Fields {
    one: RawHand,
    left: Option<At<RawHand>>,
    right: Option<At<RawHand>>,
    character: Option<At<PathBuf>>,
    mapping: Option<At<PathBuf>>,
    method: Option<At<Method>>,
    out_dir: Option<At<PathBuf>>,
    merge_into: Option<At<String>>,
    animation: Option<At<String>>,
    time_offset_s: Option<At<f64>>,
    units: Option<At<Units>>,
    input: Option<At<PathBuf>>,
    out: Option<At<PathBuf>>,
    /// Keys given with a bad value (a problem already): not also "missing".
    bad: BTreeSet<&'static str>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Level {
    Defaults,
    Take,
    Hand,
}

const HAND_KEYS: &[&str] = &["db", "set"];
const DEFAULT_KEYS: &[&str] = &[
    "db",
    "set",
    "left",
    "right",
    "character",
    "mapping",
    "method",
    "out_dir",
    "merge_into",
    "animation",
    "time_offset",
    "units",
];

impl Level {
    fn keys(self) -> String {
        let extra: &[&str] = if self == Level::Take { &["input", "out"] } else { &[] };
        let keys = if self == Level::Hand { HAND_KEYS } else { DEFAULT_KEYS };
        extra.iter().chain(keys).copied().collect::<Vec<_>>().join(", ")
    }
}

/// What the parse of one table needs: the folder paths are relative to, the line table and the
/// problems found so far.
struct Cx<'a> {
    dir: &'a Path,
    lines: &'a Lines,
    problems: &'a mut BTreeSet<Problem>,
}

impl Cx<'_> {
    fn problem(&mut self, line: Option<usize>, message: String) {
        self.problems.insert(Problem { line, message });
    }

    fn line(&self, span: std::ops::Range<usize>) -> usize {
        self.lines.at(span.start)
    }

    /// The value as a string, or a problem naming the key and the type given.
    fn string(&mut self, key: &str, ctx: &str, v: &Spanned<DeValue<'_>>) -> Option<At<String>> {
        let line = self.line(v.span());
        match v.get_ref() {
            DeValue::String(s) if s.trim().is_empty() => {
                self.problem(Some(line), format!("`{key}` in {ctx} is empty"));
                None
            }
            DeValue::String(s) => Some(At { v: s.to_string(), line }),
            other => {
                self.problem(
                    Some(line),
                    format!("`{key}` in {ctx} wants a string, got {}", other.type_str()),
                );
                None
            }
        }
    }

    fn path(&mut self, key: &str, ctx: &str, v: &Spanned<DeValue<'_>>) -> Option<At<PathBuf>> {
        self.string(key, ctx, v).map(|s| At { v: self.dir.join(s.v), line: s.line })
    }

    /// A marker set: an array of names or one comma-separated string, not empty, no name twice.
    fn set(&mut self, ctx: &str, v: &Spanned<DeValue<'_>>) -> Option<At<Vec<String>>> {
        let line = self.line(v.span());
        let names: Vec<String> = match v.get_ref() {
            DeValue::String(s) => {
                s.split(',').map(|n| n.trim().to_string()).filter(|n| !n.is_empty()).collect()
            }
            DeValue::Array(a) => {
                let mut names = Vec::new();
                for item in a.iter() {
                    match item.get_ref() {
                        DeValue::String(s) if !s.trim().is_empty() => names.push(s.trim().to_string()),
                        other => {
                            let what = if other.is_str() { "an empty string" } else { other.type_str() };
                            self.problem(
                                Some(self.line(item.span())),
                                format!("`set` in {ctx} wants marker names, got {what}"),
                            );
                            return None;
                        }
                    }
                }
                names
            }
            other => {
                self.problem(
                    Some(line),
                    format!(
                        "`set` in {ctx} wants an array of marker names or a comma-separated string, got {}",
                        other.type_str()
                    ),
                );
                return None;
            }
        };
        if names.is_empty() {
            self.problem(Some(line), format!("`set` in {ctx} is empty"));
            return None;
        }
        if let Some(n) = crate::names::first_repeated(&names) {
            self.problem(Some(line), format!("`set` in {ctx} names {n} twice"));
            return None;
        }
        Some(At { v: names, line })
    }

    fn number(&mut self, key: &str, ctx: &str, v: &Spanned<DeValue<'_>>) -> Option<At<f64>> {
        let line = self.line(v.span());
        let x = match v.get_ref() {
            DeValue::Float(f) => f.as_str().replace('_', "").parse::<f64>().ok(),
            DeValue::Integer(i) => {
                i64::from_str_radix(&i.as_str().replace('_', ""), i.radix()).ok().map(|i| i as f64)
            }
            other => {
                self.problem(
                    Some(line),
                    format!("`{key}` in {ctx} wants a number, got {}", other.type_str()),
                );
                return None;
            }
        };
        match x {
            Some(x) if x.is_finite() => Some(At { v: x, line }),
            _ => {
                self.problem(
                    Some(line),
                    format!("`{key}` in {ctx} wants a finite number (not NaN or an infinity)"),
                );
                None
            }
        }
    }

    /// The keys of one table at `level`; every unknown key is a problem.
    fn fields(&mut self, table: &DeTable<'_>, level: Level, ctx: &str) -> Fields {
        let mut f = Fields::default();
        for (k, v) in table.iter() {
            let key: &str = k.get_ref();
            let key_line = self.line(k.span());
            let problems = self.problems.len();
            match (key, level) {
                ("db", _) => f.one.db = self.path(key, ctx, v),
                ("set", _) => f.one.set = self.set(ctx, v),
                ("left" | "right", Level::Defaults | Level::Take) => {
                    let sub = match v.get_ref() {
                        DeValue::Table(t) => {
                            let sctx =
                                format!("[{}.{key}]", if level == Level::Take { "take" } else { "defaults" });
                            let h = self.fields(t, Level::Hand, &format!("{sctx} of {ctx}"));
                            Some(At { v: h.one, line: key_line })
                        }
                        other => {
                            self.problem(
                                Some(key_line),
                                format!("`{key}` in {ctx} wants a table (db, set), got {}", other.type_str()),
                            );
                            None
                        }
                    };
                    if key == "left" {
                        f.left = sub;
                    } else {
                        f.right = sub;
                    }
                }
                ("character", Level::Defaults | Level::Take) => f.character = self.path(key, ctx, v),
                ("mapping", Level::Defaults | Level::Take) => f.mapping = self.path(key, ctx, v),
                ("out_dir", Level::Defaults | Level::Take) => f.out_dir = self.path(key, ctx, v),
                ("merge_into", Level::Defaults | Level::Take) => f.merge_into = self.string(key, ctx, v),
                ("animation", Level::Defaults | Level::Take) => f.animation = self.string(key, ctx, v),
                ("time_offset", Level::Defaults | Level::Take) => f.time_offset_s = self.number(key, ctx, v),
                ("method", Level::Defaults | Level::Take) => {
                    f.method = self.string(key, ctx, v).and_then(|s| match Method::parse(&s.v) {
                        Some(m) => Some(At { v: m, line: s.line }),
                        None => {
                            let ids: Vec<&str> = Method::ALL.iter().map(|m| m.id()).collect();
                            self.problem(
                                Some(s.line),
                                format!("unknown method {:?} in {ctx} (one of {})", s.v, ids.join(", ")),
                            );
                            None
                        }
                    })
                }
                ("units", Level::Defaults | Level::Take) => {
                    f.units = self.string(key, ctx, v).and_then(|s| match Units::parse(&s.v) {
                        Some(u) => Some(At { v: u, line: s.line }),
                        None => {
                            self.problem(
                                Some(s.line),
                                format!("unknown unit {:?} in {ctx} (mm, cm, dm, m, in)", s.v),
                            );
                            None
                        }
                    })
                }
                ("input", Level::Take) => f.input = self.path(key, ctx, v),
                ("out", Level::Take) => f.out = self.path(key, ctx, v),
                _ => {
                    self.problem(
                        Some(key_line),
                        format!("unknown key `{}` in {ctx} (known: {})", key.escape_debug(), level.keys()),
                    );
                    continue;
                }
            }
            if self.problems.len() > problems {
                match key {
                    "db" | "set" => f.one.bad = true,
                    "input" => drop(f.bad.insert("input")),
                    "character" => drop(f.bad.insert("character")),
                    "out" | "out_dir" => drop(f.bad.insert("out")),
                    _ => {}
                }
            }
        }
        f
    }

    /// A file the take reads: it must be there and a regular file.
    fn file(&mut self, what: &str, p: &At<PathBuf>) {
        let shown = crate::names::path(&p.v);
        let problem = match std::fs::metadata(&p.v) {
            Ok(m) if m.is_file() => return,
            Ok(_) => format!("{what} {shown} is not a regular file"),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => format!("{what} {shown} does not exist"),
            Err(e) => format!("{what} {shown} cannot be read: {e}"),
        };
        self.problem(Some(p.line), problem);
    }
}

/// The takes of a manifest's text; every problem goes to `problems`.
fn parse_document(text: &str, dir: &Path, lines: &Lines, problems: &mut BTreeSet<Problem>) -> Vec<TakePlan> {
    let (doc, errors) = DeTable::parse_recoverable(text);
    let mut cx = Cx { dir, lines, problems };
    if !errors.is_empty() {
        for e in &errors {
            let what = e.message().split_whitespace().collect::<Vec<_>>().join(" ");
            let line = e.span().map(|s| cx.line(s));
            cx.problem(line, format!("TOML: {what}"));
        }
        return Vec::new();
    }
    let mut defaults = Fields::default();
    let mut raw_takes = Vec::new();
    for (k, v) in doc.get_ref().iter() {
        let key: &str = k.get_ref();
        let line = cx.line(k.span());
        match (key, v.get_ref()) {
            ("defaults", DeValue::Table(t)) => defaults = cx.fields(t, Level::Defaults, "[defaults]"),
            ("take", DeValue::Array(a)) => {
                if a.len() > MAX_TAKES {
                    cx.problem(Some(line), format!("{} takes, above the limit of {MAX_TAKES}", a.len()));
                    return Vec::new();
                }
                for (i, item) in a.iter().enumerate() {
                    let tline = cx.line(item.span());
                    match item.get_ref() {
                        DeValue::Table(t) => {
                            let f = cx.fields(t, Level::Take, &format!("take {}", i + 1));
                            raw_takes.push((tline, f));
                        }
                        other => cx.problem(
                            Some(tline),
                            format!("take {} is {}, not a table", i + 1, other.type_str()),
                        ),
                    }
                }
            }
            ("defaults" | "take", other) => cx.problem(
                Some(line),
                format!(
                    "`{key}` wants {}, got {}",
                    if key == "take" { "[[take]] tables" } else { "a table" },
                    other.type_str()
                ),
            ),
            _ => cx.problem(
                Some(line),
                format!("unknown key `{}` at the top (known: defaults, take)", key.escape_debug()),
            ),
        }
    }
    if raw_takes.is_empty() && cx.problems.is_empty() {
        cx.problem(None, "no takes: add [[take]] tables with an `input`".into());
    }
    if defaults.one.given() && (defaults.left.is_some() || defaults.right.is_some()) {
        let line = defaults.one.db.as_ref().map(|d| d.line).or(defaults.one.set.as_ref().map(|s| s.line));
        cx.problem(
            line,
            "[defaults] gives both `db`/`set` and a [defaults.left]/[defaults.right] table: give one or the other".into(),
        );
    }
    let takes: Vec<TakePlan> = raw_takes
        .iter()
        .enumerate()
        .filter_map(|(i, (line, t))| resolve(&mut cx, &defaults, t, i, *line))
        .collect();
    check_outputs(&mut cx, &takes, &raw_takes);
    takes
}

/// One take with the defaults under it, checked; `None` where it has a problem.
fn resolve(cx: &mut Cx<'_>, d: &Fields, t: &Fields, index: usize, line: usize) -> Option<TakePlan> {
    let ctx = format!("take {}", index + 1);
    let before = cx.problems.len();
    let Some(input) = t.input.clone() else {
        if !t.bad.contains("input") {
            cx.problem(Some(line), format!("{ctx} has no `input`"));
        }
        return None;
    };
    cx.file("the input", &input);
    let name = input.v.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| ctx.clone());
    let ctx = format!("{ctx} ({name})");
    // the take's own form of the hands wins over the defaults' (see docs/cli.md)
    let take_hands = t.left.is_some() || t.right.is_some();
    if t.one.given() && take_hands {
        cx.problem(
            Some(line),
            format!(
                "{ctx} gives both `db`/`set` and a [take.left]/[take.right] table: give one or the other"
            ),
        );
        return None;
    }
    let (one, left, right) = if t.one.given() {
        (t.one.over(&d.one), None, None)
    } else if take_hands {
        let hand = |a: &Option<At<RawHand>>, b: &Option<At<RawHand>>| match (a, b) {
            (Some(a), Some(b)) => Some(At { v: a.v.over(&b.v), line: a.line }),
            (a, b) => a.clone().or(b.clone()),
        };
        (RawHand::default(), hand(&t.left, &d.left), hand(&t.right, &d.right))
    } else {
        (d.one.clone(), d.left.clone(), d.right.clone())
    };
    let mut hand_plan = |h: &RawHand, which: &str, at: usize| -> Option<HandPlan> {
        match (&h.db, &h.set) {
            (Some(db), Some(set)) => {
                cx.file("the database", db);
                Some(HandPlan { db: db.v.clone(), set: set.v.clone() })
            }
            _ if h.bad => None,
            (None, _) => {
                cx.problem(Some(at), format!("{ctx} has no `db`{which}"));
                None
            }
            (_, None) => {
                cx.problem(Some(at), format!("{ctx} has no `set`{which}"));
                None
            }
        }
    };
    let hands = match (one.given(), &left, &right) {
        (true, _, _) => hand_plan(&one, "", line).map(|hand| Hands::One { side: None, hand }),
        (false, Some(l), None) => hand_plan(&l.v, " for the left hand", l.line)
            .map(|hand| Hands::One { side: Some(Side::Left), hand }),
        (false, None, Some(r)) => hand_plan(&r.v, " for the right hand", r.line)
            .map(|hand| Hands::One { side: Some(Side::Right), hand }),
        (false, Some(l), Some(r)) => {
            let left = hand_plan(&l.v, " for the left hand", l.line);
            let right = hand_plan(&r.v, " for the right hand", r.line);
            left.zip(right).map(|(left, right)| Hands::Both { left, right })
        }
        (false, None, None) if one.bad => None,
        (false, None, None) => {
            cx.problem(
                Some(line),
                format!("{ctx} has no pose database: give `db` and `set` (or [left]/[right] tables) in [defaults] or in the take"),
            );
            None
        }
    };
    let character = t.character.clone().or(d.character.clone());
    match &character {
        Some(c) => cx.file("the character", c),
        None if t.bad.contains("character") || d.bad.contains("character") => {}
        None => cx.problem(Some(line), format!("{ctx} has no `character`")),
    }
    let mapping = t.mapping.clone().or(d.mapping.clone());
    if let Some(m) = &mapping {
        cx.file("the mapping file", m);
    }
    let out = match (&t.out, t.out_dir.as_ref().or(d.out_dir.as_ref())) {
        (Some(o), _) => Some(o.clone()),
        (None, Some(dir)) => Some(At { v: dir.v.join(format!("{name}.glb")), line: dir.line }),
        (None, None) => {
            if !t.bad.contains("out") && !d.bad.contains("out") {
                cx.problem(Some(line), format!("{ctx} has no `out`, and no `out_dir` is given"));
            }
            None
        }
    };
    if let Some(o) = &out {
        let ext = o.v.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
        if ext != "glb" && ext != "gltf" {
            cx.problem(
                Some(o.line),
                format!("the output {} of {ctx} is not a .glb or .gltf", crate::names::path(&o.v)),
            );
        }
        let folder = o.v.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if !folder.is_dir() {
            cx.problem(
                Some(o.line),
                format!("the output folder {} of {ctx} does not exist", crate::names::path(folder)),
            );
        }
    }
    if cx.problems.len() > before {
        return None;
    }
    Some(TakePlan {
        index,
        name,
        line,
        input: input.v,
        out: out?.v,
        hands: hands?,
        character: character?.v,
        mapping: mapping.map(|m| m.v),
        method: t.method.as_ref().or(d.method.as_ref()).map_or(Method::DEFAULT, |m| m.v),
        units: t.units.as_ref().or(d.units.as_ref()).map(|u| u.v),
        merge_into: t.merge_into.clone().or(d.merge_into.clone()).map(|m| m.v),
        animation: t.animation.clone().or(d.animation.clone()).map_or_else(|| "fingers".into(), |a| a.v),
        time_offset_s: t.time_offset_s.as_ref().or(d.time_offset_s.as_ref()).map(|o| o.v),
    })
}

/// `p` as one file whatever its spelling: absolute, `.` and `..` taken out, its folder's
/// canonical path (links resolved) where the folder exists.
fn file_key(p: &Path) -> PathBuf {
    let abs =
        if p.is_absolute() { p.to_path_buf() } else { std::env::current_dir().unwrap_or_default().join(p) };
    let mut clean = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                clean.pop();
            }
            c => clean.push(c),
        }
    }
    match (clean.parent().and_then(|d| d.canonicalize().ok()), clean.file_name()) {
        (Some(d), Some(n)) => d.join(n),
        _ => clean,
    }
}

/// Two takes with one output, and an output that another take reads.
fn check_outputs(cx: &mut Cx<'_>, takes: &[TakePlan], raw: &[(usize, Fields)]) {
    let out_line = |t: &TakePlan| {
        let f = &raw[t.index].1;
        f.out.as_ref().map(|o| o.line).unwrap_or(t.line)
    };
    let mut written: HashMap<PathBuf, &TakePlan> = HashMap::new();
    for t in takes {
        for w in crate::rig::export::written_files(&t.out) {
            match written.get(&file_key(&w)) {
                Some(first) => cx.problem(
                    Some(out_line(t)),
                    format!(
                        "take {} ({}) writes {}, as take {} ({}, line {}) does",
                        t.index + 1,
                        t.name,
                        crate::names::path(&w),
                        first.index + 1,
                        first.name,
                        first.line
                    ),
                ),
                None => {
                    written.insert(file_key(&w), t);
                }
            }
        }
    }
    for t in takes {
        let mut read = vec![t.input.clone(), t.character.clone()];
        read.extend(t.mapping.clone());
        read.extend(t.edits().into_iter().flatten());
        match &t.hands {
            Hands::One { hand, .. } => read.push(hand.db.clone()),
            Hands::Both { left, right } => read.extend([left.db.clone(), right.db.clone()]),
        }
        for r in read {
            if let Some(w) = written.get(&file_key(&r))
                && w.index != t.index
            {
                cx.problem(
                    Some(out_line(w)),
                    format!(
                        "take {} ({}) writes {}, which take {} ({}, line {}) reads",
                        w.index + 1,
                        w.name,
                        crate::names::path(&w.out),
                        t.index + 1,
                        t.name,
                        t.line
                    ),
                );
            }
        }
    }
}

/// `--shard I/N`: the takes whose index (0-based) modulo `count` is `index − 1`, so `count`
/// tasks with `index` 1 to `count` cover every take exactly once.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    /// 1-based.
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub fn parse(spec: &str) -> Result<Shard, BatchError> {
        let bad = || BatchError::Shard { spec: spec.to_string() };
        let (i, n) = spec.split_once('/').ok_or_else(bad)?;
        let whole = |s: &str| s.trim().parse::<usize>().map_err(|_| bad());
        let (index, count) = (whole(i)?, whole(n)?);
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Whether the take at `index` (0-based) is this shard's.
    pub fn holds(&self, index: usize) -> bool {
        index % self.count == self.index - 1
    }
}

impl std::str::FromStr for Shard {
    type Err = BatchError;

    fn from_str(s: &str) -> Result<Shard, BatchError> {
        Shard::parse(s)
    }
}

/// SHA-256 of files, each read once a run (a database or a character many takes share).
#[derive(Default)]
struct FileHashes(Mutex<HashMap<PathBuf, String>>);

impl FileHashes {
    fn get(&self, path: &Path, kind: InputKind) -> Result<String, InputError> {
        let key = file_key(path);
        if let Some(h) = self.0.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
            return Ok(h.clone());
        }
        let h = sha256_file(path, kind)?;
        self.0.lock().unwrap_or_else(|e| e.into_inner()).insert(key, h.clone());
        Ok(h)
    }
}

/// The SHA-256 of a file (opened as every input is, within `kind`'s limit), streamed.
fn sha256_file(path: &Path, kind: InputKind) -> Result<String, InputError> {
    let (mut file, _) = Input::open(path, kind)?.into_file()?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = file
            .read(&mut buf)
            .map_err(|e| InputError::Read { cause: e.to_string(), path: path.to_path_buf() })?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The digest of everything a take's output depends on: this program's version, the bytes of
/// the input take, the database(s), the character, the mapping file and the edits sidecar
/// (`edits`, or its absence), and the options (set, method, units, hand, animation, merge,
/// time offset). A take whose recorded digest equals this one, and whose outputs are as they
/// were written, is up to date.
pub fn take_digest(t: &TakePlan, edits: &[Option<PathBuf>]) -> Result<String, InputError> {
    take_digest_with(t, edits, &FileHashes::default())
}

fn take_digest_with(
    t: &TakePlan,
    edits: &[Option<PathBuf>],
    hashes: &FileHashes,
) -> Result<String, InputError> {
    let mut h = Sha256::new();
    h.update(format!("handover batch {STATE_VERSION}, handover {}\n", env!("CARGO_PKG_VERSION")));
    let mut file = |label: &str, p: &Path, kind: InputKind| -> Result<(), InputError> {
        h.update(format!("{label} {}\n", hashes.get(p, kind)?));
        Ok(())
    };
    file("input", &t.input, CAPTURE)?;
    let hands: Vec<(&str, &HandPlan)> = match &t.hands {
        Hands::One { hand, .. } => vec![("db", hand)],
        Hands::Both { left, right } => vec![("left db", left), ("right db", right)],
    };
    for (label, hand) in &hands {
        file(label, &hand.db, DATABASE)?;
    }
    file("character", &t.character, CHARACTER)?;
    if let Some(m) = &t.mapping {
        file("mapping", m, MAPPING)?;
    }
    for (i, e) in edits.iter().enumerate() {
        if let Some(e) = e {
            file(&format!("edits {i}"), e, EDITS)?;
        }
    }
    let options = serde_json::json!({
        "sets": hands.iter().map(|(l, hand)| (l.to_string(), hand.set.clone())).collect::<Vec<_>>(),
        "side": match &t.hands { Hands::One { side, .. } => format!("{side:?}"), Hands::Both { .. } => "both".into() },
        "method": t.method.id(),
        "units": format!("{:?}", t.units),
        "merge_into": t.merge_into,
        "animation": t.animation,
        "time_offset_s": t.time_offset_s,
        "edits": edits.iter().map(Option::is_some).collect::<Vec<_>>(),
    });
    h.update(options.to_string());
    Ok(hex(&h.finalize()))
}

/// Where the state of the output `out` is recorded: `<out's folder>/.handover-batch/<out's
/// name>.json` (one file an output, so shards running at once never write the same file).
pub fn state_path(out: &Path) -> PathBuf {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    out.with_file_name(STATE_DIR).join(format!("{name}.json"))
}

/// A take's figures in the report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// Frames reconstructed.
    pub frames: Option<usize>,
    /// Mean reconstruction error (mm) against the input's own markers, where it holds them all.
    pub error_mm_mean: Option<f64>,
    /// Mean residual of the fit (mm).
    pub residual_mm_mean: Option<f32>,
    /// Seconds the take took (for a take up to date: the run that wrote its output).
    pub seconds: f64,
    /// The notes on the edits sidecar and the fit's warnings: frames whose alignment markers do
    /// not fix the hand's rotation, a mirrored capture.
    #[serde(default)]
    pub warnings: Vec<String>,
}

#[derive(Debug, Serialize, Deserialize)]
struct State {
    version: u32,
    digest: String,
    /// SHA-256 of each written file (the output, and a `.gltf`'s `.bin`).
    outputs_sha256: Vec<String>,
    figures: Figures,
}

fn outputs_sha256(out: &Path) -> Result<Vec<String>, InputError> {
    // an output is a character the next run may read
    crate::rig::export::written_files(out).iter().map(|w| sha256_file(w, CHARACTER)).collect()
}

/// The recorded figures when the take's state says its outputs are those written from inputs
/// with `digest`; anything else (no state, another digest, a changed output) is `None`.
fn up_to_date(out: &Path, digest: &str) -> Option<Figures> {
    let bytes = crate::io::read_input(&state_path(out), STATE).ok()?;
    let s: State = serde_json::from_slice(&bytes).ok()?;
    (s.version == STATE_VERSION && s.digest == digest && outputs_sha256(out).ok()? == s.outputs_sha256)
        .then_some(s.figures)
}

fn record(out: &Path, digest: String, figures: &Figures) -> Result<(), BatchError> {
    let path = state_path(out);
    let err = |cause: String| BatchError::State { cause, path: path.clone() };
    let outputs = outputs_sha256(out).map_err(|e| err(e.to_string()))?;
    let s = State { version: STATE_VERSION, digest, outputs_sha256: outputs, figures: figures.clone() };
    if let Some(dir) = path.parent() {
        match std::fs::create_dir(dir) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(err(e.to_string())),
        }
    }
    let text = serde_json::to_string_pretty(&s).map_err(|e| err(e.to_string()))?;
    crate::io::write_atomic(&path, text.as_bytes()).map_err(|e| err(e.to_string()))
}

/// How a take ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Ok,
    Failed,
    UpToDate,
}

/// One take in the report.
#[derive(Debug, Clone, Serialize)]
pub struct TakeReport {
    /// Position in the manifest (0-based; the shard rule's index).
    pub index: usize,
    pub name: String,
    pub input: PathBuf,
    pub out: PathBuf,
    pub status: Status,
    /// The error, one line (a failed take).
    pub error: Option<String>,
    /// The edits sidecars applied (one per hand that has one).
    pub edits: Vec<PathBuf>,
    #[serde(flatten)]
    pub figures: Figures,
}

/// How many takes are done (ok or up to date), failed and left.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    pub done: usize,
    pub failed: usize,
    pub left: usize,
}

/// The report of a batch: each take of the shard in manifest order.
#[derive(Debug, Clone, Serialize)]
pub struct BatchReport {
    pub manifest: PathBuf,
    pub shard: Option<Shard>,
    pub jobs: usize,
    pub force: bool,
    pub takes: Vec<TakeReport>,
    pub ok: usize,
    pub failed: usize,
    pub up_to_date: usize,
    pub seconds: f64,
}

/// How to run a manifest.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOptions {
    /// Takes run at once (at least 1).
    pub jobs: usize,
    pub shard: Option<Shard>,
    /// Redo takes that are up to date.
    pub force: bool,
}

/// The takes at once when `--jobs` is not given: the cores.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs the takes of `opts.shard` (all without), up to `opts.jobs` at once. A failing take does
/// not stop the others. `on_take` hears each take as it ends, with the counts after it (calls
/// are one at a time).
pub fn run(
    m: &Manifest,
    opts: &RunOptions,
    cancel: &AtomicBool,
    on_take: &(dyn Fn(&TakeReport, Counts) + Sync),
) -> BatchReport {
    let start = Instant::now();
    let picked: Vec<&TakePlan> =
        m.takes.iter().filter(|t| opts.shard.is_none_or(|s| s.holds(t.index))).collect();
    let hashes = FileHashes::default();
    let results: Mutex<Vec<Option<TakeReport>>> = Mutex::new(vec![None; picked.len()]);
    let counts = Mutex::new(Counts { left: picked.len(), ..Counts::default() });
    crate::jobs::for_each_parallel(&picked, opts.jobs, |i, t| {
        let r = run_take(t, opts.force, &hashes, cancel);
        {
            let mut c = counts.lock().unwrap_or_else(|e| e.into_inner());
            c.left -= 1;
            if r.status == Status::Failed {
                c.failed += 1;
            } else {
                c.done += 1;
            }
            on_take(&r, *c);
        }
        results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
    });
    let takes: Vec<TakeReport> =
        results.into_inner().unwrap_or_else(|e| e.into_inner()).into_iter().flatten().collect();
    let count = |s: Status| takes.iter().filter(|t| t.status == s).count();
    BatchReport {
        manifest: m.path.clone(),
        shard: opts.shard,
        jobs: opts.jobs,
        force: opts.force,
        ok: count(Status::Ok),
        failed: count(Status::Failed),
        up_to_date: count(Status::UpToDate),
        takes,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// One take: skipped when up to date (unless `force`), else the one shot, then its state.
fn run_take(t: &TakePlan, force: bool, hashes: &FileHashes, cancel: &AtomicBool) -> TakeReport {
    let start = Instant::now();
    let edits = t.edits();
    let mut report = TakeReport {
        index: t.index,
        name: t.name.clone(),
        input: t.input.clone(),
        out: t.out.clone(),
        status: Status::Failed,
        error: None,
        edits: edits.iter().flatten().cloned().collect(),
        figures: Figures::default(),
    };
    let ran =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> Result<(Status, Figures), String> {
            let digest = take_digest_with(t, &edits, hashes).map_err(|e| e.to_string())?;
            if !force && let Some(figures) = up_to_date(&t.out, &digest) {
                return Ok((Status::UpToDate, figures));
            }
            let opts = one_shot(t, edits.clone()).map_err(|e| e.to_string())?;
            let rep = run_one(&opts, cancel, &|_, _| {}).map_err(|e| e.to_string())?;
            let figures = Figures {
                frames: Some(rep.reconstruct.frames),
                error_mm_mean: rep.reconstruct.error_mm_mean,
                residual_mm_mean: rep.fit.hands.first().map(|h| h.residual_mm_mean),
                seconds: start.elapsed().as_secs_f64(),
                warnings: rep.notes.iter().cloned().chain(fit_warnings(&rep.fit)).collect(),
            };
            record(&t.out, digest, &figures).map_err(|e| e.to_string())?;
            Ok((Status::Ok, figures))
        }));
    let ran = ran.unwrap_or_else(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".into());
        Err(BatchError::Panic { message }.to_string())
    });
    match ran {
        Ok((status, figures)) => {
            report.status = status;
            report.figures = figures;
        }
        Err(e) => {
            report.error = Some(e);
            report.figures.seconds = start.elapsed().as_secs_f64();
        }
    }
    report
}

/// The fit's warnings of each hand, one line each.
fn fit_warnings(fit: &super::character::FitReport) -> Vec<String> {
    let mut v = Vec::new();
    for h in &fit.hands {
        v.extend(h.alignment_warnings.iter().map(|w| w.to_string()));
        if h.mirrored {
            v.push(format!("the capture was mirrored (x -> -x) to fit the {:?} hand", h.side));
        }
    }
    v
}

/// The one shot's options for a take; what it cannot run yet is refused.
fn one_shot(t: &TakePlan, edits: Vec<Option<PathBuf>>) -> Result<HandoverOptions, BatchError> {
    let hand =
        |h: &HandPlan, edits: Option<PathBuf>| HandOptions { db: h.db.clone(), set: h.set.clone(), edits };
    let mut edits = edits.into_iter();
    let (side, hands) = match &t.hands {
        Hands::One { side, hand: h } => (*side, vec![hand(h, edits.next().flatten())]),
        Hands::Both { left, right } => {
            let (l, r) = (edits.next().flatten(), edits.next().flatten());
            (None, vec![hand(left, l), hand(right, r)])
        }
    };
    let mut job = ExportJob::new(t.character.clone(), t.out.clone());
    job.mapping = t.mapping.clone();
    job.animation = t.animation.clone();
    job.merge_into = t.merge_into.clone();
    job.time_offset_s = t.time_offset_s;
    Ok(HandoverOptions {
        hands,
        input: t.input.clone(),
        choice: MethodChoice::new(t.method),
        units: t.units,
        hand: side,
        job,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_every_take_once_and_bad_specs_are_refused() {
        let shards: Vec<Shard> = (1..=3).map(|i| Shard::parse(&format!("{i}/3")).unwrap()).collect();
        for take in 0..10 {
            assert_eq!(shards.iter().filter(|s| s.holds(take)).count(), 1, "take {take}");
        }
        assert!(Shard::parse("1/3").unwrap().holds(0) && Shard::parse("1/3").unwrap().holds(3));
        assert!(Shard::parse(" 2 / 2 ").unwrap().holds(1));
        for bad in ["0/2", "3/2", "1/0", "1", "a/b", "-1/2", "1/2/3", ""] {
            let e = Shard::parse(bad).unwrap_err().to_string();
            assert_eq!(
                e,
                format!("--shard wants I/N, whole numbers with 1 <= I <= N (such as 2/8), got {bad:?}")
            );
        }
    }

    #[test]
    fn lines_are_counted_from_one() {
        let l = Lines::new("a\nbc\n\nd");
        assert_eq!([0, 1, 2, 4, 5, 6, 7].map(|o| l.at(o)), [1, 1, 2, 2, 3, 4, 4]);
    }

    #[test]
    fn every_problem_of_a_manifest_is_named_with_its_line() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.trc"), "x").unwrap();
        let text = "[defaults]\ncolour = 1\nset = \"A,B,A\"\nmethod = \"best\"\ntime_offset = nan\n\
                    [[take]]\ninput = \"a.trc\"\nout = 5\n[[take]]\nout = \"x.glb\"\n";
        let e = Manifest::parse(text, &dir.path().join("m.toml")).unwrap_err();
        let BatchError::Manifest { problems, .. } = &e else { panic!("{e}") };
        let got: Vec<String> = problems.iter().map(Problem::to_string).collect();
        assert_eq!(
            got,
            [
                "line 2: unknown key `colour` in [defaults] (known: db, set, left, right, character, mapping, method, out_dir, merge_into, animation, time_offset, units)",
                "line 3: `set` in [defaults] names A twice",
                "line 4: unknown method \"best\" in [defaults] (one of nn, nn-cone, blend, lwr, coherent)",
                "line 5: `time_offset` in [defaults] wants a finite number (not NaN or an infinity)",
                "line 6: take 1 (a) has no `character`",
                "line 8: `out` in take 1 wants a string, got integer",
                "line 9: take 2 has no `input`",
            ]
        );
        assert!(e.to_string().starts_with("7 problems in the batch manifest: line 2: unknown key"), "{e}");
        assert!(e.to_string().ends_with("m.toml"), "{e}");
        let e = Manifest::parse("[[take]\ninput = 1", Path::new("m.toml")).unwrap_err().to_string();
        assert!(e.starts_with("1 problem in the batch manifest: line 1: TOML: "), "{e}");
        let e = Manifest::parse("", Path::new("m.toml")).unwrap_err().to_string();
        assert_eq!(
            e,
            "1 problem in the batch manifest: no takes: add [[take]] tables with an `input`: m.toml"
        );
    }

    #[test]
    fn hands_are_taken_from_the_takes_form_over_the_defaults() {
        let dir = tempfile::tempdir().unwrap();
        for f in ["a.trc", "b.trc", "c.trc", "l.hodb", "r.hodb", "one.hodb", "rig.glb"] {
            std::fs::write(dir.path().join(f), "x").unwrap();
        }
        let text = "[defaults]\ncharacter = \"rig.glb\"\nout_dir = \".\"\ntime_offset = 2\n\
                    [defaults.left]\ndb = \"l.hodb\"\nset = [\"A\", \"B\"]\n\
                    [defaults.right]\ndb = \"r.hodb\"\nset = \"C, D\"\n\
                    [[take]]\ninput = \"a.trc\"\n\
                    [[take]]\ninput = \"b.trc\"\ndb = \"one.hodb\"\nset = \"E\"\nmethod = \"nn\"\n\
                    [[take]]\ninput = \"c.trc\"\nout = \"c.gltf\"\n[take.left]\nset = \"F\"\n";
        let m = Manifest::parse(text, &dir.path().join("m.toml")).unwrap();
        let d = dir.path();
        let hand = |db: &str, set: &[&str]| HandPlan {
            db: d.join(db),
            set: set.iter().map(|s| s.to_string()).collect(),
        };
        assert_eq!(
            m.takes[0].hands,
            Hands::Both { left: hand("l.hodb", &["A", "B"]), right: hand("r.hodb", &["C", "D"]) }
        );
        assert_eq!(m.takes[1].hands, Hands::One { side: None, hand: hand("one.hodb", &["E"]) });
        assert_eq!(
            m.takes[2].hands,
            Hands::Both { left: hand("l.hodb", &["F"]), right: hand("r.hodb", &["C", "D"]) }
        );
        assert_eq!(m.takes[0].out, d.join(".").join("a.glb"));
        assert_eq!(m.takes[2].out, d.join("c.gltf"));
        assert_eq!((m.takes[1].method, m.takes[0].method), (Method::Nn, Method::DEFAULT));
        assert_eq!(m.takes[2].line, 18);
        assert_eq!((m.takes[0].time_offset_s, m.takes[1].time_offset_s), (Some(2.0), Some(2.0)));
        // both hands: a database and a set each, in the order left, right
        let both = one_shot(&m.takes[0], vec![None, None]).unwrap();
        let dbs: Vec<&PathBuf> = both.hands.iter().map(|h| &h.db).collect();
        assert_eq!((dbs, both.hand), (vec![&d.join("l.hodb"), &d.join("r.hodb")], None));
        // each hand its own sidecar, the right hand's going to the right database
        let r = d.join("a.right.edits.json");
        let both = one_shot(&m.takes[0], vec![None, Some(r.clone())]).unwrap();
        assert_eq!((&both.hands[0].edits, &both.hands[1].edits), (&None, &Some(r)));
        let one = one_shot(&m.takes[1], vec![Some(d.join("b.edits.json"))]).unwrap();
        assert_eq!(one.job.time_offset_s, Some(2.0));
        assert_eq!(
            one.hands,
            [HandOptions {
                db: d.join("one.hodb"),
                set: vec!["E".into()],
                edits: Some(d.join("b.edits.json"))
            }]
        );
    }
}
