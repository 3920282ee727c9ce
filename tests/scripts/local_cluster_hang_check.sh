#!/usr/bin/env bash
# A trainer that hangs mid-stage (SIGSTOP: alive, connected, silent): `toda
# up` (2 Gloo trainers, 2 augmenters) runs the tiny experiment with a
# checkpoint every step; once stage 1 has made progress the test SIGSTOPs
# trainer 1. Then it checks that:
#   - the coordinator declares trainer 1 lost and aborts the attempt, and
#     trainer 0, blocked in a Gloo all-reduce on its silent peer, leaves it
#     at once instead of at the 120 s collective timeout: it exits with 75
#     (its group is wedged) and `toda up` starts it again, within 45 s of
#     the SIGSTOP;
#   - after the hung trainer is killed (and started again by `toda up`),
#     the experiment SUCCEEDED, its second attempt of stage 1 resumed from
#     a checkpoint of the first.
#   local_cluster_hang_check.sh TODA_EXE SOURCE_DIR
set -euo pipefail
toda="$1"; src="$2"
source "$(dirname "$0")/tiny_cluster_lib.sh"
victim=""
on_exit='[[ -n "$victim" ]] && kill -CONT "$victim" 2>/dev/null'

tiny_cluster_data
start_tiny_cluster --restarts 2 --timeout 500
wait_for_stage1_step 3
victim=$(trainer_pid 1)
[[ -n "$victim" ]] || fail "no trainer 1 pid printed"
kill -STOP "$victim"
stopped_at=$SECONDS
echo "stopped trainer 1 (pid $victim) during stage 1"

# Trainer 0 must leave the blocked collective and be started again.
for _ in $(seq 1 225); do
  grep -q "^trainer 0  restarted  pid" "$work/up.out" && break
  kill -0 "$up_pid" 2>/dev/null || fail "toda up ended while trainer 1 was stopped"
  sleep 0.2
done
grep -q "^trainer 0  restarted  pid" "$work/up.out" || fail "trainer 0 was not free within 45 s of the SIGSTOP"
echo "trainer 0 left its wedged group and was started again $((SECONDS - stopped_at)) s after the SIGSTOP"
grep -q "exited on its own with status 75" "$work/up.err" || fail "trainer 0 did not exit with 75 (wedged group)"
grep -q "collective was interrupted" "$work/up.err" || fail "no 'collective was interrupted' line from trainer 0"

kill -KILL "$victim"
victim=""
wait "$up_pid" || fail "toda up exited with $?"
up_pid=""
grep -q "^trainer 1  restarted  pid" "$work/up.out" || fail "toda up did not restart trainer 1"
grep -q "EXPERIMENT_STATE_SUCCEEDED" "$work/up.out" || fail "the experiment did not succeed after the hang"
exp="$work/cluster/artifacts/exp-000001"
[[ -d "$exp/targetmix/g1" ]] || fail "no second attempt (g1) of stage 1"
resumed=$(grep -ho "resuming [^ ]* at step [0-9]*" "$work/up.err" | head -1 || true)
[[ -n "$resumed" && "${resumed##* }" -gt 0 ]] || fail "the second attempt did not resume from a checkpoint"
echo "second attempt: $resumed"
echo "PASS"
