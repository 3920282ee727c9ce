# Source-only baseline: the detector trains on labelled source scans alone,
# with the standard augmentations of the paper's setup (random flip along x
# and y, random rotation, random scaling), then the range crop and shuffle.
# Inputs: primary = a labelled source scan. Keys: configs/augment/README.md.
description: source-only training (no adaptation)
ops:
  - op: random_flip
    axes: [x, y]
    probability: 0.5
  - op: random_rotation
    range_deg: [-45, 45]
  - op: random_scaling
    range: [0.9, 1.1]
  - op: intensity_normalization
    tanh: auto              # tanh for Waymo scans, then each scan's own max
  - op: range_crop
    range: [-54, -54, -5, 54, 54, 4.8]
  - op: shuffle
