# Table V, row 2: Polar coordinate-based mix alone (PolarMix's single
# 180-degree sector), no Enhanced Mix Strategy, no LDM; stage 1 only.
name: polar
description: "Table V: Polar"
base: _base.yaml
stage1:
  variant: mix
  pipeline: ../augment/stage1_targetmix.yaml
  p_mix: 0.2
  polar_mix: true
  enhanced: false
  ldm: false
output_dir: ../../runs/experiments/polar
