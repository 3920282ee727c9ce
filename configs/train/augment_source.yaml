# Training augmentations of configs/train/synthetic_source.yaml: as
# augment_source_tiny.yaml, cropped to centerpoint_pillar_waymo's range.
# Keys: configs/augment/README.md.
description: source-only training augmentations, Waymo-like detector range
ops:
  - op: random_flip
    axes: [x, y]
    probability: 0.5
  - op: random_rotation
    range_deg: [-45, 45]
  - op: random_scaling
    range: [0.95, 1.05]
  - op: range_crop
    range: [-74.88, -74.88, -2, 74.88, 74.88, 4]
  - op: shuffle
