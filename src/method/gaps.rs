//! Corpus frames with gaps for the pose database: a frame missing some candidate markers still
//! enters the clustering, its missing markers imputed from the nearest complete frame, and
//! every cluster is represented by a complete captured frame.
//!
//! # Imputation
//!
//! A frame with a wrist frame and at least [`MIN_PRESENT`] of its candidates present, but not
//! all, is a *partial* frame. Its missing markers take the positions they have in the complete
//! frame nearest to it on the markers it does hold (sum of squared distances over those
//! markers, the first such frame on ties). The partial frame then counts in k-means with
//! weight 1 like any other: it pulls centres towards the poses the corpus was in when a marker
//! dropped out (a hand curled round the neck hides fingertips), which the complete frames alone
//! under-represent. Imputation never invents a pose outside the complete frames' span for the
//! missing markers; it only borrows them.
//!
//! # Representatives
//!
//! The database stores captured poses. A representative must hold every marker it stands for,
//! so each centre is represented by the nearest **complete** frame of its cluster (or of the
//! corpus when the cluster has none). A corpus without partial frames gives exactly the rows,
//! clustering and representatives it gave before imputation existed.

use rayon::prelude::*;

use super::align::Aligned;
use super::kmeans::{self, KMeansResult};
use super::posedb::PoseOrigin;

/// Least share of its candidates a frame must hold to enter the clustering (imputed).
pub const MIN_PRESENT: f64 = 0.5;

/// The clustering rows of a corpus.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CorpusRows {
    /// `n × 3M` rows (frame-major, marker, axis), takes in order, frames in order.
    pub rows: Vec<f32>,
    /// Where each row came from.
    pub origins: Vec<PoseOrigin>,
    /// Whether each row is a complete frame (not imputed).
    pub complete: Vec<bool>,
    /// Rows per take.
    pub per_take: Vec<usize>,
}

impl CorpusRows {
    pub fn n(&self) -> usize {
        self.complete.len()
    }

    /// Rows whose missing markers were imputed.
    pub fn imputed(&self) -> usize {
        self.complete.iter().filter(|&&c| !c).count()
    }
}

/// The rows of every complete frame and every partial frame (imputed) of `corpus`, whose takes
/// share one marker list.
pub fn corpus_rows(corpus: &[Aligned]) -> CorpusRows {
    let m = corpus.first().map_or(0, |a| a.n_markers());
    let d = m * 3;
    let least = ((m as f64) * MIN_PRESENT).ceil().max(1.0) as usize;
    let mut out = CorpusRows::default();
    let mut masks: Vec<Vec<bool>> = Vec::new();
    for (t, al) in corpus.iter().enumerate() {
        let mut used = 0;
        for f in (0..al.n_frames()).filter(|&f| al.has_frame(f)) {
            let (pos, present) = al.frame(f);
            let held = present.iter().filter(|&&p| p).count();
            if held < least {
                continue;
            }
            for p in pos {
                out.rows.extend_from_slice(p);
            }
            out.origins.push(PoseOrigin { take: t as u32, frame: f as u32 });
            out.complete.push(held == m);
            if held < m {
                masks.push(present.to_vec());
            }
            used += 1;
        }
        out.per_take.push(used);
    }
    let complete: Vec<usize> = (0..out.n()).filter(|&i| out.complete[i]).collect();
    let partial: Vec<usize> = (0..out.n()).filter(|&i| !out.complete[i]).collect();
    if partial.is_empty() {
        return out;
    }
    if complete.is_empty() {
        // nothing to borrow from: the partial frames cannot enter
        return keep_rows(out, d, &complete);
    }
    let rows = &out.rows;
    let fills: Vec<usize> = partial
        .par_iter()
        .zip(masks.par_iter())
        .map(|(&i, mask)| {
            let r = &rows[i * d..(i + 1) * d];
            let mut best = (f32::INFINITY, complete[0]);
            for &c in &complete {
                let q = &rows[c * d..(c + 1) * d];
                let mut s = 0.0f32;
                for (j, _) in mask.iter().enumerate().filter(|(_, p)| **p) {
                    for k in 0..3 {
                        let e = r[j * 3 + k] - q[j * 3 + k];
                        s += e * e;
                    }
                }
                if s < best.0 {
                    best = (s, c);
                }
            }
            best.1
        })
        .collect();
    for ((&i, mask), &c) in partial.iter().zip(&masks).zip(&fills) {
        for (j, _) in mask.iter().enumerate().filter(|(_, p)| !**p) {
            for k in 0..3 {
                out.rows[i * d + j * 3 + k] = out.rows[c * d + j * 3 + k];
            }
        }
    }
    out
}

