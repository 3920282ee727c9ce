#!/usr/bin/env bash
# Train-step throughput of toda's LibTorch CenterPoint-pillar against the
# same architecture in PyTorch eager (bench/peers/centerpoint_pillar_torch.py),
# on the same synthetic batch, in one run. On the GPU machine:
#
#   bench/run_train_step_bench.sh build [model.yaml] [batch_size] [steps]
#
# Prints both JSON lines and the samples/s ratio.
set -euo pipefail
build=${1:-build}
model=${2:-configs/models/centerpoint_pillar_nuscenes.yaml}
batch_size=${3:-4}
steps=${4:-30}
python=${TODA_PYTHON:-python3}
batch_file=$(mktemp /tmp/toda_batch.XXXXXX)
trap 'rm -f "$batch_file"' EXIT

run_pair() {  # $1: extra flags for both (e.g. --no-bf16 / nothing)
  local cxx_flags=$1 py_flags=$2
  ours=$("$build/bench/train_step_bench" --model "$model" --batch-size "$batch_size" --steps "$steps" \
         --warmup 5 --write-batch "$batch_file" $cxx_flags)
  peer=$("$python" bench/peers/centerpoint_pillar_torch.py --config "$model" --batch "$batch_file" \
         --steps "$steps" --warmup 5 $py_flags)
  echo "$ours"
  echo "$peer"
  "$python" - "$ours" "$peer" <<'PY'
import json, sys
ours, peer = json.loads(sys.argv[1]), json.loads(sys.argv[2])
print(f"ratio (toda / pytorch-eager samples/s, bf16={ours['bf16']}): {ours['samples_per_s'] / peer['samples_per_s']:.2f}x")
PY
}

echo "== bf16 autocast"
run_pair "" "--bf16"
echo "== float32"
run_pair "--no-bf16" ""
