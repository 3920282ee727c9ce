// DetectorConfig: every parameter of the CenterPoint-pillar detector, as
// plain structs whose tree mirrors the module tree and the YAML file
// (configs/models/*.yaml). Loaded and validated in one place; the modules take
// their own sub-struct and nothing else.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "model/point_filter.h"

namespace toda::model {

struct PillarEncoderConfig {
  std::array<float, 2> pillar_size{0.2f, 0.2f};  // metres in x and y; one pillar spans the full z range
  std::vector<int> filters{64};                   // output width of each PFN layer
  bool use_absolute_xyz = true;                   // per-point xyz in the features
  double bn_eps = 1e-3;
  double bn_momentum = 0.01;
};

struct BevBackboneConfig {
  std::vector<int> layer_nums{3, 5, 5};      // extra 3x3 convs per level after its (strided) first conv
  std::vector<int> layer_strides{2, 2, 2};
  std::vector<int> num_filters{64, 128, 256};
  std::vector<double> upsample_strides{0.5, 1, 2};  // < 1 means a strided conv down, as OpenPCDet
  std::vector<int> num_upsample_filters{128, 128, 128};
  double bn_eps = 1e-3;
  double bn_momentum = 0.01;
};

struct CenterHeadConfig {
  std::vector<std::vector<std::string>> tasks{{"car"}};  // class names per task (ObjectClass names)
  int shared_conv_channels = 64;
  int head_conv_channels = 64;
  int num_head_convs = 2;  // convs per branch, the last one producing the outputs
  bool with_velocity = false;
  bool use_bias_before_norm = true;  // the 3x3 convs followed by BN also carry a bias (OpenPCDet's USE_BIAS_BEFORE_NORM)
  double heatmap_init_bias = -2.19;
  double bn_eps = 1e-3;
  double bn_momentum = 0.01;
};

struct TargetConfig {
  int out_size_factor = 4;   // BEV grid cells per head-output cell
  double gaussian_overlap = 0.1;
  int min_radius = 2;
  int max_objects = 500;
};

struct LossConfig {
  double cls_weight = 1.0;
  double loc_weight = 0.25;
  // Per regression channel: center(2), center_z(1), dim(3), rot(2)[, vel(2)].
  std::vector<double> code_weights{1, 1, 1, 1, 1, 1, 1, 1};
};

struct PostProcessConfig {
  int max_pre_nms = 1000;        // top-K cells per task before NMS
  double score_threshold = 0.1;
  double nms_iou_threshold = 0.2;
  int max_post_nms = 83;
  std::array<float, 6> post_center_range{-61.2f, -61.2f, -10.f, 61.2f, 61.2f, 10.f};
};

struct OptimizerConfig {
  double lr = 1e-3;               // peak LR of the one cycle
  double weight_decay = 0.01;     // decoupled (AdamW-style)
  std::array<double, 2> moms{0.95, 0.85};
  double pct_start = 0.4;
  double div_factor = 10;
  double final_div_factor = 1e4;  // end LR = lr / div_factor / final_div_factor
  double grad_norm_clip = 10;
};

struct DetectorConfig {
  std::string name;
  PointCloudRange point_cloud_range{-51.2f, -51.2f, -5.f, 51.2f, 51.2f, 3.f};
  PillarEncoderConfig encoder;
  BevBackboneConfig backbone;
  CenterHeadConfig head;
  TargetConfig targets;
  LossConfig loss;
  PostProcessConfig post_process;
  OptimizerConfig optimizer;

  // Every class name of every task, in task order: class index c + 1 in
  // DetectionBatch::gt_boxes is class_names()[c].
  std::vector<std::string> class_names() const;
  // The BEV pillar grid: {nx, ny} = range extent / pillar size, rounded.
  std::array<int, 2> grid_size() const;
  // The head's output grid {W, H} = grid_size() / targets.out_size_factor
  // (validated to be what the backbone produces).
  std::array<int, 2> out_grid_size() const;
  // Channels of every regression map of a task, in HeadOutput order:
  // center 2, center_z 1, dim 3, rot 2 (+ vel 2): 8 or 10.
  int regression_channels() const { return head.with_velocity ? 10 : 8; }
};

// The backbone's output {W, H} for an input grid {nx, ny}: the size every
// deblock must produce. Throws std::invalid_argument (naming `where`) when
// the levels do not line up, so that a bad config fails at load, not in
// the first forward pass.
std::array<int, 2> backbone_output_size(const BevBackboneConfig& backbone, std::array<int, 2> grid,
                                        const std::string& where);

// Checks every constraint of the config (load_detector_config calls it);
// for configs built in code. Throws std::invalid_argument naming the key.
void validate_detector_config(const DetectorConfig& config, const std::string& where);

// Reads and validates a config YAML (layout: configs/models/README.md).
// Throws std::invalid_argument naming the file and the offending key.
DetectorConfig load_detector_config(const std::string& yaml_path);
DetectorConfig parse_detector_config_text(const std::string& yaml_text, const std::string& where);

}  // namespace toda::model
