//! Integration tests: io_text — the text capture readers on real data and generated fixtures,
//! format sniffing, the TRC round trip, and property tests (no panics on any bytes).

use std::fmt::Write as _;
use std::path::Path;

use handover::io::{self, Format, IoError, LoadOptions, motive, plain_csv, qualisys, text::TextError, trc};
use handover::take::{RawTake, Take, Units, UpAxis};
use proptest::prelude::*;

use crate::common::shared_data;

fn prefix(p: &Path) -> Vec<u8> {
    let b = std::fs::read(p).unwrap();
    b[..b.len().min(io::SNIFF_BYTES)].to_vec()
}

#[test]
fn guitar_arpeggio_plain_csv() {
    let Some(p) = shared_data("markers/guitar_nokov/Arpeggio.csv") else { return };
    assert_eq!(io::sniff(&prefix(&p)), Some(Format::PlainCsv));
    let (f, t) = io::load(&p).unwrap();
    assert_eq!(f, Format::PlainCsv);
    assert_eq!((t.n_frames(), t.n_markers()), (2968, 42));
    assert_eq!(t.rate_hz, 120.0);
    assert_eq!((t.units_read, t.up_read), (Units::Mm, UpAxis::Z));
    assert_eq!(&t.markers[..5], &["Marker1", "Marker2", "Marker3", "Marker4", "L-A1"]);
    assert_eq!(t.markers[41], "R-Wan-wai");
    // first row: Marker1 = 205.278137,103.990356,753.238281 (Z-up) -> (x, z, -y)
    let m1 = t.get(0, 0).unwrap();
    let want = ["205.278137", "753.238281", "-103.990356"].map(|c| c.parse::<f32>().unwrap());
    assert_eq!(m1.to_array(), want);
    // the first row's 33rd marker (columns 97-99) is `nan`
    assert_eq!(t.markers[32], "R-D1");
    assert_eq!(t.get(0, 32), None);
    assert!(t.get(0, 31).is_some() && t.get(0, 33).is_some());
    // hands are above the floor once Z is up
    let wrist = t.marker_index("L-Wan-1").unwrap();
    assert!(t.get(0, wrist).unwrap().y > 500.0);

    let (_, t240) = io::load_with(&p, &LoadOptions { rate_hz: Some(240.0), ..Default::default() }).unwrap();
    assert_eq!(t240.rate_hz, 240.0);
    assert_eq!(t240.positions_mm(), t.positions_mm());
}

#[test]
fn guitar_benddual_missing_fractions() {
    let Some(p) = shared_data("markers/guitar_nokov/BendDual.csv") else { return };
    let (_, t) = io::load(&p).unwrap();
    assert_eq!((t.n_frames(), t.n_markers()), (2310, 39));
    let frac = |n: &str| t.missing_fraction(t.marker_index(n).unwrap());
    assert!((frac("L-D2") - 0.464).abs() < 0.005, "{}", frac("L-D2"));
    assert!((frac("L-C1") - 0.33).abs() < 0.005, "{}", frac("L-C1"));
    assert_eq!(frac("L-Wan-1"), 0.0);
}

#[test]
fn qualisys_tsv_real_recording() {
    let Some(p) = shared_data("markers/dfki_qualisys/recording.tsv") else { return };
    assert_eq!(io::sniff(&prefix(&p)), Some(Format::QualisysTsv));
    let (f, t) = io::load(&p).unwrap();
    assert_eq!(f, Format::QualisysTsv);
    assert_eq!((t.n_frames(), t.n_markers(), t.rate_hz), (6000, 21, 100.0));
    assert_eq!((t.units_read, t.up_read, t.first_frame), (Units::Mm, UpAxis::Z, 1));
    assert_eq!(t.markers[0], "hand_top");
    assert_eq!(t.markers[20], "pillow_right");
    // frame 1: hand_top 110.406 135.075 460.584 (Z-up)
    assert_eq!(t.get(0, 0).unwrap().to_array(), [110.406, 460.584, -135.075]);
    // frame 886 (index 885): thumb_tip is nan, thumb_middle present
    let tip = t.marker_index("thumb_tip").unwrap();
    assert_eq!(t.get(885, tip), None);
    assert_eq!(t.get(885, tip + 1).unwrap().to_array(), [293.230, 185.544, -295.901]);
    assert!(t.missing_fraction(tip) > 0.05 && t.missing_fraction(tip) < 0.1);
    assert!((t.duration_s() - 60.0).abs() < 1e-9);
}

