//! The compute floor (feature `gpu`, on with `gui`): the marker-set search's blocks scored on
//! the GPU through a wgpu compute pipeline (`shaders/search.wgsl`). The one place besides
//! `render/` that imports wgpu; `ops::search` picks it (`Device`), the method layer sees only a
//! [`BlockScorer`].
//!
//! # What runs where
//!
//! The search's walk is cut into blocks of at most `BLOCK_NODES` subsets (module docs of
//! [`crate::method::search`]); the GPU scores one block at a time, given as runs of consecutive
//! subsets in lexicographic order ([`SetRun`]). Per batch of frames it builds the distance
//! tables (every candidate marker to every pose) and, for every (subset, frame), the nearest
//! pose under the subset's ED, with the CPU walk's f32 arithmetic in the same order, ties to
//! the lower pose. It returns only the chosen pose's index; the CPU takes that pose's error
//! exactly as its walk does (the all-marker mean or the subset's sum, f32) and sums it per
//! subset in f64 over tiles of [`TILE_FRAMES`](crate::method::search::TILE_FRAMES) frames in
//! frame order. So the block's sums are the CPU's bit for bit wherever the adapter's f32
//! distances are the CPU's (lavapipe's are; a GPU whose `sqrt` or fused multiply-add rounds
//! differently can pick another pose on a near tie), and the search's one top-K and tie rule
//! rank them.
//!
//! # Memory
//!
//! Every buffer is bounded by `BATCH_BYTES` (64 MiB) or the adapter's limit: the frames of a
//! batch are as many as their distance tables and the block's chosen poses fit, so memory
//! grows neither with C(M, m) nor with the test take.

mod search;

use std::sync::OnceLock;

use crate::method::nearest::PoseTable;
use crate::method::search::{BlockScorer, Criterion, SearchError, SetRun};
use crate::work::Work;

/// The search kernels: distance tables and the subset leaves.
pub const SEARCH_WGSL: &str = include_str!("../../shaders/search.wgsl");
/// Every compute shader with its file name (validated by a test with naga).
pub const SHADERS: &[(&str, &str)] = &[("search.wgsl", SEARCH_WGSL)];

/// Keeps the Vulkan stack quiet where no Wayland session runs (`XDG_RUNTIME_DIR` unset or not
/// a folder: ssh sessions, containers, CI runners). Mesa's implicit device-select layer asks the
/// Wayland compositor which GPU drives the screen whenever an instance enables the Wayland
/// surface extension (wgpu always does), and libwayland prints "error: XDG_RUNTIME_DIR is
/// invalid or not set in the environment." on every adapter enumeration; a successful command
/// would print those lines. Without a session there is no compositor to ask, so the layer is
/// turned off through its documented switch (`NODEVICE_SELECT=1`); wgpu still sees every
/// adapter and picks one by its own preference. A user's own `NODEVICE_SELECT` is kept.
///
/// # Safety
///
/// Sets an environment variable: call it first thing in `main`, before any thread starts.
pub unsafe fn quiet_vulkan_without_session() {
    let has_session = std::env::var_os("XDG_RUNTIME_DIR")
        .is_some_and(|d| !d.is_empty() && std::path::Path::new(&d).is_dir());
    if !has_session && std::env::var_os("NODEVICE_SELECT").is_none() {
        // SAFETY: the caller's promise: no other thread runs yet
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
}

/// Errors of opening the GPU.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter found (without a GPU, the software Vulkan driver lavapipe from mesa-vulkan-drivers provides one)"
    )]
    NoAdapter,
    #[error("the GPU adapter {adapter} cannot run compute shaders")]
    NoCompute { adapter: String },
    #[error("opening the GPU adapter {adapter}: {cause}")]
    Device { adapter: String, cause: String },
}

/// An opened adapter with the search pipelines.
pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    distances: wgpu::ComputePipeline,
    leaves: wgpu::ComputePipeline,
    /// Most bytes one buffer of a batch holds ([`search::BATCH_BYTES`]; smaller in tests).
    batch_bytes: u64,
}

impl std::fmt::Debug for Gpu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gpu").field("adapter", &self.label()).finish()
    }
}

impl Gpu {
    /// Opens the best adapter wgpu finds (high-performance first; `WGPU_BACKEND` and
    /// `VK_ICD_FILENAMES` choose among them as for the app).
    pub fn open() -> Result<Gpu, GpuError> {
        Gpu::open_with_batch_bytes(search::BATCH_BYTES)
    }

