//! Integration tests: hand layouts of full-body captures (issue 23): the vendors' marker sets
//! as presets, and hands found from the data, one layout per hand, on generated captures.

use handover::layout::discover::{RIGID_MM, discover, triple_spread_mm};
use handover::layout::{Finger, HandLayout, Side, detect};
use handover::method::synth::body::{ALL_JOINTS, DorsumAt, HandSet, Mark, SIXTEEN, body_take};
use handover::take::Take;

const FRAMES: usize = 900;
const RATE_HZ: f64 = 60.0;
/// The markers' noise (mm, half-width): a real capture's, so no two are exactly rigid.
const NOISE_MM: f32 = 0.5;

fn letter(side: Side) -> char {
    match side {
        Side::Left => 'L',
        Side::Right => 'R',
    }
}

/// Vicon's body marker names for the generator's body keys (`LFWT`, `C7`, ...).
fn body_name(side: Option<Side>, key: &str) -> String {
    side.map_or(key.to_string(), |s| format!("{}{key}", letter(s)))
}

pub(crate) const VICON_10: [(Finger, u8); 10] = [
    (Finger::Thumb, 1),
    (Finger::Thumb, 3),
    (Finger::Index, 1),
    (Finger::Index, 3),
    (Finger::Middle, 0),
    (Finger::Middle, 3),
    (Finger::Ring, 1),
    (Finger::Ring, 3),
    (Finger::Pinky, 1),
    (Finger::Pinky, 3),
];
const VICON_5: [(Finger, u8); 5] =
    [(Finger::Thumb, 3), (Finger::Index, 3), (Finger::Middle, 3), (Finger::Ring, 3), (Finger::Pinky, 3)];
const VICON_3: [(Finger, u8); 3] = [(Finger::Thumb, 1), (Finger::Index, 1), (Finger::Pinky, 1)];

/// Vicon FrontWaist / Production names (`Actor1:LTHM3`, `Actor1:LIWR`, ...).
pub(crate) fn vicon(m: Mark) -> Option<String> {
    let n = match m {
        Mark::Body { side, key } => body_name(side, key),
        Mark::Wrist { side, radial } => format!("{}{}WR", letter(side), if radial { 'I' } else { 'O' }),
        Mark::Dorsum { side, at } => {
            format!("{}{}HAND", letter(side), if at == DorsumAt::Radial { 'I' } else { 'O' })
        }
        Mark::Finger { side, finger, joint } => {
            let f = ["THM", "IDX", "MID", "RNG", "PNK"][finger as usize];
            format!("{}{f}{}", letter(side), [0, 3, 3, 6][joint as usize])
        }
    };
    Some(format!("Actor1:{n}"))
}

/// ART finger-tracking names (`Human4:LTIN`, `Human4:LIFT`, `Human4:LHAN`, ...).
fn art(m: Mark) -> Option<String> {
    let n = match m {
        Mark::Body { side, key } => body_name(side, key),
        Mark::Dorsum { side, .. } => format!("{}HAN", letter(side)),
        Mark::Finger { side, finger: Finger::Thumb, joint } => {
            format!("{}T{}", letter(side), ["IN", "MI", "OU", "TI"][joint as usize])
        }
        Mark::Finger { side, finger, joint } => {
            let f = ["", "IF", "MF", "RF", "PI"][finger as usize];
            format!("{}{f}{}", letter(side), ['I', 'M', 'O', 'T'][joint as usize])
        }
        Mark::Wrist { .. } => return None,
    };
    Some(format!("Human4:{n}"))
}

/// The same capture under names of no preset: a hand's markers `L_h07`, `R_h31` (the side
/// letter only), the body's `b00`, `b01`, ...
fn renamed(mut t: Take, marks: &[Mark]) -> Take {
    t.markers = marks
        .iter()
        .enumerate()
        .map(|(i, m)| match m.hand(true) {
            Some(side) => format!("{}_h{i:02}", letter(side)),
            None => format!("b{i:02}"),
        })
        .collect();
    t
}

/// The names of one hand's markers in `t` (wrist markers counted as the hand's).
fn hand_names(t: &Take, marks: &[Mark], side: Side) -> Vec<String> {
    let mut v: Vec<String> = marks
        .iter()
        .zip(&t.markers)
        .filter(|(m, _)| m.hand(true) == Some(side))
        .map(|(_, n)| n.clone())
        .collect();
    v.sort();
    v
}

fn sorted(l: &HandLayout) -> Vec<String> {
    let mut v = l.all_markers();
    v.sort();
    v
}

/// Exactly one left and one right layout, each holding exactly that hand's markers, with rigid
/// alignment markers.
fn assert_one_layout_per_hand(t: &Take, marks: &[Mark], found: &[HandLayout], preset: &str) {
    let sides: Vec<(Side, &str)> = found.iter().map(|l| (l.side, l.preset.as_str())).collect();
    assert_eq!(sides, [(Side::Left, preset), (Side::Right, preset)], "{found:#?}");
    for l in found {
        assert_eq!(sorted(l), hand_names(t, marks, l.side), "the {} hand", l.side);
        let idx = l.align.clone().map(|n| t.marker_index(&n).unwrap());
        let spread = triple_spread_mm(t, idx).unwrap();
        assert!(spread < RIGID_MM, "{} hand: alignment {:?} spread {spread} mm", l.side, l.align);
    }
}

