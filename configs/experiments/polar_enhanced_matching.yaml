# Table V, row 4: the full TargetMix (sectors + Enhanced + LiDAR
# distribution matching); stage 1 only. TODA's teacher is this model.
name: polar_enhanced_matching
description: "Table V: Polar + Enhanced + Matching (TargetMix)"
base: _base.yaml
stage1:
  variant: mix
  pipeline: ../augment/stage1_targetmix.yaml
  p_mix: 0.2
  polar_mix: false
  enhanced: true
  ldm: true
output_dir: ../../runs/experiments/polar_enhanced_matching
