// KITTI 3D object detection AP (AP_BEV and AP_3D, R40 and R11), by the
// official procedure of the KITTI devkit's evaluate_object (and of its
// Python port kitti_object_eval_python, which OpenPCDet uses):
//
//  1. For each frame, class and difficulty, flag the objects
//     (kitti_difficulty.h) and match: each counted or ignored ground-truth
//     object, in file order, takes the unassigned detection with the
//     highest score whose overlap exceeds min_overlap (strictly); matches
//     to a counted object with a counted detection are true positives.
//  2. get_thresholds: sort those TP scores in descending order and pick,
//     for the 41 recall targets 0, 1/40, ..., 1, the score whose recall
//     (i + 1) / num_gt is nearest, walking forward (every score can serve
//     one target only). With few ground-truth objects this yields fewer
//     than 41 thresholds, so even perfect detections of n < 41 objects
//     score (n - 1) / 40 in R40: the definition, kept as is.
//  3. At each threshold, match again with detections below it ignored,
//     now taking the highest-overlap counted detection (an ignored one only
//     if there is none), and count TP, FP (unassigned counted detections)
//     and FN over all frames; precision = TP / (TP + FP).
//  4. The precision envelope (each point the maximum to its right, over
//     41 points, zero past the last threshold), then
//     AP_R40 = sum of points 1..40 / 40 and AP_R11 = sum of points
//     0, 4, ..., 40 / 11 (the 11 recall positions 0, 0.1, ..., 1).
//
// Overlaps are exact rotated IoUs from toda::data geometry: camera_box maps
// a camera-frame object onto an ordinary Box3D (x, z, -y axes; a proper
// rotation), so BEV and 3D IoU are those of the camera-frame boxes. Default
// min_overlap (both BEV and 3D) is 0.7 for Car, Van and Truck and 0.5 for
// Pedestrian, Person_sitting and Cyclist, KITTI's official values.
#pragma once

#include <array>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "augment/data/box.h"
#include "augment/data/kitti_label.h"
#include "model/eval/kitti_difficulty.h"

namespace toda::eval::kitti {

inline constexpr int kNumSamplePoints = 41;

// The classes KITTI evaluates, in the devkit's order (lower case).
const std::vector<std::string>& kitti_class_names();
// KITTI's official minimum overlap of a class (0.7 or 0.5); invalid_argument
// for a class not in kitti_class_names().
double default_min_overlap(const std::string& class_name);

// One frame: ground-truth labels and detections (which need scores).
struct EvalFrame {
  std::string id;
  std::vector<data::KittiObject> ground_truth;
  std::vector<data::KittiObject> detections;
};

struct EvalOptions {
  DifficultyMode difficulty_mode = DifficultyMode::kAuto;
  // Classes to evaluate (lower case, from kitti_class_names()); empty: every
  // class that occurs among the ground truth or the detections.
  std::vector<std::string> classes;
  // Overrides of default_min_overlap (same for BEV and 3D); <= 0: default.
  double min_overlap = 0;
};

enum class OverlapKind { kBev, k3d };

struct MetricResult {
  // Precision envelope per difficulty.
  std::array<std::array<double, kNumSamplePoints>, 3> precision{};
  std::array<double, 3> ap_r40{}, ap_r11{};  // fractions in [0, 1]
};

struct ClassResult {
  std::string name;
  double min_overlap = 0;
  std::array<int, 3> num_ground_truth{};  // counted objects per difficulty
  MetricResult bev, box3d;
};

struct EvalResult {
  DifficultyMode difficulty_mode = DifficultyMode::kKitti;  // as resolved
  std::vector<ClassResult> classes;

  // {"car": {"3d": {"easy_R40": .., "moderate_R40": .., "hard_R40": ..,
  //  "easy_R11": .., ...}, "bev": {...}}, ...} in percent.
  nlohmann::ordered_json to_json() const;
  // A readable table, one row per class and metric.
  std::string format() const;
};

// The box of a camera-frame object in axes (x_cam, z_cam, -y_cam): centre
// (x, z, -y + h/2), size (l, w, h), heading -rotation_y.
data::Box3D camera_box(const data::KittiObject& object);

// Step 2 on its own.
std::vector<double> get_thresholds(std::vector<double> tp_scores, int num_ground_truth);
// Step 4 on its own: AP from a precision envelope.
double ap_r40(const std::array<double, kNumSamplePoints>& precision);
double ap_r11(const std::array<double, kNumSamplePoints>& precision);

// Detections without a score, or a class outside kitti_class_names(), throw
// std::invalid_argument naming the frame (and line).
EvalResult evaluate_kitti(const std::vector<EvalFrame>& frames, const EvalOptions& options = {});

}  // namespace toda::eval::kitti
