# Source only: the detector trains on the labelled source (Waymo-like) scans
# alone, with the standard augmentations, and is evaluated on the target.
name: source_only
description: labelled source only, no adaptation
base: _base.yaml
stage1:
  variant: source_only
  pipeline: ../augment/source_only.yaml
output_dir: ../../runs/experiments/source_only