#[test]
fn real_files_re_encoded_load_the_same() {
    // the same content as UTF-8 with a BOM, with LF instead of CRLF, and as UTF-16 (LE and BE,
    // as a spreadsheet's "Unicode text" export writes) gives the same take
    let (Some(tsv), Some(csv)) = (
        shared_data("markers/dfki_qualisys/recording.tsv"),
        shared_data("markers/guitar_nokov/Arpeggio.csv"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for p in [tsv, csv] {
        let (f, t) = io::load(&p).unwrap();
        let text = String::from_utf8(std::fs::read(&p).unwrap()).unwrap();
        let name = p.file_name().unwrap().to_str().unwrap();
        let variants: [(&str, Vec<u8>); 4] = [
            ("bom", [&b"\xEF\xBB\xBF"[..], text.as_bytes()].concat()),
            ("lf", text.replace("\r\n", "\n").into_bytes()),
            (
                "utf16le",
                [0xFF, 0xFE].into_iter().chain(text.encode_utf16().flat_map(u16::to_le_bytes)).collect(),
            ),
            (
                "utf16be",
                [0xFE, 0xFF].into_iter().chain(text.encode_utf16().flat_map(u16::to_be_bytes)).collect(),
            ),
        ];
        for (how, bytes) in variants {
            let q = dir.path().join(format!("{how}_{name}"));
            std::fs::write(&q, bytes).unwrap();
            let (g, u) = io::load(&q).unwrap_or_else(|e| panic!("{how}: {e}"));
            assert_eq!(g, f, "{how} {name}");
            assert_eq!((u.markers.as_slice(), u.rate_hz), (t.markers.as_slice(), t.rate_hz), "{how} {name}");
            assert_eq!(u.positions_mm(), t.positions_mm(), "{how} {name}");
            assert_eq!(u.present_mask(), t.present_mask(), "{how} {name}");
        }
    }
}

#[test]
fn real_takes_round_trip_through_trc_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    for rel in ["markers/guitar_nokov/BendDual.csv", "markers/dfki_qualisys/recording.tsv"] {
        let Some(p) = shared_data(rel) else { return };
        let (_, t) = io::load(&p).unwrap();
        let out = dir.path().join("out.trc");
        trc::write(&t, &out).unwrap();
        let (f, back) = io::load(&out).unwrap();
        assert_eq!(f, Format::Trc);
        assert_eq!(back.markers, t.markers);
        assert_eq!(back.rate_hz, t.rate_hz);
        assert_eq!(back.first_frame, t.first_frame);
        assert_eq!(back.present_mask(), t.present_mask());
        let bits = |t: &Take| t.positions_mm().iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert!(bits(&back) == bits(&t), "{rel}: positions differ after the TRC round trip");
    }
}

/// A small Motive CSV export as Motive 2.x writes it: a rigid body (rotation, position, mean
/// error), its rigid-body markers (position, quality), labelled markers, an unlabelled marker.
fn motive_fixture(frames: usize, units: &str) -> (String, Vec<Vec<Option<[f32; 3]>>>) {
    let names = ["LHand:Thumb", "LHand:Index", "Unlabeled 1002"];
    let mut s = format!(
        "Format Version,1.23,Take Name,Take 2026-12-14 05.00.00 AM,Take Notes,,Capture Frame Rate,240.000000,\
         Export Frame Rate,120.000000,Capture Start Time,2026-12-14 05.00.00.000 AM,Capture Start Frame,100,\
         Total Frames in Take,{frames},Total Exported Frames,{frames},Rotation Type,Quaternion,Length Units,{units},\
         Coordinate Space,Global\n\n"
    );
    let mut ty = String::from(",Type");
    let mut nm = String::from(",Name");
    let mut id = String::from(",ID");
    let mut pr = String::from(",");
    let mut ax = String::from("Frame,Time (Seconds)");
    let mut col = |t: &str, n: &str, i: &str, p: &str, a: &str| {
        let _ = write!(ty, ",{t}");
        let _ = write!(nm, ",{n}");
        let _ = write!(id, ",{i}");
        let _ = write!(pr, ",{p}");
        let _ = write!(ax, ",{a}");
    };
    for a in ["X", "Y", "Z", "W"] {
        col("Rigid Body", "LHand", "1", "Rotation", a);
    }
    for a in ["X", "Y", "Z"] {
        col("Rigid Body", "LHand", "1", "Position", a);
    }
    col("Rigid Body", "LHand", "1", "Mean Marker Error", "");
    for a in ["X", "Y", "Z"] {
        col("Rigid Body Marker", "LHand:Marker1", "1", "Position", a);
    }
    col("Rigid Body Marker", "LHand:Marker1", "1", "Marker Quality", "");
    for (k, n) in names.iter().enumerate() {
        for a in ["X", "Y", "Z"] {
            col("Marker", n, &format!("{}", 50 + k), "Position", a);
        }
    }
    for line in [ty, nm, id, pr, ax] {
        s.push_str(&line);
        s.push('\n');
    }
    let mut truth = Vec::new();
    for f in 0..frames {
        let _ = write!(s, "{},{:.6}", 100 + f, f as f64 / 120.0);
        s.push_str(",0.1,0.2,0.3,0.927362,0.5,1.1,0.25,0.000213,0.51,1.12,0.26,1.0");
        let mut row = Vec::new();
        for k in 0..names.len() {
            // the index marker drops out every fifth frame, the unlabelled one after frame 2
            let missing = (k == 1 && f % 5 == 0) || (k == 2 && f > 2);
            if missing {
                s.push_str(",,,");
                row.push(None);
            } else {
                let p = [0.3 + 0.01 * f as f32, 1.05 - 0.002 * k as f32, -0.25 + 0.0001 * f as f32];
                let _ = write!(s, ",{},{},{}", p[0], p[1], p[2]);
                row.push(Some(p));
            }
        }
        truth.push(row);
        s.push('\n');
    }
    (s, truth)
}

#[test]
fn motive_csv_fixture_loads_markers_in_mm() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("take.csv");
    let (csv, truth) = motive_fixture(12, "Meters");
    std::fs::write(&p, &csv).unwrap();
    let (f, t) = io::load(&p).unwrap();
    assert_eq!(f, Format::MotiveCsv);
    assert_eq!(t.markers, vec!["LHand:Thumb", "LHand:Index", "Unlabeled 1002"]);
    assert_eq!((t.n_frames(), t.rate_hz, t.first_frame), (12, 120.0, 100));
    assert_eq!((t.units_read, t.up_read), (Units::M, UpAxis::Y));
    for (fi, row) in truth.iter().enumerate() {
        for (m, want) in row.iter().enumerate() {
            let want = want.map(|p| [p[0] * 1000.0, p[1] * 1000.0, p[2] * 1000.0]);
            assert_eq!(t.get(fi, m).map(|v| v.to_array()), want, "frame {fi} marker {m}");
        }
    }
    assert!((t.missing_fraction(1) - 3.0 / 12.0).abs() < 1e-12);

    let with_rb = LoadOptions { motive_rigid_body_markers: true, ..Default::default() };
    let (_, t) = io::load_with(&p, &with_rb).unwrap();
    assert_eq!(t.markers[0], "LHand:Marker1");
    assert_eq!(t.get(0, 0).unwrap().to_array(), [510.0, 1120.0, 260.0]);

    let (mm, _) = motive_fixture(3, "Millimeters");
    let r = motive::from_str(&mm, Default::default()).unwrap();
    assert_eq!(r.units, Units::Mm);
}

