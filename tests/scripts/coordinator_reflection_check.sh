#!/usr/bin/env bash
# A gRPC client that is not ours (Python grpcio with reflection, from PyPI)
# against a real `toda coordinator` process on loopback: it lists the
# services, sees health SERVING and submits an experiment. Then the
# coordinator must stop cleanly on SIGTERM.
#   coordinator_reflection_check.sh TODA_EXE SOURCE_DIR PYTHON VENV_DIR
# PYTHON is used when it has (or can pip-install) grpcio, grpcio-reflection
# and grpcio-health-checking; otherwise a venv is made (or reused) at
# VENV_DIR. Exits 77 (skipped) when PyPI cannot be reached.
set -euo pipefail
toda="$1"; src="$2"; python="$3"; venv="$4"
work="$(mktemp -d)"
coordinator_pid=""
cleanup() {
  if [[ -n "$coordinator_pid" ]] && kill -0 "$coordinator_pid" 2>/dev/null; then kill "$coordinator_pid"; fi
  rm -rf "$work"
}
trap cleanup EXIT

have_modules() { "$1" -c 'import grpc, grpc_reflection, grpc_health' 2>/dev/null; }
packages=(grpcio grpcio-reflection grpcio-health-checking)
if ! have_modules "$python"; then
  if "$python" -c 'import sys; sys.exit(0 if sys.prefix != sys.base_prefix else 1)' 2>/dev/null; then
    timeout 300 "$python" -m pip install --quiet "${packages[@]}" >"$work/pip.log" 2>&1 || true
  fi
fi
if ! have_modules "$python"; then
  if [[ ! -x "$venv/bin/python" ]]; then python3 -m venv "$venv" >/dev/null 2>&1 || true; fi
  if [[ -x "$venv/bin/python" ]] && ! have_modules "$venv/bin/python"; then
    timeout 300 "$venv/bin/python" -m pip install --quiet "${packages[@]}" >"$work/pip.log" 2>&1 || true
  fi
  python="$venv/bin/python"
fi
if ! have_modules "$python"; then
  echo "skipped: cannot install ${packages[*]} from PyPI"; tail -3 "$work/pip.log" 2>/dev/null || true
  exit 77
fi

"$toda" coordinator --listen 127.0.0.1:0 --db "$work/coordinator.db" --artifacts "$work/artifacts" \
  --metrics-port -1 >"$work/out" 2>"$work/err" &
coordinator_pid=$!
address=""
for _ in $(seq 1 300); do
  address="$(sed -n 's/^toda coordinator listening on \([^,]*\).*/\1/p' "$work/out")"
  [[ -n "$address" ]] && break
  if ! kill -0 "$coordinator_pid" 2>/dev/null; then cat "$work/err"; echo "the coordinator exited early"; exit 1; fi
  sleep 0.1
done
[[ -n "$address" ]] || { cat "$work/err"; echo "the coordinator did not start"; exit 1; }

"$python" "$src/tests/python/coordinator_reflection_check.py" "$address"

kill -TERM "$coordinator_pid"
status=0; wait "$coordinator_pid" || status=$?
coordinator_pid=""
[[ $status -eq 0 ]] || { cat "$work/err"; echo "the coordinator exited with $status on SIGTERM"; exit 1; }
echo "coordinator stopped cleanly"
