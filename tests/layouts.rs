//! Integration tests: hand layouts of full-body captures (issue 23): the vendors' marker sets
//! as presets, and hands found from the data, one layout per hand, on generated captures.

use handover::layout::discover::{RIGID_MM, discover, triple_spread_mm};
use handover::layout::{Finger, HandLayout, Place, Side, detect};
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

/// OptiTrack Motive's finger markers: each finger's three joints from the knuckle on.
const OPTITRACK_15: [(Finger, u8); 15] = {
    let f = [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Pinky];
    let mut v = [(Finger::Thumb, 0u8); 15];
    let mut i = 0;
    while i < 15 {
        v[i] = (f[i / 3], (i % 3) as u8 + 1);
        i += 1;
    }
    v
};
/// Qualisys's Animation Marker Set with fingers: three tips.
const QUALISYS_TIPS: [(Finger, u8); 3] = [(Finger::Thumb, 3), (Finger::Index, 3), (Finger::Pinky, 3)];
/// Qualisys's full fingers: every tip and the thumb's MCP, the fingers' PIP.
const QUALISYS_FULL: [(Finger, u8); 10] = [
    (Finger::Thumb, 1),
    (Finger::Thumb, 3),
    (Finger::Index, 1),
    (Finger::Index, 3),
    (Finger::Middle, 1),
    (Finger::Middle, 3),
    (Finger::Ring, 1),
    (Finger::Ring, 3),
    (Finger::Pinky, 1),
    (Finger::Pinky, 3),
];
/// The KIT set's one finger marker, on the index finger's distal phalanx.
const KIT_FINGER: [(Finger, u8); 1] = [(Finger::Index, 3)];

const WORDS: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Pinky"];

/// OptiTrack's and Qualisys's names of the generator's arm and leg markers (the rest keep
/// Vicon's): the elbow, forearm and shoulder markers a hand must not take.
fn out_in_body(side: Option<Side>, key: &str) -> String {
    let word = match key {
        "SHO" => "ShoulderTop",
        "UPA" => "Arm",
        "ELB" => "ElbowOut",
        "IEL" => "ElbowIn",
        "FRM" => "ForeArm",
        "THI" => "Thigh",
        "KNE" => "KneeOut",
        "ANK" => "AnkleOut",
        _ => key,
    };
    body_name(side, word)
}

/// The wrist and hand markers OptiTrack and Qualisys share (`LWristOut`, `LHandIn`, ...), or
/// `None` for a finger marker.
fn wrist_out_in(m: Mark) -> Option<String> {
    match m {
        Mark::Body { side, key } => Some(out_in_body(side, key)),
        Mark::Wrist { side, radial } => {
            Some(format!("{}Wrist{}", letter(side), if radial { "Out" } else { "In" }))
        }
        Mark::Dorsum { side, at } => {
            // `HandOut` sits below the little finger's knuckle, `HandIn` below the index's
            Some(format!("{}Hand{}", letter(side), if at == DorsumAt::Ulnar { "Out" } else { "In" }))
        }
        Mark::Finger { .. } => None,
    }
}

/// OptiTrack Motive names (`Skeleton001:LWristOut`, `Skeleton001:LIndex2`, ...).
fn optitrack(m: Mark) -> Option<String> {
    let n = match m {
        Mark::Finger { side, finger, joint } => format!("{}{}{joint}", letter(side), WORDS[finger as usize]),
        m => wrist_out_in(m)?,
    };
    Some(format!("Skeleton001:{n}"))
}

/// Qualisys Animation Marker Set names (`LWristOut`, `LThumbTip`, `LThumb1`, `LIndex2`, ...).
fn qualisys(m: Mark) -> Option<String> {
    match m {
        Mark::Finger { side, finger, joint } => {
            let w = WORDS[finger as usize];
            Some(match (finger, joint) {
                (_, 3) => format!("{}{w}Tip", letter(side)),
                (Finger::Thumb, 1) => format!("{}{w}1", letter(side)),
                (_, 1) => format!("{}{w}2", letter(side)),
                _ => panic!("no Qualisys marker at joint {joint} of the {finger:?}"),
            })
        }
        m => wrist_out_in(m),
    }
}

/// KIT Whole-Body Human Motion Database names (`LWTS`, `LHPS`, `LIFD`, `LAEL`, `LFRA`, ...).
fn kit(m: Mark) -> Option<String> {
    Some(match m {
        Mark::Body { side, key } => {
            let key = match key {
                "ELB" => "AEL",
                "IEL" => "AOL",
                "FRM" => "FRA",
                k => k,
            };
            body_name(side, key)
        }
        Mark::Wrist { side, radial } => format!("{}{}", letter(side), if radial { "WTS" } else { "WPS" }),
        Mark::Dorsum { side, at } => {
            format!("{}{}", letter(side), if at == DorsumAt::Radial { "HTS" } else { "HPS" })
        }
        Mark::Finger { side, finger: Finger::Index, joint: 3 } => format!("{}IFD", letter(side)),
        Mark::Finger { .. } => panic!("the KIT set has one finger marker, LIFD"),
    })
}