    /// [`Gpu::open`] with batches of at most `batch_bytes` per buffer (distance tables, chosen
    /// poses) instead of 64 MiB: the same sums in more dispatches (tests cut the tiles with it).
    pub fn open_with_batch_bytes(batch_bytes: u64) -> Result<Gpu, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        }))
        .map_err(|_| GpuError::NoAdapter)?;
        let info = adapter.get_info();
        let label = adapter_label(&info);
        if !adapter.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS) {
            return Err(GpuError::NoCompute { adapter: label });
        }
        // the adapter's own limits: big storage buffers keep the batches few
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("handover search"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device { adapter: label.clone(), cause: e.to_string() })?;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("search.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SEARCH_WGSL.into()),
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let (distances, leaves) = (pipeline("distances"), pipeline("leaves"));
        Ok(Gpu { device, queue, info, distances, leaves, batch_bytes: batch_bytes.max(16) })
    }

    /// The adapter this process opens once and shares (the app and `table` search many times).
    pub fn shared() -> Result<&'static Gpu, GpuError> {
        static GPU: OnceLock<Result<Gpu, GpuError>> = OnceLock::new();
        GPU.get_or_init(Gpu::open).as_ref().map_err(Clone::clone)
    }

    /// The adapter's name, backend and kind, for notes and reports.
    pub fn label(&self) -> String {
        adapter_label(&self.info)
    }

    /// A software rasteriser (lavapipe, WARP): slower than the CPU walk it would replace.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }
}

impl BlockScorer for Gpu {
    fn score_block(
        &self,
        table: &PoseTable,
        frames: &[[f32; 3]],
        runs: &[SetRun],
        criterion: Criterion,
        sums: &mut [f64],
        sumsq: &mut [f64],
        work: Work<'_>,
    ) -> Result<(), SearchError> {
        search::score_block(self, table, frames, runs, criterion, sums, sumsq, work)
    }

    fn label(&self) -> String {
        format!("GPU: {}", Gpu::label(self))
    }
}

