# Oracle: every target train frame labelled, target only (the upper end of
# the closed gap).
name: oracle
description: fully supervised target
base: _base.yaml
data:
  source: null
labels:
  fraction: 1.0
stage1:
  variant: target_only
  pipeline: ../augment/source_only.yaml
output_dir: ../../runs/experiments/oracle
