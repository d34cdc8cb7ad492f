//! The nearest-pose kernel every method shares: the paper's ED (sum of the observed markers'
//! Euclidean distances) from one frame to every pose of a database or a corpus, in a
//! structure-of-arrays table ([`PoseTable`]), and the k nearest poses of a [`Reference`].

use super::align::Aligned;
use super::posedb::PoseDb;

/// Coordinate of the padding poses (never the nearest).
const PAD: f32 = 1e17;

/// The database in structure-of-arrays form for fast distance loops:
/// `xyz[(marker * 3 + axis) * pp + pose]`, poses padded to a multiple of 16 with far-away
/// dummies that are never the nearest.
#[derive(Debug, Clone)]
pub struct PoseTable {
    pub p: usize,
    /// Padded pose count (multiple of 16).
    pub pp: usize,
    pub m: usize,
    xyz: Vec<f32>,
}

impl PoseTable {
    pub fn new(db: &PoseDb) -> PoseTable {
        PoseTable::from_poses(db.poses_mm(), db.n_markers())
    }

    /// From pose-major `p × m` positions.
    pub fn from_poses(poses: &[[f32; 3]], m: usize) -> PoseTable {
        let p = poses.len() / m;
        let pp = p.div_ceil(16).max(1) * 16;
        let mut xyz = vec![PAD; m * 3 * pp];
        for i in 0..p {
            for j in 0..m {
                for a in 0..3 {
                    xyz[(j * 3 + a) * pp + i] = poses[i * m + j][a];
                }
            }
        }
        PoseTable { p, pp, m, xyz }
    }

    #[inline]
    pub(crate) fn axis(&self, marker: usize, a: usize) -> &[f32] {
        &self.xyz[(marker * 3 + a) * self.pp..(marker * 3 + a + 1) * self.pp]
    }

    /// Adds the Euclidean distance from `q` to marker `j` of every pose into `acc` (len `pp`).
    #[inline(always)]
    pub(crate) fn add_dist(&self, j: usize, q: [f32; 3], acc: &mut [f32]) {
        self.each_dist(j, q, acc, |a, d| *a += d);
    }

    /// The Euclidean distance from `q` to marker `j` of every pose, into `out` (len `pp`): the
    /// values [`PoseTable::add_dist`] adds to zeros, without the zeros.
    #[inline(always)]
    pub(crate) fn set_dist(&self, j: usize, q: [f32; 3], out: &mut [f32]) {
        self.each_dist(j, q, out, |a, d| *a = d);
    }

    /// `f(out[pose], distance from q to marker j of the pose)` for every pose.
    #[inline(always)]
    fn each_dist(&self, j: usize, q: [f32; 3], out: &mut [f32], f: impl Fn(&mut f32, f32)) {
        let (xs, ys, zs) = (self.axis(j, 0), self.axis(j, 1), self.axis(j, 2));
        for (((a, x), y), z) in out.iter_mut().zip(xs).zip(ys).zip(zs) {
            let (dx, dy, dz) = (x - q[0], y - q[1], z - q[2]);
            f(a, (dx * dx + dy * dy + dz * dz).sqrt());
        }
    }

    /// The paper's ED from one frame to every pose: `out[pose] = Σ_k ||points[k] − pose[set[k]]||`
    /// (`out` has `pp` entries; padding entries are huge).
    pub fn distances(&self, set: &[usize], points: &[[f32; 3]], out: &mut Vec<f32>) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2.
            return unsafe { self.distances_avx2(set, points, out) };
        }
        self.distances_impl(set, points, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn distances_avx2(&self, set: &[usize], points: &[[f32; 3]], out: &mut Vec<f32>) {
        self.distances_impl(set, points, out)
    }

    #[inline(always)]
    fn distances_impl(&self, set: &[usize], points: &[[f32; 3]], out: &mut Vec<f32>) {
        out.clear();
        out.resize(self.pp, 0.0);
        for (&j, &q) in set.iter().zip(points) {
            self.add_dist(j, q, out);
        }
    }

    /// The nearest pose to a frame under the ED of `set`: `(pose, ED in mm)`. `points[k]` is the
    /// frame's position of candidate `set[k]` in the wrist frame. Ties go to the lower pose.
    pub fn nearest(&self, set: &[usize], points: &[[f32; 3]], scratch: &mut Vec<f32>) -> (usize, f32) {
        self.distances(set, points, scratch);
        let (i, v) = argmin(scratch);
        (i as usize, v)
    }

    /// The `k` nearest poses, nearest first: `(pose, ED in mm)` (fewer when p < k).
    pub fn nearest_k(
        &self,
        set: &[usize],
        points: &[[f32; 3]],
        k: usize,
        scratch: &mut Vec<f32>,
    ) -> Vec<(usize, f32)> {
        self.distances(set, points, scratch);
        nearest_k_of(&scratch[..self.p], k)
    }
}

/// The `k` smallest entries of `d` as `(index, value)`, smallest first, ties by index.
pub fn nearest_k_of(d: &[f32], k: usize) -> Vec<(usize, f32)> {
    let k = k.min(d.len());
    let mut best: Vec<(usize, f32)> = Vec::with_capacity(k + 1);
    for (i, &v) in d.iter().enumerate() {
        if best.len() == k && v >= best[k - 1].1 {
            continue;
        }
        let at = best.partition_point(|&(_, b)| b <= v);
        best.insert(at, (i, v));
        best.truncate(k);
    }
    best
}

