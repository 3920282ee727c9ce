#include "client/eval_commands.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <ctime>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "augment/data/dataset_registry.h"
#include "augment/data/nuscenes_reader.h"
#include "model/eval/kitti_average_precision.h"
#include "model/eval/kitti_eval_frames.h"
#include "model/eval/nuscenes_detection_metrics.h"
#include "model/eval/nuscenes_ground_truth.h"

namespace toda::client {

namespace {

using Clock = std::chrono::steady_clock;

// Wall and CPU seconds since construction, for the progress logs.
struct Stopwatch {
  Clock::time_point wall = Clock::now();
  std::clock_t cpu = std::clock();
  std::string elapsed() const {
    const double w = std::chrono::duration<double>(Clock::now() - wall).count();
    const double c = static_cast<double>(std::clock() - cpu) / CLOCKS_PER_SEC;
    return fmt::format("{:.2f} s ({:.2f} s CPU)", w, c);
  }
};

struct NuScenesEvalOptions {
  std::string gt;
  std::string pred;
  std::string dataroot;
  std::string version;
  std::string split = "all";
  std::string config;
  std::vector<std::string> classes;
  std::string save_gt;
  bool json = false;
};

struct KittiEvalOptions {
  std::string gt_labels;
  std::string pred;
  std::string difficulty = "auto";
  std::vector<std::string> classes;
  double min_overlap = 0;
  bool json = false;
};

int run_eval_nuscenes(const NuScenesEvalOptions& o) {
  using namespace eval::nuscenes;
  if (o.gt.empty() == o.dataroot.empty()) throw std::invalid_argument("give exactly one of --gt and --dataroot");
  DetectionConfig config = o.config.empty() ? detection_cvpr_2019() : read_detection_config(o.config);
  if (!o.classes.empty()) config = config.restricted_to(o.classes);

  const Stopwatch read_pred;
  EvalBoxes pred = read_eval_boxes(o.pred);
  spdlog::info("eval nuscenes: {} predictions over {} samples read in {}", pred.num_boxes(), pred.num_samples(),
               read_pred.elapsed());
  const Stopwatch read_gt;
  EvalBoxes gt;
  BikeRacks racks;
  const BikeRacks* use_racks = nullptr;
  if (!o.dataroot.empty()) {
    const std::string version = o.version.empty() ? data::find_nuscenes_version(o.dataroot) : o.version;
    data::NuScenesReaderOptions reader_options;
    reader_options.min_lidar_points = 0;
    const data::NuScenesReader reader(o.dataroot, version, o.split, reader_options);
    gt = load_ground_truth(reader.database(), reader.frame_ids());
    racks = load_bike_racks(reader.database(), reader.frame_ids());
    use_racks = &racks;
    // As the devkit's add_center_dist: prediction distances from the ego poses.
    for (const std::string& token : pred.sample_tokens())
      if (!reader.database().find<data::nuscenes::Sample>(token))
        throw data::DatasetError(o.pred + ": sample '" + token + "' is not in " + o.dataroot + "/" + version);
    add_center_dist(reader.database(), pred);
    if (!o.save_gt.empty()) write_eval_boxes(o.save_gt, gt);
  } else {
    gt = read_eval_boxes(o.gt);
  }
  spdlog::info("eval nuscenes: {} ground-truth boxes over {} samples loaded in {}", gt.num_boxes(), gt.num_samples(),
               read_gt.elapsed());
  const Stopwatch scoring;
  const DetectionMetrics metrics = evaluate_detection(std::move(gt), std::move(pred), config, use_racks);
  spdlog::info("eval nuscenes: filtered, matched and scored in {}", scoring.elapsed());
  if (o.json)
    std::cout << metrics.summary_json().dump(2) << "\n";
  else
    std::cout << format_detection_metrics(metrics);
  return 0;
}

int run_eval_kitti(const KittiEvalOptions& o) {
  using namespace eval::kitti;
  EvalOptions options;
  options.difficulty_mode = parse_difficulty_mode(o.difficulty);
  options.classes = o.classes;
  options.min_overlap = o.min_overlap;
  const Stopwatch watch;
  const std::vector<EvalFrame> frames = read_eval_frames(o.gt_labels, o.pred);
  const EvalResult result = evaluate_kitti(frames, options);
  spdlog::info(
      "eval kitti: {} frames in {}; difficulties: {}", frames.size(), watch.elapsed(),
      result.difficulty_mode == DifficultyMode::kAllEasy ? "every object easy (no image annotation)" : "KITTI");
  if (o.json)
    std::cout << result.to_json().dump(2) << "\n";
  else
    std::cout << result.format();
  return 0;
}

template <typename Options, typename Run>
void run_guarded(const char* name, const std::shared_ptr<Options>& options, Run run, int& exit_code) {
  try {
    exit_code = run(*options);
  } catch (const std::exception& e) {
    spdlog::error("eval {}: {}", name, e.what());
    exit_code = 1;
  }
}

}  // namespace

void add_eval_commands(CLI::App& app, int& exit_code) {
  auto* eval_cmd = app.add_subcommand("eval", "Score detections with the nuScenes or KITTI metrics");
  eval_cmd->require_subcommand(1);

  auto nu = std::make_shared<NuScenesEvalOptions>();
  auto* nus = eval_cmd->add_subcommand(
      "nuscenes", "nuScenes detection metrics (mAP over 0.5/1/2/4 m, TP errors, NDS), as the official devkit");
  nus->add_option("--pred", nu->pred, "Predictions: the detection results JSON ({\"results\": {token: [boxes]}})")
      ->required();
  nus->add_option("--gt", nu->gt,
                  "Ground truth in the same layout, each box with ego_translation and num_pts (DetectionBox)");
  nus->add_option("--dataroot", nu->dataroot, "Ground truth from a nuScenes dataroot instead of --gt");
  nus->add_option("--version", nu->version, "With --dataroot: the table folder (default: the only v1.0-*)");
  nus->add_option("--split", nu->split, "With --dataroot: 'all' or a file of scene names (default all)");
  nus->add_option("--save-gt", nu->save_gt, "With --dataroot: also write the ground truth as --gt JSON here");
  nus->add_option("--config", nu->config, "A devkit detection config JSON (default detection_cvpr_2019)");
  nus->add_option("--classes", nu->classes, "Evaluate only these classes (e.g. car); means run over them")
      ->delimiter(',');
  nus->add_flag("--json", nu->json, "Print metrics_summary.json");
  nus->callback([nu, &exit_code] { run_guarded("nuscenes", nu, run_eval_nuscenes, exit_code); });

  auto ki = std::make_shared<KittiEvalOptions>();
  auto* kit = eval_cmd->add_subcommand(
      "kitti", "KITTI AP_3D and AP_BEV (R40 and R11, easy/moderate/hard), as the official devkit");
  kit->add_option("--gt-labels", ki->gt_labels, "Folder of ground-truth label files (<frame>.txt)")->required();
  kit->add_option("--pred", ki->pred, "Folder of result files (<frame>.txt, score as the 16th value)")->required();
  kit->add_option("--difficulty", ki->difficulty,
                  "auto (every object easy when no label has image annotation), kitti or all-easy")
      ->check(CLI::IsMember({"auto", "kitti", "all-easy"}));
  kit->add_option("--classes", ki->classes, "Classes (car, pedestrian, cyclist, van, person_sitting, truck)")
      ->delimiter(',');
  kit->add_option("--min-overlap", ki->min_overlap, "IoU threshold for every class (default: KITTI's 0.7 / 0.5)")
      ->check(CLI::Range(0.0, 1.0));
  kit->add_flag("--json", ki->json, "Print {class: {3d: {easy_R40, ...}, bev: {...}}} in percent");
  kit->callback([ki, &exit_code] { run_guarded("kitti", ki, run_eval_kitti, exit_code); });
}

}  // namespace toda::client
