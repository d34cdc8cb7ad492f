//! Takes and corpora: loading capture files, finding the hand layout, and a corpus aligned to
//! its wrist frame with the hand size it records.

use std::ops::Range;
use std::path::{Path, PathBuf};

use super::OpsError;
use super::refine::{self, CorpusNote, CorpusOptions};
use crate::layout::{self, HandLayout, Side};
use crate::method::align::{Aligned, align_take};
use crate::method::coverage::MarkerCoverage;
use crate::method::handsize;
use crate::method::posedb::{PoseDb, SourceFile};
use crate::take::{Take, Units};

/// Loads any supported capture file, its unit decided from the data.
pub fn load_take(path: &Path) -> Result<Take, OpsError> {
    load_take_in(path, None)
}

/// Loads any supported capture file; `units` (`--units`) overrides the unit decided from the
/// data ([`crate::io::units`]).
pub fn load_take_in(path: &Path, units: Option<Units>) -> Result<Take, OpsError> {
    Ok(crate::io::load_with(path, &crate::io::LoadOptions { units, ..Default::default() })?.1)
}

/// Loads a take (in `units` when given) and keeps `frames` of it (0-based, end exclusive) when
/// given.
pub fn load_test_take(
    path: &Path,
    frames: Option<Range<usize>>,
    units: Option<Units>,
) -> Result<Take, OpsError> {
    let take = load_take_in(path, units)?;
    match frames {
        None => Ok(take),
        Some(r) if r.end > take.n_frames() || r.start >= r.end => Err(OpsError::FrameRange {
            start: r.start,
            end: r.end,
            frames: take.n_frames(),
            path: path.to_path_buf(),
        }),
        Some(r) => take.select_frames(r).map_err(|cause| OpsError::Take { cause, path: path.to_path_buf() }),
    }
}

/// How the hand layout is chosen: detected (for one side, when given), or named.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LayoutChoice {
    pub side: Option<Side>,
    /// Alignment markers origin, primary, plane (exactly three); default: the detected layout's.
    pub align: Option<Vec<String>>,
    /// Candidate markers; default: the detected layout's.
    pub markers: Option<Vec<String>>,
}

fn source_path(take: &Take) -> PathBuf {
    take.source.clone().unwrap_or_default()
}

fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// The hand layouts a take's names give (presets, left first), each of the side the file
/// records ([`Take::side`]) or its name spells out where the names carry none
/// ([`layout::detect_named`]): what `fit`, `inspect` and the app read a marker file with.
pub fn named_layouts(take: &Take) -> Vec<HandLayout> {
    layout::detect_named(&take.markers, &file_name(&source_path(take)), take.side)
}

/// The one hand a take is of, by its names, the side its file records or its file name
/// ([`layout::take_side`]); `None` when they do not say.
pub fn take_hand(take: &Take) -> Option<Side> {
    layout::take_side(&take.markers, &file_name(&source_path(take)), take.side)
}

/// The hand a database holds, where something other than a default says so: its markers' names,
/// its source files' names, the geometry (preset `data`) or a build that mirrored takes onto it.
/// A ManipNet database built from files whose names spell no side is of either hand.
pub fn db_hand(db: &PoseDb) -> Option<Side> {
    let h = &db.header;
    held_hand(&h.layout, &h.sources, !h.mirrored.is_empty())
}

/// [`db_hand`] of a corpus.
pub fn corpus_hand(c: &Corpus) -> Option<Side> {
    held_hand(&c.layout, &c.sources, !c.mirrored.is_empty())
}

fn held_hand(l: &HandLayout, sources: &[SourceFile], mirrored: bool) -> Option<Side> {
    let names = layout::take_side(&l.all_markers(), "", None) == Some(l.side);
    let files =
        sources.iter().any(|s| layout::side_from_name(&file_name(Path::new(&s.path))) == Some(l.side));
    (names || files || l.preset == "data" || mirrored).then_some(l.side)
}

