// Which KITTI objects count for one class and difficulty: the official
// devkit's clean_data (evaluate_object.cpp; the same rules as the widely
// used Python port kitti_object_eval_python/eval.py).
//
// Difficulties (an easy object also counts for moderate and hard):
//   easy      2D box height > 40 px, occlusion <= 0, truncation <= 0.15
//   moderate  height > 25 px, occlusion <= 1, truncation <= 0.30
//   hard      height > 25 px, occlusion <= 2, truncation <= 0.50
// Ground truth flags (class names compared case-insensitively):
//    0  the class and within the difficulty: must be found
//    1  ignored: the class but too hard, or the neighbouring class
//       (Van for Car, Person_sitting for Pedestrian): matching it is
//       neither a TP nor an FP
//   -1  any other type, DontCare included: not looked at
// Detection flags: -1 another class; 1 ignored when its 2D box is lower
// than the difficulty's minimum height (strictly; |bottom - top|); else 0.
// DontCare regions matter only to the 2D-box metric, which toda does not
// compute: for BEV and 3D overlaps the devkits never match them.
//
// Every-object-easy mode (DifficultyMode::kAllEasy): for datasets scored
// with the KITTI metric that have no 2D boxes, occlusion or truncation, every
// object of the class passes every difficulty and no detection is ignored
// for its height, so easy = moderate = hard, as the domain-adaptation
// literature does (it fills such labels with a [0, 0, 50, 50] box,
// truncation 0 and occlusion 0). kAuto picks it when no ground-truth object
// (other than DontCare) carries image annotation: see has_image_annotation.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "augment/data/kitti_label.h"

namespace toda::eval::kitti {

enum class Difficulty { kEasy = 0, kModerate = 1, kHard = 2 };
inline constexpr std::array<Difficulty, 3> kDifficulties = {Difficulty::kEasy, Difficulty::kModerate,
                                                            Difficulty::kHard};
const char* difficulty_name(Difficulty d);  // "easy", "moderate", "hard"

struct DifficultyLimits {
  double min_height;  // pixels
  int max_occlusion;
  double max_truncation;
};
DifficultyLimits difficulty_limits(Difficulty d);

enum class DifficultyMode { kAuto, kKitti, kAllEasy };
// "auto", "kitti", "all-easy"; std::invalid_argument otherwise.
DifficultyMode parse_difficulty_mode(std::string_view name);

// True when the object has the fields KITTI's difficulties need: a 2D box
// of positive height and non-negative occlusion and truncation (result
// files and converted datasets write -1 for unknown ones).
bool has_image_annotation(const data::KittiObject& object);

// kAllEasy or kKitti: kAuto becomes kAllEasy exactly when no ground-truth
// object other than DontCare in `ground_truth` has image annotation.
DifficultyMode resolve_difficulty_mode(DifficultyMode mode,
                                       const std::vector<const std::vector<data::KittiObject>*>& ground_truth);

// True when `type` is `class_name`, ignoring case.
bool same_class(std::string_view type, std::string_view class_name);
// True when `type` is the neighbouring class of `class_name` (Van for Car,
// Person_sitting for Pedestrian), ignoring case.
bool neighbouring_class(std::string_view type, std::string_view class_name);

// The flags above, one per object; mode must be resolved (kKitti or kAllEasy).
int ground_truth_flag(const data::KittiObject& gt, std::string_view class_name, Difficulty d, DifficultyMode mode);
int detection_flag(const data::KittiObject& det, std::string_view class_name, Difficulty d, DifficultyMode mode);

}  // namespace toda::eval::kitti
