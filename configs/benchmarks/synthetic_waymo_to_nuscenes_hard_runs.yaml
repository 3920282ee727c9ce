# The runs of the hard synthetic Waymo -> nuScenes benchmark (paper Tables
# I, V, VI and VII), read by bench/run_benchmark.sh --benchmark
# hard through `toda run --plan`. The domains come from the generator config
# beside it; the keys are those of synthetic_waymo_to_nuscenes_runs.yaml
# (sizes.<size>.only: the runs of that size, all when absent;
# runs[i].name and runs[i].set: a run's own name and overrides;
# runs[i].teacher "x_{pct}": the run x of the same fraction), plus
# `comparisons`: the paired differences over seeds that the seeds
# table prints (each [run, baseline]: the paper's claim that run beats
# baseline). Fixed before any adaptation method ran on it.
#
# `bench/run_benchmark.sh --benchmark hard --seed S` trains every run with
# seed S and the label split's seed S, so that seeds vary both the training
# and the labelled frames, and pairs of runs of one seed share both.
generator: synthetic_waymo_to_nuscenes_hard.yaml
sizes:
  cpu:                        # 2 CPU cores, under 20 minutes: a pipeline check, not a result
    only: [source_only, oracle, co_training_1pct, cutmix, polar_enhanced_matching, ssda3d_1pct, toda_1pct]
    frames:
      source: {train: 24}
      target: {train: 100, val: 24}
    set:
      - model=../models/centerpoint_pillar_tiny.yaml
      - stage1.epochs=2
      - stage1.batch_size=4
      - ?stage2.epochs=1
      - ?stage2.batch_size=4
      - loader_threads=2
      - eval_batch_size=8
      - device=cpu
  gpu:                        # one H100 or H200: 1 % = 20 labelled target frames
    frames:
      source: {train: 2000}
      target: {train: 2000, val: 300}
    set:
      - model=../models/centerpoint_pillar_nuscenes.yaml
      - stage1.epochs=4
      - stage1.batch_size=8
      - ?stage2.epochs=2
      - ?stage2.batch_size=8
      - loader_threads=14
      - eval_batch_size=16
      - eval_every_epochs=1     # the learning curves in every run's train.jsonl
      - device=cuda
runs:
  # Table I: the references first (the benchmark's gap), then the methods at
  # 0.5, 1, 5 and 10 % labels.
  - {config: source_only.yaml}
  - {config: oracle.yaml}
  - {config: co_training.yaml, fractions: [0.01, 0.005, 0.05, 0.1]}
  # Table V (stage 1 only, 1 %): CutMix, Polar, +Enhanced, +Matching.
  - {config: cutmix.yaml}
  - {config: polar_enhanced_matching.yaml}
  - {config: ssda3d.yaml, fractions: [0.01], teacher: cutmix}
  - {config: toda.yaml, fractions: [0.01], teacher: polar_enhanced_matching}
  - {config: polar.yaml}
  - {config: polar_enhanced.yaml}
  # Table VI (stage 2 on the TargetMix teacher, 1 %): +Adv, +Cons; +MixUp is toda_1pct.
  - {config: adv.yaml, teacher: polar_enhanced_matching}
  - {config: adv_cons.yaml, teacher: polar_enhanced_matching}
  # Table I at 0.5, 5 and 10 %, each on the stage-1 run of its fraction
  # (Figure 3: first and second stage over the fractions).
  - {config: cutmix.yaml, fractions: [0.005, 0.05, 0.1]}
  - {config: polar_enhanced_matching.yaml, fractions: [0.005, 0.05, 0.1]}
  - {config: ssda3d.yaml, fractions: [0.005, 0.05, 0.1], teacher: "cutmix_{pct}"}
  - {config: toda.yaml, fractions: [0.005, 0.05, 0.1], teacher: "polar_enhanced_matching_{pct}"}
  - {config: target_only.yaml, fractions: [0.01, 0.05]}
  # Table VII (1 %): (a) the first stage at P_tm in {0.2, 0.4, 0.6} (0.2 is
  # polar_enhanced_matching); (b) TODA at P_am in {0.2, 0.4, 0.6} on the
  # P_tm = 0.2 teacher (0.6 is toda_1pct).
  - {config: polar_enhanced_matching.yaml, name: targetmix_ptm0p4, set: [stage1.p_mix=0.4]}
  - {config: polar_enhanced_matching.yaml, name: targetmix_ptm0p6, set: [stage1.p_mix=0.6]}
  - {config: toda.yaml, name: toda_pam0p2, teacher: polar_enhanced_matching, set: [labels.fraction=0.01, stage2.p_am=0.2]}
  - {config: toda.yaml, name: toda_pam0p4, teacher: polar_enhanced_matching, set: [labels.fraction=0.01, stage2.p_am=0.4]}
  # Diagnostics, added on 2026-12-20 AFTER the 1 % rows of seeds 0-2 came in
  # (bench/RESULTS.md, "seeds 0, 1 and 2"): they change no run above and
  # no part of the benchmark, and their results are read as diagnostics,
  # never as Table rows. LiDAR distribution matching cost the TargetMix
  # teacher 10 AP there, and no stage 1 had flattened at 4 epochs:
  # (a) TODA's stage 2 on the TargetMix teacher without matching;
  # (b) the three stage-1 variants with 8 epochs instead of 4.
  - {config: toda.yaml, name: toda_on_polar_enhanced, teacher: polar_enhanced, set: [labels.fraction=0.01]}
  - {config: cutmix.yaml, name: cutmix_8ep, set: [stage1.epochs=8]}
  - {config: polar_enhanced.yaml, name: polar_enhanced_8ep, set: [stage1.epochs=8]}
  - {config: polar_enhanced_matching.yaml, name: targetmix_8ep, set: [stage1.epochs=8]}
  # Diagnostic, added on 2026-12-20 AFTER every result above (issue 23):
  # LiDAR distribution matching fed the target sensor that `toda sensor
  # infer` estimated from 20 unlabelled target train scans
  # (configs/sensors/inferred/synthetic_hard_target.yaml) instead of the
  # sensor YAML; the TargetMix teacher and TODA on it. It changes no run
  # above and no part of the benchmark; read against
  # polar_enhanced_matching and toda_1pct, never as a Table row.
  - {config: polar_enhanced_matching_inferred_target.yaml, name: targetmix_inferred_target}
  - {config: toda.yaml, name: toda_inferred_target, teacher: targetmix_inferred_target, set: [labels.fraction=0.01]}
comparisons:
  - [toda_1pct, ssda3d_1pct]
  - [toda_0p5pct, ssda3d_0p5pct]
  - [toda_5pct, ssda3d_5pct]
  - [toda_10pct, ssda3d_10pct]
  - [ssda3d_1pct, co_training_1pct]
  - [co_training_1pct, source_only]
  - [polar, cutmix]
  - [polar_enhanced, polar]
  - [polar_enhanced_matching, polar_enhanced]
  - [adv, polar_enhanced_matching]
  - [adv_cons, adv]
  - [toda_1pct, adv_cons]
  # the diagnostics'
  - [toda_on_polar_enhanced, ssda3d_1pct]
  - [toda_on_polar_enhanced, toda_1pct]
  - [targetmix_8ep, polar_enhanced_8ep]
  - [polar_enhanced_8ep, cutmix_8ep]
  - [targetmix_inferred_target, polar_enhanced_matching]
  - [toda_inferred_target, toda_1pct]
