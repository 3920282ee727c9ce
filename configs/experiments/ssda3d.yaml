# SSDA3D-style baseline: Inter-domain Point-CutMix in stage 1, then stage 2
# with Intra-domain Point-MixUp on pseudo-labelled frames, without
# adversarial points and without the consistency loss (one view).
name: ssda3d
description: Point-CutMix stage 1, Point-MixUp stage 2
base: _stage2.yaml
stage1:
  variant: mix
  pipeline: ../augment/stage1_point_cutmix.yaml
stage2:
  adversarial: false
  consistency: false
  mixup: true
output_dir: ../../runs/experiments/ssda3d
compare:
  source_only: ../../runs/experiments/source_only/results.json
  oracle: ../../runs/experiments/oracle/results.json
