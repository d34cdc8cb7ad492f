//! Hands found from the data, for captures whose marker names match no preset (a vendor's own
//! abbreviations, markers named by the lab, or names that mean nothing).
//!
//! # How
//!
//! 1. Over (up to [`MAX_FRAMES`] evenly spaced) frames, every pair of markers gets the mean,
//!    standard deviation and maximum of its distance over the frames holding both. Markers
//!    within [`crate::geom::COINCIDENT_MM`] of an earlier one in every frame are
//!    one marker (the later is passed over).
//! 2. An **alignment triple** is three markers that stay rigid with respect to each other
//!    (every pair's distance varies by at most [`RIGID_MM`] standard deviation), hand-sized
//!    (sides [`MIN_SIDE_MM`]..[`MAX_SIDE_MM`]) and present together in most frames.
//! 3. Its **candidates** are the markers that stay within hand reach ([`REACH_MM`]) of each of
//!    the three and move with it (distance standard deviation at most [`FOLLOW_MM`]), except
//!    markers rigid with something out of reach (a prop: the guitar's markers are rigid with
//!    each other half a metre apart).
//!    Of those, the ones more than [`WRIST_ZONE_MM`] behind the triple (against the distal
//!    direction, from the triple's centroid towards its candidates, in its frame) are not the
//!    hand's: the forearm marker, the elbow, the waist by a hanging arm.
//! 4. Among the triples with at least [`MIN_CANDIDATES`] candidates, those within
//!    [`RIGID_SLACK_MM`] of the most rigid count as rigid as it; of those, the one with the most
//!    candidates (a wrist triple on the knuckles of the thumb and the little finger loses the
//!    index fingertip, which curls towards and away from them), then the one whose triangle
//!    has the largest smallest height (the best conditioned wrist frame) is a hand; its
//!    markers leave the pool and the next hand is sought among the rest. A triple whose
//!    smallest height is under [`MIN_HEIGHT_MM`] is no wrist frame: a finger held still for a
//!    take is as rigid as the back of the hand (the guitar's left index finger, L-B1..B3, is
//!    the most rigid triple of `Arpeggio.csv`) but its markers lie nearly on a line. The
//!    number of candidates ranks only triples as rigid as the most rigid: ranked first, a
//!    triple of fingertips reaches further, into the other hand (L-C2, L-D1, L-D2 of
//!    `Arpeggio.csv` reach the right thumb), and would win.
//!    The slack is tight because a loose one lets a long side pick markers that move with the
//!    fingers (with 1 mm: R-A1, the thumb tip, whose reconstruction of the guitar's right
//!    hand erred 14% more than the preset's wrist triple's); 0.3 mm misses the wrist triple of
//!    the first 2300 frames of `Arpeggio.csv` (0.79 mm against 0.43 mm of R-Wan-nei, R-Wan-2,
//!    R-Wan-wai, a flatter triangle, 34 mm high against 45 mm).
//!    The hand then walks out along the limb: a triple among its candidates, as rigid, jointed
//!    to it (some pair across the two is not rigid) and [`DISTAL_STEP_MM`] distal of it takes
//!    its place (the styloid and forearm markers of a full-body set are one rigid body that holds
//!    the hand as candidates; the hand's own triple lies beyond the wrist). A later triple whose
//!    markers all move with an earlier hand's is that hand again and never a second hand.
//! 5. The **side** comes from the names when the hand's markers share a side word or prefix
//!    (`L`/`R`, `Left`/`Right`, `l_`, ...). When they say nothing it comes from the hand's
//!    chirality: with `d` the distal direction (wrist towards the hand's markers), `n` the
//!    palmar normal and `t` the thumb's side, a right hand has `(d × n) · t > 0`, a left hand
//!    `< 0`. In the wrist frame, over the mean positions: the palm plane's normal is their
//!    least-variance direction; the thumb's side is the side of the lateral axis (`d ×` normal)
//!    with the farthest marker (the thumb sticks out further than the little finger), the
//!    thumb the markers beyond [`THUMB_SHARE`] of that reach; the palmar side is the side of
//!    the plane the other markers lie on relative to the thumb (the fingers curl palmar).
//!    Measured right on every hand of the guitar takes and the ManipNet takes in
//!    `../shared/data` (`tests/corpora.rs`).