/// Index and value of the minimum (first one on ties).
#[inline(always)]
pub(crate) fn argmin(v: &[f32]) -> (u32, f32) {
    let mut best = [f32::INFINITY; 8];
    let mut bi = [0u32; 8];
    let mut idx: [u32; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
    for c in v.chunks_exact(8) {
        for l in 0..8 {
            let lt = c[l] < best[l];
            best[l] = if lt { c[l] } else { best[l] };
            bi[l] = if lt { idx[l] } else { bi[l] };
            idx[l] += 8;
        }
    }
    reduce_lanes(best, bi)
}

#[inline(always)]
pub(crate) fn reduce_lanes(best: [f32; 8], bi: [u32; 8]) -> (u32, f32) {
    let mut r = (bi[0], best[0]);
    for l in 1..8 {
        if best[l] < r.1 || (best[l] == r.1 && bi[l] < r.0) {
            r = (bi[l], best[l]);
        }
    }
    r
}

/// Poses to draw neighbours from, in the wrist frame (mm).
#[derive(Debug, Clone)]
pub struct Reference {
    pub markers: Vec<String>,
    /// Pose-major `n × M`.
    poses: Vec<[f32; 3]>,
    pub(crate) table: PoseTable,
}

impl Reference {
    /// The database's p poses.
    pub fn from_db(db: &PoseDb) -> Reference {
        Reference::from_poses(db.markers().to_vec(), db.poses_mm().to_vec())
    }

    /// Every complete frame of the aligned corpus takes (which must share their markers).
    pub fn from_corpus(corpus: &[Aligned]) -> Reference {
        let markers = corpus.first().map(|a| a.markers.clone()).unwrap_or_default();
        let mut rows = Vec::new();
        for al in corpus.iter().filter(|a| a.markers == markers) {
            let (_, r) = al.complete_rows();
            rows.extend(r.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        }
        Reference::from_poses(markers, rows)
    }

    /// From pose-major positions of `markers`.
    pub fn from_poses(markers: Vec<String>, poses: Vec<[f32; 3]>) -> Reference {
        let m = markers.len().max(1);
        let table = PoseTable::from_poses(&poses, m);
        Reference { markers, poses, table }
    }

    /// The poses scaled about the wrist origin by `s` (hand-size normalisation), borrowed as
    /// they are when `s` is 1.
    pub fn scaled_by(&self, s: f32) -> std::borrow::Cow<'_, Reference> {
        if s == 1.0 { std::borrow::Cow::Borrowed(self) } else { std::borrow::Cow::Owned(self.scaled(s)) }
    }

    /// The same poses scaled about the wrist origin by `s`.
    pub fn scaled(&self, s: f32) -> Reference {
        let poses = self.poses.iter().map(|p| [p[0] * s, p[1] * s, p[2] * s]).collect();
        Reference::from_poses(self.markers.clone(), poses)
    }

    pub fn len(&self) -> usize {
        self.poses.len() / self.n_markers().max(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn n_markers(&self) -> usize {
        self.markers.len()
    }

    pub fn pose(&self, i: usize) -> &[[f32; 3]] {
        let m = self.n_markers();
        &self.poses[i * m..(i + 1) * m]
    }

    /// The `k` nearest poses to the observed points (`points[k]` of candidate `set[k]`) by
    /// ED, nearest first.
    pub fn nearest_k(
        &self,
        set: &[usize],
        points: &[[f32; 3]],
        k: usize,
        scratch: &mut Vec<f32>,
    ) -> Vec<(usize, f32)> {
        self.table.distances(set, points, scratch);
        let d = &scratch[..self.len()];
        if k >= 16 && d.len() > 4 * k {
            // selection in O(n) then a sort of k: same order as `nearest_k_of` (distance, then
            // index), several times faster for k = 64
            let mut all: Vec<(usize, f32)> = d.iter().copied().enumerate().collect();
            let by = |a: &(usize, f32), b: &(usize, f32)| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0));
            all.select_nth_unstable_by(k - 1, by);
            all.truncate(k);
            all.sort_unstable_by(by);
            return all;
        }
        nearest_k_of(d, k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::posedb::tests::small_db;

    #[test]
    fn nearest_k_is_sorted_and_starts_with_nearest() {
        let (_, db) = small_db(30, 300, 1);
        let t = PoseTable::new(&db);
        let set = [1usize, 7, 13];
        let pts: Vec<[f32; 3]> = set.iter().map(|&j| db.pose(4)[j]).collect();
        let mut s = Vec::new();
        assert_eq!(t.nearest(&set, &pts, &mut s), (4, 0.0));
        let k = t.nearest_k(&set, &pts, 5, &mut s);
        assert_eq!(k.len(), 5);
        assert_eq!(k[0], (4, 0.0));
        assert!(k.windows(2).all(|w| w[0].1 <= w[1].1));
        assert_eq!(nearest_k_of(&[3.0, 1.0, 2.0, 1.0], 3), vec![(1, 1.0), (3, 1.0), (2, 2.0)]);
    }
}
