# Table V, row 3: K = 3 polar sectors with the Enhanced Mix Strategy, no
# LDM; stage 1 only.
name: polar_enhanced
description: "Table V: Polar + Enhanced"
base: _base.yaml
stage1:
  variant: mix
  pipeline: ../augment/stage1_targetmix.yaml
  p_mix: 0.2
  polar_mix: false
  enhanced: true
  ldm: false
output_dir: ../../runs/experiments/polar_enhanced
