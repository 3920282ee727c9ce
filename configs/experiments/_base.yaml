# Shared settings of the synthetic Waymo -> nuScenes experiments; every
# experiment file names it with `base: _base.yaml` and overrides what it
# changes. Paths are relative to this folder. The data are the two domains
# `toda synth configs/benchmarks/synthetic_waymo_to_nuscenes.yaml --out
# data/synth/w2n` writes (bench/run_benchmark.sh generates them). Keys:
# README.md.
model: ../models/centerpoint_pillar_nuscenes.yaml
data:
  source: {format: waymo, root: ../../data/synth/w2n/source, split: train}
  target_train: {format: nuscenes, root: ../../data/synth/w2n/target, split: splits/train.txt}
  target_val: {format: nuscenes, root: ../../data/synth/w2n/target, split: splits/val.txt}
labels:
  fraction: 0.01              # 1 % of the target train frames are labelled
  seed: 0                     # the label split's seed (saved under <runs>/splits/)
stage1:
  variant: mix
  pipeline: ../augment/stage1_targetmix.yaml
  epochs: 20
  batch_size: 4
pseudo_labels:                # the reference's post-processing and stage-2 threshold
  detection_threshold: 0.1
  nms_iou: 0.2
  max_boxes: 83
  keep_threshold: 0.3
seed: 0
device: cpu
bf16: true
loader_threads: 1
eval_batch_size: 4
min_box_points: 1
