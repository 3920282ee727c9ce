# Training augmentations of configs/train/synthetic_source_tiny.yaml: the
# paper's standard global augmentations (flip in x and y, rotation
# U(-45, 45) deg, scaling U(0.95, 1.05)), then the crop to the tiny
# detector's range and a shuffle. Intensity is normalised when the frames
# are loaded (worker/stages/frame_dataset.h), so there is no
# intensity_normalization op here. Keys: configs/augment/README.md.
description: source-only training augmentations, tiny detector range
ops:
  - op: random_flip
    axes: [x, y]
    probability: 0.5
  - op: random_rotation
    range_deg: [-45, 45]
  - op: random_scaling
    range: [0.95, 1.05]
  - op: range_crop
    range: [-32, -32, -3, 32, 32, 3]
  - op: shuffle
