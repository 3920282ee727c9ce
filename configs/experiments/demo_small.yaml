# A TODA run small enough for 2 CPU cores in a few minutes (scripts/demo):
# the tiny detector, a few dozen synthetic scans, 2 + 1 epochs. Its numbers
# only show that every stage runs; bench/run_benchmark.sh makes the table.
# scripts/demo writes its data to data/synth/demo/ first:
#   toda synth configs/benchmarks/synthetic_waymo_to_nuscenes.yaml \
#     --out data/synth/demo --domain source --split train --count 24
#   ... --domain target --split train,val --count 40
name: demo_small
description: TODA end to end on a few synthetic scans (CPU)
base: _stage2.yaml
model: ../models/centerpoint_pillar_tiny.yaml
data:
  source: {format: waymo, root: ../../data/synth/demo/source, split: train, limit: 24}
  target_train: {format: nuscenes, root: ../../data/synth/demo/target, split: splits/train.txt, limit: 40}
  target_val: {format: nuscenes, root: ../../data/synth/demo/target, split: splits/val.txt, limit: 12}
labels:
  fraction: 0.1
stage1:
  variant: mix
  pipeline: ../augment/stage1_targetmix.yaml
  p_mix: 0.5
  epochs: 2
  batch_size: 4
stage2:
  epochs: 1
  batch_size: 4
device: cpu
output_dir: ../../runs/demo_small