use glam::Vec3;

use super::{HandLayout, Place, Side};
use crate::geom::COINCIDENT_MM;
use crate::take::Take;

/// Most frames looked at (evenly spaced over the take).
pub const MAX_FRAMES: usize = 3000;
/// Largest standard deviation (mm) of a pair's distance for the pair to count as rigid.
pub const RIGID_MM: f32 = 2.0;
/// A triple's sides: at least this long (mm), so the wrist frame is well conditioned.
pub const MIN_SIDE_MM: f32 = 15.0;
/// ...and at most this long (mm): a hand, not a prop.
pub const MAX_SIDE_MM: f32 = 150.0;
/// A candidate stays within this distance (mm) of each alignment marker.
pub const REACH_MM: f32 = 250.0;
/// A candidate's distance to each alignment marker varies by at most this (mm, std).
pub const FOLLOW_MM: f32 = 25.0;
/// Triples this close (mm) to the most rigid one's spread count as rigid as it.
pub const RIGID_SLACK_MM: f32 = 0.4;
/// A triple's smallest height (mm): its plane marker stands at least this far off the line of
/// the other two, so the frame's rotation about that line is well defined.
pub const MIN_HEIGHT_MM: f32 = 15.0;
/// Fewest candidates a hand has.
pub const MIN_CANDIDATES: usize = 4;
/// Markers this far (share of the farthest) out on the thumb's side of the palm are the thumb.
pub const THUMB_SHARE: f32 = 0.6;
/// Least share of the frames a triple must be present in together.
pub const MIN_TRIPLE_COVERAGE: f64 = 0.5;
/// How far (mm) a hand's own markers lie behind its triple, against the distal direction: the
/// wrist's styloid markers sit 50–70 mm behind a triple on the back of the hand; a forearm
/// marker (halfway up the forearm) 150 mm and more, the elbow and the waist further.
pub const WRIST_ZONE_MM: f32 = 100.0;
/// A triple this far (mm) distal of a hand's triple, among its candidates, rigid in itself but
/// jointed to it, is the hand's and the first one the forearm's (the styloids and the forearm
/// marker are one rigid body; the hand moves against it at the wrist).
pub const DISTAL_STEP_MM: f32 = 30.0;
/// Frames looked at to place the candidates in a triple's frame (evenly spaced).
const PLACE_FRAMES: usize = 300;

/// Distance statistics of one pair of markers over the frames holding both.
#[derive(Debug, Clone, Copy, Default)]
struct PairStats {
    n: usize,
    mean: f32,
    std: f32,
    max: f32,
}

/// A hand found from the data, with what it was found from.
#[derive(Debug, Clone, PartialEq)]
pub struct FoundHand {
    pub layout: HandLayout,
    /// Largest standard deviation (mm) of the triple's pairwise distances.
    pub spread_mm: f32,
    /// Whether the side came from the names (else from the chirality).
    pub side_from_names: bool,
}

struct Sampled {
    frames: Vec<usize>,
}

fn sample(take: &Take) -> Sampled {
    let n = take.n_frames();
    let step = n.div_ceil(MAX_FRAMES).max(1);
    Sampled { frames: (0..n).step_by(step).collect() }
}

fn pair_stats(take: &Take, s: &Sampled) -> Vec<PairStats> {
    let m = take.n_markers();
    let mut out = vec![PairStats::default(); m * m];
    for a in 0..m {
        for b in a + 1..m {
            let (mut n, mut sum, mut sum2, mut max) = (0usize, 0f64, 0f64, 0f32);
            for &f in &s.frames {
                if let (Some(p), Some(q)) = (take.get(f, a), take.get(f, b)) {
                    let d = p.distance(q);
                    n += 1;
                    sum += d as f64;
                    sum2 += (d as f64) * (d as f64);
                    max = max.max(d);
                }
            }
            let st = if n == 0 {
                PairStats::default()
            } else {
                let mean = sum / n as f64;
                let var = (sum2 / n as f64 - mean * mean).max(0.0);
                PairStats { n, mean: mean as f32, std: var.sqrt() as f32, max }
            };
            out[a * m + b] = st;
            out[b * m + a] = st;
        }
    }
    out
}

