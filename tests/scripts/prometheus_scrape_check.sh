#!/usr/bin/env bash
# Debian's real Prometheus against a `toda up` cluster (1 coordinator, 2
# trainers, 2 augmenters) on loopback:
#   - `promtool check config` accepts deploy/prometheus/prometheus.yml;
#   - every process serves /metrics, and `promtool check metrics` passes on
#     each (the trainer and augmenter names of worker/worker_metrics.h are
#     there, and every process's process_* series and toda_build_info);
#   - every metric name the Grafana dashboard's expressions and variables
#     name (deploy/grafana/dashboards/toda.json) is one the processes export;
#   - a Prometheus server scraping the five targets reports each one up;
#   - SIGTERM stops the cluster with every worker reaped (no orphans).
#   prometheus_scrape_check.sh TODA_EXE SOURCE_DIR
# Exits 77 (skipped) when prometheus or promtool is not installed.
set -euo pipefail
toda="$1"; src="$2"
command -v prometheus >/dev/null && command -v promtool >/dev/null || { echo "skipped: no prometheus/promtool"; exit 77; }
work="$(mktemp -d)"
up_pid=""; prom_pid=""
cleanup() {
  [[ -n "$prom_pid" ]] && kill "$prom_pid" 2>/dev/null && wait "$prom_pid" 2>/dev/null || true
  [[ -n "$up_pid" ]] && kill -TERM "$up_pid" 2>/dev/null && wait "$up_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; cat "$work/up.out" 2>/dev/null || true; tail -20 "$work/up.err" 2>/dev/null || true; exit 1; }

promtool check config "$src/deploy/prometheus/prometheus.yml" >/dev/null || fail "deploy/prometheus/prometheus.yml"

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
# Five consecutive free ports for the cluster's /metrics.
for _ in $(seq 20); do
  base=$((20000 + RANDOM % 30000)); ok=1
  for i in 0 1 2 3 4; do (exec 3<>/dev/tcp/127.0.0.1/$((base + i))) 2>/dev/null && ok=0; done
  [[ $ok == 1 ]] && break
done
"$toda" up --trainers 2 --augmenters 2 --dir "$work/cluster" --metrics-port "$base" >"$work/up.out" 2>"$work/up.err" &
up_pid=$!

ports=(); for i in 0 1 2 3 4; do ports+=($((base + i))); done
for port in "${ports[@]}"; do
  for _ in $(seq 150); do curl -sf "http://127.0.0.1:$port/metrics" >/dev/null && break; sleep 0.2; done
  curl -sf "http://127.0.0.1:$port/metrics" >"$work/metrics_$port.txt" || fail "no /metrics on port $port"
  promtool check metrics <"$work/metrics_$port.txt" >"$work/promtool_$port.txt" 2>&1 ||
    { cat "$work/promtool_$port.txt"; fail "promtool check metrics failed on port $port"; }
done
grep -q '^toda_experiments{' "$work/metrics_${ports[0]}.txt" || fail "coordinator metrics missing"
for port in "${ports[1]}" "${ports[2]}"; do
  for name in toda_augmenter_batches_total toda_augmenter_augment_seconds_bucket toda_augmenter_stream_bytes_total \
              toda_augmenter_queue_depth; do
    grep -q "^$name" "$work/metrics_$port.txt" || fail "augmenter on $port lacks $name"
  done
done
for port in "${ports[3]}" "${ports[4]}"; do
  for name in toda_trainer_loss toda_trainer_samples_total toda_trainer_step_seconds_bucket \
              toda_trainer_data_wait_seconds_total toda_trainer_allreduce_seconds_total toda_trainer_gpu_memory_bytes; do
    grep -q "^$name" "$work/metrics_$port.txt" || fail "trainer on $port lacks $name"
  done
done
for port in "${ports[@]}"; do
  for name in process_cpu_seconds_total process_resident_memory_bytes process_open_fds process_start_time_seconds \
              toda_build_info; do
    grep -q "^$name" "$work/metrics_$port.txt" || fail "the process on $port lacks $name"
  done
done
grep -q '^toda_rpc_in_flight{method="SubmitExperiment",service="toda.v1.Experiments"}' "$work/metrics_${ports[0]}.txt" ||
  fail "coordinator lacks toda_rpc_in_flight"
for port in "${ports[3]}" "${ports[4]}"; do
  for name in toda_trainer_step_data_wait_seconds_bucket toda_trainer_step_compute_seconds_bucket \
              toda_trainer_step_allreduce_seconds_bucket; do
    grep -q "^$name" "$work/metrics_$port.txt" || fail "trainer on $port lacks $name"
  done
done
echo "promtool check metrics: ok on all ${#ports[@]} processes"

# Every metric the dashboard names is exported by one of the processes.
cat "$work"/metrics_*.txt >"$work/all_metrics.txt"
python3 - "$src/deploy/grafana/dashboards/toda.json" "$work/all_metrics.txt" <<'PY' || fail "the dashboard names metrics no process exports"
import json, re, sys
dashboard = json.load(open(sys.argv[1]))
exported = {re.match(r"[a-zA-Z_:][a-zA-Z0-9_:]*", line).group(0)
            for line in open(sys.argv[2]) if line.strip() and not line.startswith("#")}
exprs = []
def walk(node):
    if isinstance(node, dict):
        for key, value in node.items():
            if key in ("expr", "definition") and isinstance(value, str):
                exprs.append(value)
            walk(value)
    elif isinstance(node, list):
        for value in node:
            walk(value)
walk(dashboard)
names = {n for e in exprs for n in re.findall(r"\b((?:toda|process)_[a-z0-9_]+)", e)}
missing = sorted(names - exported)
print(f"dashboard: {len(exprs)} expressions name {len(names)} metrics", "" if not missing else f"; not exported: {missing}")
sys.exit(1 if missing or not names else 0)
PY

# A real Prometheus server scrapes all five.
prom_port=$(free_port)
{
  echo "global: {scrape_interval: 1s}"
  echo "scrape_configs:"
  echo "  - job_name: toda-coordinator"
  echo "    static_configs: [{targets: ['127.0.0.1:${ports[0]}']}]"
  echo "  - job_name: toda-augmenter"
  echo "    static_configs: [{targets: ['127.0.0.1:${ports[1]}', '127.0.0.1:${ports[2]}']}]"
  echo "  - job_name: toda-trainer"
  echo "    static_configs: [{targets: ['127.0.0.1:${ports[3]}', '127.0.0.1:${ports[4]}']}]"
} >"$work/prometheus.yml"
promtool check config "$work/prometheus.yml" >/dev/null || fail "generated prometheus.yml"
prometheus --config.file="$work/prometheus.yml" --storage.tsdb.path="$work/tsdb" \
  --web.listen-address="127.0.0.1:$prom_port" >"$work/prometheus.log" 2>&1 &
prom_pid=$!
up_count=0
for _ in $(seq 60); do
  sleep 1
  targets=$(curl -sf "http://127.0.0.1:$prom_port/api/v1/targets" || true)
  up_count=$( (grep -o '"health":"up"' <<<"$targets" || true) | wc -l)
  [[ "$up_count" -ge 5 ]] && break
done
[[ "$up_count" -ge 5 ]] || { tail -20 "$work/prometheus.log"; echo "$targets"; fail "prometheus sees $up_count of 5 targets up"; }
series=$(curl -sf "http://127.0.0.1:$prom_port/api/v1/query?query=toda_trainer_samples_total" || true)
grep -q '"result":\[{' <<<"$series" || fail "prometheus has no toda_trainer_samples_total series"
echo "prometheus: all 5 targets up"

# Clean stop: SIGTERM reaps every worker.
pids=$(grep -o 'pid [0-9]*' "$work/up.out" | awk '{print $2}')
kill -TERM "$up_pid"; wait "$up_pid" || fail "toda up exited non-zero after SIGTERM"
up_pid=""
for pid in $pids; do
  if kill -0 "$pid" 2>/dev/null; then fail "worker $pid still running after toda up stopped"; fi
done
echo "toda up stopped cleanly; $(wc -w <<<"$pids") workers reaped"
