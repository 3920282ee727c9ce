#!/usr/bin/env bash
# Data-parallel weak scaling of the trainer (issue 8), in one call.
#
#   bench/run_scaling_sweep.sh [--gpus "1 2 4 8"] [--backend nccl|gloo] [--toda BIN] [--bench BIN]
#       [--per-gpu-batch B] [--steps S] [--augmenters-per-trainer A] [--model YAML] [--bench-model YAML]
#       [--bench-bytes N] [--keep DIR]
#
# For each world size W of --gpus (with nccl, those above the visible GPU
# count are skipped, saying so):
#   (i)  the service run: `toda up --trainers W --augmenters A*W` on a small
#        stage-1 (TargetMix) experiment at a fixed per-GPU batch B (global
#        batch W*B, data scaled with W so every W runs about S steps). Each
#        rank's summary line (`trainer: rank R targetmix: N steps in T s; ...
#        data wait D s ...; exposed all-reduce X s ...`) gives samples/s =
#        N*W*B / max_r T, the efficiency samples/s(W) / (W * samples/s(1)),
#        and the step split (rank means): exposed all-reduce X/T, data wait
#        D/T, compute = 1 - both (the line carries no compute time), and
#        the steady step: the slowest rank's median step time after its
#        warm-up steps (`steady step S ms`);
#   (ii) bench/worker/allreduce_bench at W: plain all-reduce vs the bucketed
#        gradient all-reduce of the detector, exposed wait after a real
#        backward, and bit-identical parameters after the steps.
# Every rank runs with NVLink multicast off (NCCL_NVLS_ENABLE=0,
# TORCH_SYMM_MEM_DISABLE_MULTICAST=1, NVSHMEM_DISABLE_NVLS=1). Prints the
# markdown table for bench/RESULTS.md (card, date, command) on stdout;
# progress and failures go to stderr. Exit status 1 if any run failed or a
# parameter check said FAIL.
set -euo pipefail
src="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
gpus="1 2 4 8"; backend=nccl; toda="$src/build/bin/toda"; bench=""; batch=""; steps=""
aug_per=2; model=""; bench_model=""; bench_bytes=""; keep=""
command_line="bench/run_scaling_sweep.sh$(printf ' %q' "$@")"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --gpus) gpus="$2"; shift 2 ;;
    --backend) backend="$2"; shift 2 ;;
    --toda) toda="$2"; shift 2 ;;
    --bench) bench="$2"; shift 2 ;;
    --per-gpu-batch) batch="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --augmenters-per-trainer) aug_per="$2"; shift 2 ;;
    --model) model="$2"; shift 2 ;;
    --bench-model) bench_model="$2"; shift 2 ;;
    --bench-bytes) bench_bytes="$2"; shift 2 ;;
    --keep) keep="$2"; shift 2 ;;
    -h|--help) sed -n '2,25p' "$0"; exit 0 ;;
    *) echo "run_scaling_sweep: unknown option $1" >&2; exit 2 ;;
  esac
done
case "$backend" in nccl|gloo) ;; *) echo "run_scaling_sweep: --backend must be nccl or gloo" >&2; exit 2 ;; esac
[[ -x "$toda" ]] || { echo "run_scaling_sweep: no toda executable at $toda (use --toda)" >&2; exit 2; }
[[ -n "$bench" ]] || bench="$(dirname "$(dirname "$toda")")/bench/allreduce_bench"
[[ -x "$bench" ]] || { echo "run_scaling_sweep: no allreduce_bench at $bench (use --bench)" >&2; exit 2; }
for w in $gpus; do [[ "$w" =~ ^[1-9][0-9]*$ ]] || { echo "run_scaling_sweep: bad world size '$w'" >&2; exit 2; }; done
if [[ "$backend" == nccl ]]; then
  : "${batch:=4}" "${steps:=30}" "${model:=$src/configs/models/centerpoint_pillar_nuscenes.yaml}"
  : "${bench_model:=$src/configs/models/centerpoint_pillar_nuscenes.yaml}" "${bench_bytes:=1073741824}"
  bench_steps=10
  visible=$(nvidia-smi -L 2>/dev/null | grep -c '^GPU' || true)
  card="$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1) x $visible"
  device=cuda; gpus_per_trainer=1
