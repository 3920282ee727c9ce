# Shared steps of the fault checks that run the tiny experiment under
# `toda up` (local_cluster_restart_check.sh, local_cluster_hang_check.sh,
# local_cluster_full_disk_check.sh). Source it after setting `toda` and
# `src`; it makes $work, removes it (and stops `toda up`) on exit, and gives:
#   fail MESSAGE                  print the cluster's output tails and exit 1
#   tiny_cluster_data             16 synthetic scans per domain in $work/data
#   start_tiny_cluster ARGS...    `toda up` on the tiny experiment, 4 stage-1
#                                 epochs with a checkpoint every step, in the
#                                 background ($up_pid; output in $work/up.*),
#                                 ARGS added to its command line
#   wait_for_stage1_step N        until stage 1 reports step N or later
#   trainer_pid RANK              the pid `toda up` printed for that trainer
# A check may set `on_exit` to a command run first at exit.
work="$(mktemp -d)"
up_pid=""
on_exit=""
tiny_cluster_cleanup() {
  [[ -n "$on_exit" ]] && eval "$on_exit" || true
  if [[ -n "$up_pid" ]] && kill -0 "$up_pid" 2>/dev/null; then kill -TERM "$up_pid"; wait "$up_pid" || true; fi
  rm -rf "$work"
}
trap tiny_cluster_cleanup EXIT
fail() { echo "FAIL: $*"; echo "--- toda up stdout (tail)"; tail -30 "$work/up.out" || true;
         echo "--- stderr (tail)"; tail -40 "$work/up.err" || true; exit 1; }
tiny_cluster_data() {
  "$toda" synth "$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml" --out "$work/data" --count 16 --threads 2 \
    >/dev/null 2>"$work/synth.err" || { tail "$work/synth.err"; exit 1; }
}
start_tiny_cluster() {
  "$toda" up --dir "$work/cluster" --metrics-port -1 "$@" \
    --submit "$src/tests/scripts/local_cluster_tiny.yaml" \
    --set "data.source.root=$work/data/source" --set "data.target_train.root=$work/data/target" \
    --set "data.target_val.root=$work/data/target" --set "output_dir=$work/cluster/runs/cluster_tiny" \
    --set stage1.epochs=4 --set checkpoint_every_steps=1 >"$work/up.out" 2>"$work/up.err" &
  up_pid=$!
}
wait_for_stage1_step() {
  local pattern="TARGETMIX step ([$1-9]|[1-9][0-9])/"
  for _ in $(seq 1 600); do
    kill -0 "$up_pid" 2>/dev/null || fail "toda up ended before stage 1 reached step $1"
    grep -Eq "$pattern" "$work/up.out" && return 0
    sleep 0.2
  done
  fail "stage 1 did not reach step $1"
}
trainer_pid() { sed -n "s/^trainer $1  pid \([0-9]*\).*/\1/p" "$work/up.out" | head -1; }
