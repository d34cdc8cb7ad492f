//! One block of the search on the GPU: batches of frames through the two kernels of
//! `search.wgsl`, the chosen poses read back, and their errors summed on the CPU in the CPU
//! walk's order into the block's slots.

use rayon::prelude::*;
use wgpu::util::DeviceExt;

use super::Gpu;
use crate::method::nearest::PoseTable;
use crate::method::search::{Criterion, SearchError, SetRun, TILE_FRAMES};
use crate::work::Work;

/// Largest buffer one batch asks for (distance tables, chosen poses): well inside every
/// adapter's storage binding limit, and few batches at the search's sizes.
pub(super) const BATCH_BYTES: u64 = 64 << 20;
/// Threads per workgroup of both kernels (`@workgroup_size(64)`).
const GROUP: u32 = 64;
/// Most workgroups along one dispatch dimension (WebGPU's limit).
const MAX_GROUPS: u32 = 65_535;

/// The uniform block of `search.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    n_markers: u32,
    m: u32,
    p: u32,
    pp: u32,
    n_frames: u32,
    n_subsets: u32,
    row_threads: u32,
    _pad: u32,
}

/// Sums of error and error² over `frames` of every subset of `runs` into their slots of `sums`
/// and `sumsq` (zeroed), as `BlockScorer::score_block` asks.
#[allow(clippy::too_many_arguments)]
pub(super) fn score_block(
    gpu: &Gpu,
    table: &PoseTable,
    frames: &[[f32; 3]],
    runs: &[SetRun],
    criterion: Criterion,
    sums: &mut [f64],
    sumsq: &mut [f64],
    work: Work<'_>,
) -> Result<(), SearchError> {
    let big_m = table.m;
    let n = frames.len() / big_m.max(1);
    let (p, pp) = (table.p, table.pp);
    let hi = runs.iter().map(|r| r.m).max().unwrap_or(0);
    let most = runs.iter().map(|r| r.count).max().unwrap_or(0);
    if n == 0 || p == 0 || hi == 0 || most == 0 {
        return Ok(());
    }
    let label = gpu.label();
    let fail = |what: &str, e: &dyn std::fmt::Display| SearchError::Device {
        device: label.clone(),
        cause: format!("{what}: {e}"),
    };
    let limits = gpu.device.limits();
    let cap = gpu.batch_bytes.min(limits.max_storage_buffer_binding_size).min(limits.max_buffer_size);
    let groups = MAX_GROUPS.min(limits.max_compute_workgroups_per_dimension).max(1);
    // frames per batch: their distance tables fit one buffer, and one dispatch
    let frame_bytes = (big_m * pp * 4) as u64;
    let nf = ((cap / frame_bytes) as usize).min(n).min(groups as usize);
    if nf == 0 {
        let cause = format!("one frame's distance table ({frame_bytes} bytes, p = {p}, M = {big_m})");
        return Err(fail("over the adapter's buffer limit", &format!("{cause} > {cap} bytes")));
    }
    // subsets per chunk: their chosen poses on a batch fit one buffer, and one dispatch
    let max_rows = groups as usize * groups as usize * GROUP as usize;
    let nsc = ((cap / (nf as u64 * 4)).min(cap / (hi as u64 * 4)) as usize).min(most).min(max_rows).max(1);
    let sets: Vec<Vec<u32>> =
        runs.iter().map(|r| r.sets(big_m).into_iter().map(|j| j as u32).collect()).collect();

    let dev = &gpu.device;
    let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
    let xyz: Vec<f32> =
        (0..big_m).flat_map(|j| (0..3).flat_map(move |a| table.axis(j, a).to_vec())).collect();
    let poses = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("poses"),
        contents: bytemuck::cast_slice(&xyz),
        usage: storage,
    });
    let buffer = |label: &str, size: u64, usage: wgpu::BufferUsages| {
        dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(16),
            usage,
            mapped_at_creation: false,
        })
    };
    let params = buffer(
        "params",
        std::mem::size_of::<Params>() as u64,
        wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    );
    let frames_buf = buffer("frames", (nf * big_m * 3 * 4) as u64, storage);
    let dist = buffer("dist", nf as u64 * frame_bytes, wgpu::BufferUsages::STORAGE);
    let subs = buffer("subsets", (nsc * hi * 4) as u64, storage);
    let best_bytes = (nsc * nf * 4) as u64;
    let best = buffer("best", best_bytes, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC);
    let staging =
        buffer("best read-back", best_bytes, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
    // each entry point's auto layout holds only the bindings it uses
    let dist_group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &gpu.distances.get_bind_group_layout(0),
        entries: &[(0, &params), (1, &poses), (2, &frames_buf), (3, &dist)]
            .map(|(binding, b)| wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() }),
    });
    let leaf_group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &gpu.leaves.get_bind_group_layout(0),
        entries: &[(0, &params), (3, &dist), (4, &subs), (5, &best)]
            .map(|(binding, b)| wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() }),
    });

    // the running tile sums per slot (a tile may straddle two batches)
    let mut tile_s = vec![0.0f64; sums.len()];
    let mut tile_s2 = vec![0.0f64; sums.len()];
    let n_batches = n.div_ceil(nf);
    for (bi, f0) in (0..n).step_by(nf).enumerate() {
        work.check()?;
        let nfb = nf.min(n - f0);
        let batch = &frames[f0 * big_m..(f0 + nfb) * big_m];
        gpu.queue.write_buffer(&frames_buf, 0, bytemuck::cast_slice(batch));
        let mut prm = Params {
            n_markers: big_m as u32,
            m: 0,
            p: p as u32,
            pp: pp as u32,
            n_frames: nfb as u32,
            n_subsets: 0,
            row_threads: 0,
            _pad: 0,
        };
        gpu.queue.write_buffer(&params, 0, bytemuck::bytes_of(&prm));
        let mut enc = dev.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&gpu.distances);
            pass.set_bind_group(0, &dist_group, &[]);
            pass.dispatch_workgroups((pp as u32).div_ceil(GROUP), big_m as u32, nfb as u32);
        }
        gpu.queue.submit([enc.finish()]);
        // the CPU's error of every pose on this batch's frames, as the CPU walk computes it
        let cpu = CpuErrors::new(table, batch, criterion);
        for (run, flat) in runs.iter().zip(&sets) {
            let m = run.m;
            for s0 in (0..run.count).step_by(nsc) {
                work.check()?;
                let nss = nsc.min(run.count - s0);
                gpu.queue.write_buffer(&subs, 0, bytemuck::cast_slice(&flat[s0 * m..(s0 + nss) * m]));
                let wx = (nss as u32).div_ceil(GROUP).min(groups);
                prm.m = m as u32;
                prm.row_threads = wx * GROUP;
                prm.n_subsets = nss as u32;
                let wy = (nss as u32).div_ceil(prm.row_threads);
                gpu.queue.write_buffer(&params, 0, bytemuck::bytes_of(&prm));
                let mut enc = dev.create_command_encoder(&Default::default());
                {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    pass.set_pipeline(&gpu.leaves);
                    pass.set_bind_group(0, &leaf_group, &[]);
                    pass.dispatch_workgroups(wx, wy, nfb as u32);
                }
                let bytes = (nss * nfb * 4) as u64;
                enc.copy_buffer_to_buffer(&best, 0, &staging, 0, bytes);
                gpu.queue.submit([enc.finish()]);
                let slice = staging.slice(..bytes);
                let (tx, rx) = std::sync::mpsc::channel();
                slice.map_async(wgpu::MapMode::Read, move |r| {
                    let _ = tx.send(r);
                });
                dev.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| fail("waiting for the GPU", &e))?;
                let read = "reading the chosen poses back";
                rx.recv().map_err(|e| fail(read, &e))?.map_err(|e| fail(read, &e))?;
                {
                    let view = slice.get_mapped_range().map_err(|e| fail(read, &e))?;
                    let chosen: &[u32] = bytemuck::cast_slice(&view);
                    if let Some(&bad) = chosen.iter().find(|&&i| i as usize >= p) {
                        return Err(fail("the GPU chose a pose out of range", &format!("{bad} of {p}")));
                    }
                    let at = run.offset + s0..run.offset + s0 + nss;
                    let acc =
                        Acc { f0, n, nfb, m, criterion, cpu: &cpu, sets: &flat[s0 * m..(s0 + nss) * m] };
                    acc.add(
                        chosen,
                        &mut sums[at.clone()],
                        &mut sumsq[at.clone()],
                        &mut tile_s[at.clone()],
                        &mut tile_s2[at],
                    );
                }
                staging.unmap();
            }
        }
        work.report((bi + 1) as f32 / n_batches as f32);
    }
    Ok(())
}