/// Refuses a take of the other hand than the one `held` (by the database or the corpus, `by`):
/// its poses would be applied mirrored without a word. Nothing is refused where either side is
/// not known. Search, reconstruction, `handover`, `compare` and the app all check through here.
pub fn check_hand(held: Option<Side>, by: HeldBy, take: &Take) -> Result<(), OpsError> {
    match (held, take_hand(take)) {
        (Some(held), Some(side)) if held != side => {
            Err(OpsError::OtherHand { take: side, held, by, path: source_path(take) })
        }
        _ => Ok(()),
    }
}

/// [`check_hand`] of a take against a database.
pub fn check_db_hand(db: &PoseDb, take: &Take) -> Result<(), OpsError> {
    check_hand(db_hand(db), HeldBy::Database, take)
}

/// What holds the hand a take is checked against ([`check_hand`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeldBy {
    Database,
    Corpus,
}

impl std::fmt::Display for HeldBy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            HeldBy::Database => "the database holds",
            HeldBy::Corpus => "the corpus takes are of",
        })
    }
}

/// Every hand layout of a take: by the names ([`named_layouts`]), or when no preset matches,
/// found from the data ([`layout::discover`]; preset `data`).
pub fn detect_layouts(take: &Take) -> Vec<HandLayout> {
    let by_names = named_layouts(take);
    if !by_names.is_empty() {
        return by_names;
    }
    layout::discover::discover(take).into_iter().map(|h| h.layout).collect()
}

/// [`layout::detect_side`] over [`detect_layouts`].
fn detect_side(take: &Take, side: Option<Side>) -> Result<HandLayout, layout::LayoutError> {
    let found = detect_layouts(take);
    if found.is_empty() {
        return Err(layout::LayoutError::Unknown { found: take.markers.clone() });
    }
    match side {
        None => Ok(found[0].clone()),
        Some(s) => found
            .iter()
            .find(|l| l.side == s)
            .cloned()
            .ok_or_else(|| layout::LayoutError::NoSuchHand { side: s, found: layout::describe(&found) }),
    }
}

/// The hand layout of a take under `choice`. A marker named twice (among the alignment
/// markers or the candidates) or not in the take is an error naming it and the take's file.
pub fn resolve_layout(take: &Take, choice: &LayoutChoice) -> Result<HandLayout, OpsError> {
    let path = source_path(take);
    let wrap = |cause| OpsError::Layout { cause, path: path.clone() };
    if let Some(a) = &choice.align {
        if a.len() != 3 {
            return Err(OpsError::AlignCount { got: a.len() });
        }
        let side = choice
            .side
            .or_else(|| layout::detect_side(&take.markers, None).ok().map(|l| l.side))
            .unwrap_or(Side::Left);
        let arr = [a[0].clone(), a[1].clone(), a[2].clone()];
        return layout::explicit(&take.markers, side, arr, choice.markers.as_deref()).map_err(wrap);
    }
    let mut l = detect_side(take, choice.side).map_err(wrap)?;
    if let Some(m) = &choice.markers {
        // the same check as an explicit layout's: known names, each once
        l.candidates = layout::chosen_candidates(&take.markers, m).map_err(wrap)?;
    }
    Ok(l)
}

/// The layouts to fit for `sides` (`None`: every hand recognised) among those recognised in
/// `take` ([`named_layouts`]: of the side the file records or its name spells out where the
/// names carry none). A layout whose marker names carry no side (ManipNet BVH) is taken as the
/// requested hand.
pub fn choose_layouts(take: &Take, sides: Option<&[Side]>, path: &Path) -> Result<Vec<HandLayout>, OpsError> {
    let wrap = |cause| OpsError::Layout { cause, path: path.to_path_buf() };
    let markers = &take.markers;
    let found = named_layouts(take);
    if found.is_empty() {
        return Err(wrap(layout::LayoutError::Unknown { found: markers.to_vec() }));
    }
    let Some(sides) = sides else { return Ok(found) };
    sides
        .iter()
        .map(|&s| {
            if let Some(l) = found.iter().find(|l| l.side == s) {
                return Ok(l.clone());
            }
            // names without a side, in a file that states none: the hand the caller says
            if found.len() == 1 && found[0].preset == "manipnet" && take_hand(take).is_none() {
                return Ok(found[0].clone().with_side(s));
            }
            Err(wrap(layout::LayoutError::NoSuchHand { side: s, found: layout::describe(&found) }))
        })
        .collect()
}

