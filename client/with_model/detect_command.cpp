#include "client/with_model/detect_command.h"

#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "augment/data/dataset.h"
#include "augment/data/dataset_registry.h"
#include "augment/data/kitti_calib.h"
#include "augment/data/kitti_dataset.h"
#include "augment/data/kitti_results.h"
#include "augment/data/nuscenes_reader.h"
#include "augment/data/nuscenes_results.h"
#include "model/centerpoint.h"
#include "model/checkpoint.h"
#include "model/detector_config.h"
#include "model/eval/nuscenes_eval_boxes.h"
#include "model/eval/nuscenes_ground_truth.h"
#include "worker/stages/detector_evaluation.h"
#include "worker/stages/detector_trainer.h"
#include "worker/stages/frame_dataset.h"
#include "worker/stages/train_config.h"

namespace toda::client {

namespace {

struct DetectOptions {
  std::string config;
  std::string checkpoint;
  std::string data;
  std::string format;
  std::string out;
  std::string device = "cpu";
  int batch_size = 4;
  std::size_t limit = 0;
};

// FORMAT:ROOT[:SPLIT]
data::DatasetLocation parse_data_spec(const std::string& spec) {
  const std::size_t first = spec.find(':');
  if (first == std::string::npos || first == 0 || first + 1 == spec.size())
    throw std::invalid_argument("--data '" + spec + "': expected FORMAT:ROOT[:SPLIT]");
  data::DatasetLocation loc;
  loc.kind = data::parse_dataset_kind(spec.substr(0, first));
  const std::string rest = spec.substr(first + 1);
  const std::size_t second = rest.find(':');
  loc.root = rest.substr(0, second);
  if (second != std::string::npos) loc.split = rest.substr(second + 1);
  if (loc.split.empty()) {
    if (loc.kind == data::DatasetKind::kNuScenes) loc.split = "all";
    if (loc.kind == data::DatasetKind::kKitti) loc.split = "val";
  }
  return loc;
}

// A model config, or a training config naming one.
std::string model_config_path(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw data::DatasetError(path + ": " + e.what());
  }
  if (root.IsMap() && root["train"] && root["model"]) return stages::load_train_config(path).model_config;
  return path;
}

void write_nuscenes(const DetectOptions& o, const data::DatasetReader& reader, const std::vector<data::Frame>& frames,
                    const std::vector<std::vector<data::Box3D>>& boxes) {
  data::nuscenes::Results results;
  results.meta.use_lidar = true;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    std::vector<data::nuscenes::Detection> dets =
        data::nuscenes::detections_from_boxes(frames[i].frame_id, boxes[i], frames[i].pose);
    for (data::nuscenes::Detection& d : dets) d.ego_translation = d.box.translation - frames[i].pose.translation();
    results.detections[frames[i].frame_id] = std::move(dets);
  }
  eval::nuscenes::EvalBoxes eval_boxes = eval::nuscenes::eval_boxes_from_results(results, o.out);
  if (const auto* nus = dynamic_cast<const data::NuScenesReader*>(&reader))
    eval::nuscenes::add_center_dist(nus->database(), eval_boxes);  // distances from the ego poses
  eval::nuscenes::write_eval_boxes(o.out, eval_boxes);
}

void write_kitti(const DetectOptions& o, const data::DatasetReader& reader, const std::vector<data::Frame>& frames,
                 const std::vector<std::vector<data::Box3D>>& boxes) {
  const auto* kitti = dynamic_cast<const data::KittiReader*>(&reader);
  const data::KittiCalib fallback = data::default_kitti_calib();
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const data::KittiCalib calib = kitti ? kitti->read_calib(frames[i].frame_id) : fallback;
    data::write_kitti_results(o.out, frames[i].frame_id, boxes[i], calib);
  }
}

int run_detect(const DetectOptions& o) {
  if (o.format != "nuscenes" && o.format != "kitti")
    throw std::invalid_argument("--format must be nuscenes or kitti, got '" + o.format + "'");
  const model::DetectorConfig config = model::load_detector_config(model_config_path(o.config));
  model::CenterPoint net(config);
  model::load_checkpoint(o.checkpoint, *net, nullptr, config.name);
  net->to(stages::parse_training_device(o.device));

  const data::DatasetLocation location = parse_data_spec(o.data);
  const std::unique_ptr<data::DatasetReader> reader = data::open_dataset_reader(location);
  const std::vector<data::Frame> frames = stages::load_frames(location, stages::preprocessing_for(config), o.limit);
  stages::EvaluationOptions eval;
  eval.batch_size = o.batch_size;
  eval.bf16_autocast = o.device != "cpu";
  const std::vector<std::vector<data::Box3D>> boxes = stages::predict_frames(*net, frames, eval);
  std::size_t count = 0;
  for (const auto& b : boxes) count += b.size();
  if (o.format == "nuscenes")
    write_nuscenes(o, *reader, frames, boxes);
  else
    write_kitti(o, *reader, frames, boxes);
  spdlog::info("detect: {} boxes over {} frames written to {}", count, frames.size(), o.out);
  return 0;
}

}  // namespace

void add_detect_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<DetectOptions>();
  auto* cmd = app.add_subcommand("detect", "Run a trained detector over a dataset and write results files");
  cmd->add_option("--config", options->config, "Detector config (configs/models/*.yaml) or a training config")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--checkpoint", options->checkpoint, "Checkpoint (.pt) of that detector")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--data", options->data, "Dataset FORMAT:ROOT[:SPLIT] (kitti, nuscenes, waymo)")->required();
  cmd->add_option("--format", options->format, "Results format")
      ->required()
      ->check(CLI::IsMember({"nuscenes", "kitti"}));
  cmd->add_option("--out", options->out, "nuscenes: the results JSON; kitti: the results folder")->required();
  cmd->add_option("--device", options->device, "cpu, cuda or cuda:N");
  cmd->add_option("--batch-size", options->batch_size, "Frames per forward pass")->check(CLI::PositiveNumber);
  cmd->add_option("--limit", options->limit, "Frames read (0: all)");
  cmd->callback([options, &exit_code] {
    try {
      exit_code = run_detect(*options);
    } catch (const std::exception& e) {
      spdlog::error("detect: {}", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace toda::client