/// The largest standard deviation of the pairwise distances of `triple` in `take`: how rigid
/// it is (mm). `None` when two of them are never present together.
pub fn triple_spread_mm(take: &Take, triple: [usize; 3]) -> Option<f32> {
    let s = sample(take);
    let mut worst = 0f32;
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let (a, b) = (triple[i], triple[j]);
        let d: Vec<f32> =
            s.frames.iter().filter_map(|&f| Some(take.get(f, a)?.distance(take.get(f, b)?))).collect();
        if d.is_empty() {
            return None;
        }
        let mean = d.iter().map(|&x| x as f64).sum::<f64>() / d.len() as f64;
        let var = d.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / d.len() as f64;
        worst = worst.max(var.sqrt() as f32);
    }
    Some(worst)
}

struct Triple {
    idx: [usize; 3],
    spread: f32,
    /// The triangle's smallest height (mm, on the mean distances).
    height: f32,
    members: Vec<usize>,
    /// The markers within reach that move with it, before the prop and distal filters: a
    /// later triple all of whose markers are here is this hand seen again.
    near: Vec<usize>,
    /// The members' mean positions in the triple's frame, its centroid there and the distal
    /// direction (from the centroid towards the members).
    placed: Vec<(usize, Vec3)>,
    centre: Vec3,
    distal: Vec3,
}

/// The smallest height (mm) of a triangle with sides `a`, `b`, `c` (twice the area, by Heron,
/// over the longest side): how far the farthest-from-collinear point stands off the others.
fn smallest_height_mm(a: f32, b: f32, c: f32) -> f32 {
    let s = (a + b + c) / 2.0;
    let area = (s * (s - a) * (s - b) * (s - c)).max(0.0).sqrt();
    2.0 * area / a.max(b).max(c).max(f32::EPSILON)
}

/// Every hand found in `take` from its geometry (left first). Names are used only for the side.
pub fn discover(take: &Take) -> Vec<FoundHand> {
    let m = take.n_markers();
    let s = sample(take);
    if s.frames.is_empty() || m < 3 + MIN_CANDIDATES {
        return Vec::new();
    }
    let st = pair_stats(take, &s);
    let at = |a: usize, b: usize| st[a * m + b];
    let least = (s.frames.len() as f64 * MIN_TRIPLE_COVERAGE).ceil() as usize;
    // one physical marker under two names: the later one is passed over
    let mut alias = vec![false; m];
    for b in 0..m {
        for a in (0..b).filter(|&a| !alias[a]) {
            let p = at(a, b);
            if p.n > 0 && p.max <= COINCIDENT_MM {
                alias[b] = true;
                break;
            }
        }
    }
    let live: Vec<usize> = (0..m).filter(|&i| !alias[i]).collect();
    let step = s.frames.len().div_ceil(PLACE_FRAMES).max(1);
    let placed_frames: Vec<usize> = s.frames.iter().copied().step_by(step).collect();
    let rigid = |a: usize, b: usize| {
        let p = at(a, b);
        p.n >= least && p.std <= RIGID_MM && (MIN_SIDE_MM..=MAX_SIDE_MM).contains(&p.mean)
    };
    let mut triples: Vec<Triple> = Vec::new();
    for (x, &a) in live.iter().enumerate() {
        for (y, &b) in live.iter().enumerate().skip(x + 1) {
            if !rigid(a, b) {
                continue;
            }
            for &c in &live[y + 1..] {
                if !rigid(a, c) || !rigid(b, c) {
                    continue;
                }
                let together = s
                    .frames
                    .iter()
                    .filter(|&&f| take.is_present(f, a) && take.is_present(f, b) && take.is_present(f, c))
                    .count();
                if together < least {
                    continue;
                }
                let height = smallest_height_mm(at(a, b).mean, at(a, c).mean, at(b, c).mean);
                if height < MIN_HEIGHT_MM {
                    continue;
                }
                let idx = [a, b, c];
                let near = near_of(&live, idx, &at);
                let members = members_of(&live, idx, &at);
                let spread = at(a, b).std.max(at(a, c).std).max(at(b, c).std);
                let (members, placed, centre, distal) = distal_only(take, &placed_frames, idx, members);
                triples.push(Triple { idx, spread, height, members, near, placed, centre, distal });
            }
        }
    }
    let mut in_triple = vec![false; m];
    let mut taken = vec![false; m];
    let mut chosen: Vec<&Triple> = Vec::new();
    choose(&triples, &mut chosen, &mut in_triple, &mut taken, &at);
    // a marker two hands could hold goes to the one it follows most closely
    let follow = |x: usize, t: &Triple| t.idx.iter().map(|&a| at(x, a).std).fold(0f32, f32::max);
    let mut hands = Vec::new();
    for (h, t) in chosen.iter().enumerate() {
        let members: Vec<usize> = t
            .members
            .iter()
            .copied()
            .filter(|&x| !in_triple[x])
            .filter(|&x| {
                chosen.iter().enumerate().all(|(o, u)| {
                    o == h
                        || !u.members.contains(&x)
                        || follow(x, t) < follow(x, u)
                        || (follow(x, t) == follow(x, u) && h < o)
                })
            })
            .collect();
        if members.len() >= MIN_CANDIDATES {
            hands.push(hand(take, &s, t.idx, members, t.spread));
        }
    }
    hands.sort_by_key(|h| h.layout.side == Side::Right);
    hands
}

