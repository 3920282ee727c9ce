# Table V, row 4 (polar_enhanced_matching.yaml) with LiDAR distribution
# matching to the target sensor inferred from the unlabelled target scans
# (configs/sensors/inferred/, `toda sensor infer`) instead of the sensor
# YAML: a diagnostic of the hard benchmark (issue 23), not a Table row.
name: polar_enhanced_matching_inferred_target
description: "TargetMix with LDM to the inferred target sensor"
base: polar_enhanced_matching.yaml
stage1:
  pipeline: ../augment/stage1_targetmix_inferred_target.yaml
output_dir: ../../runs/experiments/polar_enhanced_matching_inferred_target
