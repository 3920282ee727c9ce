# The smallest TODA experiment that runs every stage through the service
# (tests/scripts/local_cluster_experiment_check.sh): the tiny detector, a
# dozen synthetic scans per domain, one epoch per stage. The data roots are
# set by the test (--set data.*.root=...). Paths are relative to this folder.
name: cluster_tiny
description: every stage of TODA through `toda up` on a few synthetic scans
stages: [targetmix, pseudo_label, advmix, evaluate]
service:
  trainers: 2
  augmenters: 2
model: ../../configs/models/centerpoint_pillar_tiny.yaml
data:
  source: {format: waymo, root: /nonexistent/source, split: train, limit: 8}
  target_train: {format: nuscenes, root: /nonexistent/target, split: splits/train.txt, limit: 12}
  target_val: {format: nuscenes, root: /nonexistent/target, split: splits/val.txt, limit: 4}
labels:
  fraction: 0.34
  seed: 0
stage1:
  variant: mix
  pipeline: ../../configs/augment/stage1_targetmix.yaml
  p_mix: 0.5
  epochs: 1
  batch_size: 4
pseudo_labels:
  detection_threshold: 0.1
  nms_iou: 0.2
  max_boxes: 83
  keep_threshold: 0.3
stage2:
  am_pipeline: ../../configs/augment/stage2_advmix.yaml
  pm_pipeline: ../../configs/augment/stage2_pointmix.yaml
  adversarial: true
  consistency: true
  mixup: true
  lambda: 1.0
  consistency_term: paper_l2
  match_gate_m2: 1.0
  labelled_probability: 0.3
  epochs: 1
  batch_size: 4
seed: 0
device: cpu
bf16: true
loader_threads: 0
eval_batch_size: 4
min_box_points: 1
output_dir: /nonexistent/runs/cluster_tiny
