#!/usr/bin/env bash
# The artifact disk fills up mid-stage: `toda up` (2 Gloo trainers, 2
# augmenters) runs the tiny experiment with a checkpoint every step, its
# artifact root on a 16 MiB tmpfs of a private mount namespace; once stage
# 1 has made progress the test fills that tmpfs. Then it checks that:
#   - the next checkpoint fails with "No space left on device", a permanent
#     failure: the experiment is FAILED at once, within 60 s, without a
#     second attempt of the stage (no g1), and its error names the full disk,
#     not a peer's closed Gloo connection;
#   - the checkpoints written before the disk filled are still there and
#     verify (zip CRCs, as a resume would check them).
# Skips (77) where no mount namespace can be made.
#   local_cluster_full_disk_check.sh TODA_EXE SOURCE_DIR
set -euo pipefail
toda="$1"; src="$2"
if [[ "${TODA_IN_MOUNT_NS:-}" != 1 ]]; then
  unshare --mount --propagation private true 2>/dev/null ||
    unshare --user --map-root-user --mount true 2>/dev/null || { echo "SKIP: no mount namespace here"; exit 77; }
  if unshare --mount --propagation private true 2>/dev/null; then ns=(unshare --mount --propagation private);
  else ns=(unshare --user --map-root-user --mount); fi
  TODA_IN_MOUNT_NS=1 exec "${ns[@]}" bash "$0" "$@"
fi
source "$(dirname "$0")/tiny_cluster_lib.sh"
on_exit='umount "$work/cluster/artifacts" 2>/dev/null'

tiny_cluster_data
mkdir -p "$work/cluster/artifacts"
mount -t tmpfs -o size=16m tmpfs "$work/cluster/artifacts" || { echo "SKIP: cannot mount a tmpfs"; exit 77; }
start_tiny_cluster --restarts 0 --timeout 400
wait_for_stage1_step 2
ckpts="$work/cluster/artifacts/exp-000001/targetmix/g0/checkpoints"
before=$(ls "$ckpts"/step_*.pt 2>/dev/null | wc -l)
[[ "$before" -gt 0 ]] || fail "no checkpoint before the disk filled"
dd if=/dev/zero of="$work/cluster/artifacts/filler" bs=1M count=64 2>/dev/null || true
filled_at=$SECONDS
echo "artifact disk filled after $before checkpoint(s): $(df -h "$work/cluster/artifacts" | tail -1)"

set +e; wait "$up_pid"; code=$?; set -e
up_pid=""
elapsed=$((SECONDS - filled_at))
[[ "$code" -ne 0 ]] || fail "toda up succeeded although the disk was full"
grep -q "^error: .*[Nn]o space left on device" "$work/up.out" || fail "the experiment's error does not name the full disk"
grep -q "failed (permanent)" "$work/up.err" || fail "no rank classed the failure as permanent"
[[ ! -d "$work/cluster/artifacts/exp-000001/targetmix/g1" ]] || fail "the stage was retried on a full disk"
[[ "$elapsed" -le 60 ]] || fail "the experiment took $elapsed s to fail after the disk filled"
echo "FAILED $elapsed s after the disk filled: $(grep '^error: ' "$work/up.out" | head -1 | cut -c1-160)"
for f in "$ckpts"/step_*.pt; do
  python3 - "$f" <<'PY' || fail "checkpoint $f written before the disk filled does not verify"
import sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z:
    bad = z.testzip()
    sys.exit(1 if bad else 0)
PY
done
echo "the $(ls "$ckpts"/step_*.pt | wc -l) checkpoint(s) written before it verify"
echo "PASS"