/// Picks the hands' triples, greedily: the most rigid first; a later triple must hold a marker
/// that is not an earlier hand's (else it is that hand seen from another triple).
fn choose<'a>(
    triples: &'a [Triple],
    chosen: &mut Vec<&'a Triple>,
    in_triple: &mut [bool],
    taken: &mut [bool],
    at: &dyn Fn(usize, usize) -> PairStats,
) {
    loop {
        let count = |t: &Triple| t.members.iter().filter(|&&i| !in_triple[i]).count();
        // a triple whose markers all move with an earlier hand's triple is that hand again (an
        // ART hand's finger bases, the forearm behind a hand): one hand is never two
        let seen =
            |t: &Triple| chosen.iter().any(|u| t.idx.iter().all(|i| u.idx.contains(i) || u.near.contains(i)));
        let open: Vec<&Triple> = triples
            .iter()
            .filter(|t| t.idx.iter().all(|&i| !in_triple[i]) && t.idx.iter().any(|&i| !taken[i]))
            .filter(|t| count(t) >= MIN_CANDIDATES && !seen(t))
            .collect();
        let least_spread = open.iter().map(|t| t.spread).fold(f32::INFINITY, f32::min);
        let best = |v: Vec<&'a Triple>| {
            v.into_iter().max_by(|a, b| count(a).cmp(&count(b)).then(a.height.total_cmp(&b.height)))
        };
        // as rigid as the most rigid: the one holding the most of the hand, then the best
        // conditioned wrist frame
        let Some(mut t) =
            best(open.iter().copied().filter(|t| t.spread <= least_spread + RIGID_SLACK_MM).collect())
        else {
            break;
        };
        // then as far out along the limb as a rigid triple goes: a triple on the forearm holds
        // the hand as its candidates, and the hand's own triple lies distal of it, jointed
        for _ in 0..triples.len() {
            let further = open.iter().copied().filter(|u| {
                u.spread <= least_spread + RIGID_SLACK_MM
                    && u.idx.iter().all(|i| t.members.contains(i))
                    && jointed(t.idx, u.idx, &at)
                    && distal_step(t, u) >= DISTAL_STEP_MM
            });
            match best(further.collect()) {
                Some(u) => t = u,
                None => break,
            }
        }
        for &i in t.idx.iter().chain(&t.members) {
            taken[i] = true;
        }
        for &i in &t.idx {
            in_triple[i] = true;
        }
        chosen.push(t);
    }
}

