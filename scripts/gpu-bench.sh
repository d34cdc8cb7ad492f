#!/usr/bin/env bash
# The search on a GPU against the CPU walk on the same machine, in one go: the big case (M = 20,
# m = 6, p = 1000, 1000 test frames) and m = 3, through `tests/benches/search_gpu.rs` (divan).
#
#   scripts/gpu-bench.sh            build (release, feature gpu, no GUI) and run here
#   scripts/gpu-bench.sh build      build only; the bench binary goes to .gpubench/search_gpu
#   scripts/gpu-bench.sh run        run .gpubench/search_gpu (a machine without cargo)
#
# On a machine without a Vulkan loader (`ldconfig -p | grep libvulkan` prints nothing), unpack the
# loader packages into .gl/ first (docs/benchmarks.md, "The search on the GPU"); this script
# unpacks .gl/*.deb when it finds them and points Vulkan at the NVIDIA driver where one is
# installed there. HANDOVER_BENCH_FRAMES (default 1000) sets the big case's test frames.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-all}"

build() {
    cargo bench --no-default-features --features gpu --bench search_gpu --no-run
    local exe
    exe=$(ls -t "${CARGO_TARGET_DIR:-target}"/release/deps/search_gpu-* | grep -v '\.d$' | head -1)
    mkdir -p .gpubench
    cp "$exe" .gpubench/search_gpu
    echo "built .gpubench/search_gpu (from $exe)"
}

run() {
    if [ -d .gl ] && ls .gl/*.deb >/dev/null 2>&1 && ! ldconfig -p | grep libvulkan >/dev/null; then
        for f in .gl/*.deb; do dpkg -x "$f" /; done
        ldconfig
    fi
    local icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$icd" ]; then
        export VK_DRIVER_FILES="$icd"
    fi
    export WGPU_BACKEND="${WGPU_BACKEND:-vulkan}"
    export HANDOVER_BENCH_FRAMES="${HANDOVER_BENCH_FRAMES:-1000}"
    echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
    command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
    # divan prints one row per bench: gpu_* on the adapter it names first, cpu_* the CPU walk
    .gpubench/search_gpu --bench
}

case "$mode" in
    build) build ;;
    run) run ;;
    all) build && run ;;
    *) echo "usage: $0 [build|run]" >&2; exit 2 ;;
esac
