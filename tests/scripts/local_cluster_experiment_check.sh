#!/usr/bin/env bash
# The service end to end on loopback: `toda up` with 1 coordinator, 2
# trainers (Gloo) and 2 augmenters takes a tiny TODA experiment
# (tests/scripts/local_cluster_tiny.yaml) through every stage to SUCCEEDED.
# Then it checks:
#   - the results rows (one per class, AP and NDS in [0, 1]) and the
#     artifacts (checkpoints, the pseudo-label artifact, metrics.json);
#   - that both trainers' parameters were bit-identical after every step of
#     both training stages (per-step hashes, --check-parameters);
#   - with `toda-coordinator` (no LibTorch) on the cluster's database: that
#     `toda logs` has every worker's lines of every stage, filtered by stage
#     and rank, and that `toda artifacts` lists the checkpoints and
#     downloads a file byte for byte;
#   - that the final model matches a single-process `toda run` of the same
#     config (same global batch, seeds and samples) within tolerance, and
#     that a one-trainer cluster reproduces `toda run` bit for bit (the
#     streamed samples, their order and the stage logic are the same; only
#     data parallelism changes the numbers: the summation order of the
#     all-reduced gradients, loss normalisers and BatchNorm moments).
#   local_cluster_experiment_check.sh TODA_EXE SOURCE_DIR PYTHON
# PYTHON must have torch (to read the checkpoints); without it the model
# comparison is skipped (the rest still runs).
set -euo pipefail
toda="$1"; src="$2"; python="${3:-python3}"
work="$(mktemp -d)"
up_pid=""; coordinator_pid=""
cleanup() {
  if [[ -n "$up_pid" ]] && kill -0 "$up_pid" 2>/dev/null; then kill -TERM "$up_pid"; wait "$up_pid" || true; fi
  if [[ -n "$coordinator_pid" ]]; then kill -TERM "$coordinator_pid" 2>/dev/null; wait "$coordinator_pid" || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; echo "--- toda up stdout"; cat "$work/up.out" || true; echo "--- stderr (tail)"; tail -40 "$work/up.err" || true; exit 1; }

config="$src/tests/scripts/local_cluster_tiny.yaml"
"$toda" synth "$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml" --out "$work/data" --count 16 --threads 2 \
  >/dev/null 2>"$work/synth.err" || { tail "$work/synth.err"; exit 1; }
sets=(--set "data.source.root=$work/data/source" --set "data.target_train.root=$work/data/target"
      --set "data.target_val.root=$work/data/target")

# 1. The cluster runs the experiment (metrics ports off: tests may run side by side).
"$toda" up --dir "$work/cluster" --metrics-port -1 --check-parameters --submit "$config" "${sets[@]}" \
  --set "output_dir=$work/cluster/runs/cluster_tiny" --timeout 400 >"$work/up.out" 2>"$work/up.err" &
up_pid=$!
wait "$up_pid" || fail "toda up exited with $?"
up_pid=""
grep -q "EXPERIMENT_STATE_SUCCEEDED" "$work/up.out" || fail "the experiment did not succeed"
for state in TARGETMIX PSEUDO_LABEL ADVMIX EVALUATE; do
  grep -q "EXPERIMENT_STATE_$state" "$work/up.out" || fail "stage $state never showed"
done
grep -Eq "^result  cluster_tiny  target_val  car  AP [0-9.e-]+  NDS [0-9.e-]+" "$work/up.out" || fail "no results row"
exp="$work/cluster/artifacts/exp-000001"
for f in targetmix/g0/checkpoints/latest.pt pseudo_label/g0/pseudo_labels.todapl advmix/g0/checkpoints/latest.pt \
         evaluate/g0/metrics.json; do
  [[ -s "$exp/$f" ]] || fail "artifact $f missing"
done

# 1b. The workers' logs and the artifacts, through a LibTorch-free coordinator on the cluster's state.
coordinator_bin="$(dirname "$toda")/toda-coordinator"
if ldd "$coordinator_bin" | grep -q libtorch; then fail "toda-coordinator links LibTorch"; fi
"$coordinator_bin" --listen 127.0.0.1:0 --db "$work/cluster/coordinator.db" --artifacts "$work/cluster/artifacts" \
  --metrics-port -1 >"$work/coordinator.out" 2>"$work/coordinator.err" &
coordinator_pid=$!
for _ in $(seq 100); do grep -q "listening on" "$work/coordinator.out" && break; sleep 0.1; done
address=$(sed -n 's/^toda coordinator listening on \([^, ]*\).*/\1/p' "$work/coordinator.out")
[[ -n "$address" ]] || { cat "$work/coordinator.err"; fail "toda-coordinator did not start"; }
ctl=(--coordinator "$address")
"$toda" logs exp-000001 "${ctl[@]}" >"$work/logs.txt" || fail "toda logs failed"
for who in "targetmix g0 trainer r0" "targetmix g0 trainer r1" "targetmix g0 augmenter r0" "advmix g0 trainer r1" \
           "pseudo_label g0 trainer r0" "evaluate g0 trainer r0"; do
  grep -q "  $who  " "$work/logs.txt" || fail "toda logs has no line of $who"