#[test]
fn bad_files_name_line_column_and_path_last() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = motive_fixture(4, "Meters");
    let bad = csv.replacen(",0.3,1.05,-0.25", ",0.3,1.05,-0.2x5", 1);
    let p = dir.path().join("bad.csv");
    std::fs::write(&p, bad).unwrap();
    let e = io::load(&p).unwrap_err();
    let IoError::Text { format: Format::MotiveCsv, cause, .. } = &e else { panic!("{e}") };
    assert_eq!(*cause, TextError::BadNumber { line: 8, column: 17, text: "-0.2x5".into() });
    let msg = e.to_string();
    assert!(msg.starts_with("Motive CSV: bad number \"-0.2x5\" at line 8, column 17 in "), "{msg}");
    assert!(msg.ends_with("bad.csv"), "{msg}");

    // every problem is collected, not only the first
    let p2 = dir.path().join("ragged.csv");
    std::fs::write(&p2, "a-X,a-Y,a-Z\n1,2\n1,2,3\nq,2,3\n1,2,3,4\n").unwrap();
    let msg = io::load(&p2).unwrap_err().to_string();
    for part in ["line 2 has 2 cells", "\"q\" at line 4, column 1", "line 5 has 4 cells"] {
        assert!(msg.contains(part), "{part:?} not in {msg}");
    }

    // a header-only file: no frames, named
    let p3 = dir.path().join("empty.csv");
    std::fs::write(&p3, "a-X,a-Y,a-Z\n").unwrap();
    let msg = io::load(&p3).unwrap_err().to_string();
    assert!(msg.contains("no data rows") && msg.ends_with("empty.csv"), "{msg}");
}