/// The layouts to fit over one or more marker files (`fit --markers A --markers B`): each
/// file's hands ([`choose_layouts`]), paired with the index of its take, for `sides` (`None`:
/// every hand found). One file is [`choose_layouts`]. Over several, a hand found in two files
/// is refused ([`OpsError::SameHand`]), and so are hands whose sizes (on their alignment
/// markers) differ by more than [`MAX_HAND_RATIO`]: the files' units disagree
/// ([`OpsError::UnitsDisagree`]).
pub fn choose_hand_layouts(
    takes: &[(&Take, &Path)],
    sides: Option<&[Side]>,
) -> Result<Vec<(usize, HandLayout)>, OpsError> {
    if let [(take, path)] = takes {
        return Ok(choose_layouts(take, sides, path)?.into_iter().map(|l| (0, l)).collect());
    }
    let mut found: Vec<(usize, HandLayout)> = Vec::new();
    for (i, (take, path)) in takes.iter().enumerate() {
        for l in choose_layouts(take, None, path)? {
            if let Some((j, _)) = found.iter().find(|(_, o)| o.side == l.side) {
                return Err(OpsError::SameHand {
                    side: l.side,
                    what: "marker files",
                    first: takes[*j].1.to_path_buf(),
                    second: path.to_path_buf(),
                });
            }
            found.push((i, l));
        }
    }
    same_units(takes, &found)?;
    // the hands go into one animation: their files must share one timeline
    let all: Vec<&Take> = takes.iter().map(|(t, _)| *t).collect();
    if let Err(cause) = Take::same_frames(&all) {
        let bad = all.iter().position(|t| Take::same_frames(&[all[0], t]).is_err()).unwrap_or(0);
        return Err(OpsError::Take { cause, path: takes[bad].1.to_path_buf() });
    }
    let Some(sides) = sides else { return Ok(found) };
    sides
        .iter()
        .map(|&s| {
            found.iter().find(|(_, l)| l.side == s).cloned().ok_or_else(|| OpsError::Layout {
                cause: layout::LayoutError::NoSuchHand {
                    side: s,
                    found: layout::describe(&found.iter().map(|(_, l)| l.clone()).collect::<Vec<_>>()),
                },
                path: takes[0].1.to_path_buf(),
            })
        })
        .collect()
}

/// Refuses hands of different files whose sizes differ by more than [`MAX_HAND_RATIO`], naming
/// the smallest and the largest with their sides, files and how each unit was decided.
fn same_units(takes: &[(&Take, &Path)], hands: &[(usize, HandLayout)]) -> Result<(), OpsError> {
    let sizes: Vec<(usize, &HandLayout, f32)> = hands
        .iter()
        .filter_map(|(i, l)| {
            let mm = handsize::hand_size_mm(takes[*i].0, &l.align, &[]).ok().flatten()?;
            (mm > 0.0).then_some((*i, l, mm))
        })
        .collect();
    let small = sizes.iter().min_by(|a, b| a.2.total_cmp(&b.2));
    let big = sizes.iter().max_by(|a, b| a.2.total_cmp(&b.2));
    match (small, big) {
        (Some(s), Some(b)) if s.0 != b.0 && b.2 > s.2 * MAX_HAND_RATIO => {
            let entry = |(i, l, mm): &(usize, &HandLayout, f32)| {
                let t = takes[*i].0;
                (
                    l.side,
                    *mm,
                    crate::io::units::describe(t.units_read, &t.units_from),
                    takes[*i].1.to_path_buf(),
                )
            };
            Err(OpsError::UnitsDisagree { hands: vec![entry(s), entry(b)], max_ratio: MAX_HAND_RATIO })
        }
        _ => Ok(()),
    }
}

