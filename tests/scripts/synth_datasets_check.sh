#!/usr/bin/env bash
# End to end over the real formats: `toda synth` writes the benchmark's source
# (Waymo TFRecords) and target (nuScenes) domains, `toda data info --json`
# reads them back, and the official nuScenes devkit loads the target and
# agrees that every box's num_lidar_pts equals the points inside it.
# `toda sensor infer` recovers each domain's sensor from those files (beams,
# columns), writes a YAML that reads back, and its evidence PNG.
#   synth_datasets_check.sh TODA_EXE SOURCE_DIR PYTHON
# Exits 77 (skipped) when PYTHON lacks the devkit.
set -euo pipefail
toda="$1"; src="$2"; python="$3"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
config="$src/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml"

"$toda" synth "$config" --out "$work" --count 3 --split train,val --threads 2

"$toda" data info --format waymo "$work/source" --split train --json > "$work/source.json"
"$toda" data info --format nuscenes "$work/target" --split "$work/target/splits/val.txt" --json > "$work/target_val.json"
"$toda" data info --format nuscenes "$work/target" --split all --json > "$work/target_all.json"
"$toda" sensor infer --format waymo "$work/source" --split train --out "$work/source_sensor.yaml" --json > "$work/source_sensor.json"
"$toda" sensor infer --format nuscenes "$work/target" --split all --out "$work/target_sensor.yaml" \
  --evidence "$work/target_sensor.png" --json > "$work/target_sensor.json"
[[ -s "$work/target_sensor.png" ]] || { echo "sensor infer wrote no evidence picture"; exit 1; }

"$python" - "$work" <<'PY'
import json, sys
work = sys.argv[1]
def load(name):
    with open(f"{work}/{name}") as f:
        return json.load(f)
src, val, tgt = load("source.json"), load("target_val.json"), load("target_all.json")
assert src["num_frames"] == 3, src["num_frames"]
assert val["num_frames"] == 3, val["num_frames"]
assert tgt["num_frames"] == 6, tgt["num_frames"]
for info in (src, tgt):
    for frame in info["frames"]:
        assert frame["num_points"] > 1000, (info["format"], frame["id"], frame["num_points"])
        for box in frame["boxes"]:
            assert box["dx"] > 0 and box["dy"] > 0 and box["dz"] > 0, box
boxes = sum(len(f["boxes"]) for f in tgt["frames"])
assert boxes > 0, "the target domain has no boxes"
print(f"data info: source {src['num_frames']} frames, target {tgt['num_frames']} frames, {boxes} target boxes")
# The generator's sensors (configs/sensors/waymo_top.yaml, nuscenes_hdl32e.yaml), inferred back.
for name, beams, columns, top, bottom in (("source", 64, 2200, 2.4, -17.6), ("target", 32, 1100, 10.0, -30.0)):
    s = load(f"{name}_sensor.json")
    assert len(s["inclinations_deg"]) == beams and s["columns"] == columns, (name, len(s["inclinations_deg"]), s["columns"])
    assert abs(s["inclinations_deg"][0] - top) < 0.05 and abs(s["inclinations_deg"][-1] - bottom) < 0.05, name
    assert s["ring_check"]["ordered"] and s["ring_check"]["agreement"] > 0.999, (name, s["ring_check"])
print("sensor infer: both domains' sensors recovered (beams, columns, VFOV, ring check)")
PY

if ! "$python" -c 'import nuscenes' 2>/dev/null; then
  echo "skipped: $python has no nuscenes-devkit"; exit 77
fi
"$python" "$src/tests/python/nuscenes_devkit_check.py" "$work/target" v1.0-trainval
