#include "model/eval/kitti_difficulty.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace toda::eval::kitti {

namespace {

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto lower = [](char c) { return c >= 'A' && c <= 'Z' ? static_cast<char>(c - 'A' + 'a') : c; };
    if (lower(a[i]) != lower(b[i])) return false;
  }
  return true;
}

}  // namespace

const char* difficulty_name(Difficulty d) {
  switch (d) {
    case Difficulty::kEasy:
      return "easy";
    case Difficulty::kModerate:
      return "moderate";
    case Difficulty::kHard:
      return "hard";
  }
  return "";
}

DifficultyLimits difficulty_limits(Difficulty d) {
  switch (d) {
    case Difficulty::kEasy:
      return {40, 0, 0.15};
    case Difficulty::kModerate:
      return {25, 1, 0.3};
    case Difficulty::kHard:
      return {25, 2, 0.5};
  }
  throw std::invalid_argument("unknown KITTI difficulty");
}

DifficultyMode parse_difficulty_mode(std::string_view name) {
  if (name == "auto") return DifficultyMode::kAuto;
  if (name == "kitti") return DifficultyMode::kKitti;
  if (name == "all-easy") return DifficultyMode::kAllEasy;
  throw std::invalid_argument("unknown difficulty mode '" + std::string(name) + "' (auto, kitti or all-easy)");
}

bool has_image_annotation(const data::KittiObject& object) {
  return object.bbox[3] - object.bbox[1] > 0 && object.occluded >= 0 && object.truncated >= 0;
}

DifficultyMode resolve_difficulty_mode(DifficultyMode mode,
                                       const std::vector<const std::vector<data::KittiObject>*>& ground_truth) {
  if (mode != DifficultyMode::kAuto) return mode;
  for (const auto* frame : ground_truth)
    for (const data::KittiObject& o : *frame)
      if (!o.is_dont_care() && has_image_annotation(o)) return DifficultyMode::kKitti;
  return DifficultyMode::kAllEasy;
}

bool same_class(std::string_view type, std::string_view class_name) { return iequals(type, class_name); }

bool neighbouring_class(std::string_view type, std::string_view class_name) {
  return (iequals(class_name, "car") && iequals(type, "van")) ||
         (iequals(class_name, "pedestrian") && iequals(type, "person_sitting"));
}

int ground_truth_flag(const data::KittiObject& gt, std::string_view class_name, Difficulty d, DifficultyMode mode) {
  if (mode == DifficultyMode::kAuto)
    throw std::invalid_argument("ground_truth_flag: resolve the difficulty mode first");
  int valid_class = -1;
  if (same_class(gt.type, class_name))
    valid_class = 1;
  else if (neighbouring_class(gt.type, class_name))
    valid_class = 0;
  bool ignore = false;
  if (mode == DifficultyMode::kKitti) {
    const DifficultyLimits limits = difficulty_limits(d);
    const double height = gt.bbox[3] - gt.bbox[1];
    ignore = gt.occluded > limits.max_occlusion || gt.truncated > limits.max_truncation || height <= limits.min_height;
  }
  if (valid_class == 1 && !ignore) return 0;
  if (valid_class == 0 || (ignore && valid_class == 1)) return 1;
  return -1;
}

int detection_flag(const data::KittiObject& det, std::string_view class_name, Difficulty d, DifficultyMode mode) {
  if (mode == DifficultyMode::kAuto) throw std::invalid_argument("detection_flag: resolve the difficulty mode first");
  const bool valid_class = same_class(det.type, class_name);
  if (mode == DifficultyMode::kKitti && std::abs(det.bbox[3] - det.bbox[1]) < difficulty_limits(d).min_height) return 1;
  return valid_class ? 0 : -1;
}

}  // namespace toda::eval::kitti
