//! A take's unit decided from the data: human proportions, measured on the markers the names
//! identify, pick the unit that puts them in range.
//!
//! # The rule
//!
//! * Measures: the **hand**, wrist to middle fingertip (the hand layouts of
//!   [`crate::layout::detect`]: the wrist marker to the farthest marker of the middle finger, or
//!   of any finger when the middle one has none), in range for [`HAND_MM`]; the **body**, top of
//!   the head to the foot along the vertical (the highest marker named `*head*`/`*FHD`/`*BHD`
//!   above the lowest named `*foot*`, `*toe*`, `*heel*`, `*ankle*`, `*ANK`, `*HEE`), in range for
//!   [`BODY_MM`]. Each is the median over up to [`SAMPLED_FRAMES`] frames spread over the take.
//! * Candidates: the file's unit first, then [`CANDIDATES`] (`mm cm dm m in`); the one that
//!   puts the most measures in range wins, the earlier on a tie. Adjacent candidates are at least
//!   2.5× apart and each range spans less, so at most one candidate fits a measure.
//! * A format without a unit (BVH, whose reader assumes dm; the per-column CSV, mm): the unit
//!   is inferred when a measure fits one, else the format's stays ([`UnitsHow::Format`]).
//! * A format that declares its unit (C3D `POINT:UNITS`, TRC `Units`, Motive `Length Units`):
//!   the declared unit stays when it fits or nothing fits; a declared unit the proportions
//!   contradict (a hand of 1.86 m, a 19 mm hand) is **corrected** to the one that fits, and the
//!   report says both ([`describe`]: `cm: inferred from a 186 mm hand; the file declares mm`).
//! * `--units` (and the app's per-take choice) overrides it all ([`UnitsHow::Given`]).
//!
//! Nothing is guessed from the geometry alone: a take whose names identify no hand and no body
//! keeps its file's unit.

use std::ops::RangeInclusive;

use super::Format;
use crate::layout::{self, Finger, Place};
use crate::take::{Proportion, Take, TakeError, Units, UnitsFrom, UnitsHow};

/// A hand, wrist to middle fingertip, in mm.
pub const HAND_MM: RangeInclusive<f32> = 150.0..=230.0;
/// A body, head to foot, in mm.
pub const BODY_MM: RangeInclusive<f32> = 1400.0..=2100.0;
/// The units a take's may be inferred as, in the order ties are broken.
pub const CANDIDATES: [Units; 5] = [Units::Mm, Units::Cm, Units::Dm, Units::M, Units::In];
/// Frames a measure looks at, spread evenly over the take.
pub const SAMPLED_FRAMES: usize = 256;

/// Whether a format's files state their unit (the others get the format's unit).
pub fn declares_units(format: Format) -> bool {
    matches!(format, Format::C3d | Format::Trc | Format::MotiveCsv)
}

/// The range a proportion must fall in (mm).
pub fn range_of(p: Proportion) -> RangeInclusive<f32> {
    match p {
        Proportion::Hand => HAND_MM,
        Proportion::Body => BODY_MM,
    }
}

/// Decides the unit of a take read as `take.units_read` from a file of `format`, and rescales it
/// to that unit ([`Take::reunit`]); `given` overrides the inference.
pub fn settle(take: Take, format: Format, given: Option<Units>) -> Result<Take, TakeError> {
    let file = take.units_read;
    let k_file = file.mm_per_unit();
    // the measures in the file's numbers, so that each candidate only rescales them
    let raw: Vec<(Proportion, f32)> =
        measures_mm(&take).into_iter().map(|(p, mm)| (p, mm / k_file)).collect();
    let at = |u: Units| raw.iter().map(|&(p, r)| (p, r * u.mm_per_unit())).collect::<Vec<_>>();
    let fits = |u: Units| at(u).iter().filter(|(p, mm)| range_of(*p).contains(mm)).count();
    // the in-range measure (the first when none is) at the unit decided
    let shown = |u: Units| {
        let all = at(u);
        all.iter().copied().find(|(p, mm)| range_of(*p).contains(mm)).or(all.first().copied())
    };
    let declared = declares_units(format).then_some(file);
    if let Some(u) = given {
        return take.reunit(u, UnitsFrom { how: UnitsHow::Given, file: declared, measure: shown(u) });
    }
    let mut best = file;
    for u in std::iter::once(file).chain(CANDIDATES) {
        if fits(u) > fits(best) {
            best = u;
        }
    }
    let how = match (fits(best) > 0, declared.is_some(), best == file) {
        (false, true, _) | (true, true, true) => UnitsHow::Declared,
        (false, false, _) => UnitsHow::Format,
        (true, _, _) => UnitsHow::Inferred,
    };
    take.reunit(best, UnitsFrom { how, file: declared, measure: shown(best) })
}

