#!/usr/bin/env bash
# The detector learning run: `toda synth` writes a synthetic Waymo-like
# source domain (train + held-out val), `toda train` trains on train and
# evaluates on val (nuScenes-style car AP, KITTI-style AP R40), and
# `toda plot curve` draws loss vs step and val AP vs epoch.
#
#   bench/learning_run.sh                      # CPU-sized (about 15 min on 2 cores)
#   TRAIN_FRAMES=1000 VAL_FRAMES=200 EPOCHS=20 DEVICE=cuda \
#     CONFIG=configs/train/synthetic_source.yaml TODA=build/bin/toda bench/learning_run.sh
#
# Environment (defaults in brackets):
#   TODA          the toda binary [build/bin/toda]
#   CONFIG        training config [configs/train/synthetic_source_tiny.yaml]
#   TRAIN_FRAMES  source train frames generated [160] (scenes of 20 frames)
#   VAL_FRAMES    source val frames generated [40]
#   EPOCHS        epochs [6]
#   DEVICE        cpu | cuda [cpu]
#   WORK          data and run folder [${TMPDIR:-/tmp}/toda_learning_run]
#   PNG           the curve [docs/images/learning_curve.png]
#   THREADS       generator threads [2]
# Prints the val metrics as JSON on stdout (also WORK/run/metrics.json) and
# a one-line summary with the wall time on stderr.
set -euo pipefail
src="$(cd "$(dirname "$0")/.." && pwd)"
toda="${TODA:-$src/build/bin/toda}"
config="${CONFIG:-$src/configs/train/synthetic_source_tiny.yaml}"
train_frames="${TRAIN_FRAMES:-160}"
val_frames="${VAL_FRAMES:-40}"
epochs="${EPOCHS:-6}"
device="${DEVICE:-cpu}"
work="${WORK:-${TMPDIR:-/tmp}/toda_learning_run}"
png="${PNG:-$src/docs/images/learning_curve.png}"
threads="${THREADS:-2}"
bench="$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml"

start=$(date +%s)
mkdir -p "$work"
if [[ ! -f "$work/data/.done_${train_frames}_${val_frames}" ]]; then
  rm -rf "$work/data"
  "$toda" synth "$bench" --out "$work/data" --domain source --split train --count "$train_frames" --threads "$threads"
  "$toda" synth "$bench" --out "$work/data" --domain source --split val --count "$val_frames" --threads "$threads"
  touch "$work/data/.done_${train_frames}_${val_frames}"
fi
generated=$(date +%s)

rm -rf "$work/run"
"$toda" train --config "$config" --train-root "$work/data/source" --val-root "$work/data/source" \
  --out "$work/run" --epochs "$epochs" --device "$device" --json > "$work/run_summary.json"
trained=$(date +%s)

mkdir -p "$(dirname "$png")"
"$toda" plot curve --log "$work/run/train.jsonl" --out "$png" \
  --title "synthetic source ($train_frames train, $val_frames val)"

cat "$work/run_summary.json"
echo "learning run: generate $((generated - start)) s, train+eval $((trained - generated)) s, total $(( $(date +%s) - start )) s;" \
     "config $config, $train_frames train / $val_frames val frames, $epochs epochs on $device; machine: $(nproc) cores," \
     "$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')" >&2