/// Whether two triples move against each other (some pair across them is not rigid).
fn jointed(a: [usize; 3], b: [usize; 3], at: &dyn Fn(usize, usize) -> PairStats) -> bool {
    a.iter().any(|&x| b.iter().any(|&y| x != y && at(x, y).std > RIGID_MM))
}

/// How far (mm) `u`'s markers lie distal of `t`'s centroid, in `t`'s frame.
fn distal_step(t: &Triple, u: &Triple) -> f32 {
    let at = |i: usize| t.placed.iter().find(|p| p.0 == i).map(|p| p.1);
    let Some(ps) = u.idx.iter().map(|&i| at(i)).collect::<Option<Vec<Vec3>>>() else { return f32::MIN };
    let c = ps.iter().sum::<Vec3>() / 3.0;
    (c - t.centre).dot(t.distal)
}

/// The markers that stay within reach of every marker of `idx` and move with it, less those
/// rigid with a marker out of reach (a prop near the hand).
fn members_of(live: &[usize], idx: [usize; 3], at: &dyn Fn(usize, usize) -> PairStats) -> Vec<usize> {
    let near = |x: usize| near_to(x, idx, at);
    live.iter()
        .copied()
        .filter(|x| !idx.contains(x))
        .filter(|&x| near(x))
        .filter(|&x| {
            !live.iter().any(|&y| {
                let p = at(x, y);
                y != x && p.n > 0 && p.std <= RIGID_MM * 0.25 && !idx.contains(&y) && !near(y)
            })
        })
        .collect()
}

/// Whether `x` stays within reach of every marker of `idx` and moves with it.
fn near_to(x: usize, idx: [usize; 3], at: &dyn Fn(usize, usize) -> PairStats) -> bool {
    idx.iter().all(|&t| {
        let p = at(x, t);
        p.n > 0 && p.max <= REACH_MM && p.std <= FOLLOW_MM
    })
}

/// The markers near `idx` ([`near_to`]), props and all.
fn near_of(live: &[usize], idx: [usize; 3], at: &dyn Fn(usize, usize) -> PairStats) -> Vec<usize> {
    live.iter().copied().filter(|x| !idx.contains(x) && near_to(*x, idx, at)).collect()
}

/// Mean positions of `members` in the frame of `idx` over `frames`, and the members that are
/// not behind it: with the distal direction from the triple's centroid to the members', those
/// at most [`WRIST_ZONE_MM`] behind (a member never seen with the triple is kept). Returns the
/// kept members, the placed ones, the centroid and the distal direction.
fn distal_only(
    take: &Take,
    frames: &[usize],
    idx: [usize; 3],
    members: Vec<usize>,
) -> (Vec<usize>, Vec<(usize, Vec3)>, Vec3, Vec3) {
    let mut sum = vec![(Vec3::ZERO, 0usize); members.len()];
    let (mut tri, mut n_tri) = (Vec3::ZERO, 0usize);
    for &f in frames {
        let Some(a) = idx.iter().map(|&i| take.get(f, i)).collect::<Option<Vec<Vec3>>>() else { continue };
        let Some(w) = crate::geom::wrist_frame(a[0], a[1], a[2]) else { continue };
        let inv = w.inverse();
        tri += a.iter().map(|p| inv.transform_point3(*p)).sum::<Vec3>() / 3.0;
        n_tri += 1;
        for (k, &i) in members.iter().enumerate() {
            if let Some(p) = take.get(f, i) {
                sum[k].0 += inv.transform_point3(p);
                sum[k].1 += 1;
            }
        }
    }
    let centre = tri / n_tri.max(1) as f32;
    let placed: Vec<(usize, Vec3)> =
        members.iter().zip(&sum).filter(|(_, s)| s.1 > 0).map(|(&i, s)| (i, s.0 / s.1 as f32)).collect();
    let place = |i: usize| placed.iter().find(|p| p.0 == i).map(|p| p.1);
    let mut kept = members.clone();
    let mut distal = Vec3::ZERO;
    // twice: the first direction leans towards the markers behind, which the second leaves out
    for _ in 0..2 {
        let ps: Vec<Vec3> = kept.iter().filter_map(|&i| place(i)).collect();
        if ps.is_empty() {
            break;
        }
        distal = (ps.iter().sum::<Vec3>() / ps.len() as f32 - centre).normalize_or_zero();
        kept = members
            .iter()
            .copied()
            .filter(|&i| place(i).is_none_or(|p| (p - centre).dot(distal) >= -WRIST_ZONE_MM))
            .collect();
    }
    (kept, placed, centre, distal)
}

