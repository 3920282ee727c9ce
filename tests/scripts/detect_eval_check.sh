#!/usr/bin/env bash
# `toda train` -> `toda detect` -> `toda eval` on tiny generated datasets:
#  - nuScenes: `toda synth` writes a nuScenes-like dataroot, a few steps of
#    `toda train` give a checkpoint, `toda detect --format nuscenes` writes
#    the results JSON, `toda eval nuscenes --dataroot` scores it (ground
#    truth from the tables); the results name every sample, every box has
#    ego_translation, and `toda eval` with --gt (ground truth saved from the
#    dataroot) gives the same numbers;
#  - KITTI: the same scenes written as KITTI, `toda detect --format kitti`,
#    `toda eval kitti`; one result file per frame, the JSON layout;
#  - `toda plot curve` draws the run's log (a PNG of the requested size);
#  - a checkpoint of another detector is refused with exit code 1.
#   detect_eval_check.sh TODA_EXE SOURCE_DIR PYTHON
set -euo pipefail
toda="$1"; src="$2"; python="$3"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
bench="$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml"

"$toda" synth "$bench" --out "$work/nus" --domain target --split train --count 4 --threads 2
# The same generator writing KITTI files.
sed -e 's/^  format: nuscenes .*/  format: kitti/' "$bench" > "$work/kitti_bench.yaml"
echo "sensor_dir: $src/configs/sensors" >> "$work/kitti_bench.yaml"
"$toda" synth "$work/kitti_bench.yaml" --out "$work/kit" --domain target --split train --count 3 --threads 2

# The tiny detector keeping every box, with BN statistics that settle within
# a short run (as in tests/stages/detector_overfit_test.cpp).
sed -e 's/^  score_threshold: .*/  score_threshold: 0.0/' -e 's/^  bn_momentum: 0.01$/  bn_momentum: 0.1/' \
  "$src/configs/models/centerpoint_pillar_tiny.yaml" > "$work/tiny_all_boxes.yaml"
cat > "$work/train.yaml" <<YAML
model: $work/tiny_all_boxes.yaml
train: {format: nuscenes, root: $work/nus/target, split: $work/nus/target/splits/train.txt}
val: {format: nuscenes, root: $work/nus/target, split: $work/nus/target/splits/train.txt}
epochs: 16
batch_size: 2
loader_threads: 1
output_dir: $work/run
YAML
"$toda" train --config "$work/train.yaml" --json > "$work/train_summary.json"
ckpt="$work/run/checkpoints/latest.pt"
test -f "$ckpt"

"$toda" detect --config "$work/train.yaml" --checkpoint "$ckpt" \
  --data "nuscenes:$work/nus/target:$work/nus/target/splits/train.txt" --format nuscenes --out "$work/pred.json"
"$toda" eval nuscenes --dataroot "$work/nus/target" --split "$work/nus/target/splits/train.txt" \
  --pred "$work/pred.json" --save-gt "$work/gt.json" --classes car --json > "$work/eval_dataroot.json"
"$toda" eval nuscenes --gt "$work/gt.json" --pred "$work/pred.json" --classes car --json > "$work/eval_gt.json"

"$toda" detect --config "$work/tiny_all_boxes.yaml" --checkpoint "$ckpt" \
  --data "kitti:$work/kit/target:train" --format kitti --out "$work/kitti_pred"
"$toda" eval kitti --gt-labels "$work/kit/target/training/label_2" --pred "$work/kitti_pred" --json \
  > "$work/eval_kitti.json"

"$toda" plot curve --log "$work/run/train.jsonl" --out "$work/curve.png" --width 640 --height 240

if "$toda" detect --config "$src/configs/models/centerpoint_pillar_nuscenes.yaml" --checkpoint "$ckpt" \
     --data "nuscenes:$work/nus/target:all" --format nuscenes --out "$work/bad.json" 2> "$work/bad.log"; then
  echo "detect accepted a checkpoint of another detector"; exit 1
fi
grep -q "centerpoint_pillar_tiny" "$work/bad.log"

"$python" - "$work" <<'PY'
import json, math, os, struct, sys
work = sys.argv[1]
def load(name):
    with open(os.path.join(work, name)) as f:
        return json.load(f)
summary = load("train_summary.json")
assert summary["steps"] == summary["total_steps"] == 32, summary
pred = load("pred.json")
tokens = [l.strip() for l in open(os.path.join(work, "nus/target/splits/train.txt"))]
assert len(pred["results"]) == 4, len(pred["results"])
n = 0
for token, boxes in pred["results"].items():
    for b in boxes:
        n += 1
        assert b["sample_token"] == token
        assert len(b["ego_translation"]) == 3 and all(math.isfinite(v) for v in b["ego_translation"])
        assert b["detection_name"] == "car" and 0 <= b["detection_score"] <= 1
        assert len(b["rotation"]) == 4 and len(b["size"]) == 3
assert n > 4, n
assert pred["meta"]["use_lidar"] is True
a, b = load("eval_dataroot.json"), load("eval_gt.json")
for key in ("mean_ap", "nd_score"):
    assert abs(a[key] - b[key]) < 1e-9, (key, a[key], b[key])
    assert 0 <= a[key] <= 1, (key, a[key])
assert set(a["label_aps"]) == {"car"}, a["label_aps"].keys()
assert set(a["label_aps"]["car"]) == {"0.5", "1.0", "2.0", "4.0"}, a["label_aps"]["car"]
kitti = load("eval_kitti.json")
frames = sorted(os.listdir(os.path.join(work, "kit/target/training/label_2")))
assert sorted(os.listdir(os.path.join(work, "kitti_pred"))) == frames, frames
for metric in ("3d", "bev"):
    for key in ("easy_R40", "moderate_R40", "hard_R40", "easy_R11"):
        v = kitti["car"][metric][key]
        assert 0 <= v <= 100, (metric, key, v)
with open(os.path.join(work, "curve.png"), "rb") as f:
    head = f.read(24)
assert head[:8] == b"\x89PNG\r\n\x1a\n"
assert struct.unpack(">II", head[16:24]) == (640, 240), struct.unpack(">II", head[16:24])
# The in-process val metrics of `toda train` (distances from the LiDAR) and
# `toda eval` on the written results (car only; distances from the ego
# poses) agree but for boxes near the 50 m class range.
inproc = summary["val"]
assert abs(inproc["mean_ap"] - a["mean_ap"]) < 0.05, (inproc["mean_ap"], a["mean_ap"])
assert a["mean_ap"] > 0.1, a["mean_ap"]
print(f"detect/eval: {n} nuScenes boxes over 4 samples, mAP {a['mean_ap']:.4f}, NDS {a['nd_score']:.4f}; "
      f"KITTI car 3D easy R40 {kitti['car']['3d']['easy_R40']:.2f} over {len(frames)} frames")
PY
