#!/usr/bin/env bash
# `toda eval nuscenes` against the official nuScenes devkit: random
# ground-truth/prediction sets in the DetectionBox JSON (several seeds, with
# score ties), then ground truth straight from a small `toda synth` nuScenes
# dataroot; every metric must agree to 1e-6
# (tests/python/nuscenes_eval_devkit_check.py says what is compared).
#   nuscenes_eval_devkit_check.sh TODA_EXE SOURCE_DIR PYTHON
# Exits 77 (skipped) when PYTHON lacks the devkit.
set -euo pipefail
toda="$1"; src="$2"; python="$3"
if ! "$python" -c 'import nuscenes.eval.detection.algo' 2>/dev/null; then
  echo "skipped: $python has no nuscenes-devkit"; exit 77
fi
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT

"$toda" synth "$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml" --out "$work" \
  --domain target --split val --count 6 --threads 2
"$python" "$src/tests/python/nuscenes_eval_devkit_check.py" "$toda" --seeds 6 \
  --dataroot "$work/target" --version v1.0-trainval