/// A corpus ready for a pose database: its layout, every take aligned to the wrist frame, where
/// each take came from, and the hand size the database records.
#[derive(Debug, Clone)]
pub struct Corpus {
    /// The layout asked for, less the candidates the corpus cannot serve (see `notes`).
    pub layout: HandLayout,
    pub aligned: Vec<Aligned>,
    pub sources: Vec<SourceFile>,
    /// The mean over takes of each take's median hand size (mm; [`handsize`]).
    pub hand_mm: Option<f32>,
    /// Coverage of each candidate kept, over the frames with a wrist frame.
    pub coverage: Vec<MarkerCoverage>,
    /// The candidates left out and why, each naming its marker and file.
    pub notes: Vec<CorpusNote>,
    /// The takes (indices into `aligned` and `sources`) of the other hand, mirrored onto
    /// `layout.side` ([`CorpusOptions::mirror`]).
    pub mirrored: Vec<usize>,
}

impl Corpus {
    /// [`Corpus::from_takes_with`] under the default [`CorpusOptions`].
    pub fn from_takes(layout: HandLayout, takes: &[(&Take, SourceFile)]) -> Result<Corpus, OpsError> {
        Corpus::from_takes_with(layout, takes, &CorpusOptions::default())
    }

    /// Aligns `takes` with `layout` and measures the hand; each take comes with what the
    /// database header records of its source. The candidates are those every take holds
    /// (a note names what each file lacks), each physical marker once (a marker coincident with
    /// another is left out with a note), with a coverage of at least `opts.min_coverage`.
    pub fn from_takes_with(
        layout: HandLayout,
        takes: &[(&Take, SourceFile)],
        opts: &CorpusOptions,
    ) -> Result<Corpus, OpsError> {
        if takes.is_empty() {
            return Err(OpsError::NoCorpus);
        }
        let scaled = same_hand_size(&layout, takes, opts)?;
        let owned: Vec<(&Take, SourceFile)>;
        let takes = match &scaled {
            Some(v) => {
                owned = v.iter().zip(takes).map(|(t, (_, s))| (t, s.clone())).collect();
                &owned[..]
            }
            None => takes,
        };
        // one layout aligns every take, so takes of the other hand would be merged in as this
        // one's without a word (ManipNet's `cup1_leftHand.bvh` and `cup1_rightHand.bvh` have the
        // same marker names); the command line and the app both build through here
        let sides: Vec<Option<Side>> = takes
            .iter()
            .map(|(t, s)| layout::take_side(&t.markers, &file_name(Path::new(&s.path)), t.side))
            .collect();
        let hands: Vec<(Side, PathBuf)> = sides
            .iter()
            .zip(takes)
            .filter_map(|(side, (_, s))| side.map(|side| (side, PathBuf::from(&s.path))))
            .collect();
        let mirrored: Vec<usize> = if opts.mirror {
            (0..takes.len()).filter(|&i| sides[i].is_some_and(|s| s != layout.side)).collect()
        } else {
            if hands.iter().any(|(s, _)| *s != hands[0].0) {
                return Err(OpsError::MixedHands { hands });
            }
            Vec::new()
        };
        let paths: Vec<PathBuf> = takes.iter().map(|(_, s)| PathBuf::from(&s.path)).collect();
        let with_paths: Vec<(&Take, PathBuf)> =
            takes.iter().map(|(t, _)| *t).zip(paths.iter().cloned()).collect();
        let (mut layout, mut notes) = refine::shared_markers(&layout, &with_paths);
        let no_candidates = |side| OpsError::Layout {
            cause: layout::LayoutError::NoCandidates { side },
            path: paths[0].clone(),
        };
        if layout.candidates.is_empty() {
            return Err(no_candidates(layout.side));
        }
        let mut aligned = align_all(takes, &layout, &mirrored)?;
        let (mut coverage, low) = refine::low_coverage(&aligned, &paths, opts.min_coverage);
        if !low.is_empty() {
            let out: Vec<&String> =
                coverage.iter().filter(|c| c.fraction < opts.min_coverage).map(|c| &c.name).collect();
            layout.candidates.retain(|c| !out.contains(&c));
            coverage.retain(|c| c.fraction >= opts.min_coverage);
            notes.extend(low);
            if layout.candidates.is_empty() {
                return Err(no_candidates(layout.side));
            }
            aligned = align_all(takes, &layout, &mirrored)?;
        }
        // the places of markers left out would send the rig after markers no output holds
        let kept: Vec<String> = layout.all_markers();
        layout.places.retain(|(n, _)| kept.contains(n));
        let hand_mm = handsize::corpus_hand_mm(takes.iter().map(|(t, _)| *t), &layout.align)
            .map_err(|cause| OpsError::Take { cause, path: PathBuf::from(&takes[0].1.path) })?;
        let sources = takes.iter().map(|(_, s)| s.clone()).collect();
        Ok(Corpus { layout, aligned, sources, hand_mm, coverage, notes, mirrored })
    }