#[test]
fn vicon_frontwaist_finger_sets_give_one_preset_layout_per_hand() {
    for (set, n) in [(&VICON_10[..], 10), (&VICON_5[..], 5), (&VICON_3[..], 3)] {
        let (t, marks) = body_take(FRAMES, RATE_HZ, 1, NOISE_MM, HandSet::WristAndDorsum(set), &vicon);
        let found = detect(&t.markers);
        assert_one_layout_per_hand(&t, &marks, &found, "vicon_fingers");
        let l = &found[0];
        assert_eq!(l.align, ["Actor1:LIWR", "Actor1:LOWR", "Actor1:LIHAND"]);
        assert_eq!(l.candidates.len(), n + 1, "{n} fingers and OHAND: {:?}", l.candidates);
        assert!(found[1].candidates.iter().all(|c| c.starts_with("Actor1:R")));
    }
    let (t, _) = body_take(10, RATE_HZ, 1, NOISE_MM, HandSet::WristAndDorsum(&VICON_10), &vicon);
    let l = &detect(&t.markers)[1];
    assert_eq!(
        l.place_of("Actor1:RMID0"),
        Some(handover::layout::Place::Finger { finger: Finger::Middle, joint: 0 })
    );
    assert_eq!(
        l.place_of("Actor1:RPNK6"),
        Some(handover::layout::Place::Finger { finger: Finger::Pinky, joint: 3 })
    );
}

#[test]
fn art_finger_tracking_gives_one_preset_layout_per_hand() {
    let (t, marks) = body_take(FRAMES, RATE_HZ, 2, NOISE_MM, HandSet::Dorsum(&ALL_JOINTS), &art);
    let found = detect(&t.markers);
    assert_one_layout_per_hand(&t, &marks, &found, "art");
    assert_eq!(found[1].align, ["Human4:RHAN", "Human4:RIFI", "Human4:RPII"]);
    assert_eq!(found[1].candidates.len(), 18);
    assert_eq!(
        found[0].place_of("Human4:LTOU"),
        Some(handover::layout::Place::Finger { finger: Finger::Thumb, joint: 2 })
    );
}

/// Found from the data alone: exactly one hand per side, with every marker of that hand and no
/// marker of the body (the elbow, the forearm, the waist), whichever triple it aligns on.
fn assert_found_one_hand_per_side(t: &Take, marks: &[Mark]) -> Vec<HandLayout> {
    assert!(detect(&t.markers).is_empty(), "the names match a preset");
    let found: Vec<HandLayout> = discover(t).into_iter().map(|h| h.layout).collect();
    let sides: Vec<Side> = found.iter().map(|l| l.side).collect();
    assert_eq!(sides, [Side::Left, Side::Right], "{found:#?}");
    for l in &found {
        let body: Vec<String> =
            sorted(l).into_iter().filter(|n| !hand_names(t, marks, l.side).contains(n)).collect();
        assert!(
            body.is_empty(),
            "the {} hand holds body markers {body:?} ({:?})",
            l.side,
            named(t, marks, &body)
        );
    }
    found
}

/// What the generator calls each of `names`, for the messages.
fn named(t: &Take, marks: &[Mark], names: &[String]) -> Vec<String> {
    names.iter().map(|n| format!("{:?}", marks[t.marker_index(n).unwrap()])).collect()
}

#[test]
fn a_full_body_capture_named_by_no_preset_gives_one_hand_of_17_markers_per_side() {
    let (t, marks) =
        body_take(FRAMES, RATE_HZ, 3, NOISE_MM, HandSet::Dorsum(&SIXTEEN), &|m| Some(format!("{m:?}")));
    let t = renamed(t, &marks);
    let found = assert_found_one_hand_per_side(&t, &marks);
    for l in &found {
        assert_eq!(sorted(l), hand_names(&t, &marks, l.side), "the {} hand", l.side);
        assert_eq!(l.all_markers().len(), 17);
    }
    // the same through the corpus's choice (no preset, so found from the data)
    let by_ops = handover::ops::corpus::detect_layouts(&t);
    assert_eq!(by_ops, found);
}

#[test]
fn a_vicon_like_capture_named_by_no_preset_gives_each_hand_its_10_finger_markers() {
    let (t, marks) = body_take(FRAMES, RATE_HZ, 4, NOISE_MM, HandSet::WristAndDorsum(&VICON_10), &|m| {
        Some(format!("{m:?}"))
    });
    let t = renamed(t, &marks);
    let found = assert_found_one_hand_per_side(&t, &marks);
    for l in &found {
        let fingers: Vec<String> = marks
            .iter()
            .zip(&t.markers)
            .filter(|(m, _)| matches!(m, Mark::Finger { side, .. } if *side == l.side))
            .map(|(_, n)| n.clone())
            .collect();
        assert_eq!(fingers.len(), 10);
        let all = l.all_markers();
        let missing: Vec<&String> = fingers.iter().filter(|f| !all.contains(f)).collect();
        assert!(missing.is_empty(), "the {} hand lacks {missing:?}", l.side);
    }
}
