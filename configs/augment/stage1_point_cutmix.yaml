# Ablation baseline for stage 1: SSDA3D's Inter-domain Point-CutMix in place
# of TargetMix (the paper's "CutMix" row). Inputs as stage1_targetmix.yaml.
description: stage 1 with Point-CutMix (SSDA3D baseline), Waymo -> nuScenes
ops:
  - op: random_flip
    apply_to: [primary, partner]
  - op: random_rotation
    apply_to: [primary, partner]
    range_deg: [-45, 45]
  - op: random_scaling
    apply_to: [primary, partner]
    range: [0.9, 1.1]
  - op: intensity_normalization
    apply_to: [primary, partner]
  - op: point_cutmix
    with: partner
    probability: 0.2
    xy_range: [108, 108]
    scale: [0.5, 1.0]
    min_side_ratio: 0.75
    min_target_points: 10000
  - op: range_crop
    range: [-54, -54, -5, 54, 54, 4.8]
  - op: shuffle
