#include "model/eval/nuscenes_matching.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "model/eval/numpy_interp.h"

namespace toda::eval::nuscenes {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// numpy.linspace(0, 1, 101): i * 0.01, with the end point exactly 1.
const std::vector<double>& recall_points() {
  static const std::vector<double> points = [] {
    std::vector<double> r(kNumRecallPoints);
    const double step = 1.0 / (kNumRecallPoints - 1);
    for (int i = 0; i < kNumRecallPoints; ++i) r[i] = static_cast<double>(i) * step;
    r.back() = 1.0;
    return r;
  }();
  return points;
}

// Python's float modulo: the result takes the sign of the divisor.
double python_mod(double a, double b) {
  double m = std::fmod(a, b);
  if (m != 0) {
    if ((b < 0) != (m < 0)) m += b;
  } else {
    m = std::copysign(0.0, b);
  }
  return m;
}

template <typename T>
std::vector<T> reversed(std::vector<T> v) {
  std::reverse(v.begin(), v.end());
  return v;
}

void copy_curve(const std::vector<double>& from, DetectionMetricData::Curve& to) {
  std::copy(from.begin(), from.end(), to.begin());
}

// The devkit's 101 recall points' worth of interpolated TP errors.
void interpolate_errors(const std::vector<double>& errors, const std::vector<double>& match_conf,
                        const DetectionMetricData::Curve& confidence, DetectionMetricData::Curve& out) {
  const std::vector<double> x = reversed(std::vector<double>(confidence.begin(), confidence.end()));
  const std::vector<double> y = numpy_interp(x, reversed(match_conf), reversed(cummean(errors)));
  copy_curve(reversed(y), out);
}

}  // namespace

const char* tp_metric_name(TpMetric metric) {
  switch (metric) {
    case TpMetric::kTrans:
      return "trans_err";
    case TpMetric::kScale:
      return "scale_err";
    case TpMetric::kOrient:
      return "orient_err";
    case TpMetric::kVel:
      return "vel_err";
    case TpMetric::kAttr:
      return "attr_err";
  }
  return "";
}

DetectionMetricData DetectionMetricData::no_predictions() {
  DetectionMetricData md;
  copy_curve(recall_points(), md.recall);
  md.precision.fill(0);
  md.confidence.fill(0);
  for (Curve* c : {&md.trans_err, &md.vel_err, &md.scale_err, &md.orient_err, &md.attr_err}) c->fill(1);
  return md;
}

const DetectionMetricData::Curve& DetectionMetricData::errors(TpMetric metric) const {
  switch (metric) {
    case TpMetric::kTrans:
      return trans_err;
    case TpMetric::kScale:
      return scale_err;
    case TpMetric::kOrient:
      return orient_err;
    case TpMetric::kVel:
      return vel_err;
    case TpMetric::kAttr:
      return attr_err;
  }
  throw std::invalid_argument("unknown TP metric");
}

int DetectionMetricData::max_recall_ind() const {
  for (int i = kNumRecallPoints - 1; i >= 0; --i)
    if (confidence[i] != 0) return i;
  return 0;
}

double center_distance(const EvalBox& gt, const EvalBox& pred) {
  const double dx = pred.translation.x() - gt.translation.x();
  const double dy = pred.translation.y() - gt.translation.y();
  return std::sqrt(dx * dx + dy * dy);
}

double velocity_l2(const EvalBox& gt, const EvalBox& pred) {
  const double dx = pred.velocity.x() - gt.velocity.x();
  const double dy = pred.velocity.y() - gt.velocity.y();
  return std::sqrt(dx * dx + dy * dy);
}

double scale_iou(const EvalBox& gt, const EvalBox& pred) {
  const Eigen::Vector3d& a = gt.size;
  const Eigen::Vector3d& b = pred.size;
  const double intersection = std::min(a[0], b[0]) * std::min(a[1], b[1]) * std::min(a[2], b[2]);
  const double volume_gt = a[0] * a[1] * a[2];
  const double volume_pred = b[0] * b[1] * b[2];
  return intersection / (volume_gt + volume_pred - intersection);
}

