// Evaluation of a detector on a list of frames: batched prediction, then
// the torch-free metrics of toda_eval on the frames' own boxes as ground
// truth.
//
//  - nuScenes-style: the devkit's detection metrics (model/eval/
//    nuscenes_detection_metrics.h, the CVPR 2019 configuration: class range
//    car 50 m, ground truth with 0 points dropped, greedy centre-distance
//    matching at 0.5 / 1 / 2 / 4 m, 101-point AP, TP errors, NDS), restricted
//    to the detector's classes. Boxes are scored in each scan's own frame
//    (pose identity), so ego_translation is the box centre: distances are
//    from the LiDAR, where the devkit measures from the ego pose (the two
//    differ by the sensor's mount, which matters only for boxes near the
//    class range). Give frames with every box (not cropped to the
//    detector's range) to get the numbers `toda eval` gives.
//  - KITTI-style: AP_3D and AP_BEV, R40 (and R11), at IoU 0.7 for cars,
//    by the official procedure (model/eval/kitti_average_precision.h). The
//    frames carry no 2D boxes, occlusion or truncation, so every object is
//    easy (the domain-adaptation convention); ground truth with 0 points is
//    dropped as for nuScenes, and only boxes within the class range count.
//
// Guarantees: the metrics depend only on the predictions and the frames
// (the same boxes give the same numbers on CPU and CUDA); an empty frame
// list, frames without ids or with duplicate ids, or a prediction list of
// the wrong length throw std::invalid_argument naming what failed.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "augment/data/box.h"
#include "augment/data/frame.h"
#include "model/centerpoint.h"

namespace toda::stages {

struct EvaluationOptions {
  int batch_size = 4;          // frames per forward pass
  bool bf16_autocast = false;  // on CUDA only
};

// One class's numbers. AP values are fractions in [0, 1]; TP errors in
// metres / radians / 1 - IoU as the devkit defines them (NaN undefined).
struct ClassEvaluation {
  std::string name;                      // ObjectClass name ("car")
  std::vector<double> ap_by_distance;    // nuScenes AP at 0.5, 1, 2, 4 m
  double mean_distance_ap = 0;           // their mean
  double ate = 0, ase = 0, aoe = 0;      // nuScenes TP errors at 2 m
  double kitti_ap3d_r40 = 0;             // KITTI AP_3D R40, IoU 0.7 for cars (easy = all)
  double kitti_apbev_r40 = 0;            // KITTI AP_BEV R40
  double kitti_ap3d_r11 = 0;
  double kitti_apbev_r11 = 0;
  std::size_t num_ground_truth = 0;      // GT boxes that count (in range, > 0 points)
  std::size_t num_predictions = 0;       // predicted boxes of the class
  // The operating point of all the predictions at the TP threshold (2 m):
  // the recall they reach and the precision there (the devkit's curves,
  // 101 recall points; 0 and 0 when nothing matches).
  double max_recall = 0;
  double precision_at_max_recall = 0;
};

struct DetectionEvaluation {
  std::size_t num_frames = 0;
  std::vector<double> distance_thresholds;  // 0.5, 1, 2, 4
  std::vector<ClassEvaluation> classes;     // the detector's classes, in order
  double mean_ap = 0;                       // nuScenes mAP over those classes
  double nd_score = 0;                      // nuScenes NDS over those classes

  // The class's entry; throws std::out_of_range for a class not evaluated.
  const ClassEvaluation& at(const std::string& class_name) const;
  // {"num_frames", "mean_ap", "nd_score", "classes": {name: {"ap": {"0.5":
  //  .., ...}, "mean_distance_ap", "ate", "ase", "aoe", "kitti_ap3d_r40",
  //  "kitti_apbev_r40", "kitti_ap3d_r11", "kitti_apbev_r11",
  //  "num_ground_truth", "num_predictions", "max_recall",
  //  "precision_at_max_recall"}}}; NaN as null.
  nlohmann::ordered_json to_json() const;
  // A readable table: one row per class.
  std::string format() const;
};

// The model's boxes for every frame (eval mode, no gradients, batches of
// options.batch_size), Box3D with cls, label and score set.
std::vector<std::vector<toda::data::Box3D>> predict_frames(toda::model::CenterPointImpl& model,
                                                           const std::vector<toda::data::Frame>& frames,
                                                           const EvaluationOptions& options = {});

// Scores predictions[i] against frames[i].boxes for `class_names`.
DetectionEvaluation evaluate_predictions(const std::vector<toda::data::Frame>& frames,
                                         const std::vector<std::vector<toda::data::Box3D>>& predictions,
                                         const std::vector<std::string>& class_names);

// predict_frames + evaluate_predictions with the model's classes.
DetectionEvaluation evaluate_detector(toda::model::CenterPointImpl& model, const std::vector<toda::data::Frame>& frames,
                                      const EvaluationOptions& options = {});

}  // namespace toda::stages
