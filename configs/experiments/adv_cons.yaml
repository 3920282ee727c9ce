# Table VI, row "+Adv +Cons": perturbed and clean views with L_cons, no
# MixUp, on the TargetMix teacher.
name: adv_cons
description: "Table VI: +Adv +Cons"
base: _stage2.yaml
stage1:
  checkpoint: ../../runs/experiments/polar_enhanced_matching/targetmix/checkpoints/latest.pt
stage2:
  adversarial: true
  consistency: true
  mixup: false
output_dir: ../../runs/experiments/adv_cons
