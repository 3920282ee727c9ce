#!/usr/bin/env bash
# A user cancels an experiment whose augmenters hang: `toda up` (2 Gloo
# trainers, 2 augmenters) runs the tiny experiment with a long stage 1; once
# stage 1 has written a checkpoint, both augmenters are frozen (SIGSTOP, as
# on a hung host), so the trainers soon wait for samples that never come,
# and `toda cancel` ends the experiment. Then it checks that:
#   - both trainers stop their assignment within STOP_LIMIT seconds of the
#     cancel, although each waits on an open sample stream that sends
#     nothing. A trainer that only looks for an abort between steps would
#     wait there for good;
#   - the experiment is CANCELLED and its stage-1 checkpoint is kept;
#   - `toda resume` runs it again (g1) from that checkpoint, and status
#     keeps the cancelled attempt (then it is cancelled again);
#   - once the augmenters run again (SIGCONT; by then the coordinator may
#     have marked them LOST and they register again), the same cluster
#     takes a second experiment to SUCCEEDED, so the cancel left no worker
#     stuck or leased.
#   local_cluster_cancel_check.sh TODA_EXE SOURCE_DIR
set -euo pipefail
toda="$1"; src="$2"
STOP_LIMIT="${STOP_LIMIT:-6}"
work="$(mktemp -d)"
up_pid=""
frozen=()
cleanup() {
  if ((${#frozen[@]})); then kill -CONT "${frozen[@]}" 2>/dev/null || true; fi
  if [[ -n "$up_pid" ]] && kill -0 "$up_pid" 2>/dev/null; then kill -TERM "$up_pid"; wait "$up_pid" || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; echo "--- toda up stdout"; cat "$work/up.out" || true;
         echo "--- stderr (tail)"; tail -40 "$work/up.err" || true; exit 1; }

"$toda" synth "$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml" --out "$work/data" --count 16 --threads 2 \
  >/dev/null 2>"$work/synth.err" || { tail "$work/synth.err"; exit 1; }
config="$src/tests/scripts/local_cluster_tiny.yaml"
sets=(--set "data.source.root=$work/data/source" --set "data.target_train.root=$work/data/target"
      --set "data.target_val.root=$work/data/target")

# The cluster, without --submit: experiments come through the CLI.
"$toda" up --dir "$work/cluster" --metrics-port -1 --config-root "$src/tests/scripts" \
  >"$work/up.out" 2>"$work/up.err" &
up_pid=$!
address=""
for _ in $(seq 1 300); do
  kill -0 "$up_pid" 2>/dev/null || fail "toda up ended at start"
  address=$(sed -n 's/^coordinator  \([^ ]*\).*/\1/p' "$work/up.out" | head -1)
  [[ -n "$address" ]] && break
  sleep 0.1
done
[[ -n "$address" ]] || fail "no coordinator address printed"
export TODA_COORDINATOR="$address"
# `toda up` serves mTLS with certificates of its own; the CLI is its admin.
certs="$work/cluster/certs"
export TODA_TLS_CA="$certs/ca.pem" TODA_TLS_CERT="$certs/admin.pem" TODA_TLS_KEY="$certs/admin-key.pem"

# 1. A stage 1 far longer than the test (200 epochs), a checkpoint every step.
first=$("$toda" submit "$config" "${sets[@]}" --set stage1.epochs=200 --set checkpoint_every_steps=1 \
  --set "output_dir=$work/cluster/runs/long" | awk '{print $1}')
[[ "$first" == exp-* ]] || fail "submit printed no experiment id ('$first')"
checkpoint="$work/cluster/artifacts/$first/targetmix/g0/checkpoints/latest.pt"
for _ in $(seq 1 1200); do
  [[ -s "$checkpoint" ]] && break
  kill -0 "$up_pid" 2>/dev/null || fail "toda up ended during stage 1"
  sleep 0.2
done
[[ -s "$checkpoint" ]] || fail "stage 1 wrote no checkpoint in 240 s"

# 2. The augmenters hang; the trainers drain what they hold and wait. Then
# the cancel, and both trainers stopping.
mapfile -t frozen < <(sed -n 's/^augmenter [0-9]*  pid \([0-9]*\).*/\1/p' "$work/up.out")
((${#frozen[@]} == 2)) || fail "expected 2 augmenter pids, found ${#frozen[@]}"
kill -STOP "${frozen[@]}"
frozen_at=$SECONDS
# Stage 1 checkpoints every step: once latest.pt stops changing, the
# trainers have used up the steps in flight (a block of 8) and wait on
# their streams. (About 10 s after the freeze the coordinator may also
# find the augmenters LOST and abort the attempt: either abort must reach
# a trainer that waits for samples.)
last="" still=0
while (( SECONDS - frozen_at < 40 && still < 8 )); do
  now=$(stat -c %.9Y "$checkpoint" 2>/dev/null || echo gone)
  if [[ "$now" == "$last" ]]; then still=$((still + 1)); else still=0; last="$now"; fi
  sleep 0.25
done
(( still >= 8 )) || fail "stage 1 still advanced 40 s after the augmenters froze"
"$toda" cancel "$first" >"$work/cancel.out" || fail "toda cancel failed: $(cat "$work/cancel.out")"
cancelled_at=$SECONDS
stopped=0
while (( SECONDS - cancelled_at <= STOP_LIMIT )); do
  stopped=$(grep -cE "trainer: [^ ]*$first[^ ]* stopped: " "$work/up.err" || true)
  (( stopped >= 2 )) && break
  sleep 0.2
done
(( stopped >= 2 )) || fail "$stopped of 2 trainers stopped within $STOP_LIMIT s of the cancel"
echo "both trainers stopped $((SECONDS - cancelled_at)) s after the cancel, the augmenters frozen"
kill -CONT "${frozen[@]}"
frozen=()
"$toda" status "$first" >"$work/status.out" || true
grep -q "CANCELLED" "$work/status.out" || fail "experiment $first is not CANCELLED: $(cat "$work/status.out")"
[[ -s "$checkpoint" ]] || fail "the cancel lost the stage-1 checkpoint"

# 2b. `toda resume`: the cancelled experiment goes back to stage 1 (g1) and
# resumes from the checkpoint the cancelled attempt left; then it is
# cancelled again, so that the cluster is free for the next one.
"$toda" resume "$first" --reason "resume check" >"$work/resume.out" || fail "toda resume failed: $(cat "$work/resume.out")"
resumed_from=""
for _ in $(seq 1 600); do
  resumed_from=$("$toda" status "$first" --json 2>/dev/null | python3 -c '
import json, sys
e = json.load(sys.stdin)
for a in e.get("attempts", []):
    if a.get("generation", 0) == 1 and a.get("status") == "ATTEMPT_STATUS_RUNNING" and int(a.get("start_step", "0")) > 0:
        print(a["start_step"])
' 2>/dev/null || true)
  [[ -n "$resumed_from" ]] && break
  sleep 0.2
done
[[ -n "$resumed_from" ]] || fail "the resumed $first did not run g1 from a checkpoint: $("$toda" status "$first")"
"$toda" status "$first" | grep -q "targetmix g0 cancelled" || fail "status lost the cancelled attempt"
"$toda" cancel "$first" >"$work/cancel2.out" || fail "the second cancel failed: $(cat "$work/cancel2.out")"
cancelled_at=$SECONDS
while (( SECONDS - cancelled_at <= 30 )); do  # training, they stop between steps
  stopped=$(grep -cE "trainer: [^ ]*$first[^ ]* stopped: " "$work/up.err" || true)
  (( stopped >= 4 )) && break
  sleep 0.2
done
(( stopped >= 4 )) || fail "the resumed attempt's trainers did not stop within 30 s of the second cancel"
echo "toda resume ran $first again from step $resumed_from of the cancelled attempt"

# 3. The same workers run the next experiment to the end.
second=$("$toda" submit "$config" "${sets[@]}" --set "output_dir=$work/cluster/runs/after" | awk '{print $1}')
[[ "$second" == exp-* && "$second" != "$first" ]] || fail "second submit printed '$second'"
timeout 400 "$toda" watch "$second" >"$work/watch.out" 2>&1 || { cat "$work/watch.out"; fail "$second did not succeed"; }
grep -q "SUCCEEDED" "$work/watch.out" || fail "no SUCCEEDED in the watch of $second"
echo "after the cancel, $second SUCCEEDED on the same cluster"
echo "PASS"