    /// Frames of the corpus without a wrist frame (skipped by the database).
    pub fn frames_without_wrist(&self) -> usize {
        self.aligned.iter().map(|a| a.skipped.len()).sum()
    }
}

/// Every take aligned with `layout`, the takes `mirrored` mirrored in the wrist frame; a take
/// that cannot be aligned is an error naming its file.
fn align_all(
    takes: &[(&Take, SourceFile)],
    layout: &HandLayout,
    mirrored: &[usize],
) -> Result<Vec<Aligned>, OpsError> {
    takes
        .iter()
        .enumerate()
        .map(|(i, (t, s))| {
            let a = align_take(t, &layout.align, &layout.candidates)
                .map_err(|cause| OpsError::Align { cause, path: PathBuf::from(&s.path) })?;
            Ok(if mirrored.contains(&i) { a.mirrored() } else { a })
        })
        .collect()
}

/// [`load_corpus_with`] under the default [`CorpusOptions`].
pub fn load_corpus(paths: &[PathBuf], choice: &LayoutChoice) -> Result<Corpus, OpsError> {
    load_corpus_with(paths, choice, &CorpusOptions::default())
}

/// The largest ratio of two corpus takes' hand sizes accepted as one corpus: people's hands
/// differ by less (a 150 to a 230 mm hand), a unit read wrong by 2.5x or more.
pub const MAX_HAND_RATIO: f32 = 1.5;

