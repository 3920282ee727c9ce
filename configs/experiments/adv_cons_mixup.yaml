# Table VI, row "+Adv +Cons +MixUp": the full AdvMix on the TargetMix
# teacher (= TODA with the teacher reused).
name: adv_cons_mixup
description: "Table VI: +Adv +Cons +MixUp"
base: _stage2.yaml
stage1:
  checkpoint: ../../runs/experiments/polar_enhanced_matching/targetmix/checkpoints/latest.pt
output_dir: ../../runs/experiments/adv_cons_mixup
