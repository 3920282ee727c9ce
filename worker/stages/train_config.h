// The YAML of a single-process training run (`toda train --config
// configs/train/<x>.yaml`; every key in configs/train/README.md): the
// detector config, the train and val splits, the augmentation pipeline, the
// trainer's options and the output folder. Loaded and validated in one
// place; relative paths resolve against the YAML file's folder, and a
// nuScenes split file against its dataroot (worker/stages/dataset_spec.h).
//
//   model: ../models/centerpoint_pillar_tiny.yaml
//   train: {format: waymo, root: ../../data/synth/waymo, split: training, limit: 0}
//   val:   {format: waymo, root: ..., split: validation}      # optional
//   augment: ../augment/source_only.yaml                      # optional
//   min_box_points: 1        # training boxes need this many points
//   epochs: 20
//   batch_size: 4
//   lr: 0.003                # optional: overrides the model's optimizer.lr
//   seed: 0
//   device: cpu              # cpu | cuda | cuda:N
//   bf16: true
//   loader_threads: 1
//   checkpoint_every_steps: 0
//   eval_every_epochs: 0
//   eval_batch_size: 4
//   output_dir: ../../runs/x # checkpoints/, train.jsonl, metrics.json
//
// Errors: an unreadable file, bad YAML, an unknown or missing key, a wrong
// type or an out-of-range value throw toda::data::DatasetError naming the
// file, the line and the key.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "worker/stages/dataset_spec.h"
#include "worker/stages/detector_evaluation.h"
#include "worker/stages/detector_trainer.h"

namespace toda::stages {

struct TrainConfig {
  std::string source;          // the YAML file (or the `where` of parsed text)
  std::string model_config;    // the detector YAML, resolved
  DatasetSpec train;
  std::optional<DatasetSpec> val;
  std::string augment;         // the augmentation pipeline YAML, resolved; empty: none
  int min_box_points = 1;
  std::optional<double> lr;    // overrides the detector config's optimizer.lr
  TrainerOptions trainer;      // epochs, batch_size, seed, device, bf16, loader_threads,
                               // checkpoint_every_steps, eval_every_epochs (paths set from output_dir)
  EvaluationOptions evaluation;
  std::string output_dir;      // resolved
};

TrainConfig load_train_config(const std::string& yaml_path);
// `where` names the text in errors; relative paths resolve against base_dir.
TrainConfig parse_train_config_text(const std::string& yaml_text, const std::string& where,
                                    const std::string& base_dir);

// The run's files under output_dir.
std::string checkpoint_dir_of(const TrainConfig& config);   // <output_dir>/checkpoints
std::string training_log_of(const TrainConfig& config);     // <output_dir>/train.jsonl
std::string metrics_path_of(const TrainConfig& config);     // <output_dir>/metrics.json

}  // namespace toda::stages
