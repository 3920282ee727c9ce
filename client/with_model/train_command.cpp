#include "client/with_model/train_command.h"

#include <ATen/core/Generator.h>
#include <ATen/Context.h>
#include <spdlog/spdlog.h>

#include <exception>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "augment/augment_pipeline.h"
#include "augment/data/dataset.h"
#include "model/centerpoint.h"
#include "model/detector_config.h"
#include "worker/stages/detector_evaluation.h"
#include "worker/stages/detector_trainer.h"
#include "worker/stages/frame_dataset.h"
#include "worker/stages/sample_source.h"
#include "worker/stages/supervised_objective.h"
#include "worker/stages/train_config.h"

namespace toda::client {

namespace {

struct TrainCommandOptions {
  std::string config;
  std::string device;
  int epochs = 0;
  std::string out;
  std::string train_root;
  std::string val_root;
  long long train_limit = -1;
  long long val_limit = -1;
  bool resume = false;
  bool json = false;
};

int run_train(const TrainCommandOptions& o) {
  stages::TrainConfig config = stages::load_train_config(o.config);
  if (!o.device.empty()) config.trainer.device = o.device;
  if (o.epochs > 0) config.trainer.epochs = o.epochs;
  if (!o.train_root.empty()) stages::set_dataset_root(config.train, o.train_root);
  if (!o.val_root.empty()) {
    if (!config.val) throw std::invalid_argument("--val-root: " + o.config + " has no val split");
    stages::set_dataset_root(*config.val, o.val_root);
  }
  if (o.train_limit >= 0) config.train.limit = static_cast<std::size_t>(o.train_limit);
  if (o.val_limit >= 0 && config.val) config.val->limit = static_cast<std::size_t>(o.val_limit);
  if (!o.out.empty()) {
    config.output_dir = o.out;
    config.trainer.checkpoint_dir = stages::checkpoint_dir_of(config);
    config.trainer.log_path = stages::training_log_of(config);
  }
  config.trainer.resume = o.resume;

  model::DetectorConfig detector = model::load_detector_config(config.model_config);
  std::optional<model::OptimizerConfig> optimizer;
  if (config.lr) {
    optimizer = detector.optimizer;
    optimizer->lr = *config.lr;
  }
  config.trainer.optimizer = optimizer;

  stages::FramePreprocessing train_prep = stages::preprocessing_for(detector);
  train_prep.min_box_points = config.min_box_points;
  std::vector<data::Frame> train_frames = stages::load_frames(config.train.location, train_prep, config.train.limit);
  std::vector<data::Frame> val_frames;
  if (config.val) {
    // Ground truth keeps its 0-point boxes and the boxes beyond the detector's
    // range: the evaluation applies the devkit's rules (0 points, class range
    // 50 m for cars), as `toda eval` does on the same split. The detector
    // ignores the points outside its range.
    stages::FramePreprocessing val_prep = stages::preprocessing_for(detector);
    val_prep.crop_to_range = false;
    val_frames = stages::load_frames(config.val->location, val_prep, config.val->limit);
  }

  std::unique_ptr<stages::FrameListSource> source;
  if (!config.augment.empty()) {
    auto pipeline = std::make_shared<const augment::AugmentPipeline>(
        augment::AugmentPipeline::from_file(config.augment, train_frames));
    source = std::make_unique<stages::FrameListSource>(std::move(train_frames), pipeline, config.trainer.seed);
  } else {
    source = std::make_unique<stages::FrameListSource>(std::move(train_frames));
  }

  at::manual_seed(config.trainer.seed);
  model::CenterPoint net(detector);
  stages::SupervisedObjectiveOptions objective_options;
  objective_options.bf16_autocast = config.trainer.bf16;
  stages::SupervisedObjective objective(objective_options);
  stages::TrainerCallbacks callbacks;
  if (!val_frames.empty()) {
    callbacks.evaluate = [&](model::CenterPointImpl& m, std::uint64_t epochs_done) {
      stages::DetectionEvaluation e = stages::evaluate_detector(m, val_frames, config.evaluation);
      spdlog::info("train: val after epoch {}: car-style mAP {:.4f}, NDS {:.4f}", epochs_done, e.mean_ap,
                   e.nd_score);
      return e;
    };
  }
  spdlog::info("train: {} ({}), {} training frames, {} val frames, {} epochs of batch {} on {}", config.source,
               detector.name, source->size(), val_frames.size(), config.trainer.epochs, config.trainer.batch_size,
               config.trainer.device);
  const stages::TrainingSummary summary = stages::train_detector(*net, *source, objective, config.trainer, callbacks);

  nlohmann::ordered_json out;
  out["config"] = config.source;
  out["model"] = detector.name;
  out["steps"] = summary.steps_done;
  out["total_steps"] = summary.total_steps;
  out["wall_s"] = summary.wall_seconds;
  out["samples_per_s"] = summary.samples_per_second;
  out["checkpoint"] = summary.last_checkpoint;
  if (summary.last_loss) out["final_loss"] = summary.last_loss->total;
  if (!summary.evaluations.empty()) {
    out["val_epoch"] = summary.evaluations.back().epoch;
    out["val"] = summary.evaluations.back().metrics.to_json();
  }
  {
    const std::string path = stages::metrics_path_of(config);
    std::ofstream file(path, std::ios::trunc);
    file << out.dump(2) << "\n";
    if (!file) throw data::DatasetError("train: cannot write " + path);
  }
  if (o.json) {
    std::cout << out.dump(2) << "\n";
  } else if (!summary.evaluations.empty()) {
    std::cout << "val metrics after epoch " << summary.evaluations.back().epoch << " ("
              << summary.evaluations.back().metrics.num_frames << " frames):\n"
              << summary.evaluations.back().metrics.format();
  } else {
    std::cout << "trained " << summary.steps_done << " of " << summary.total_steps << " steps; no val split\n";
  }
  return 0;
}

}  // namespace

void add_train_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<TrainCommandOptions>();
  auto* cmd = app.add_subcommand("train", "Train a detector in this process (configs/train/*.yaml)");
  cmd->add_option("--config", options->config, "Training config YAML")->required()->check(CLI::ExistingFile);
  cmd->add_option("--device", options->device, "cpu, cuda or cuda:N (overrides the config)");
  cmd->add_option("--epochs", options->epochs, "Epochs (overrides the config)")->check(CLI::PositiveNumber);
  cmd->add_option("--out", options->out, "Output folder (overrides output_dir)");
  cmd->add_option("--train-root", options->train_root, "Training dataset root (overrides train.root)");
  cmd->add_option("--val-root", options->val_root, "Val dataset root (overrides val.root)");
  cmd->add_option("--train-limit", options->train_limit, "Training frames read (0: all)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--val-limit", options->val_limit, "Val frames read (0: all)")->check(CLI::NonNegativeNumber);
  cmd->add_flag("--resume", options->resume, "Continue from <output_dir>/checkpoints/latest.pt");
  cmd->add_flag("--json", options->json, "Print the summary and val metrics as JSON");
  cmd->callback([options, &exit_code] {
    try {
      exit_code = run_train(*options);
    } catch (const std::exception& e) {
      spdlog::error("train: {}", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace toda::client