/// The layout of a found hand: the triple ordered `[origin, primary, plane]` (origin the marker
/// farthest from the candidates, primary the farther of the others from it), the side.
fn hand(take: &Take, s: &Sampled, idx: [usize; 3], members: Vec<usize>, spread: f32) -> FoundHand {
    let mean_of = |i: usize| -> Vec3 {
        let (mut sum, mut n) = (Vec3::ZERO, 0);
        for &f in &s.frames {
            if let Some(p) = take.get(f, i) {
                sum += p;
                n += 1;
            }
        }
        sum / n.max(1) as f32
    };
    // distances on the mean world positions only order the triple; nothing is measured there
    let centre = members.iter().map(|&i| mean_of(i)).sum::<Vec3>() / members.len().max(1) as f32;
    let mut tri = idx;
    tri.sort_by(|&a, &b| mean_of(b).distance(centre).total_cmp(&mean_of(a).distance(centre)));
    let (o, rest) = (tri[0], [tri[1], tri[2]]);
    let (p, q) = if mean_of(rest[0]).distance(mean_of(o)) >= mean_of(rest[1]).distance(mean_of(o)) {
        (rest[0], rest[1])
    } else {
        (rest[1], rest[0])
    };
    let mut candidates = members;
    candidates.sort_unstable();
    let names_of = |v: &[usize]| v.iter().map(|&i| take.markers[i].clone()).collect::<Vec<_>>();
    let all: Vec<usize> = [o, p, q].into_iter().chain(candidates.iter().copied()).collect();
    let (side, from_names) = match side_from_names(&names_of(&all)) {
        Some(side) => (side, true),
        None => (chirality(take, s, [o, p, q], &candidates), false),
    };
    let align = [o, p, q].map(|i| take.markers[i].clone());
    let cands = names_of(&candidates);
    let places = all.iter().map(|&i| (take.markers[i].clone(), Place::Other)).collect();
    FoundHand {
        layout: HandLayout { side, preset: "data".into(), align, candidates: cands, places },
        spread_mm: spread,
        side_from_names: from_names,
    }
}

/// The side the names of one hand's markers agree on: a shared side word (`left`, `right`) or
/// a side letter before a separator or a capital (`L-`, `R_`, `LTHM1`, `l.index`). `None` when
/// they disagree or say nothing.
pub fn side_from_names(names: &[String]) -> Option<Side> {
    let of = |n: &str| -> Option<Side> {
        let lower = n.to_ascii_lowercase();
        let stripped = lower.rsplit([':', '|']).next().unwrap_or(&lower);
        if let Some(side) = super::side_from_name(stripped) {
            return Some(side);
        }
        let raw = n.rsplit([':', '|']).next().unwrap_or(n);
        let mut ch = raw.chars();
        let first = ch.next()?;
        let second = ch.next();
        let sep =
            matches!(second, Some('-' | '_' | '.' | ' ')) || second.is_some_and(|c| c.is_ascii_uppercase());
        match (first, sep) {
            ('L' | 'l', true) => Some(Side::Left),
            ('R' | 'r', true) => Some(Side::Right),
            _ => None,
        }
    };
    let sides: Vec<Option<Side>> = names.iter().map(|n| of(n)).collect();
    let first = sides.first().copied().flatten()?;
    sides.iter().all(|s| *s == Some(first)).then_some(first)
}