/// How the unit was decided, in a few words: `cm: inferred from a 186 mm hand`,
/// `mm: declared; a 186 mm hand agrees`, `dm: the format's unit; nothing to measure`.
pub fn describe(units: Units, from: &UnitsFrom) -> String {
    let unit = units.label();
    let measure = from.measure.map(|(p, mm)| {
        let what = match p {
            Proportion::Hand => format!("a {mm:.0} mm hand"),
            Proportion::Body => format!("a {:.2} m body", mm / 1000.0),
        };
        (what, range_of(p).contains(&mm))
    });
    let check = match &measure {
        Some((what, true)) => format!("; {what} agrees"),
        Some((what, false)) => format!("; {what} fits no unit"),
        None => "; nothing to measure".to_string(),
    };
    match from.how {
        UnitsHow::Declared => format!("{unit}: declared{check}"),
        UnitsHow::Format => format!("{unit}: the format's unit{check}"),
        UnitsHow::Given => format!("{unit}: given{check}"),
        UnitsHow::Inferred => {
            let what = measure.map_or_else(|| "the proportions".to_string(), |(w, _)| w);
            match from.file {
                Some(f) if f != units => {
                    format!("{unit}: inferred from {what}; the file declares {}", f.label())
                }
                _ => format!("{unit}: inferred from {what}"),
            }
        }
    }
}

/// The measures the names allow, in mm as the take holds them: the hand (the mean of the
/// hands found) first, then the body.
pub fn measures_mm(take: &Take) -> Vec<(Proportion, f32)> {
    let mut out = Vec::new();
    let hands: Vec<f32> = layout::detect(&take.markers).iter().filter_map(|l| hand_mm(take, l)).collect();
    if !hands.is_empty() {
        out.push((Proportion::Hand, hands.iter().sum::<f32>() / hands.len() as f32));
    }
    if let Some(b) = body_mm(take) {
        out.push((Proportion::Body, b));
    }
    out
}

/// Frame indices a measure looks at.
fn sampled(take: &Take) -> impl Iterator<Item = usize> {
    let n = take.n_frames();
    let k = n.clamp(1, SAMPLED_FRAMES);
    (0..k).map(move |i| i * n / k)
}

fn median(mut v: Vec<f32>) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f32::total_cmp);
    Some(v[v.len() / 2])
}

/// Wrist to middle fingertip of one hand layout (median over the sampled frames).
fn hand_mm(take: &Take, l: &layout::HandLayout) -> Option<f32> {
    let all = l.all_markers();
    let wrist = all.iter().find(|m| l.place_of(m) == Some(Place::Wrist)).unwrap_or(&l.align[0]);
    let wrist = take.marker_index(wrist)?;
    let finger_of = |m: &String| match l.place_of(m) {
        Some(Place::Finger { finger, .. }) => Some(finger),
        _ => None,
    };
    let middle: Vec<&String> = all.iter().filter(|m| finger_of(m) == Some(Finger::Middle)).collect();
    let tips =
        if middle.is_empty() { all.iter().filter(|m| finger_of(m).is_some()).collect() } else { middle };
    let tips: Vec<usize> = tips.into_iter().filter_map(|m| take.marker_index(m)).collect();
    let per_frame = sampled(take).filter_map(|f| {
        let w = take.get(f, wrist)?;
        tips.iter().filter_map(|&t| take.get(f, t)).map(|p| p.distance(w)).reduce(f32::max)
    });
    median(per_frame.collect())
}

