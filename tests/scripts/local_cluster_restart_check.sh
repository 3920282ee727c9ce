#!/usr/bin/env bash
# A trainer that dies mid-stage: `toda up` (2 Gloo trainers, 2 augmenters)
# runs the tiny experiment with a checkpoint every step; once stage 1 has
# made progress the test SIGKILLs trainer 1. Then it checks that:
#   - `toda up` started the trainer again (--restarts) and the experiment
#     still SUCCEEDED with results;
#   - the coordinator ran a second attempt of stage 1 (generation g1) that
#     resumed from a checkpoint of the first (`resuming ... at step N`, N > 0)
#     instead of starting over;
#   - both ranks of that attempt stayed bit-identical after every step.
#   local_cluster_restart_check.sh TODA_EXE SOURCE_DIR
set -euo pipefail
toda="$1"; src="$2"
work="$(mktemp -d)"
up_pid=""
cleanup() {
  if [[ -n "$up_pid" ]] && kill -0 "$up_pid" 2>/dev/null; then kill -TERM "$up_pid"; wait "$up_pid" || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; echo "--- toda up stdout (tail)"; tail -30 "$work/up.out" || true;
         echo "--- stderr (tail)"; tail -40 "$work/up.err" || true; exit 1; }

"$toda" synth "$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml" --out "$work/data" --count 16 --threads 2 \
  >/dev/null 2>"$work/synth.err" || { tail "$work/synth.err"; exit 1; }
# Stage 1 long enough to be interrupted (4 epochs of 3 steps), a checkpoint
# after every step so the retry has one to resume from.
"$toda" up --dir "$work/cluster" --metrics-port -1 --check-parameters --restarts 1 \
  --submit "$src/tests/scripts/local_cluster_tiny.yaml" \
  --set "data.source.root=$work/data/source" --set "data.target_train.root=$work/data/target" \
  --set "data.target_val.root=$work/data/target" --set "output_dir=$work/cluster/runs/cluster_tiny" \
  --set stage1.epochs=4 --set checkpoint_every_steps=1 --timeout 500 >"$work/up.out" 2>"$work/up.err" &
up_pid=$!

# Wait for stage-1 progress past step 2, then kill trainer 1 outright.
victim=""
for _ in $(seq 1 600); do
  kill -0 "$up_pid" 2>/dev/null || fail "toda up ended before the kill"
  victim=$(sed -n 's/^trainer 1  pid \([0-9]*\).*/\1/p' "$work/up.out" | head -1)
  if [[ -n "$victim" ]] && grep -Eq "TARGETMIX step ([3-9]|[1-9][0-9])/" "$work/up.out"; then break; fi
  sleep 0.2
done
[[ -n "$victim" ]] || fail "no trainer 1 pid printed"
grep -Eq "TARGETMIX step ([3-9]|[1-9][0-9])/" "$work/up.out" || fail "stage 1 made no progress to interrupt"
kill -KILL "$victim"
echo "killed trainer 1 (pid $victim) during stage 1"

wait "$up_pid" || fail "toda up exited with $?"
up_pid=""
grep -q "trainer 1  restarted  pid" "$work/up.out" || fail "toda up did not restart trainer 1"
grep -q "EXPERIMENT_STATE_SUCCEEDED" "$work/up.out" || fail "the experiment did not succeed after the restart"
grep -Eq "^result  cluster_tiny  target_val  car  AP [0-9.e-]+" "$work/up.out" || fail "no results row"
exp="$work/cluster/artifacts/exp-000001"
[[ -d "$exp/targetmix/g1" ]] || fail "no second attempt (g1) of stage 1"
resumed=$(grep -ho "resuming [^ ]* at step [0-9]*" "$work/up.err" | head -1 || true)
[[ -n "$resumed" ]] || fail "the second attempt did not resume from a checkpoint"
step=${resumed##* }
[[ "$step" -gt 0 ]] || fail "resumed at step 0"
echo "second attempt: $resumed"
r0="$exp/targetmix/g1/parameter_hashes_rank0.jsonl"; r1="$exp/targetmix/g1/parameter_hashes_rank1.jsonl"
[[ -s "$r0" && -s "$r1" ]] || fail "g1: no parameter hashes"
diff <(sed 's/"rank": [0-9]*, //' "$r0") <(sed 's/"rank": [0-9]*, //' "$r1") >/dev/null || fail "g1: the ranks differ"
first=$(head -1 "$r0" | sed -E 's/.*"step": ([0-9]+).*/\1/')
# Hashes are written after each step (1-based): a resume at step N trains N + 1 first.
[[ "$first" -eq $((step + 1)) ]] || fail "g1 resumed at step $step but its first step was $first"
echo "g1: ranks bit-identical after each of $(wc -l <"$r0") step(s), from step $first"
[[ -s "$exp/advmix/g0/checkpoints/latest.pt" ]] || fail "no stage-2 checkpoint"
echo "PASS"
