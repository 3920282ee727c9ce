# Table VI, row "+Adv": stage 2 on the TargetMix teacher with adversarial
# points only (one perturbed view, L_det; no consistency, no MixUp).
# stage1.checkpoint reuses the Table V TargetMix teacher.
name: adv
description: "Table VI: +Adv"
base: _stage2.yaml
stage1:
  checkpoint: ../../runs/experiments/polar_enhanced_matching/targetmix/checkpoints/latest.pt
stage2:
  adversarial: true
  consistency: false
  mixup: false
output_dir: ../../runs/experiments/adv
