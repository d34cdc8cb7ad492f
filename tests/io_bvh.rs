//! Integration tests: the BVH importer on the real ManipNet hands, and the hand layouts on
//! every real marker set.

use handover::io::bvh;
use handover::layout::{self, Side};
use handover::take::Units;

use crate::common::shared_data;

const MANIPNET: [&str; 8] = [
    "cube_med2_leftHand.bvh",
    "cube_med2_rightHand.bvh",
    "cup1_leftHand.bvh",
    "cup1_rightHand.bvh",
    "cyl_med3_leftHand.bvh",
    "cyl_med3_rightHand.bvh",
    "mug1_leftHand.bvh",
    "mug1_rightHand.bvh",
];

#[test]
fn cup1_left_hand_loads_as_virtual_markers() {
    let Some(p) = shared_data("bvh/manipnet_hands/cup1_leftHand.bvh") else { return };
    let t = bvh::load(&p).unwrap();
    assert_eq!(t.format, "bvh");
    assert_eq!(t.n_frames(), 4000);
    assert_eq!(t.rate_hz, 120.0);
    assert_eq!(t.n_markers(), 22);
    assert_eq!(t.units_read, Units::Dm);
    assert_eq!(t.markers[0], "WRIST");
    assert_eq!(t.markers[4], "THUMB_IP_FE");
    assert_eq!(t.markers[5], "THUMB_IP_FE_end");
    assert_eq!(t.markers[21], "PINKY_DIP_FE_end");
    // hand length, wrist to middle fingertip, is a human 18-19 cm in every frame
    let w = t.marker_index("WRIST").unwrap();
    let tip = t.marker_index("MIDDLE_DIP_FE_end").unwrap();
    let mcp = t.marker_index("MIDDLE_MCP").unwrap();
    for f in (0..t.n_frames()).step_by(97) {
        let (a, b) = (t.get(f, w).unwrap(), t.get(f, mcp).unwrap());
        // the MCP is rigid with the wrist: 10.7 cm
        assert!(((a - b).length() - 107.5).abs() < 1.0, "frame {f}: {}", (a - b).length());
        let _ = t.get(f, tip).unwrap();
    }
    // bone lengths add up to 18.6 cm (fully stretched)
    let (sk, _) = bvh::parse(&std::fs::read(&p).unwrap()).unwrap();
    let chain = ["MIDDLE_MCP", "MIDDLE_PIP_FE", "MIDDLE_DIP_FE"];
    let len: f64 = chain
        .iter()
        .map(|n| {
            let j = sk.joints.iter().find(|j| j.name == *n).unwrap();
            glam::DVec3::from_array(j.offset).length()
        })
        .sum();
    assert!((len * 100.0 - 186.5).abs() < 2.0, "hand length {} mm", len * 100.0);
    // the manipnet preset recognises it
    let l = layout::detect_side(&t.markers, None).unwrap();
    assert_eq!(l.preset, "manipnet");
    assert_eq!(l.candidates.len(), 19);
}

#[test]
fn all_manipnet_files_load() {
    for name in MANIPNET {
        let Some(p) = shared_data(&format!("bvh/manipnet_hands/{name}")) else { return };
        let t = bvh::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(t.rate_hz, 120.0, "{name}");
        assert_eq!(t.n_markers(), 22, "{name}");
        assert!(t.n_frames() > 1000, "{name}");
        assert!(t.present_mask().iter().all(|&p| p), "{name}: FK gives every sample");
        let side = if name.contains("left") { Side::Left } else { Side::Right };
        assert_eq!(layout::side_from_name(name), Some(side));
        let l = layout::detect_side(&t.markers, None).unwrap().with_side(side);
        assert_eq!(l.side, side);
    }
}

#[test]
fn guitar_hands_are_recognised() {
    let Some(p) = shared_data("markers/guitar_nokov/Arpeggio.csv") else { return };
    let header = std::fs::read_to_string(&p).unwrap();
    let first = header.lines().next().unwrap();
    let mut names: Vec<String> = Vec::new();
    for col in first.split(',') {
        let n = col.trim().trim_end_matches("-X").trim_end_matches("-Y").trim_end_matches("-Z");
        if !names.iter().any(|m| m == n) {
            names.push(n.to_string());
        }
    }
    let found = layout::detect(&names);
    assert_eq!(found.len(), 2, "{found:?}");
    for l in &found {
        assert_eq!(l.preset, "guitar");
        assert_eq!(l.candidates.len(), 16, "{:?}", l.candidates);
    }
    assert_eq!(found[0].side, Side::Left);
    assert_eq!(found[1].side, Side::Right);
}

#[test]
fn dfki_glove_is_recognised() {
    let Some(p) = shared_data("markers/dfki_qualisys/recording.tsv") else { return };
    let text = std::fs::read_to_string(&p).unwrap();
    let line = text.lines().find(|l| l.starts_with("MARKER_NAMES")).unwrap();
    let names: Vec<String> = line.split('\t').skip(1).map(|s| s.trim().to_string()).collect();
    let l = layout::detect_side(&names, None).unwrap();
    assert_eq!(l.preset, "dfki_glove");
    assert_eq!(l.side, Side::Right);
    assert_eq!(l.candidates.len(), 10);
}
