# Labelled target only (the paper's "Labeled Target"): the label fraction of
# the target train set, nothing else.
name: target_only
description: labelled target only
base: _base.yaml
data:
  source: null
stage1:
  variant: target_only
  pipeline: ../augment/source_only.yaml
output_dir: ../../runs/experiments/target_only