double quaternion_yaw(const Eigen::Vector4d& wxyz) {
  Eigen::Vector4d q = wxyz;
  const double sum_of_squares = q.squaredNorm();
  if (!(std::abs(1.0 - sum_of_squares) < 1e-14) && sum_of_squares > 0) q /= std::sqrt(sum_of_squares);
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  // The first column of the rotation matrix: where the box's x axis points.
  const double r00 = w * w + x * x - y * y - z * z;
  const double r10 = 2 * (x * y + w * z);
  return std::atan2(r10, r00);
}

double angle_diff(double x, double y, double period) {
  double diff = python_mod(x - y + period / 2, period) - period / 2;
  if (diff > kPi) diff -= 2 * kPi;
  return diff;
}

double yaw_diff(const EvalBox& gt, const EvalBox& pred, double period) {
  return std::abs(angle_diff(quaternion_yaw(gt.rotation), quaternion_yaw(pred.rotation), period));
}

double attr_acc(const EvalBox& gt, const EvalBox& pred) {
  if (gt.attribute_name.empty()) return kNaN;
  return gt.attribute_name == pred.attribute_name ? 1.0 : 0.0;
}

std::vector<double> cummean(const std::vector<double>& x) {
  const bool all_nan = std::all_of(x.begin(), x.end(), [](double v) { return std::isnan(v); });
  if (all_nan) return std::vector<double>(x.size(), 1.0);
  std::vector<double> out(x.size());
  double sum = 0;
  std::size_t count = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!std::isnan(x[i])) {
      sum += x[i];
      ++count;
    }
    out[i] = count ? sum / static_cast<double>(count) : 0.0;
  }
  return out;
}

ClassAccumulator::ClassAccumulator(const EvalBoxes& gt, const EvalBoxes& pred, std::string class_name)
    : class_name_(std::move(class_name)) {
  gt_begin_.reserve(gt.num_samples() + 1);
  for (std::size_t s = 0; s < gt.num_samples(); ++s) {
    gt_begin_.push_back(gt_.size());
    for (const EvalBox& b : gt.boxes(s))
      if (b.detection_name == class_name_) gt_.push_back({b.translation.x(), b.translation.y(), &b});
  }
  gt_begin_.push_back(gt_.size());

  std::vector<const EvalBox*> listed;  // pred_boxes.all order
  std::vector<std::ptrdiff_t> listed_sample;
  for (std::size_t s = 0; s < pred.num_samples(); ++s) {
    const auto gt_sample = gt.find(pred.sample_tokens()[s]);
    for (const EvalBox& b : pred.boxes(s)) {
      if (b.detection_name != class_name_) continue;
      listed.push_back(&b);
      listed_sample.push_back(gt_sample ? static_cast<std::ptrdiff_t>(*gt_sample) : -1);
    }
  }
  std::vector<std::size_t> order(listed.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const double sa = listed[a]->detection_score, sb = listed[b]->detection_score;
    return sa > sb || (sa == sb && a > b);
  });
  preds_.reserve(order.size());
  pred_sample_.reserve(order.size());
  for (std::size_t i : order) {
    preds_.push_back(listed[i]);
    pred_sample_.push_back(listed_sample[i]);
  }
}

