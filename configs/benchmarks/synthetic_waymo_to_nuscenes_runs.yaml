# The runs of the synthetic Waymo -> nuScenes benchmark (paper Table I plus
# the Table V and VI ablations), read by bench/run_benchmark.sh through
# `toda run --plan`. The domains come from the generator config beside it
# (synthetic_waymo_to_nuscenes.yaml, unchanged); a size says how many frames
# `toda synth` writes per split and which experiment keys it overrides.
# Every run uses the same seeds (the experiments' seed: 0, labels.seed: 0).
#
#   sizes.<size>.frames.<domain>.<split>: frames `toda synth --count` writes
#   sizes.<size>.set: overrides for every run ("?key=v": only where the
#                     parent map exists)
#   runs[i].config: an experiment under configs/experiments/
#   runs[i].fractions: label fractions (one run each, named <name>_<pct>);
#                      absent: the config's own fraction, one run
#   runs[i].teacher: reuse this run's stage-1 model (stage1.checkpoint)
#                    instead of training an identical one again
generator: synthetic_waymo_to_nuscenes.yaml
sizes:
  small:                      # CPU, 2 shared cores: about 20-25 minutes; a pipeline check
    frames:
      source: {train: 16}
      target: {train: 60, val: 24}
    set:
      - model=../models/centerpoint_pillar_tiny.yaml
      - stage1.epochs=3
      - stage1.batch_size=4
      - ?stage2.epochs=1
      - ?stage2.batch_size=4
      - loader_threads=1
      - eval_batch_size=8
      - device=cpu
  medium:                     # CPU, 2 cores, about an hour: teachers trained long enough
    frames:                   # to keep pseudo-boxes (ten times small's stage-1 steps)
      source: {train: 160}
      target: {train: 200, val: 40}
    set:
      - model=../models/centerpoint_pillar_tiny.yaml
      - stage1.epochs=5
      - stage1.batch_size=4
      - ?stage2.epochs=2
      - ?stage2.batch_size=4
      - loader_threads=2
      - eval_batch_size=8
      - device=cpu
  full:                       # one H100 or H200 (the lead's GPU run)
    frames:
      source: {train: 400}
      target: {train: 600, val: 150}
    set:
      - model=../models/centerpoint_pillar_nuscenes.yaml
      - stage1.epochs=10
      - stage1.batch_size=8
      - ?stage2.epochs=5
      - ?stage2.batch_size=8
      - loader_threads=8
      - eval_batch_size=8
      - device=cuda
runs:
  # Table I: baselines and TODA at 1 % and 5 % labels.
  - {config: source_only.yaml}
  - {config: oracle.yaml}
  - {config: target_only.yaml, fractions: [0.01, 0.05]}
  - {config: co_training.yaml, fractions: [0.01, 0.05]}
  # Table V (stage 1 only, 1 %): CutMix, Polar, +Enhanced, +Matching.
  - {config: cutmix.yaml}
  - {config: polar.yaml}
  - {config: polar_enhanced.yaml}
  - {config: polar_enhanced_matching.yaml}
  - {config: ssda3d.yaml, fractions: [0.01], teacher: cutmix}
  - {config: ssda3d.yaml, fractions: [0.05]}
  - {config: toda.yaml, fractions: [0.01], teacher: polar_enhanced_matching}
  - {config: toda.yaml, fractions: [0.05]}
  # Table VI (stage 2 on the TargetMix teacher, 1 %): +Adv, +Cons; the
  # +MixUp row is toda_1pct (the same teacher and stage 2).
  - {config: adv.yaml, teacher: polar_enhanced_matching}
  - {config: adv_cons.yaml, teacher: polar_enhanced_matching}
