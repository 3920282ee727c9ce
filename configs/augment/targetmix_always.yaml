# TargetMix on every sample (P_tm = 1), without the global augmentations:
# the docs' TargetMix picture and quick looks at the mix. Inputs as
# stage1_targetmix.yaml.
description: LDM + TargetMix on every sample (pictures)
ops:
  - op: ldm
    source: waymo_top
    target: nuscenes_hdl32e
  - op: intensity_normalization
    apply_to: [primary, partner]
  - op: target_mix
    with: partner
    k: 3
    width_deg: 90
    p_tm: 1.0