/// Left or right from the geometry alone (see the module documentation).
fn chirality(take: &Take, s: &Sampled, align: [usize; 3], candidates: &[usize]) -> Side {
    let with_triple: Vec<usize> = candidates.iter().copied().chain(align).collect();
    let frames = wrist_frames(take, s, align, &with_triple);
    if frames.is_empty() {
        return Side::Left;
    }
    let k = candidates.len();
    let n = frames.len() as f32;
    let mean_all: Vec<Vec3> = (0..k + 3).map(|j| frames.iter().map(|f| f[j]).sum::<Vec3>() / n).collect();
    let (mean, triple) = mean_all.split_at(k);
    let centre = mean.iter().sum::<Vec3>() / k as f32;
    // distal: from the wrist (the triple's centroid, whichever marker is the frames' origin) to
    // the hand
    let wrist = triple.iter().sum::<Vec3>() / 3.0;
    let d = (centre - wrist).normalize_or_zero();
    // the palm plane's normal: least-variance direction of the mean positions, made normal to d
    let normal = smallest_eigenvector(covariance(mean.iter().map(|p| *p - centre)));
    let normal = (normal - d * normal.dot(d)).normalize_or_zero();
    let lateral = d.cross(normal);
    // the thumb sticks out furthest to one side of the palm
    let l: Vec<f32> = mean.iter().map(|p| (*p - centre).dot(lateral)).collect();
    let (hi, lo) = (l.iter().copied().fold(f32::MIN, f32::max), l.iter().copied().fold(f32::MAX, f32::min));
    let thumb_side = if hi >= -lo { 1.0 } else { -1.0 };
    let reach = hi.max(-lo);
    let thumb: Vec<usize> = (0..k).filter(|&j| l[j] * thumb_side >= THUMB_SHARE * reach).collect();
    let rest: Vec<usize> = (0..k).filter(|j| !thumb.contains(j)).collect();
    // the fingers curl palmar of the thumb: the palmar normal points from the thumb to them
    let along = |v: &[usize]| v.iter().map(|&j| mean[j].dot(normal)).sum::<f32>() / v.len().max(1) as f32;
    let palmar = if along(&rest) >= along(&thumb) { 1.0 } else { -1.0 };
    // t · (d × n_palm) with t = thumb_side · lateral, n_palm = palmar · normal
    if thumb_side * palmar > 0.0 { Side::Right } else { Side::Left }
}

/// The candidates in the triple's wrist frame, in the sampled frames where all are present.
fn wrist_frames(take: &Take, s: &Sampled, align: [usize; 3], candidates: &[usize]) -> Vec<Vec<Vec3>> {
    let mut out = Vec::new();
    for &f in &s.frames {
        let Some(a) = align.iter().map(|&i| take.get(f, i)).collect::<Option<Vec<Vec3>>>() else { continue };
        let Some(w) = crate::geom::wrist_frame(a[0], a[1], a[2]) else { continue };
        let inv = w.inverse();
        let Some(c) = candidates.iter().map(|&i| take.get(f, i).map(|p| inv.transform_point3(p))).collect()
        else {
            continue;
        };
        out.push(c);
    }
    out
}

fn covariance(points: impl Iterator<Item = Vec3>) -> glam::Mat3 {
    let pts: Vec<Vec3> = points.collect();
    let mut c = glam::Mat3::ZERO;
    for p in &pts {
        c += glam::Mat3::from_cols(*p * p.x, *p * p.y, *p * p.z);
    }
    c * (1.0 / pts.len().max(1) as f32)
}

/// The eigenvector of the smallest eigenvalue of a symmetric 3×3 matrix (power iteration on
/// the shifted matrix `tr·I − C`, whose largest eigenvalue is C's smallest).
fn smallest_eigenvector(c: glam::Mat3) -> Vec3 {
    let tr = c.x_axis.x + c.y_axis.y + c.z_axis.z;
    let shifted = glam::Mat3::from_diagonal(Vec3::splat(tr)) - c;
    let mut v = Vec3::new(0.577, 0.577, 0.577);
    for _ in 0..200 {
        let w = shifted * v;
        let len = w.length();
        if len <= f32::EPSILON {
            break;
        }
        v = w / len;
    }
    v
}
