#include "model/eval/nuscenes_detection_config.h"

#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "augment/data/dataset.h"
#include "augment/data/nuscenes_categories.h"
#include "augment/data/nuscenes_file_io.h"

namespace toda::eval::nuscenes {

namespace {

using data::DatasetError;
// ordered: class_range keeps the file's class order, as Python's dict does.
using json = nlohmann::ordered_json;

}  // namespace

std::vector<std::string> DetectionConfig::class_names() const {
  std::vector<std::string> out;
  out.reserve(class_range.size());
  for (const auto& [name, range] : class_range) out.push_back(name);
  return out;
}

double DetectionConfig::range_of(std::string_view detection_name) const {
  for (const auto& [name, range] : class_range)
    if (name == detection_name) return range;
  return -1;
}

void DetectionConfig::validate() const {
  const auto fail = [](const std::string& what) { throw std::invalid_argument("detection config: " + what); };
  if (class_range.empty()) fail("class_range is empty");
  for (std::size_t i = 0; i < class_range.size(); ++i) {
    const auto& [name, range] = class_range[i];
    if (!data::nuscenes::is_detection_name(name)) fail("class_range: unknown detection name '" + name + "'");
    for (std::size_t k = 0; k < i; ++k)
      if (class_range[k].first == name) fail("class_range: '" + name + "' is listed twice");
    if (!(std::isfinite(range) && range > 0)) fail("class_range['" + name + "'] must be a positive distance");
  }
  if (dist_ths.empty()) fail("dist_ths is empty");
  bool tp_listed = false;
  for (double th : dist_ths) {
    if (!(std::isfinite(th) && th > 0)) fail("dist_ths must be positive distances");
    tp_listed = tp_listed || th == dist_th_tp;
  }
  if (!tp_listed) fail("dist_th_tp (" + std::to_string(dist_th_tp) + ") must be one of dist_ths");
  if (!(min_recall >= 0 && min_recall <= 1)) fail("min_recall must lie in [0, 1]");
  if (!(min_precision >= 0 && min_precision < 1)) fail("min_precision must lie in [0, 1)");
  if (max_boxes_per_sample < 1) fail("max_boxes_per_sample must be positive");
  if (!(std::isfinite(mean_ap_weight) && mean_ap_weight >= 0)) fail("mean_ap_weight must be finite and >= 0");
}

DetectionConfig DetectionConfig::restricted_to(const std::vector<std::string>& classes) const {
  DetectionConfig out = *this;
  out.class_range.clear();
  for (const std::string& name : classes) {
    const double range = range_of(name);
    if (range < 0) throw std::invalid_argument("detection config: class '" + name + "' is not evaluated");
    out.class_range.emplace_back(name, range);
  }
  out.validate();
  return out;
}

DetectionConfig detection_cvpr_2019() {
  DetectionConfig c;
  c.class_range = {
      {"car", 50},        {"truck", 50},      {"bus", 50},     {"trailer", 50},      {"construction_vehicle", 50},
      {"pedestrian", 40}, {"motorcycle", 40}, {"bicycle", 40}, {"traffic_cone", 30}, {"barrier", 30}};
  c.dist_ths = {0.5, 1.0, 2.0, 4.0};
  c.dist_th_tp = 2.0;
  c.min_recall = 0.1;
  c.min_precision = 0.1;
  c.max_boxes_per_sample = 500;
  c.mean_ap_weight = 5;
  return c;
}

DetectionConfig parse_detection_config(std::string_view json_text, const std::string& source) {
  json doc;
  try {
    doc = json::parse(json_text.begin(), json_text.end());
  } catch (const json::exception& e) {
    throw DatasetError(source + ": invalid JSON: " + e.what());
  }
  const auto fail = [&](const std::string& key, const std::string& problem) -> void {
    throw DatasetError(source + ": key '" + key + "': " + problem);
  };
  if (!doc.is_object()) throw DatasetError(source + ": expected a JSON object");
  const auto number = [&](const char* key) {
    if (!doc.contains(key)) fail(key, "missing");
    if (!doc[key].is_number()) fail(key, "expected a number");
    return doc[key].get<double>();
  };
  DetectionConfig c;
  if (!doc.contains("class_range") || !doc["class_range"].is_object()) fail("class_range", "expected an object");
  for (const auto& [name, range] : doc["class_range"].items()) {
    if (!range.is_number()) fail("class_range." + name, "expected a number");
    c.class_range.emplace_back(name, range.get<double>());
  }
  if (!doc.contains("dist_fcn") || !doc["dist_fcn"].is_string()) fail("dist_fcn", "expected a string");
  if (doc["dist_fcn"].get<std::string>() != "center_distance")
    fail("dist_fcn", "only 'center_distance' is defined for detection");
  if (!doc.contains("dist_ths") || !doc["dist_ths"].is_array()) fail("dist_ths", "expected an array");
  for (const auto& th : doc["dist_ths"]) {
    if (!th.is_number()) fail("dist_ths", "expected numbers");
    c.dist_ths.push_back(th.get<double>());
  }
  c.dist_th_tp = number("dist_th_tp");
  c.min_recall = number("min_recall");
  c.min_precision = number("min_precision");
  if (!doc.contains("max_boxes_per_sample") || !doc["max_boxes_per_sample"].is_number_integer())
    fail("max_boxes_per_sample", "expected an integer");
  const auto max_boxes = doc["max_boxes_per_sample"].get<std::int64_t>();
  if (max_boxes < 1 || max_boxes > 1000000000) fail("max_boxes_per_sample", "out of range");
  c.max_boxes_per_sample = static_cast<int>(max_boxes);
  c.mean_ap_weight = number("mean_ap_weight");
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    throw DatasetError(source + ": " + e.what());
  }
  return c;
}

DetectionConfig read_detection_config(const std::string& path) {
  return parse_detection_config(data::nuscenes::read_file_bytes(path), path);
}

nlohmann::ordered_json detection_config_json(const DetectionConfig& config) {
  nlohmann::ordered_json ranges = nlohmann::ordered_json::object();
  for (const auto& [name, range] : config.class_range) ranges[name] = range;
  return {{"class_range", ranges},
          {"dist_fcn", "center_distance"},
          {"dist_ths", config.dist_ths},
          {"dist_th_tp", config.dist_th_tp},
          {"min_recall", config.min_recall},
          {"min_precision", config.min_precision},
          {"max_boxes_per_sample", config.max_boxes_per_sample},
          {"mean_ap_weight", config.mean_ap_weight}};
}

}  // namespace toda::eval::nuscenes
