#!/usr/bin/env bash
# Runs the CPU benchmarks of the data layer and the augmentations, one after
# another, each pinned to one core, and prints their tables; then the
# TargetMix / LDM comparison with the NumPy peer.
#   bench/run_cpu_benches.sh [BUILD_DIR]     (default: build)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${1:-$ROOT/build}"
cd "$ROOT"
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load $(cut -d' ' -f1-3 /proc/loadavg)"
for bench in synth_bench reader_bench waymo_bench geometry_bench ops_latency_bench ldm_fidelity_bench; do
  exe="$BUILD/bench/$bench"
  [[ -x "$exe" ]] || { echo "missing $exe"; exit 1; }
  echo; echo "=== $bench (taskset -c 0)"
  taskset -c 0 "$exe" 2>&1 | grep -v '\[info\]'
done
echo; echo "=== TargetMix and LDM against NumPy (bench/peers/run_numpy_peer.sh)"
"$ROOT/bench/peers/run_numpy_peer.sh" "$BUILD"
