# TODA stage 1, TargetMix, with LiDAR distribution matching fed the target
# sensor INFERRED from the unlabelled target scans (`toda sensor infer`,
# docs/sensor_inference.md) instead of configs/sensors/nuscenes_hdl32e.yaml:
# the hard benchmark's diagnostic run targetmix_inferred_target. Everything
# else is stage1_targetmix.yaml's.
description: TODA stage 1 (TargetMix), Waymo -> nuScenes, LDM to the inferred target sensor
ops:
  - op: ldm
    apply_to: primary
    source: waymo_top
    target: ../sensors/inferred/synthetic_hard_target.yaml   # toda sensor infer on the hard cpu target train split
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
