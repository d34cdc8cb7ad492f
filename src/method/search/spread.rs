//! The second criterion: the markers' spread over the database poses.

use super::*;

/// `mean_pd[a * M + b]`: mean over the poses of the distance between markers a and b.
pub fn pairwise_mean_distances(db: &PoseDb) -> Vec<f64> {
    let m = db.n_markers();
    let mut out = vec![0.0f64; m * m];
    for i in 0..db.p() {
        let pose = db.pose(i);
        for a in 0..m {
            for b in a + 1..m {
                let d = glam::Vec3::from_array(pose[a]).distance(glam::Vec3::from_array(pose[b])) as f64;
                out[a * m + b] += d;
            }
        }
    }
    for a in 0..m {
        for b in a + 1..m {
            out[a * m + b] /= db.p() as f64;
            out[b * m + a] = out[a * m + b];
        }
    }
    out
}

/// Marker spread of a subset: mean over pairs of `mean_pd` (0 for fewer than two markers).
pub fn spread_of(mean_pd: &[f64], big_m: usize, set: &[usize]) -> f64 {
    let mut s = 0.0;
    let mut n = 0;
    for (k, &a) in set.iter().enumerate() {
        for &b in &set[k + 1..] {
            s += mean_pd[a * big_m + b];
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { s / n as f64 }
}
