# TODA stage 2: the clean D_PM view that pairs with stage2_advmix.yaml. The
# same ops without Adversarial Point Augmentation; since streams are keyed
# by op type and ordinal, both views draw the same flips, rotations,
# scalings, GT samples and the same decision to mix. `stream: 1` gives
# Point-MixUp its own lambda_2 (the paper's independent lambda). Inputs as
# stage2_advmix.yaml.
description: TODA stage 2 (AdvMix), D_PM view, Waymo -> nuScenes
ops:
  - op: random_flip
    apply_to: [primary, partner]
  - op: random_rotation
    apply_to: [primary, partner]
    range_deg: [-45, 45]
  - op: random_scaling
    apply_to: [primary, partner]
    range: [0.9, 1.1]
  - op: gt_sampling
    apply_to: partner
    class: car
    count: 2
    min_points: 5
  - op: intensity_normalization
    apply_to: [primary, partner]
  - op: point_mixup
    with: partner
    stream: 1
    probability: 0.6
    margin: 0.1
  - op: range_crop
    range: [-54, -54, -5, 54, 54, 4.8]
  - op: shuffle
