// The nuScenes detection metrics (mAP, the TP errors mATE/mASE/mAOE/mAVE/
// mAAE and the nuScenes Detection Score) computed exactly as the official
// devkit's DetectionEval.evaluate and DetectionMetrics do, plus their
// metrics_summary.json layout.
//
// evaluate_detection(gt, pred, config):
//  1. checks the inputs as the devkit's loaders assert: both sets list the
//     same sample tokens, no prediction sample has more than
//     max_boxes_per_sample boxes, every box has ego_translation
//     (toda::data::DatasetError naming the token or box);
//  2. filters both sets (nuscenes_box_filter.h);
//  3. for each class and each distance threshold: accumulate and calc_ap;
//     at dist_th_tp: calc_tp for the five errors, except those the devkit
//     leaves undefined (NaN): orientation, velocity and attribute for
//     traffic_cone, velocity and attribute for barrier.
// Summaries, as DetectionMetrics defines them:
//   mean_dist_aps[c] = mean over thresholds of label_aps[c]
//   mean_ap          = mean over classes of mean_dist_aps
//   tp_errors[m]     = mean over classes of label_tp_errors[c][m], NaN ignored
//   tp_scores[m]     = max(0, 1 - tp_errors[m]) (0 when the error is NaN)
//   nd_score         = (mean_ap_weight * mean_ap + sum tp_scores) /
//                      (mean_ap_weight + 5)
// With the official configuration NDS = (5 mAP + sum(1 - min(1, err))) / 10.
#pragma once

#include <array>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "model/eval/nuscenes_box_filter.h"
#include "model/eval/nuscenes_detection_config.h"
#include "model/eval/nuscenes_eval_boxes.h"
#include "model/eval/nuscenes_matching.h"

namespace toda::eval::nuscenes {

// False for the (class, metric) pairs the devkit sets to NaN.
bool tp_metric_defined(const std::string& class_name, TpMetric metric);

struct DetectionMetrics {
  DetectionConfig config;
  // label_aps[c][t]: AP of config.class_range[c] at config.dist_ths[t].
  std::vector<std::vector<double>> label_aps;
  // label_tp_errors[c][m], m in kTpMetrics order; NaN where undefined.
  std::vector<std::array<double, 5>> label_tp_errors;
  double eval_time = 0;         // seconds spent matching and scoring
  nlohmann::ordered_json meta;  // the predictions' "meta" (null when absent)

  double mean_dist_ap(std::size_t class_index) const;
  double mean_ap() const;
  std::array<double, 5> tp_errors() const;
  std::array<double, 5> tp_scores() const;
  double nd_score() const;
  // The devkit's metrics_summary.json: label_aps, mean_dist_aps, mean_ap,
  // label_tp_errors, tp_errors, tp_scores, nd_score, eval_time, cfg, meta.
  // Threshold keys are written as Python writes floats ("0.5", "1.0"); NaN
  // (which Python writes as a bare NaN) becomes null.
  nlohmann::ordered_json summary_json() const;
};

// The DetectionMetricData behind the metrics: details[c][t] as label_aps.
using DetectionMetricDetails = std::vector<std::vector<DetectionMetricData>>;

// Runs the whole evaluation. `racks` enables the bike-rack rule; `details`,
// when given, receives every class's curves.
DetectionMetrics evaluate_detection(EvalBoxes gt, EvalBoxes pred, const DetectionConfig& config,
                                    const BikeRacks* racks = nullptr, DetectionMetricDetails* details = nullptr);

// The devkit's printed summary: mAP, the five mean errors, NDS, then a
// per-class table of AP and errors.
std::string format_detection_metrics(const DetectionMetrics& metrics);

}  // namespace toda::eval::nuscenes