#[test]
fn qualisys_old_style_zero_gaps_and_no_column_header() {
    let mut s = String::from("NO_OF_FRAMES\t3\nNO_OF_CAMERAS\t4\nNO_OF_MARKERS\t1\nFREQUENCY\t200\n");
    s.push_str("NO_OF_ANALOG\t0\nANALOG_FREQUENCY\t0\nDESCRIPTION\t--\nTIME_STAMP\t2010-01-01, 00:00:00\n");
    s.push_str(
        "DATA_INCLUDED\t3D\nMARKER_NAMES\tfinger\n1.000\t2.000\t3.000\n0.000\t0.000\t0.000\n4\t5\t6\n",
    );
    let r = qualisys::from_str(&s).unwrap();
    assert_eq!(r.present, vec![true, false, true]);
    let t = Take::from_raw(r).unwrap();
    assert_eq!(t.get(2, 0).unwrap().to_array(), [4.0, 6.0, -5.0]);
    assert_eq!(t.rate_hz, 200.0);
}

fn raw_take(names: Vec<String>, rate_hz: f64, first_frame: i64, samples: Vec<Option<[f32; 3]>>) -> RawTake {
    RawTake {
        format: "generated",
        markers: names,
        rate_hz,
        first_frame,
        units: Units::Mm,
        up: UpAxis::Y,
        present: samples.iter().map(|s| s.is_some()).collect(),
        pos: samples.iter().map(|s| s.unwrap_or([0.0; 3])).collect(),
        source: None,
        side: None,
    }
}

/// A coordinate a take may hold (mm, within `take::MAX_POS_MM`), often with many digits.
fn finite_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -5000.0f32..5000.0,
        1 => (proptest::num::f32::NORMAL | proptest::num::f32::SUBNORMAL | proptest::num::f32::ZERO)
            .prop_filter("within a take's bound", |v| v.abs() <= handover::take::MAX_POS_MM),
    ]
}

fn arb_take() -> impl Strategy<Value = Take> {
    (1usize..5, 1usize..12).prop_flat_map(|(m, f)| {
        (
            proptest::collection::vec("[A-Za-z0-9_:.#-]([A-Za-z0-9_:. -]{0,5}[A-Za-z0-9_:.-])?", m),
            prop_oneof![Just(120.0), Just(119.88), 0.5f64..5000.0],
            -1000i64..1000,
            proptest::collection::vec(
                proptest::option::weighted(0.8, [finite_f32(), finite_f32(), finite_f32()]),
                m * f,
            ),
        )
            .prop_map(|(names, rate, first, samples)| {
                let names = names.into_iter().enumerate().map(|(i, n)| format!("{n}{i}")).collect();
                Take::from_raw(raw_take(names, rate, first, samples)).unwrap()
            })
    })
}