/// The errors the CPU walk assigns to each pose of a batch's frames: the all-marker mean per
/// pose, or the distance tables for the subset-only criterion.
struct CpuErrors {
    pp: usize,
    big_m: usize,
    /// `e[frame * pp + pose]` (all markers).
    e: Vec<f32>,
    /// `d[(frame * M + marker) * pp + pose]` (subset only).
    d: Vec<f32>,
}

impl CpuErrors {
    fn new(table: &PoseTable, batch: &[[f32; 3]], criterion: Criterion) -> CpuErrors {
        let (pp, big_m) = (table.pp, table.m);
        let nfb = batch.len() / big_m;
        let mut e = Vec::new();
        let mut d = Vec::new();
        match criterion {
            Criterion::AllMarkers => {
                // as the walk: each distance row from zero, summed over markers in order, then
                // scaled by 1/M in f32
                let inv_big_m = 1.0 / big_m as f32;
                e = vec![0.0f32; nfb * pp];
                e.par_chunks_mut(pp).zip(batch.par_chunks(big_m)).for_each(|(ef, q)| {
                    let mut row = vec![0.0f32; pp];
                    for (j, &qj) in q.iter().enumerate() {
                        row.iter_mut().for_each(|x| *x = 0.0);
                        table.add_dist(j, qj, &mut row);
                        ef.iter_mut().zip(&row).for_each(|(a, b)| *a += b);
                    }
                    ef.iter_mut().for_each(|x| *x *= inv_big_m);
                });
            }
            Criterion::SubsetOnly => {
                d = vec![0.0f32; nfb * big_m * pp];
                d.par_chunks_mut(big_m * pp).zip(batch.par_chunks(big_m)).for_each(|(df, q)| {
                    for (j, &qj) in q.iter().enumerate() {
                        table.add_dist(j, qj, &mut df[j * pp..(j + 1) * pp]);
                    }
                });
            }
        }
        CpuErrors { pp, big_m, e, d }
    }
}

