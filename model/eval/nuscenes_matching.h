// The core of the nuScenes detection metric, step for step as the devkit's
// nuscenes/eval/detection/algo.py defines it: greedy matching of one
// class's predictions to ground truth by BEV centre distance, the
// precision/recall curve and the true-positive errors interpolated at 101
// recall points (DetectionMetricData), and calc_ap / calc_tp over them.
//
// accumulate(gt, pred, class, dist_th):
//  - predictions of the class are visited in descending detection_score;
//    ties go to the box that comes later in the predictions (sample order,
//    then box order), which is what the devkit's reversed ascending sort
//    of (score, index) pairs does;
//  - each takes the nearest untaken ground-truth box of the class in its
//    sample (the first of equally near ones) and is a true positive when
//    that distance is below dist_th (strictly);
//  - precision and confidence are numpy.interp'ed at recall
//    0, 0.01, ..., 1 (right of the last recall: 0); each TP error
//    (translation = centre distance, velocity = L2 of the velocity
//    difference, scale = 1 - aligned 3D IoU, orientation = smallest yaw
//    difference, with period pi for barriers, attribute = 1 - accuracy,
//    NaN when the ground truth has no attribute) is cumulatively averaged
//    ignoring NaN (all NaN: 1) and interpolated against the confidence;
//  - no ground truth of the class, or no match at all, gives
//    no_predictions(): precision 0, every error 1.
// calc_ap: mean over recall points above min_recall of
//   max(0, precision - min_precision), divided by 1 - min_precision.
// calc_tp: mean error from the first recall point above min_recall up to
//   the last point with a non-zero confidence (the maximum recall reached);
//   1 when that maximum is not above min_recall.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "model/eval/nuscenes_eval_boxes.h"

namespace toda::eval::nuscenes {

inline constexpr int kNumRecallPoints = 101;  // DetectionMetricData.nelem

// The five TP metrics, in the devkit's TP_METRICS order.
enum class TpMetric { kTrans, kScale, kOrient, kVel, kAttr };
inline constexpr std::array<TpMetric, 5> kTpMetrics = {TpMetric::kTrans, TpMetric::kScale, TpMetric::kOrient,
                                                       TpMetric::kVel, TpMetric::kAttr};
// "trans_err", "scale_err", "orient_err", "vel_err", "attr_err".
const char* tp_metric_name(TpMetric metric);

struct DetectionMetricData {
  using Curve = std::array<double, kNumRecallPoints>;
  Curve recall{}, precision{}, confidence{};
  Curve trans_err{}, vel_err{}, scale_err{}, orient_err{}, attr_err{};

  static DetectionMetricData no_predictions();
  const Curve& errors(TpMetric metric) const;
  // Index of the last non-zero confidence (0 when there is none).
  int max_recall_ind() const;
  double max_recall() const { return recall[max_recall_ind()]; }
};

// Matches one class of `pred` against `gt` at several thresholds, sorting
// and indexing the boxes once. Boxes are used as given (filter them first).
class ClassAccumulator {
 public:
  ClassAccumulator(const EvalBoxes& gt, const EvalBoxes& pred, std::string class_name);
  DetectionMetricData operator()(double dist_th) const;
  int num_gt() const { return static_cast<int>(gt_.size()); }

 private:
  struct Gt {
    double x, y;
    const EvalBox* box;
  };
  std::string class_name_;
  std::vector<Gt> gt_;                       // of the class, grouped by sample
  std::vector<std::size_t> gt_begin_;        // per GT sample: first index into gt_ (size samples + 1)
  std::vector<const EvalBox*> preds_;        // of the class, in matching order
  std::vector<std::ptrdiff_t> pred_sample_;  // GT sample index of each prediction, -1 if none
};

DetectionMetricData accumulate(const EvalBoxes& gt, const EvalBoxes& pred, const std::string& class_name,
                               double dist_th);
double calc_ap(const DetectionMetricData& md, double min_recall, double min_precision);
double calc_tp(const DetectionMetricData& md, double min_recall, TpMetric metric);

// The devkit's error functions (nuscenes/eval/common/utils.py).
double center_distance(const EvalBox& gt, const EvalBox& pred);
double velocity_l2(const EvalBox& gt, const EvalBox& pred);
double scale_iou(const EvalBox& gt, const EvalBox& pred);
double quaternion_yaw(const Eigen::Vector4d& wxyz);
// Signed smallest difference x - y modulo `period`, as utils.angle_diff.
double angle_diff(double x, double y, double period);
double yaw_diff(const EvalBox& gt, const EvalBox& pred, double period);
// 1 or 0 by attribute equality; NaN when the ground truth has no attribute.
double attr_acc(const EvalBox& gt, const EvalBox& pred);
// Cumulative mean ignoring NaN; 0 before the first number; all ones when
// every value is NaN.
std::vector<double> cummean(const std::vector<double>& x);

}  // namespace toda::eval::nuscenes