DetectionMetricData ClassAccumulator::operator()(double dist_th) const {
  if (gt_.empty()) return DetectionMetricData::no_predictions();
  const std::size_t n = preds_.size();
  std::vector<char> taken(gt_.size(), 0);
  std::vector<double> tp(n), fp(n), conf(n);
  std::vector<double> trans, vel, scale, orient, attr, match_conf;
  const double period = class_name_ == "barrier" ? kPi : 2 * kPi;
  double tp_sum = 0, fp_sum = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const EvalBox& p = *preds_[k];
    double min_dist = std::numeric_limits<double>::infinity();
    std::ptrdiff_t match = -1;
    if (pred_sample_[k] >= 0) {
      const double px = p.translation.x(), py = p.translation.y();
      const std::size_t end = gt_begin_[pred_sample_[k] + 1];
      for (std::size_t j = gt_begin_[pred_sample_[k]]; j < end; ++j) {
        if (taken[j]) continue;
        const double dx = px - gt_[j].x, dy = py - gt_[j].y;
        const double d = std::sqrt(dx * dx + dy * dy);
        if (d < min_dist) {
          min_dist = d;
          match = static_cast<std::ptrdiff_t>(j);
        }
      }
    }
    if (min_dist < dist_th) {
      taken[match] = 1;
      tp_sum += 1;
      const EvalBox& g = *gt_[match].box;
      trans.push_back(center_distance(g, p));
      vel.push_back(velocity_l2(g, p));
      scale.push_back(1 - scale_iou(g, p));
      orient.push_back(yaw_diff(g, p, period));
      attr.push_back(1 - attr_acc(g, p));
      match_conf.push_back(p.detection_score);
    } else {
      fp_sum += 1;
    }
    tp[k] = tp_sum;
    fp[k] = fp_sum;
    conf[k] = p.detection_score;
  }
  if (match_conf.empty()) return DetectionMetricData::no_predictions();

  const double npos = static_cast<double>(gt_.size());
  std::vector<double> precision(n), recall(n);
  for (std::size_t k = 0; k < n; ++k) {
    precision[k] = tp[k] / (fp[k] + tp[k]);
    recall[k] = tp[k] / npos;
  }
  DetectionMetricData md;
  copy_curve(recall_points(), md.recall);
  copy_curve(numpy_interp(recall_points(), recall, precision, precision.front(), 0.0), md.precision);
  copy_curve(numpy_interp(recall_points(), recall, conf, conf.front(), 0.0), md.confidence);
  interpolate_errors(trans, match_conf, md.confidence, md.trans_err);
  interpolate_errors(vel, match_conf, md.confidence, md.vel_err);
  interpolate_errors(scale, match_conf, md.confidence, md.scale_err);
  interpolate_errors(orient, match_conf, md.confidence, md.orient_err);
  interpolate_errors(attr, match_conf, md.confidence, md.attr_err);
  return md;
}

DetectionMetricData accumulate(const EvalBoxes& gt, const EvalBoxes& pred, const std::string& class_name,
                               double dist_th) {
  return ClassAccumulator(gt, pred, class_name)(dist_th);
}

double calc_ap(const DetectionMetricData& md, double min_recall, double min_precision) {
  if (!(min_precision >= 0 && min_precision < 1)) throw std::invalid_argument("calc_ap: min_precision not in [0, 1)");
  if (!(min_recall >= 0 && min_recall <= 1)) throw std::invalid_argument("calc_ap: min_recall not in [0, 1]");
  const int first = static_cast<int>(std::nearbyint(100 * min_recall)) + 1;        // excludes the min recall bin
  if (first >= kNumRecallPoints) return std::numeric_limits<double>::quiet_NaN();  // numpy: mean of nothing
  double sum = 0;
  for (int i = first; i < kNumRecallPoints; ++i) sum += std::max(0.0, md.precision[i] - min_precision);
  return sum / (kNumRecallPoints - first) / (1.0 - min_precision);
}

double calc_tp(const DetectionMetricData& md, double min_recall, TpMetric metric) {
  const int first = static_cast<int>(std::nearbyint(100 * min_recall)) + 1;  // excludes the error at min recall
  const int last = md.max_recall_ind();
  if (last < first) return 1.0;
  const auto& errors = md.errors(metric);
  double sum = 0;
  for (int i = first; i <= last; ++i) sum += errors[i];
  return sum / (last - first + 1);
}

}  // namespace toda::eval::nuscenes
