#include "model/eval/nuscenes_detection_metrics.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "augment/data/dataset.h"
#include "augment/data/nuscenes_json_fields.h"

namespace toda::eval::nuscenes {

namespace {

using data::DatasetError;
using data::nuscenes::quote_for_error;
using ordered_json = nlohmann::ordered_json;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void check_inputs(const EvalBoxes& gt, const EvalBoxes& pred, const DetectionConfig& config) {
  for (const std::string& token : pred.sample_tokens())
    if (!gt.find(token))
      throw DatasetError(pred.source + ": sample " + quote_for_error(token) + " is not in the ground truth (" +
                         gt.source + "); both must list the same samples");
  for (const std::string& token : gt.sample_tokens())
    if (!pred.find(token))
      throw DatasetError(pred.source + ": sample " + quote_for_error(token) + " of the ground truth (" + gt.source +
                         ") is missing; list every sample, with [] when nothing was detected");
  for (std::size_t s = 0; s < pred.num_samples(); ++s)
    if (pred.boxes(s).size() > static_cast<std::size_t>(config.max_boxes_per_sample))
      throw DatasetError(pred.source + ": results[" + quote_for_error(pred.sample_tokens()[s]) +
                         "]: " + std::to_string(pred.boxes(s).size()) + " boxes; at most " +
                         std::to_string(config.max_boxes_per_sample) + " per sample are allowed");
}

// Python's repr of a float, as json.dump writes a dict's float keys.
std::string python_float_key(double v) {
  std::string s = nlohmann::json(v).dump();
  if (s.find_first_of(".eE") == std::string::npos && s.find("inf") == std::string::npos) s += ".0";
  return s;
}

// NaN as JSON null (what nlohmann would print anyway), so readers of the
// object see it too.
ordered_json number_or_null(double v) { return std::isnan(v) ? ordered_json(nullptr) : ordered_json(v); }

}  // namespace

bool tp_metric_defined(const std::string& class_name, TpMetric metric) {
  if (class_name == "traffic_cone")
    return metric != TpMetric::kAttr && metric != TpMetric::kVel && metric != TpMetric::kOrient;
  if (class_name == "barrier") return metric != TpMetric::kAttr && metric != TpMetric::kVel;
  return true;
}

double DetectionMetrics::mean_dist_ap(std::size_t c) const {
  const auto& aps = label_aps.at(c);
  double sum = 0;
  for (double ap : aps) sum += ap;
  return sum / static_cast<double>(aps.size());
}

double DetectionMetrics::mean_ap() const {
  double sum = 0;
  for (std::size_t c = 0; c < label_aps.size(); ++c) sum += mean_dist_ap(c);
  return sum / static_cast<double>(label_aps.size());
}

std::array<double, 5> DetectionMetrics::tp_errors() const {
  std::array<double, 5> out{};
  for (std::size_t m = 0; m < 5; ++m) {
    double sum = 0;
    int count = 0;
    for (const auto& errors : label_tp_errors)
      if (!std::isnan(errors[m])) {
        sum += errors[m];
        ++count;
      }
    out[m] = count ? sum / count : kNaN;
  }
  return out;
}

std::array<double, 5> DetectionMetrics::tp_scores() const {
  std::array<double, 5> out{};
  const auto errors = tp_errors();
  // Python's max(0.0, 1 - nan) is 0.0.
  for (std::size_t m = 0; m < 5; ++m) out[m] = std::isnan(errors[m]) ? 0.0 : std::max(0.0, 1.0 - errors[m]);
  return out;
}

double DetectionMetrics::nd_score() const {
  const auto scores = tp_scores();
  double total = config.mean_ap_weight * mean_ap();
  double score_sum = 0;
  for (double s : scores) score_sum += s;
  total += score_sum;
  return total / (config.mean_ap_weight + static_cast<double>(scores.size()));
}

ordered_json DetectionMetrics::summary_json() const {
  const auto names = config.class_names();
  ordered_json aps = ordered_json::object(), mean_aps = ordered_json::object(), tps = ordered_json::object();
  for (std::size_t c = 0; c < names.size(); ++c) {
    ordered_json per_th = ordered_json::object();
    for (std::size_t t = 0; t < config.dist_ths.size(); ++t)
      per_th[python_float_key(config.dist_ths[t])] = number_or_null(label_aps[c][t]);
    aps[names[c]] = std::move(per_th);
    mean_aps[names[c]] = number_or_null(mean_dist_ap(c));
    ordered_json per_metric = ordered_json::object();
    for (std::size_t m = 0; m < 5; ++m)
      per_metric[tp_metric_name(kTpMetrics[m])] = number_or_null(label_tp_errors[c][m]);
    tps[names[c]] = std::move(per_metric);
  }
  ordered_json errors = ordered_json::object(), scores = ordered_json::object();
  const auto e = tp_errors();
  const auto s = tp_scores();
  for (std::size_t m = 0; m < 5; ++m) {
    errors[tp_metric_name(kTpMetrics[m])] = number_or_null(e[m]);
    scores[tp_metric_name(kTpMetrics[m])] = s[m];
  }
  ordered_json out = ordered_json::object();
  out["label_aps"] = std::move(aps);
  out["mean_dist_aps"] = std::move(mean_aps);
  out["mean_ap"] = number_or_null(mean_ap());
  out["label_tp_errors"] = std::move(tps);
  out["tp_errors"] = std::move(errors);
  out["tp_scores"] = std::move(scores);
  out["nd_score"] = number_or_null(nd_score());
  out["eval_time"] = eval_time;
  out["cfg"] = detection_config_json(config);
  out["meta"] = meta;
  return out;
}

DetectionMetrics evaluate_detection(EvalBoxes gt, EvalBoxes pred, const DetectionConfig& config, const BikeRacks* racks,
                                    DetectionMetricDetails* details) {
  config.validate();
  check_inputs(gt, pred, config);
  filter_eval_boxes(gt, config, racks);
  filter_eval_boxes(pred, config, racks);

  const auto start = std::chrono::steady_clock::now();
  DetectionMetrics metrics;
  metrics.config = config;
  metrics.meta = pred.meta;
  if (details) details->clear();
  for (const auto& [class_name, range] : config.class_range) {
    const ClassAccumulator accumulate(gt, pred, class_name);
    std::vector<double> aps;
    std::vector<DetectionMetricData> curves;
    std::array<double, 5> errors{};
    for (double th : config.dist_ths) {
      DetectionMetricData md = accumulate(th);
      aps.push_back(calc_ap(md, config.min_recall, config.min_precision));
      if (th == config.dist_th_tp)
        for (std::size_t m = 0; m < 5; ++m)
          errors[m] =
              tp_metric_defined(class_name, kTpMetrics[m]) ? calc_tp(md, config.min_recall, kTpMetrics[m]) : kNaN;
      if (details) curves.push_back(std::move(md));
    }
    metrics.label_aps.push_back(std::move(aps));
    metrics.label_tp_errors.push_back(errors);
    if (details) details->push_back(std::move(curves));
  }
  metrics.eval_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return metrics;
}

std::string format_detection_metrics(const DetectionMetrics& metrics) {
  static constexpr const char* kShort[5] = {"mATE", "mASE", "mAOE", "mAVE", "mAAE"};
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "mAP: %.4f\n", metrics.mean_ap());
  out += line;
  const auto errors = metrics.tp_errors();
  for (std::size_t m = 0; m < 5; ++m) {
    std::snprintf(line, sizeof line, "%s: %.4f\n", kShort[m], errors[m]);
    out += line;
  }
  std::snprintf(line, sizeof line, "NDS: %.4f\nEval time: %.1fs\n\nPer-class results:\n", metrics.nd_score(),
                metrics.eval_time);
  out += line;
  std::snprintf(line, sizeof line, "%-20s\t%-6s\t%-6s\t%-6s\t%-6s\t%-6s\t%-6s\n", "Object Class", "AP", "ATE", "ASE",
                "AOE", "AVE", "AAE");
  out += line;
  const auto names = metrics.config.class_names();
  for (std::size_t c = 0; c < names.size(); ++c) {
    const auto& e = metrics.label_tp_errors[c];
    // kTpMetrics order is trans, scale, orient, vel, attr, as the columns.
    std::snprintf(line, sizeof line, "%-20s\t%-6.3f\t%-6.3f\t%-6.3f\t%-6.3f\t%-6.3f\t%-6.3f\n", names[c].c_str(),
                  metrics.mean_dist_ap(c), e[0], e[1], e[2], e[3], e[4]);
    out += line;
  }
  return out;
}

}  // namespace toda::eval::nuscenes