/// Head to foot along the vertical (median over the sampled frames), when the names hold both.
fn body_mm(take: &Take) -> Option<f32> {
    let lower: Vec<String> = take.markers.iter().map(|m| m.to_ascii_lowercase()).collect();
    let is_head = |m: &str| m.contains("head") || m.ends_with("fhd") || m.ends_with("bhd");
    let is_foot = |m: &str| {
        ["foot", "toe", "heel", "ankle"].iter().any(|w| m.contains(w))
            || m.ends_with("ank")
            || m.ends_with("hee")
    };
    let head: Vec<usize> = (0..lower.len()).filter(|&i| is_head(&lower[i])).collect();
    let foot: Vec<usize> = (0..lower.len()).filter(|&i| is_foot(&lower[i]) && !is_head(&lower[i])).collect();
    if head.is_empty() || foot.is_empty() {
        return None;
    }
    let per_frame = sampled(take).filter_map(|f| {
        let top = head.iter().filter_map(|&m| take.get(f, m)).map(|p| p.y).reduce(f32::max)?;
        let bottom = foot.iter().filter_map(|&m| take.get(f, m)).map(|p| p.y).reduce(f32::min)?;
        Some(top - bottom)
    });
    median(per_frame.collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// A ManipNet-named hand as a file in `units` would hold it: wrist at the origin, the
    /// middle fingertip `len` numbers along +X.
    fn hand(len: f32, units: Units) -> Take {
        let names = ["WRIST", "INDEX_MCP", "PINKY_MCP", "MIDDLE_MCP", "MIDDLE_DIP_FE_end"];
        let numbers =
            [Vec3::ZERO, Vec3::new(0.5, 0.0, 0.1), Vec3::new(0.45, 0.0, -0.15), Vec3::X * 0.5, Vec3::X];
        let row: Vec<Option<Vec3>> = numbers.iter().map(|&p| Some(p * len * units.mm_per_unit())).collect();
        let mut t = Take::from_mm(names.map(String::from).to_vec(), 30.0, vec![row; 3]).unwrap();
        t.units_read = units;
        t
    }

    fn near(a: Option<Vec3>, b: Vec3) -> bool {
        a.is_some_and(|a| a.distance(b) < 1e-3 * b.length().max(1.0))
    }

    #[test]
    fn a_unitless_hand_takes_the_unit_that_fits() {
        // 18.6 numbers: cm gives 186 mm
        let t = settle(hand(18.6, Units::Dm), Format::Bvh, None).unwrap();
        assert_eq!(t.units_read, Units::Cm);
        assert!(near(t.get(0, 4), Vec3::new(186.0, 0.0, 0.0)), "{:?}", t.get(0, 4));
        assert_eq!(describe(t.units_read, &t.units_from), "cm: inferred from a 186 mm hand");
        // 1.86 numbers: dm, the reader's assumption, now inferred
        let t = settle(hand(1.86, Units::Dm), Format::Bvh, None).unwrap();
        assert_eq!((t.units_read, t.units_from.how), (Units::Dm, UnitsHow::Inferred));
        // nothing fits (a 0.5 number hand): the format's unit, said so
        let t = settle(hand(0.5, Units::Dm), Format::Bvh, None).unwrap();
        assert_eq!((t.units_read, t.units_from.how), (Units::Dm, UnitsHow::Format));
        assert_eq!(describe(t.units_read, &t.units_from), "dm: the format's unit; a 50 mm hand fits no unit");
    }

    #[test]
    fn a_declared_unit_the_hand_contradicts_is_corrected_and_said() {
        let t = settle(hand(186.0, Units::Cm), Format::C3d, None).unwrap();
        assert_eq!(t.units_read, Units::Mm);
        assert_eq!(
            describe(t.units_read, &t.units_from),
            "mm: inferred from a 186 mm hand; the file declares cm"
        );
        let t = settle(hand(186.0, Units::Mm), Format::Trc, None).unwrap();
        assert_eq!(describe(t.units_read, &t.units_from), "mm: declared; a 186 mm hand agrees");
        // inches: 7.3 in is 185 mm
        let t = settle(hand(7.3, Units::Mm), Format::Trc, None).unwrap();
        assert_eq!(t.units_read, Units::In);
    }

    #[test]
    fn given_units_win() {
        let t = settle(hand(18.6, Units::Dm), Format::Bvh, Some(Units::M)).unwrap();
        assert_eq!((t.units_read, t.units_from.how), (Units::M, UnitsHow::Given));
        assert!(near(t.get(0, 4), Vec3::new(18600.0, 0.0, 0.0)), "{:?}", t.get(0, 4));
        assert_eq!(describe(t.units_read, &t.units_from), "m: given; a 18600 mm hand fits no unit");
    }

    #[test]
    fn names_of_no_hand_or_body_keep_the_files_unit() {
        let t =
            Take::from_mm(vec!["a".into(), "b".into()], 30.0, vec![vec![Some(Vec3::ZERO), Some(Vec3::X)]]);
        let t = settle(t.unwrap(), Format::Trc, None).unwrap();
        assert_eq!(describe(t.units_read, &t.units_from), "mm: declared; nothing to measure");
    }
}