/// Only the rows `keep` (in order).
fn keep_rows(rows: CorpusRows, d: usize, keep: &[usize]) -> CorpusRows {
    let mut out = CorpusRows { per_take: vec![0; rows.per_take.len()], ..CorpusRows::default() };
    for &i in keep {
        out.rows.extend_from_slice(&rows.rows[i * d..(i + 1) * d]);
        out.origins.push(rows.origins[i]);
        out.complete.push(rows.complete[i]);
        out.per_take[rows.origins[i].take as usize] += 1;
    }
    out
}

/// For each centre of `res` (clustered on `rows.rows`), the index of the complete row that
/// represents it: the nearest complete row of its cluster, else the nearest complete row.
pub fn representatives(rows: &CorpusRows, res: &KMeansResult) -> Vec<usize> {
    if rows.complete.iter().all(|&c| c) {
        return kmeans::nearest_to_centres(&rows.rows, res);
    }
    let d = res.d;
    let idx: Vec<usize> = (0..rows.n()).filter(|&i| rows.complete[i]).collect();
    let mut sub = Vec::with_capacity(idx.len() * d);
    for &i in &idx {
        sub.extend_from_slice(&rows.rows[i * d..(i + 1) * d]);
    }
    let mut only = res.clone();
    only.labels = idx.iter().map(|&i| res.labels[i]).collect();
    kmeans::nearest_to_centres(&sub, &only).into_iter().map(|i| idx[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::align::align_take;
    use crate::method::synth;

    #[test]
    fn partial_frames_borrow_from_the_nearest_complete_frame() {
        let mut t = synth::hand_take(60, 2, &synth::SynthOptions::default());
        let (align, cands) = synth::names(&t);
        let c0 = t.marker_index(&cands[0]).unwrap();
        let c1 = t.marker_index(&cands[1]).unwrap();
        t.set_missing(10, c0);
        // too few markers left: this frame stays out
        for c in &cands[..cands.len() / 2 + 1] {
            let i = t.marker_index(c).unwrap();
            t.set_missing(20, i);
        }
        t.set_missing(30, c1);
        let al = align_take(&t, &align, &cands).unwrap();
        let rows = corpus_rows(std::slice::from_ref(&al));
        assert_eq!(rows.n(), 59);
        assert_eq!(rows.imputed(), 2);
        assert!(!rows.origins.iter().any(|o| o.frame == 20));
        let i10 = rows.origins.iter().position(|o| o.frame == 10).unwrap();
        assert!(!rows.complete[i10]);
        // the imputed marker equals that marker in the complete frame nearest on the others
        let d = cands.len() * 3;
        let held = |r: usize, q: usize| -> f32 {
            (3..d).map(|k| (rows.rows[r * d + k] - rows.rows[q * d + k]).powi(2)).sum()
        };
        let nearest = (0..rows.n())
            .filter(|&q| rows.complete[q])
            .min_by(|&a, &b| held(i10, a).partial_cmp(&held(i10, b)).unwrap());
        let q = nearest.unwrap();
        assert_eq!(&rows.rows[i10 * d..i10 * d + 3], &rows.rows[q * d..q * d + 3]);
        // the markers the frame holds are its own
        assert_eq!(rows.rows[i10 * d + 3], al.local(10, 1).unwrap().x);
        assert_eq!(rows.per_take, vec![59]);
    }

    #[test]
    fn representatives_are_complete_frames() {
        let mut t = synth::hand_take(200, 5, &synth::SynthOptions::default());
        let (align, cands) = synth::names(&t);
        let c0 = t.marker_index(&cands[0]).unwrap();
        for f in (0..200).step_by(2) {
            t.set_missing(f, c0);
        }
        let al = align_take(&t, &align, &cands).unwrap();
        let rows = corpus_rows(std::slice::from_ref(&al));
        assert_eq!(rows.imputed(), 100);
        let res = kmeans::kmeans(
            &rows.rows,
            cands.len() * 3,
            &kmeans::KMeansOptions::new(20, 1),
            crate::work::Work::none(),
        )
        .unwrap();
        let reps = representatives(&rows, &res);
        assert_eq!(reps.len(), 20);
        assert!(reps.iter().all(|&i| rows.complete[i]), "{reps:?}");
    }
}