/// Adds a chunk's chosen poses on one batch into its slots, in the CPU walk's order: per
/// subset, frames in order into the tile's sum, each finished tile into the total.
struct Acc<'a> {
    /// The batch's first frame, the test's frames, the batch's.
    f0: usize,
    n: usize,
    nfb: usize,
    m: usize,
    criterion: Criterion,
    cpu: &'a CpuErrors,
    /// The chunk's subsets, `m` markers each.
    sets: &'a [u32],
}

impl Acc<'_> {
    fn add(
        &self,
        chosen: &[u32],
        sums: &mut [f64],
        sumsq: &mut [f64],
        tile_s: &mut [f64],
        tile_s2: &mut [f64],
    ) {
        const CHUNK: usize = 256;
        let inv_m = 1.0 / self.m as f64;
        sums.par_chunks_mut(CHUNK)
            .zip(sumsq.par_chunks_mut(CHUNK))
            .zip(tile_s.par_chunks_mut(CHUNK))
            .zip(tile_s2.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (((s, s2), t), t2))| {
                for k in 0..s.len() {
                    let ls = c * CHUNK + k;
                    let set = &self.sets[ls * self.m..(ls + 1) * self.m];
                    let row = &chosen[ls * self.nfb..(ls + 1) * self.nfb];
                    for (lf, &pose) in row.iter().enumerate() {
                        let err = self.error(lf, pose as usize, set, inv_m);
                        t[k] += err;
                        t2[k] += err * err;
                        let g = self.f0 + lf;
                        if (g + 1).is_multiple_of(TILE_FRAMES) || g + 1 == self.n {
                            s[k] += t[k];
                            s2[k] += t2[k];
                            t[k] = 0.0;
                            t2[k] = 0.0;
                        }
                    }
                }
            });
    }

    #[inline]
    fn error(&self, lf: usize, pose: usize, set: &[u32], inv_m: f64) -> f64 {
        let (pp, big_m) = (self.cpu.pp, self.cpu.big_m);
        match self.criterion {
            Criterion::AllMarkers => self.cpu.e[lf * pp + pose] as f64,
            Criterion::SubsetOnly => {
                // the walk's prefix sums: from zero, the subset's markers in order
                let mut v = 0.0f32;
                for &j in set {
                    v += self.cpu.d[(lf * big_m + j as usize) * pp + pose];
                }
                v as f64 * inv_m
            }
        }
    }
}
