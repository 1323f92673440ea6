#!/usr/bin/env bash
# The check to run whenever a machine with a GPU is available (issue 31). Builds with a GPU
# backend and Bevy's GPU renderer, then prints, in BENCHMARKS.md's format:
#   1. training samples/s and decision time of every network and preset, the `paper` preset
#      (160×120) among them, on the GPU backend and on the CPU (`bench learn GPU cpu`);
#   2. the renderers' frame rates, Bevy's GPU renderer beside the CPU one (`bench render`);
#   3. the default job flown with the GPU renderer and the networks on the GPU
#      (`trials --headless --renderer gpu --backend GPU`), its wall time and tables.
#
#   bench/gpu.sh [cuda|wgpu] [OUT]
#
# The build needs what README's "GPU backends" says (cuda: the LLVM bundle, downloaded on the
# first build). Everything printed is also kept in OUT (default bench-gpu-DATE), beside
# machine.txt (the GPU's name, the cores). Run from the repository root.
set -euo pipefail
if [[ ${1:-} == -h || ${1:-} == --help ]]; then
    sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'
    exit 0
fi
backend=${1:-cuda}
out=${2:-bench-gpu-$(date +%Y%m%d-%H%M)}
[[ $backend == cuda || $backend == wgpu ]] || { echo "backend must be cuda or wgpu, not $backend" >&2; exit 2; }
mkdir -p "$out"
bin=${CARGO_TARGET_DIR:-target}/release
{
    date -u
    nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || true
    vulkaninfo --summary 2>/dev/null | grep -E 'deviceName|driverName' || true
    echo "$(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GiB"
    git rev-parse --short HEAD
} | tee "$out/machine.txt"
time cargo build --release --locked --features "$backend,render" --bin bench --bin trials
echo "== training and decisions: $backend, then cpu"
"$bin/bench" learn "$backend" cpu | tee "$out/learn.txt"
echo "== renderers"
"$bin/bench" render | tee "$out/render.txt"
echo "== the default job, GPU renderer, networks on $backend"
start=$(date +%s%N)
"$bin/trials" --headless --renderer gpu --backend "$backend" --out "$out/trials" | tee "$out/trials.txt"
awk -v ns=$(($(date +%s%N) - start)) 'BEGIN { printf "wall: %.1f s\n", ns / 1e9 }' | tee -a "$out/trials.txt"
