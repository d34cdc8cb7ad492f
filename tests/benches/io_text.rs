//! Benchmarks (divan) of the text capture readers and the TRC writer on generated takes of the
//! size of the real recordings: `cargo bench --no-default-features --bench io_text`.

use std::fmt::Write as _;

use handover::io::{plain_csv, qualisys, trc};
use handover::take::Take;

fn main() {
    divan::main();
}

/// A plain per-column CSV like the guitar recordings: 2968 frames x 42 markers, 3 % `nan`.
fn plain_csv_text() -> String {
    let (frames, markers) = (2968, 42);
    let mut s = String::new();
    for m in 0..markers {
        let _ = write!(s, "{}M{m}-X,M{m}-Y,M{m}-Z", if m == 0 { "" } else { "," });
    }
    s.push('\n');
    for f in 0..frames {
        for m in 0..markers {
            let sep = if m == 0 { "" } else { "," };
            if (f * 7 + m * 13) % 33 == 0 {
                let _ = write!(s, "{sep}nan,nan,nan");
            } else {
                let v = (f * markers + m) as f32 * 0.731;
                let _ = write!(s, "{sep}{:.6},{:.6},{:.6}", v, -v * 0.5, 700.0 + v * 0.01);
            }
        }
        s.push('\n');
    }
    s
}

/// A Qualisys TSV like the DFKI recording: 6000 frames x 21 markers with Frame/Time columns.
fn qualisys_text() -> String {
    let (frames, markers) = (6000, 21);
    let mut s =
        format!("NO_OF_FRAMES\t{frames}\nNO_OF_CAMERAS\t7\nNO_OF_MARKERS\t{markers}\nFREQUENCY\t100\n");
    s.push_str("DATA_INCLUDED\t3D\nMARKER_NAMES");
    for m in 0..markers {
        let _ = write!(s, "\tm{m}");
    }
    s.push_str("\nFrame\tTime");
    for m in 0..markers {
        let _ = write!(s, "\tm{m} X\tm{m} Y\tm{m} Z");
    }
    s.push('\n');
    for f in 0..frames {
        let _ = write!(s, "{}\t{:.5}", f + 1, f as f64 / 100.0);
        for m in 0..markers {
            let v = (f * markers + m) as f32 * 0.013;
            let _ = write!(s, "\t{:.3}\t{:.3}\t{:.3}", v, v + 100.0, 400.0 - v);
        }
        s.push('\n');
    }
    s
}

#[divan::bench]
fn parse_plain_csv_2968x42(b: divan::Bencher) {
    let s = plain_csv_text();
    b.counter(divan::counter::BytesCount::of_str(&s))
        .bench(|| plain_csv::from_str(divan::black_box(&s), 120.0).unwrap());
}

#[divan::bench]
fn parse_qualisys_6000x21(b: divan::Bencher) {
    let s = qualisys_text();
    b.counter(divan::counter::BytesCount::of_str(&s))
        .bench(|| qualisys::from_str(divan::black_box(&s)).unwrap());
}

#[divan::bench]
fn trc_write_and_read_2968x42(b: divan::Bencher) {
    let take = Take::from_raw(plain_csv::from_str(&plain_csv_text(), 120.0).unwrap()).unwrap();
    b.bench(|| {
        let s = trc::to_string(divan::black_box(&take)).unwrap();
        trc::from_str(&s).unwrap()
    });
}
