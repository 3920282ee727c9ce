# TODA stage 1, TargetMix (Waymo -> nuScenes). Inputs: primary = a labelled
# source scan (source[i mod N_s]), partner = a labelled target scan
# (target[i mod N_tl]). Order as the reference: LiDAR distribution matching
# (the paper's offline D_S -> D'_S), each scan augmented on its own,
# intensity normalised, the two mixed, then cropped and shuffled.
# P_tm: 0.2 is the ablation's best (1% labels); the reference uses 0.5 at
# 5% and 10%, 0.3 for nuScenes -> KITTI. Keys: configs/augment/README.md.
description: TODA stage 1 (TargetMix), Waymo -> nuScenes
ops:
  - op: ldm
    apply_to: primary
    source: waymo_top
    target: nuscenes_hdl32e
    mode: beam_matching     # ratio: the paper's plain 4x rows, 2x columns
    min_points: 1
  - op: random_flip
    apply_to: [primary, partner]
    axes: [x, y]
    probability: 0.5
  - op: random_rotation
    apply_to: [primary, partner]
    range_deg: [-45, 45]
  - op: random_scaling
    apply_to: [primary, partner]
    range: [0.9, 1.1]
  - op: intensity_normalization
    apply_to: [primary, partner]
    tanh: auto
  - op: target_mix
    with: partner
    k: 3
    width_deg: 90
    p_tm: 0.2
    enhanced: true          # Enhanced Mix Strategy: boxes cut by a boundary go with their points
    paste: true             # collision-checked instance paste of the target's boxes
    polar_mix: false        # true: the original PolarMix (one 180-degree sector), an ablation
    unmixed: source         # a sample that does not mix is the converted source scan (the paper)
  - op: range_crop
    range: [-54, -54, -5, 54, 54, 4.8]
  - op: shuffle