done
"$toda" logs exp-000001 --stage advmix --rank 1 "${ctl[@]}" >"$work/logs_advmix.txt" || fail "toda logs --stage failed"
[[ -s "$work/logs_advmix.txt" ]] || fail "toda logs --stage advmix --rank 1 is empty"
if grep -v "  advmix g0 [a-z]* r1  " "$work/logs_advmix.txt" | grep -q .; then fail "toda logs --stage advmix --rank 1 has other lines"; fi
echo "toda logs: $(wc -l <"$work/logs.txt") lines from every worker of every stage"
"$toda" artifacts exp-000001 "${ctl[@]}" >"$work/artifacts.txt" || fail "toda artifacts failed"
grep -Eq "^targetmix/g0/checkpoints/step_[0-9]+[.]pt +checkpoint +targetmix g0" "$work/artifacts.txt" ||
  { cat "$work/artifacts.txt"; fail "toda artifacts does not list the stage-1 checkpoint"; }
"$toda" artifacts exp-000001 --download "$work/download" --path advmix/g0/checkpoints/latest.pt "${ctl[@]}" \
  >/dev/null || fail "toda artifacts --download failed"
cmp "$work/download/advmix/g0/checkpoints/latest.pt" "$exp/advmix/g0/checkpoints/latest.pt" ||
  fail "the downloaded checkpoint differs"
kill -TERM "$coordinator_pid"; wait "$coordinator_pid" || fail "toda-coordinator exited non-zero after SIGTERM"
coordinator_pid=""

# 2. Bit-identical parameters after every step, on both ranks, in both training stages.
for stage in targetmix advmix; do
  r0="$exp/$stage/g0/parameter_hashes_rank0.jsonl"; r1="$exp/$stage/g0/parameter_hashes_rank1.jsonl"
  [[ -s "$r0" && -s "$r1" ]] || fail "$stage: no parameter hashes"
  steps=$(wc -l <"$r0")
  [[ "$steps" -ge 1 ]] || fail "$stage: no steps"
  diff <(sed 's/"rank": [0-9]*, //' "$r0") <(sed 's/"rank": [0-9]*, //' "$r1") >/dev/null ||
    fail "$stage: the ranks' parameters differ"
  echo "$stage: parameters bit-identical on both ranks after each of $steps step(s)"
done

# 3. The single-process run of the same experiment.
"$toda" run "$config" "${sets[@]}" --out "$work/single/runs/cluster_tiny" >"$work/run.out" 2>"$work/run.err" ||
  { tail -30 "$work/run.err"; fail "toda run failed"; }
single="$work/single/runs/cluster_tiny/advmix/checkpoints/latest.pt"
[[ -s "$single" ]] || fail "toda run wrote no stage-2 checkpoint"
if ! "$python" -c 'import torch' 2>/dev/null; then
  echo "model comparison skipped: $python has no torch"
  exit 0
fi
# 4. One trainer and one augmenter: bit-identical to the single process.
"$toda" up --trainers 1 --augmenters 1 --dir "$work/one" --metrics-port -1 --submit "$config" "${sets[@]}" \
  --set service.trainers=1 --set service.augmenters=1 --set "output_dir=$work/one/runs/cluster_tiny" --timeout 400 \
  >"$work/up.out" 2>"$work/up.err" || fail "the one-trainer cluster failed"
grep -q "EXPERIMENT_STATE_SUCCEEDED" "$work/up.out" || fail "the one-trainer experiment did not succeed"
one="$work/one/artifacts/exp-000001"
"$python" - "$exp/targetmix/g0/checkpoints/latest.pt" "$work/single/runs/cluster_tiny/targetmix/checkpoints/latest.pt" \
  "$exp/advmix/g0/checkpoints/latest.pt" "$single" \
  "$one/targetmix/g0/checkpoints/latest.pt" "$one/advmix/g0/checkpoints/latest.pt" <<'EOF'
# Relative L2 distance between the service's and the single-process model,
# per stage. The two ranks sum their loss normalisers and synchronise their
# BatchNorm statistics, so stage 1 agrees with one process up to float
# summation order, amplified by Adam's first steps, which move every
# parameter by about the learning rate whatever the gradient's size
# (measured 3.0e-3; 2.3e-2 with per-rank BatchNorm). Stage 2 starts from
# the cluster's own teacher and its pseudo-labels (thresholded, so a small
# difference in the teacher flips boxes), hence the looser bound (measured
# 3.7e-2). One rank agrees exactly.
import sys, torch
def weights(path):
    state = torch.load(path, map_location="cpu", weights_only=False)
    model = state["model"] if isinstance(state, dict) and "model" in state else state
    return {k: v.double() for k, v in model.items() if torch.is_tensor(v) and v.is_floating_point()}
def relative(a, b):
    wa, wb = weights(a), weights(b)
    if wa.keys() != wb.keys():
        print("parameter names differ"); sys.exit(1)
    num = sum(((wa[k] - wb[k]) ** 2).sum() for k in wa) ** 0.5
    den = sum((wb[k] ** 2).sum() for k in wb) ** 0.5
    return float(num / den)
ok = True
single = {"targetmix": sys.argv[2], "advmix": sys.argv[4]}
for name, two, one in (("targetmix", sys.argv[1], sys.argv[5]), ("advmix", sys.argv[3], sys.argv[6])):
    rel2, rel1 = relative(two, single[name]), relative(one, single[name])
    print(f"{name}: vs single process, relative L2 difference: 2 trainers {rel2:.2e}, 1 trainer {rel1:.2e}")
    ok = ok and rel2 < (1e-2 if name == "targetmix" else 1e-1) and rel1 == 0.0
sys.exit(0 if ok else 1)
EOF