/// How much the distance of markers `a` and `b` changes over the take (mm).
fn pair_range_mm(t: &Take, a: &str, b: &str) -> f32 {
    let (a, b) = (t.marker_index(a).unwrap(), t.marker_index(b).unwrap());
    let d = (0..t.n_frames()).filter_map(|f| Some(t.get(f, a)?.distance(t.get(f, b)?)));
    let (lo, hi) = d.fold((f32::MAX, f32::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)));
    hi - lo
}

/// A preset's capture, generated twice. With the markers' noise: one layout per hand holding
/// exactly that hand's markers, its alignment rigid as a found hand's must be
/// ([`assert_one_layout_per_hand`]: each distance's standard deviation under [`RIGID_MM`]).
/// Without noise: the two styloid markers (the alignment's origin and primary, both on the
/// forearm) keep their distance within 0.5 mm over the whole take. The third, on the back of
/// the hand, is across the wrist: the flexion about the styloids' line keeps its distances,
/// the radial and ulnar deviation does not (5.1 mm over the take in every preset that aligns
/// on a wrist and a hand marker, `vicon_fingers` too), which no set with two hand markers
/// avoids.
fn check_preset(
    hands: HandSet,
    name: &dyn Fn(Mark) -> Option<String>,
    preset: &str,
    seed: u64,
) -> Vec<HandLayout> {
    let (t, marks) = body_take(FRAMES, RATE_HZ, seed, NOISE_MM, hands, name);
    let found = detect(&t.markers);
    assert_one_layout_per_hand(&t, &marks, &found, preset);
    let (exact, _) = body_take(FRAMES, RATE_HZ, seed, 0.0, hands, name);
    for l in &detect(&exact.markers) {
        let range = pair_range_mm(&exact, &l.align[0], &l.align[1]);
        assert!(range < 0.5, "{preset} {} hand: {:?} vary by {range} mm", l.side, &l.align[..2]);
    }
    found
}

#[test]
fn optitrack_motive_finger_markers_give_one_preset_layout_per_hand() {
    let found = check_preset(HandSet::WristAndDorsum(&OPTITRACK_15), &optitrack, "optitrack", 5);
    let r = &found[1];
    assert_eq!(r.align, ["Skeleton001:RWristOut", "Skeleton001:RWristIn", "Skeleton001:RHandOut"]);
    assert_eq!(r.candidates.len(), 16, "HandIn and 15 finger markers: {:?}", r.candidates);
    assert_eq!(r.place_of("Skeleton001:RRing2"), Some(Place::Finger { finger: Finger::Ring, joint: 2 }));
    assert_eq!(r.place_of("Skeleton001:RThumb3"), Some(Place::Finger { finger: Finger::Thumb, joint: 3 }));
    assert_eq!(r.place_of("Skeleton001:RHandIn"), Some(Place::Dorsum));
}

#[test]
fn qualisys_animation_and_full_finger_markers_give_one_preset_layout_per_hand() {
    for (set, fingers) in [(&QUALISYS_TIPS[..], 3), (&QUALISYS_FULL[..], 10)] {
        let found = check_preset(HandSet::WristAndDorsum(set), &qualisys, "qualisys", 6);
        assert_eq!(found[1].align, ["RWristOut", "RWristIn", "RHandOut"]);
        assert_eq!(found[1].candidates.len(), fingers + 1, "HandIn and {fingers}: {:?}", found[1].candidates);
        assert_eq!(found[0].place_of("LIndexTip"), Some(Place::Finger { finger: Finger::Index, joint: 3 }));
    }
    let (t, _) = body_take(10, RATE_HZ, 6, NOISE_MM, HandSet::WristAndDorsum(&QUALISYS_FULL), &qualisys);
    let l = &detect(&t.markers)[0];
    assert_eq!(l.place_of("LThumb1"), Some(Place::Finger { finger: Finger::Thumb, joint: 1 }));
    assert_eq!(l.place_of("LMiddle2"), Some(Place::Finger { finger: Finger::Middle, joint: 1 }));
}

#[test]
fn kit_whole_body_hand_markers_give_one_preset_layout_per_hand() {
    let found = check_preset(HandSet::WristAndDorsum(&KIT_FINGER), &kit, "kit", 7);
    assert_eq!(found[1].align, ["RWTS", "RWPS", "RHTS"]);
    assert_eq!(found[1].candidates, ["RHPS", "RIFD"]);
    assert_eq!(found[0].place_of("LHPS"), Some(Place::Finger { finger: Finger::Pinky, joint: 0 }));
    assert_eq!(found[0].place_of("LIFD"), Some(Place::Finger { finger: Finger::Index, joint: 3 }));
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