/// `None` when the takes' hand sizes (on the alignment markers, [`handsize::hand_size_mm`])
/// are within [`MAX_HAND_RATIO`] of each other; else the takes each scaled to the mean hand
/// with `opts.scale_hand`, or the refusal naming the smallest and the largest hand.
fn same_hand_size(
    layout: &HandLayout,
    takes: &[(&Take, SourceFile)],
    opts: &CorpusOptions,
) -> Result<Option<Vec<Take>>, OpsError> {
    let mut sizes = Vec::with_capacity(takes.len());
    for (t, _) in takes {
        // a take without the alignment markers is told later, by the alignment
        sizes.push(handsize::hand_size_mm(t, &layout.align, &[]).ok().flatten().filter(|mm| *mm > 0.0));
    }
    let known: Vec<(usize, f32)> = sizes.iter().enumerate().filter_map(|(i, s)| s.map(|s| (i, s))).collect();
    let (Some(&small), Some(&big)) =
        (known.iter().min_by(|a, b| a.1.total_cmp(&b.1)), known.iter().max_by(|a, b| a.1.total_cmp(&b.1)))
    else {
        return Ok(None);
    };
    if big.1 <= small.1 * MAX_HAND_RATIO {
        return Ok(None);
    }
    if !opts.scale_hand {
        let entry = |(i, mm): (usize, f32)| {
            let t = takes[i].0;
            (PathBuf::from(&takes[i].1.path), mm, crate::io::units::describe(t.units_read, &t.units_from))
        };
        return Err(OpsError::HandSizes { takes: vec![entry(small), entry(big)], max_ratio: MAX_HAND_RATIO });
    }
    let mean = handsize::mean_size(&known.iter().map(|k| k.1).collect::<Vec<_>>()).unwrap_or(1.0);
    takes
        .iter()
        .zip(&sizes)
        .map(|((t, s), size)| match size {
            Some(mm) => handsize::scale_hand(t, &layout.align[0], mean / mm)
                .map_err(|cause| OpsError::Take { cause, path: PathBuf::from(&s.path) }),
            None => Ok((*t).clone()),
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// Loads corpus files, finds the layout under `choice` on the first take of the asked hand (or
/// of either), aligns every take.
pub fn load_corpus_with(
    paths: &[PathBuf],
    choice: &LayoutChoice,
    opts: &CorpusOptions,
) -> Result<Corpus, OpsError> {
    let takes = load_corpus_takes(paths, opts)?;
    corpus_of(&takes, paths, choice, opts)
}

/// A corpus of each of `sides` from the same files, read once ([`load_corpus_with`] for each
/// side, `choice.side` replaced): `build-db --hand both`, a database per hand.
pub fn load_corpora_with(
    paths: &[PathBuf],
    sides: &[Side],
    choice: &LayoutChoice,
    opts: &CorpusOptions,
) -> Result<Vec<Corpus>, OpsError> {
    let takes = load_corpus_takes(paths, opts)?;
    sides
        .iter()
        .map(|&s| corpus_of(&takes, paths, &LayoutChoice { side: Some(s), ..choice.clone() }, opts))
        .collect()
}

fn load_corpus_takes(paths: &[PathBuf], opts: &CorpusOptions) -> Result<Vec<(Take, SourceFile)>, OpsError> {
    if paths.is_empty() {
        return Err(OpsError::NoCorpus);
    }
    let mut takes = Vec::with_capacity(paths.len());
    for p in paths {
        takes.push((load_take_in(p, opts.units)?, SourceFile::hash(p, 0)?));
    }
    Ok(takes)
}

/// The corpus of the takes read from `paths` under `choice`.
fn corpus_of(
    takes: &[(Take, SourceFile)],
    paths: &[PathBuf],
    choice: &LayoutChoice,
    opts: &CorpusOptions,
) -> Result<Corpus, OpsError> {
    // the layout of the asked hand comes from a take of that hand (or of either), so a corpus
    // mixing hands is told as such (or mirrored) whichever comes first; when every take is of
    // the other hand, mirroring takes the first as the asked hand
    let side_of =
        |(t, s): &(Take, SourceFile)| layout::take_side(&t.markers, &file_name(Path::new(&s.path)), t.side);
    let (at, retarget) = match choice.side {
        Some(want) => match takes.iter().position(|x| side_of(x).is_none_or(|s| s == want)) {
            Some(i) => (i, None),
            None if opts.mirror => (0, Some(want)),
            None => (0, None),
        },
        None => (0, None),
    };
    let own = LayoutChoice { side: retarget.map_or(choice.side, |_| side_of(&takes[0])), ..choice.clone() };
    let layout = resolve_layout(&takes[at].0, &own).map_err(|e| match e {
        OpsError::Layout { cause, .. } => OpsError::Layout { cause, path: paths[at].clone() },
        e => e,
    })?;
    let layout = match retarget {
        Some(want) => layout.with_side(want),
        None => layout,
    };
    let refs: Vec<(&Take, SourceFile)> = takes.iter().map(|(t, s)| (t, s.clone())).collect();
    Corpus::from_takes_with(layout, &refs, opts)
}

/// The layout a comparison of `test` against the corpus `takes` (read from `paths`) uses: the
/// candidates the corpus serves under `opts` ([`Corpus::from_takes_with`]) that the test holds,
/// with the notes naming what was left out of which file.
pub fn compare_layout(
    layout: HandLayout,
    takes: &[Take],
    paths: &[PathBuf],
    test: &Take,
    test_path: &Path,
    opts: &CorpusOptions,
) -> Result<(HandLayout, Vec<CorpusNote>), OpsError> {
    let srcs: Vec<(&Take, SourceFile)> = takes
        .iter()
        .zip(paths)
        .map(|(t, p)| {
            (t, SourceFile { path: p.display().to_string(), sha256: String::new(), frames_used: 0 })
        })
        .collect();
    let c = Corpus::from_takes_with(layout, &srcs, opts)?;
    check_hand(corpus_hand(&c), HeldBy::Corpus, test)?;
    let mut notes = c.notes;
    let (l, note) = refine::for_test(&c.layout, test, test_path);
    notes.extend(note);
    let l = l.ok_or_else(|| OpsError::Layout {
        cause: layout::LayoutError::NoCandidates { side: c.layout.side },
        path: test_path.to_path_buf(),
    })?;
    Ok((l, notes))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::synth;

    #[test]
    fn a_corpus_records_the_mean_hand_size_and_names_the_take_it_cannot_align() {
        let a = synth::hand_take(50, 1, &synth::SynthOptions::default());
        let (align, cands) = synth::names(&a);
        let l = layout::explicit(&a.markers, Side::Left, align.clone(), Some(&cands)).unwrap();
        let src = |p: &str| SourceFile { path: p.into(), sha256: String::new(), frames_used: 0 };
        let c = Corpus::from_takes(l.clone(), &[(&a, src("a.trc")), (&a, src("b.trc"))]).unwrap();
        assert_eq!(c.aligned.len(), 2);
        let one = handsize::hand_size_mm(&a, &align, &[]).unwrap().unwrap();
        assert!((c.hand_mm.unwrap() - one).abs() < 1e-4);
        // a take lacking candidates narrows the corpus to the shared ones, with a note
        let short = a.select_markers(&["A0", "A1", "A2", "F0J3", "F1J3"]).unwrap();
        let c = Corpus::from_takes(l.clone(), &[(&a, src("a.trc")), (&short, src("short.trc"))]).unwrap();
        assert_eq!(c.layout.candidates, ["F0J3", "F1J3"]);
        assert_eq!(c.aligned[0].markers, ["F0J3", "F1J3"]);
        assert!(
            c.notes[0].to_string().starts_with("short.trc lacks F0J0, F0J1, F0J2, F1J0"),
            "{}",
            c.notes[0]
        );
        // one lacking an alignment marker cannot be aligned: the error names it
        let no_wrist = a.select_markers(&["A0", "A1", "F0J3"]).unwrap();
        let e = Corpus::from_takes(l, &[(&a, src("a.trc")), (&no_wrist, src("short.trc"))]).unwrap_err();
        assert!(e.to_string().starts_with("aligning short.trc:"), "{e}");
    }

    #[test]
    fn frame_ranges_outside_the_take_are_refused_with_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.trc");
        crate::io::trc::write(&synth::hand_take(20, 1, &synth::SynthOptions::default()), &p).unwrap();
        assert_eq!(load_test_take(&p, Some(5..10), None).unwrap().n_frames(), 5);
        let e = load_test_take(&p, Some(10..30), None).unwrap_err().to_string();
        assert!(e.contains("10..30") && e.contains("20 frames") && e.contains("t.trc"), "{e}");
    }
}
