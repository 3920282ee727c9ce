# TODA: TargetMix (LDM + K = 3 polar sectors + Enhanced Mix Strategy,
# P_tm 0.2) trains the teacher; it pseudo-labels the unlabelled target with
# adversarial gradients; AdvMix (adversarial points, Point-MixUp, L_cons)
# trains the student from it. Table VI's "+Adv +Cons +MixUp" row.
name: toda
description: TargetMix + AdvMix
base: _stage2.yaml
stage1:
  variant: mix
  pipeline: ../augment/stage1_targetmix.yaml
  p_mix: 0.2
output_dir: ../../runs/experiments/toda
compare:
  source_only: ../../runs/experiments/source_only/results.json
  oracle: ../../runs/experiments/oracle/results.json