else
  : "${batch:=1}" "${steps:=3}" "${model:=$src/configs/models/centerpoint_pillar_tiny.yaml}"
  : "${bench_model:=$src/configs/models/centerpoint_pillar_nuscenes.yaml}" "${bench_bytes:=16777216}"
  bench_steps=2
  visible=1024
  card="CPU: $(lscpu 2>/dev/null | sed -n 's/^Model name: *//p' | head -1), $(nproc) cores (Gloo on loopback)"
  device=cpu; gpus_per_trainer=0
fi
[[ "$batch" =~ ^[1-9][0-9]*$ && "$steps" =~ ^[1-9][0-9]*$ ]] || { echo "run_scaling_sweep: bad --per-gpu-batch/--steps" >&2; exit 2; }
export NCCL_NVLS_ENABLE=0 TORCH_SYMM_MEM_DISABLE_MULTICAST=1 NVSHMEM_DISABLE_NVLS=1

run=()
for w in $gpus; do
  if (( w > visible )); then echo "run_scaling_sweep: skipping W=$w: only $visible GPU(s) visible" >&2; else run+=("$w"); fi
done
(( ${#run[@]} > 0 )) || { echo "run_scaling_sweep: no world size fits" >&2; exit 1; }
max_w=0; for w in "${run[@]}"; do (( w > max_w )) && max_w=$w; done

work="${keep:-$(mktemp -d)}"; mkdir -p "$work"
[[ -n "$keep" ]] || trap 'rm -rf "$work"' EXIT
frames=$(( max_w * batch * steps + 4 ))
echo "run_scaling_sweep: synthesising $frames scans per domain in $work/data" >&2
"$toda" synth "$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml" --out "$work/data" --count "$frames" \
  --threads "$(nproc)" >/dev/null 2>"$work/synth.err" || { tail "$work/synth.err" >&2; exit 1; }

status=0
rows=()
base_sps=""
for w in "${run[@]}"; do
  n=$(( w * batch * steps ))
  cat >"$work/scaling_w$w.yaml" <<EOF
name: scaling_w$w
description: weak-scaling probe, stage 1 only, $w trainer(s) x batch $batch
stages: [targetmix]
service: {trainers: $w, augmenters: $(( aug_per * w )), gpus_per_trainer: $gpus_per_trainer}
model: $model
data:
  source: {format: waymo, root: $work/data/source, split: train, limit: $n}
  target_train: {format: nuscenes, root: $work/data/target, split: splits/train.txt, limit: $n}
  target_val: {format: nuscenes, root: $work/data/target, split: splits/val.txt, limit: 2}
labels: {fraction: 0.1, seed: 0}
stage1: {variant: mix, pipeline: $src/configs/augment/stage1_targetmix.yaml, p_mix: 0.5, epochs: 1, batch_size: $(( w * batch ))}
seed: 0
device: $device
bf16: true
loader_threads: 0
eval_batch_size: 4
min_box_points: 1
output_dir: $work/runs_w$w/scaling_w$w
EOF
  echo "run_scaling_sweep: W=$w: toda up (global batch $(( w * batch )))" >&2
  log="$work/up_w$w.err"
  if ! "$toda" up --trainers "$w" --augmenters $(( aug_per * w )) --dir "$work/cluster_w$w" --metrics-port -1 \
      --submit "$work/scaling_w$w.yaml" --timeout 1800 >"$work/up_w$w.out" 2>"$log" ||
     ! grep -q EXPERIMENT_STATE_SUCCEEDED "$work/up_w$w.out"; then
    echo "run_scaling_sweep: W=$w: toda up failed; tail of its log:" >&2; tail -20 "$log" >&2; status=1; continue
  fi
  # trainer: rank R targetmix: N steps in T s; ... data wait D s (...); exposed all-reduce X s (...)
  summary=$(grep -o 'trainer: rank [0-9]* targetmix: [0-9]* steps in [0-9.]* s;.*data wait [0-9.]* s.*exposed all-reduce [0-9.]* s' "$log" |
    sed -E 's/.*rank ([0-9]+) targetmix: ([0-9]+) steps in ([0-9.]+) s;.*data wait ([0-9.]+) s.*exposed all-reduce ([0-9.]+) s/\1 \2 \3 \4 \5/' || true)
  ranks=$(printf '%s\n' "$summary" | grep -c . || true)
  if (( ranks != w )); then
    echo "run_scaling_sweep: W=$w: found $ranks of $w trainer summary lines" >&2; status=1; continue
  fi
  read -r steps_done sps step_ms ar_pct wait_pct compute_pct < <(printf '%s\n' "$summary" | awk -v W="$w" -v B="$batch" '
    { steps = $2; if ($3 > wall) wall = $3; ar += $5 / $3; dw += $4 / $3; n++; ms += 1000 * $3 / $2 }
    END { ar /= n; dw /= n; printf "%d %.4f %.1f %.1f %.1f %.1f\n", steps, steps * W * B / wall, ms / n, 100 * ar, 100 * dw, 100 * (1 - ar - dw) }')
  # The slowest rank's median step after warm-up (the summary's "steady step").
  steady_ms=$(grep -o 'trainer: rank [0-9]* targetmix: .*steady step [0-9.]* ms' "$log" |
    sed -E 's/.*steady step ([0-9.]+) ms.*/\1/' | sort -g | tail -1)
  steady_ms=${steady_ms:-n/a}
  [[ -n "$base_sps" ]] || base_sps=$(awk -v s="$sps" -v W="$w" 'BEGIN { printf "%.6f", s / W }')
  eff=$(awk -v s="$sps" -v W="$w" -v b="$base_sps" 'BEGIN { printf "%.1f %%", 100 * s / (W * b) }')

  echo "run_scaling_sweep: W=$w: allreduce_bench" >&2
  bout="$work/bench_w$w.out"
  if ! "$bench" --world-size "$w" --backend "$backend" --bytes "$bench_bytes" --batch-size "$batch" --steps "$bench_steps" \
      --model "$bench_model" --benchmark "$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml" \
      >"$bout" 2>"$work/bench_w$w.err"; then
    echo "run_scaling_sweep: W=$w: allreduce_bench failed" >&2; tail -20 "$work/bench_w$w.err" >&2; cat "$bout" >&2; status=1
  fi
  cat "$bout" >&2
  json=$(sed -n 's/^JSON //p' "$bout" | tail -1)
  field() { printf '%s' "$json" | grep -o "\"$1\": [^,}]*" | sed 's/.*: //; s/"//g'; }
  if [[ -n "$json" ]]; then
    plain=$(printf '%.2f' "$(field plain_busbw_gbps)"); bucketed=$(printf '%.2f' "$(field bucketed_busbw_gbps)")
    b_exposed=$(awk -v e="$(field exposed_allreduce_ms)" -v s="$(field step_ms)" 'BEGIN { printf "%.1f of %.1f ms", e, s }')
    ident=$( [[ "$(field parameters_identical)" == true ]] && echo PASS || echo FAIL )
    [[ "$ident" == PASS ]] || status=1
  else
    plain=n/a; bucketed=n/a; b_exposed=n/a; ident=n/a; status=1
  fi
  rows+=("| $w | $(( w * batch )) | $steps_done | $(printf '%.3f' "$sps") | $eff | $step_ms | $steady_ms | $compute_pct % | $ar_pct % | $wait_pct % | $plain | $bucketed | $b_exposed | $ident |")
done

echo "Card: $card. Date: $(date -u '+%Y-%m-%d %H:%M UTC'). Backend: $backend, per-GPU batch $batch."
echo "Command: \`$command_line\`"
echo
echo "| W | global batch | steps | samples/s | efficiency | step ms | steady step ms | compute | exposed all-reduce | data wait | plain busbw GB/s ($(( bench_bytes >> 20 )) MiB) | bucketed busbw GB/s | bench exposed all-reduce | params identical |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
for r in "${rows[@]}"; do echo "$r"; done
exit "$status"
