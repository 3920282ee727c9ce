# Co-training: supervised on the labelled source and the labelled target
# together (N_s + N_tl samples), no mixing, no conversion.
name: co_training
description: source + labelled target, no mixing
base: _base.yaml
stage1:
  variant: co_training
  pipeline: ../augment/stage1_targetmix.yaml
  ldm: false
output_dir: ../../runs/experiments/co_training
compare:
  source_only: ../../runs/experiments/source_only/results.json
  oracle: ../../runs/experiments/oracle/results.json
