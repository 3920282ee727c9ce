// The settings of the nuScenes detection evaluation: the devkit's
// DetectionConfig (nuscenes/eval/detection/configs/detection_cvpr_2019.json),
// as a plain struct.
//
// Guarantees: detection_cvpr_2019() is the official configuration (class
// ranges car/truck/bus/trailer/construction_vehicle 50 m, pedestrian/
// motorcycle/bicycle 40 m, traffic_cone/barrier 30 m; centre distance
// thresholds 0.5/1/2/4 m; TP metrics at 2 m; min recall and min precision
// 0.1; at most 500 boxes per sample; mAP weight 5). validate() and
// parse_detection_config() reject what the devkit asserts against (unknown
// classes, a TP threshold that is not one of the thresholds, min_precision
// outside [0, 1), min_recall outside [0, 1]) plus non-finite or non-positive
// values: validate() with std::invalid_argument, the parser with
// toda::data::DatasetError naming the file and the key.
//
// Unlike the devkit, class_range may list a subset of the ten classes: the
// evaluation then covers only those classes (mAP, TP errors and NDS average
// over them), which is how car-only results ("car AP / NDS") are computed.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace toda::eval::nuscenes {

struct DetectionConfig {
  // Evaluated classes in order, each with its maximum ego distance (m, BEV,
  // exclusive). Order is the order of every per-class output.
  std::vector<std::pair<std::string, double>> class_range;
  std::vector<double> dist_ths;  // BEV centre-distance match thresholds (m)
  double dist_th_tp = 2.0;       // the threshold whose matches give the TP errors
  double min_recall = 0.1;
  double min_precision = 0.1;
  int max_boxes_per_sample = 500;
  double mean_ap_weight = 5;

  std::vector<std::string> class_names() const;
  // The maximum distance of a class, or a negative value if it is not evaluated.
  double range_of(std::string_view detection_name) const;
  // Throws std::invalid_argument for an invalid configuration.
  void validate() const;
  // Only these classes (in the given order); throws for a class not in class_range.
  DetectionConfig restricted_to(const std::vector<std::string>& classes) const;
};

// The official configuration.
DetectionConfig detection_cvpr_2019();

// The devkit's JSON layout ({"class_range": {...}, "dist_fcn":
// "center_distance", "dist_ths": [...], ...}); `source` names the file in
// errors (DatasetError). dist_fcn must be "center_distance".
DetectionConfig parse_detection_config(std::string_view json_text, const std::string& source);
DetectionConfig read_detection_config(const std::string& path);
// What DetectionConfig.serialize() writes (the "cfg" of metrics_summary.json).
nlohmann::ordered_json detection_config_json(const DetectionConfig& config);

}  // namespace toda::eval::nuscenes
