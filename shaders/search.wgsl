// The marker-set search on the GPU (src/gpu/search.rs): per-frame distance tables, then per
// (subset, frame) the nearest pose under the subset's ED. Arithmetic follows the CPU walk
// (src/method/search.rs) operation for operation, so the chosen poses are the CPU's: the
// distance is sqrt((x − qx)² + (y − qy)² + (z − qz)²) summed left to right, and the sum of a
// subset's distances is taken in the subset's marker order, starting from the first marker.

struct Params {
    // candidate markers (M)
    n_markers: u32,
    // markers per subset (m)
    m: u32,
    // real poses (p) and padded row length of the pose table (pp)
    p: u32,
    pp: u32,
    // frames in this batch and subsets in this chunk
    n_frames: u32,
    n_subsets: u32,
    // threads per row of the 2D leaf dispatch (x workgroups × 64)
    row_threads: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
// the pose table: xyz[(marker * 3 + axis) * pp + pose] (PoseTable's layout)
@group(0) @binding(1) var<storage, read> poses: array<f32>;
// the batch's frames: frames[(frame * M + marker) * 3 + axis]
@group(0) @binding(2) var<storage, read> frames: array<f32>;
// distance tables: dist[(frame * M + marker) * pp + pose]
@group(0) @binding(3) var<storage, read_write> dist: array<f32>;
// the chunk's subsets, m marker indices each, ascending
@group(0) @binding(4) var<storage, read> subsets: array<u32>;
// nearest pose per (subset, frame): best[subset * n_frames + frame]
@group(0) @binding(5) var<storage, read_write> best: array<u32>;

// One thread per (pose, marker, frame): the Euclidean distance from the frame's marker to the
// pose's.
@compute @workgroup_size(64, 1, 1)
fn distances(@builtin(global_invocation_id) id: vec3<u32>) {
    let pose = id.x;
    let j = id.y;
    let f = id.z;
    if (pose >= params.pp || j >= params.n_markers || f >= params.n_frames) {
        return;
    }
    let pp = params.pp;
    let q = (f * params.n_markers + j) * 3u;
    let dx = poses[(j * 3u) * pp + pose] - frames[q];
    let dy = poses[(j * 3u + 1u) * pp + pose] - frames[q + 1u];
    let dz = poses[(j * 3u + 2u) * pp + pose] - frames[q + 2u];
    dist[(f * params.n_markers + j) * pp + pose] = sqrt(dx * dx + dy * dy + dz * dz);
}

// One thread per (subset, frame): the first pose with the smallest sum of the subset's
// distances (strict `<` over poses in order: ties go to the lower pose, as on the CPU).
@compute @workgroup_size(64, 1, 1)
fn leaves(@builtin(global_invocation_id) id: vec3<u32>) {
    let s = id.y * params.row_threads + id.x;
    let f = id.z;
    if (s >= params.n_subsets || f >= params.n_frames) {
        return;
    }
    let m = params.m;
    let pp = params.pp;
    let base = f * params.n_markers * pp;
    let first = s * m;
    let row0 = base + subsets[first] * pp;
    var bv = 3.4028235e38;
    var bi = 0u;
    var seen = false;
    for (var i = 0u; i < params.p; i = i + 1u) {
        var v = dist[row0 + i];
        for (var k = 1u; k < m; k = k + 1u) {
            v = v + dist[base + subsets[first + k] * pp + i];
        }
        // the CPU starts from +inf; f32::MAX plus `seen` gives the same pick for finite sums
        if (!seen || v < bv) {
            bv = v;
            bi = i;
            seen = true;
        }
    }
    best[s * params.n_frames + f] = bi;
}
