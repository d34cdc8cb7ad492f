//! The reconstruction methods: one [`Method`] and one description table ([`MethodInfo`]) that
//! the command line's help, the app's selector and tooltips and `compare` all read, and the
//! registry that maps each method to its per-frame estimate, its temporal filter and its tuned
//! options. The pipeline itself is [`crate::method::reconstruct`]: every method runs through
//! it, the paper's `nn-cone` included.
//!
//! Adding a method: write its estimate (a [`Estimate::PerFrame`] function or an
//! [`Estimate::Path`] function) and its `static MethodInfo` in a file of its own, then add a
//! variant here and its line in [`Method::info`] and [`Method::ALL`].

use serde::Serialize;

use super::beyond::{blend, coherent};
use super::nearest::Reference;
use super::reconstruct::{BASE_OPTIONS, Options, Source};

/// A reconstruction method (see [`Method::info`] for what each does).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    Nn,
    NnCone,
    Blend,
    Lwr,
    Coherent,
}

impl Method {
    /// The product's default.
    pub const DEFAULT: Method = Method::Lwr;

    /// Every method, in the order menus and help list them.
    pub const ALL: [Method; 5] = [Method::Nn, Method::NnCone, Method::Blend, Method::Lwr, Method::Coherent];

    /// The registry: each method's description, estimate, filter and tuned options.
    pub fn info(self) -> &'static MethodInfo {
        match self {
            Method::Nn => &NN,
            Method::NnCone => &NN_CONE,
            Method::Blend => &blend::BLEND,
            Method::Lwr => &blend::LWR,
            Method::Coherent => &coherent::COHERENT,
        }
    }

    /// The name on the command line, in files and in JSON (`nn-cone`).
    pub fn id(self) -> &'static str {
        self.info().id
    }

    pub fn parse(s: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.id() == s)
    }

    /// The paper's methods: whole database poses, carried over frames with nothing to match,
    /// no gap bridging, the captured markers replaced by the pose.
    pub fn is_paper(self) -> bool {
        self.info().paper
    }

    /// The names of every method, comma separated (for error messages).
    pub fn list() -> String {
        Method::ALL.map(Method::id).join(", ")
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

/// What a method is, for people (help, tooltips) and for the pipeline.
pub struct MethodInfo {
    pub method: Method,
    pub id: &'static str,
    /// One line: what it does per frame and over time.
    pub summary: &'static str,
    /// The paper's conventions ([`Method::is_paper`]).
    pub paper: bool,
    pub estimate: Estimate,
    pub filter: Filter,
    /// The tuned options ([`Options::preset`]).
    pub preset: Options,
}

/// How a frame's pose comes from its nearest reference poses.
pub enum Estimate {
    /// The nearest pose, whole (the paper): one neighbour per frame.
    Nearest,
    /// Computed per frame from [`Options::k`] neighbours into `out` (every reference marker).
    PerFrame(fn(&FrameQuery<'_>, &mut Scratch, &mut [[f32; 3]])),
    /// One of each matched frame's [`Options::k`] neighbours, chosen over the whole take:
    /// `candidates[t]` holds `(pose, per-marker ED in mm)` of the t-th matched frame, nearest
    /// first; returns the chosen index into each list (`None` when there is nothing to choose).
    Path(fn(&Reference, &[Vec<(usize, f32)>], &Options) -> Option<Vec<usize>>),
}

/// The temporal filter over each reconstructed marker trajectory (wrist frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filter {
    /// None.
    None,
    /// The paper's cone (triangular) filter.
    Cone,
    /// Savitzky–Golay of degree [`Options::smooth_degree`].
    SavitzkyGolay,
}

/// One frame as a per-frame estimate sees it.
pub struct FrameQuery<'a> {
    pub reference: &'a Reference,
    /// Reference indices of the set markers observed in this frame.
    pub set: &'a [usize],
    /// Their wrist-frame positions (mm), in `set` order.
    pub points: &'a [[f32; 3]],
    /// The nearest reference poses by the paper's ED: `(pose, ED in mm)`, nearest first.
    pub neighbours: &'a [(usize, f32)],
    pub opts: &'a Options,
}

/// Buffers a per-frame estimate reuses from frame to frame (one per worker).
#[derive(Debug, Default)]
pub struct Scratch {
    pub f32s: Vec<f32>,
    pub f64a: Vec<f64>,
    pub f64b: Vec<f64>,
}

/// The options of the paper's methods: the p-pose database, one neighbour, no bridging, the
/// captured markers replaced.
const PAPER_OPTIONS: Options = Options {
    source: Source::Db,
    k: 1,
    smooth_width: 1,
    gap_fill_max: 0,
    keep_observed: false,
    ..BASE_OPTIONS
};

static NN: MethodInfo = MethodInfo {
    method: Method::Nn,
    id: "nn",
    summary: "the nearest database pose per frame by the set markers' ED, unfiltered (the paper before filtering)",
    paper: true,
    estimate: Estimate::Nearest,
    filter: Filter::None,
    preset: Options { method: Method::Nn, ..PAPER_OPTIONS },
};

static NN_CONE: MethodInfo = MethodInfo {
    method: Method::NnCone,
    id: "nn-cone",
    summary: "the paper: the nearest database pose per frame, then a cone filter of 15 samples at 120 Hz",
    paper: true,
    estimate: Estimate::Nearest,
    filter: Filter::Cone,
    preset: Options { method: Method::NnCone, smooth_width: super::filter::PAPER_WIDTH_120, ..PAPER_OPTIONS },
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_registry_names_each_method_once_and_round_trips() {
        for m in Method::ALL {
            let i = m.info();
            assert_eq!(i.method, m, "{} registered under another variant", i.id);
            assert_eq!(i.preset.method, m, "{}'s preset names another method", i.id);
            assert_eq!(Method::parse(i.id), Some(m));
            assert_eq!(serde_json::to_value(m).unwrap(), serde_json::Value::String(i.id.into()));
            assert!(!i.summary.is_empty());
        }
        let ids: Vec<&str> = Method::ALL.map(Method::id).to_vec();
        assert_eq!(ids, ["nn", "nn-cone", "blend", "lwr", "coherent"]);
        assert_eq!(Method::parse("nope"), None);
        assert!(Method::NnCone.is_paper() && !Method::Lwr.is_paper());
    }
}