fn adapter_label(info: &wgpu::AdapterInfo) -> String {
    let kind = match info.device_type {
        wgpu::DeviceType::Cpu => ", software",
        wgpu::DeviceType::DiscreteGpu => ", discrete",
        wgpu::DeviceType::IntegratedGpu => ", integrated",
        _ => "",
    };
    format!("{} ({:?}{kind})", info.name, info.backend)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::kmeans::SplitMix64;
    use crate::method::search::{Prune, n_subsets, rank_blocks};

    /// A GPU with batches of `batch_bytes`, or `None` (the test skips; it fails under `CI=true`)
    /// where wgpu finds no adapter. The software Vulkan adapter where the caller chose none.
    fn open(batch_bytes: u64) -> Option<&'static Gpu> {
        let icd = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json";
        static PIN: std::sync::Once = std::sync::Once::new();
        PIN.call_once(|| {
            if std::env::var_os("WGPU_BACKEND").is_none() && std::path::Path::new(icd).exists() {
                // SAFETY: before any wgpu instance of this test binary reads them (the app's
                // renderer is not created in unit tests)
                unsafe {
                    std::env::set_var("WGPU_BACKEND", "vulkan");
                    std::env::set_var("VK_ICD_FILENAMES", icd);
                }
            }
        });
        match Gpu::open_with_batch_bytes(batch_bytes) {
            // a test's few adapters live for the process, as the shared one does
            Ok(g) => Some(Box::leak(Box::new(g))),
            Err(e) => {
                if std::env::var("CI").is_ok_and(|v| v == "true") {
                    panic!("CI=true and the GPU search cannot be tested: {e}");
                }
                eprintln!("skipping the GPU test (install mesa-vulkan-drivers for lavapipe): {e}");
                None
            }
        }
    }

    /// Random poses and frames near them, frame-major `n × big_m`.
    fn random_data(big_m: usize, p: usize, n: usize, seed: u64) -> (PoseTable, Vec<[f32; 3]>) {
        let mut r = SplitMix64(seed);
        let mut u = move || (r.next_u64() % 10_000) as f32 / 100.0;
        let poses: Vec<[f32; 3]> = (0..p * big_m).map(|_| [u(), u(), u()]).collect();
        let frames: Vec<[f32; 3]> = (0..n)
            .flat_map(|f| poses[(f % p) * big_m..(f % p + 1) * big_m].to_vec())
            .map(|x| [x[0] + u() * 0.3, x[1] + u() * 0.3, x[2] - u() * 0.3])
            .collect();
        (PoseTable::from_poses(&poses, big_m), frames)
    }

    /// Every subset of every size in `ms` ranked by the CPU walk and by `g`, in blocks of
    /// `block` subsets: equal bit for bit on a software adapter (lavapipe's f32 is the CPU's),
    /// else the same order within 1e-4 mm.
    fn assert_blocks_alike(
        case: &str,
        g: &Gpu,
        t: &PoseTable,
        frames: &[[f32; 3]],
        ms: &[usize],
        block: usize,
    ) {
        let all = ms.iter().map(|&m| n_subsets(t.m, m) as usize).max().unwrap();
        for c in [Criterion::AllMarkers, Criterion::SubsetOnly] {
            let cpu =
                rank_blocks(t, frames, ms, c, all, block, Prune::Measured, None, Work::none()).unwrap().0;
            let gpu =
                rank_blocks(t, frames, ms, c, all, block, Prune::Measured, Some(g), Work::none()).unwrap().0;
            for ((m, c_), g_) in ms.iter().zip(&cpu).zip(&gpu) {
                assert_eq!(c_.len(), n_subsets(t.m, *m) as usize, "{case} m {m}");
                if g.is_software() {
                    assert_eq!(c_, g_, "{case} {c:?} m {m}: not bit-identical on {}", g.label());
                } else {
                    let sets =
                        |r: &[crate::method::search::Ranked]| r.iter().map(|x| x.index).collect::<Vec<_>>();
                    assert_eq!(sets(c_), sets(g_), "{case} {c:?} m {m}");
                    assert!(c_.iter().zip(g_).all(|(a, b)| (a.mean_mm - b.mean_mm).abs() <= 1e-4), "{case}");
                }
            }
        }
    }

    #[test]
    fn gpu_blocks_rank_as_the_cpu_in_many_blocks_and_small_batches() {
        // 9 candidates, p = 13 (padded to 16), 101 frames: blocks of 40, 7 and 1 subsets (many
        // blocks and passes, runs of several sizes in one block); a 2000-byte batch holds 3
        // frames' distance tables, so the batches cut the 32-frame tiles of the sums
        let Some(whole) = open(64 << 20) else { return };
        let Some(small) = open(2000) else { return };
        let (t, frames) = random_data(9, 13, 101, 5);
        for block in [crate::method::search::BLOCK_NODES, 40, 7, 1] {
            for ms in [&[1usize][..], &[2], &[5], &[9], &[2, 3, 6]] {
                let case = format!("block {block}, sizes {ms:?}");
                assert_blocks_alike(&format!("{case}, whole"), whole, &t, &frames, ms, block);
                assert_blocks_alike(&format!("{case}, small batches"), small, &t, &frames, ms, block);
            }
        }
    }

    #[test]
    fn gpu_blocks_break_exact_ties_as_the_cpu() {
        // poses on a coarse grid in pairs that agree exactly on the first half of the markers:
        // a subset inside that half finds both at the same ED and only the lower pose is the
        // CPU's choice (their all-marker errors differ); frames are copies of poses, so EDs of
        // zero tie too, and subsets that choose alike tie in the ranking
        let Some(g) = open(64 << 20) else { return };
        let (big_m, p, n) = (8usize, 45usize, 70usize);
        let mut r = SplitMix64(11);
        let mut coord = || (r.next_u64() % 5) as f32 * 10.0;
        let mut poses: Vec<[f32; 3]> = Vec::with_capacity(p * big_m);
        for i in 0..p {
            for j in 0..big_m {
                let twin = i % 2 == 1 && j < big_m / 2;
                poses.push(if twin { poses[(i - 1) * big_m + j] } else { [coord(), coord(), coord()] });
            }
        }
        let frames: Vec<[f32; 3]> = (0..n)
            .flat_map(|f| {
                let src = (f * 7) % p;
                poses[src * big_m..(src + 1) * big_m].iter().map(move |q| [q[0], q[1] + (f % 3) as f32, q[2]])
            })
            .collect();
        let t = PoseTable::from_poses(&poses, big_m);
        assert_blocks_alike("ties", g, &t, &frames, &[1, 2, 3, 4], 30);
    }

    #[test]
    fn a_cancelled_gpu_block_stops() {
        let Some(g) = open(64 << 20) else { return };
        let (t, frames) = random_data(6, 40, 10, 1);
        let cancel = std::sync::atomic::AtomicBool::new(true);
        let w = Work::new(&cancel, &|_| {});
        let e = rank_blocks(&t, &frames, &[2], Criterion::AllMarkers, 5, 4, Prune::Measured, Some(g), w)
            .unwrap_err();
        assert_eq!(e, SearchError::Cancelled(crate::work::Cancelled));
    }

    #[test]
    fn the_compute_shaders_parse_and_validate() {
        for (name, src) in SHADERS {
            let module = naga::front::wgsl::parse_str(src)
                .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name}: {e:?}"));
            let entries: Vec<&str> = module.entry_points.iter().map(|e| e.name.as_str()).collect();
            assert_eq!(entries, ["distances", "leaves"], "{name}");
        }
    }
}
