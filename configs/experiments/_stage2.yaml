# The AdvMix stage-2 settings TODA and its Table VI ablations share: the
# two views' pipelines, lambda = 1 (the paper; the reference code's 0.1 is
# `lambda: 0.1`), the paper's L2 pair term, P_am = 0.6 from the pipelines.
base: _base.yaml
stage2:
  am_pipeline: ../augment/stage2_advmix.yaml
  pm_pipeline: ../augment/stage2_pointmix.yaml
  adversarial: true
  consistency: true
  mixup: true
  lambda: 1.0
  consistency_term: paper_l2    # reference_l1_sq: the code's L1 centre + squared size
  match_gate_m2: 1.0
  labelled_probability: 0.3
  epochs: 20
  batch_size: 4
