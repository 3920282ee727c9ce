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
source "$(dirname "$0")/tiny_cluster_lib.sh"

tiny_cluster_data
# --check-parameters: every rank hashes its parameters after each step.
start_tiny_cluster --check-parameters --restarts 1 --timeout 500
# Once stage 1 is past step 2, kill trainer 1 outright.
wait_for_stage1_step 3
victim=$(trainer_pid 1)
[[ -n "$victim" ]] || fail "no trainer 1 pid printed"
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
