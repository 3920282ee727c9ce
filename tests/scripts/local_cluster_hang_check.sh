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
work="$(mktemp -d)"
up_pid=""
victim=""
cleanup() {
  [[ -n "$victim" ]] && kill -CONT "$victim" 2>/dev/null || true
  if [[ -n "$up_pid" ]] && kill -0 "$up_pid" 2>/dev/null; then kill -TERM "$up_pid"; wait "$up_pid" || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; echo "--- toda up stdout (tail)"; tail -30 "$work/up.out" || true;
         echo "--- stderr (tail)"; tail -40 "$work/up.err" || true; exit 1; }

"$toda" synth "$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml" --out "$work/data" --count 16 --threads 2 \
  >/dev/null 2>"$work/synth.err" || { tail "$work/synth.err"; exit 1; }
"$toda" up --dir "$work/cluster" --metrics-port -1 --restarts 2 \
  --submit "$src/tests/scripts/local_cluster_tiny.yaml" \
  --set "data.source.root=$work/data/source" --set "data.target_train.root=$work/data/target" \
  --set "data.target_val.root=$work/data/target" --set "output_dir=$work/cluster/runs/cluster_tiny" \
  --set stage1.epochs=4 --set checkpoint_every_steps=1 --timeout 500 >"$work/up.out" 2>"$work/up.err" &
up_pid=$!

for _ in $(seq 1 600); do
  kill -0 "$up_pid" 2>/dev/null || fail "toda up ended before the SIGSTOP"
  victim=$(sed -n 's/^trainer 1  pid \([0-9]*\).*/\1/p' "$work/up.out" | head -1)
  if [[ -n "$victim" ]] && grep -Eq "TARGETMIX step ([3-9]|[1-9][0-9])/" "$work/up.out"; then break; fi
  sleep 0.2
done
[[ -n "$victim" ]] || fail "no trainer 1 pid printed"
grep -Eq "TARGETMIX step ([3-9]|[1-9][0-9])/" "$work/up.out" || fail "stage 1 made no progress to interrupt"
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
