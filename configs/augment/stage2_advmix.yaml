# TODA stage 2, AdvMix: the D_AM view. Inputs: primary = an unlabelled
# target scan with the stage-1 teacher's pseudo-boxes (run with the sample
# marked pseudo-labelled) and its loss gradient; partner = a labelled
# target scan. Adversarial Point Augmentation runs first, on the points as
# the teacher saw them (labelled frames are never perturbed); each scan is
# augmented on its own; GT sampling pastes 2 cars from the labelled
# database into the labelled frame; Point-MixUp mixes with P_am = 0.6.
# stage2_pointmix.yaml is the matching clean D_PM view. Keys: README.md.
description: TODA stage 2 (AdvMix), D_AM view, Waymo -> nuScenes
ops:
  - op: adversarial
    apply_to: primary
    score_threshold: 0.3    # KITTI: 0.2
    fraction_mode: fixed    # the paper's rho = 0.5; uniform_grid: the reference's {1/n..1}
    fraction: 0.5
    epsilon: 0.001
    min_points_to_remove: 5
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
    probability: 0.6        # P_am
    margin: 0.1
  - op: range_crop
    range: [-54, -54, -5, 54, 54, 4.8]
  - op: shuffle
