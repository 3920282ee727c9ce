# Table V, row 1: stage 1 with SSDA3D's Point-CutMix (no polar mix, no
# Enhanced Mix Strategy, no LiDAR distribution matching); stage 1 only.
name: cutmix
description: "Table V: CutMix"
base: _base.yaml
stage1:
  variant: mix
  pipeline: ../augment/stage1_point_cutmix.yaml
output_dir: ../../runs/experiments/cutmix