proptest! {
    #[test]
    fn trc_round_trip_is_exact(t in arb_take()) {
        let s = trc::to_string(&t).unwrap();
        let back = Take::from_raw(trc::from_str(&s).unwrap()).unwrap();
        prop_assert_eq!(&back.markers, &t.markers);
        prop_assert_eq!(back.rate_hz, t.rate_hz);
        prop_assert_eq!(back.first_frame, t.first_frame);
        prop_assert_eq!(back.present_mask(), t.present_mask());
        let bits = |t: &Take| t.positions_mm().iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(bits(&back), bits(&t));
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = io::sniff(&bytes);
        let _ = trc::from_bytes(&bytes);
        let _ = qualisys::from_bytes(&bytes);
        let _ = motive::from_bytes(&bytes, Default::default());
        let _ = plain_csv::from_bytes(&bytes, 120.0);
    }

    #[test]
    fn header_then_noise_never_panics(
        which in 0usize..4,
        noise in proptest::collection::vec(prop_oneof![
            Just("\t"), Just(","), Just("\n"), Just("\r\n"), Just("1"), Just("-2.5"), Just("nan"), Just(""),
            Just("X1"), Just("Frame#"), Just("Frame"), Just("Time"), Just("Marker"), Just("Position"),
            Just("Name"), Just("Type"), Just("a X"), Just("a-X,a-Y,a-Z"), Just("MARKER_NAMES"), Just("NO_OF_FRAMES"),
            Just("Units"), Just("mm"), Just("DataRate"), Just("é"),
        ], 0..80),
    ) {
        let heads = [
            "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tNumFrames\tNumMarkers\tUnits\n100\t2\t1\tmm\n",
            "NO_OF_FRAMES\t2\nNO_OF_MARKERS\t1\nFREQUENCY\t100\nMARKER_NAMES\ta\n",
            "Format Version,1.23,Export Frame Rate,120,Length Units,Meters\n\n,Type,Marker,Marker,Marker\n,Name,a,a,a\n",
            "a-X,a-Y,a-Z\n",
        ];
        let s = format!("{}{}", heads[which], noise.concat());
        let _ = io::sniff(s.as_bytes());
        let r = match which {
            0 => trc::from_str(&s),
            1 => qualisys::from_str(&s),
            2 => motive::from_str(&s, Default::default()),
            _ => plain_csv::from_str(&s, 120.0),
        };
        if let Ok(raw) = r {
            // whatever parses has a consistent shape and validates or fails cleanly
            prop_assert_eq!(raw.pos.len(), raw.present.len());
            let _ = Take::from_raw(raw).map(|t| t.n_frames());
        }
    }
}

#[test]
fn sniffs_every_real_file_by_content() {
    let cases = [
        ("markers/guitar_nokov/BendDual.csv", Format::PlainCsv),
        ("markers/dfki_qualisys/recording.tsv", Format::QualisysTsv),
        ("c3d/sample_02/pc_real.c3d", Format::C3d),
        ("c3d/sample_02/sgi_int.c3d", Format::C3d),
        ("bvh/manipnet_hands/cup1_leftHand.bvh", Format::Bvh),
    ];
    for (rel, want) in cases {
        let Some(p) = shared_data(rel) else { return };
        assert_eq!(io::sniff(&prefix(&p)), Some(want), "{rel}");
        // the extension does not matter when the content is unambiguous
        assert_eq!(io::sniff_path(Path::new("renamed.txt"), &prefix(&p)), Some(want), "{rel}");
    }
    let Some(readme) = shared_data("c3d/sample_02/readme.txt") else { return };
    assert_eq!(io::sniff(&prefix(&readme)), None);
}
