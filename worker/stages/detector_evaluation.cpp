#include "worker/stages/detector_evaluation.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "augment/data/kitti_box_conversion.h"
#include "augment/data/kitti_calib.h"
#include "augment/data/nuscenes_categories.h"
#include "augment/data/nuscenes_results.h"
#include "model/bf16_autocast.h"
#include "model/detection_batch.h"
#include "model/detector_training.h"
#include "model/eval/kitti_average_precision.h"
#include "model/eval/nuscenes_detection_metrics.h"

namespace toda::stages {

namespace {

namespace nus = toda::eval::nuscenes;
namespace kit = toda::eval::kitti;

nlohmann::ordered_json number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

std::string threshold_key(double t) {
  std::ostringstream s;
  s << t;
  std::string k = s.str();
  if (k.find('.') == std::string::npos) k += ".0";  // as Python writes floats
  return k;
}

bool has_class(const std::vector<std::string>& names, const toda::data::Box3D& box) {
  return std::find(names.begin(), names.end(), toda::data::to_string(box.cls)) != names.end();
}

// The detection name a class is scored under.
std::string detection_name_of(const std::string& class_name) {
  toda::data::Box3D probe;
  probe.cls = toda::data::parse_object_class(class_name);
  const std::optional<std::string> name = toda::data::nuscenes::detection_name_for_box(probe);
  if (!name) throw std::invalid_argument("evaluation: class '" + class_name + "' has no nuScenes detection name");
  return *name;
}

// The KITTI class a toda class is scored as, or "" when KITTI has none.
std::string kitti_name_of(const std::string& class_name) {
  for (const std::string& k : kit::kitti_class_names())
    if (k == class_name) return k;
  return "";
}

// Boxes of the evaluated classes as detections of one sample, in the scan's
// frame: ego_translation = centre, num_pts as counted.
std::vector<toda::data::nuscenes::Detection> sample_detections(const std::string& token,
                                                               const std::vector<toda::data::Box3D>& boxes,
                                                               const std::vector<std::string>& class_names) {
  std::vector<toda::data::Box3D> kept;
  for (const toda::data::Box3D& b : boxes)
    if (has_class(class_names, b)) {
      toda::data::Box3D c = b;
      c.label = toda::data::to_string(b.cls);  // the detection name follows the class
      kept.push_back(std::move(c));
    }
  std::vector<toda::data::nuscenes::Detection> dets =
      toda::data::nuscenes::detections_from_boxes(token, kept, Eigen::Isometry3d::Identity());
  for (std::size_t i = 0; i < dets.size(); ++i) {
    dets[i].ego_translation = kept[i].center;
    dets[i].num_pts = kept[i].num_points;
  }
  return dets;
}

double bev_distance(const toda::data::Box3D& b) { return std::hypot(b.center.x(), b.center.y()); }

}  // namespace

const ClassEvaluation& DetectionEvaluation::at(const std::string& class_name) const {
  for (const ClassEvaluation& c : classes)
    if (c.name == class_name) return c;
  throw std::out_of_range("detection evaluation: class '" + class_name + "' was not evaluated");
}

nlohmann::ordered_json DetectionEvaluation::to_json() const {
  nlohmann::ordered_json j;
  j["num_frames"] = num_frames;
  j["mean_ap"] = number_or_null(mean_ap);
  j["nd_score"] = number_or_null(nd_score);
  nlohmann::ordered_json cls = nlohmann::ordered_json::object();
  for (const ClassEvaluation& c : classes) {
    nlohmann::ordered_json e;
    nlohmann::ordered_json ap = nlohmann::ordered_json::object();
    for (std::size_t t = 0; t < c.ap_by_distance.size() && t < distance_thresholds.size(); ++t)
      ap[threshold_key(distance_thresholds[t])] = number_or_null(c.ap_by_distance[t]);
    e["ap"] = std::move(ap);
    e["mean_distance_ap"] = number_or_null(c.mean_distance_ap);
    e["ate"] = number_or_null(c.ate);
    e["ase"] = number_or_null(c.ase);
    e["aoe"] = number_or_null(c.aoe);
    e["kitti_ap3d_r40"] = number_or_null(c.kitti_ap3d_r40);
    e["kitti_apbev_r40"] = number_or_null(c.kitti_apbev_r40);
    e["kitti_ap3d_r11"] = number_or_null(c.kitti_ap3d_r11);
    e["kitti_apbev_r11"] = number_or_null(c.kitti_apbev_r11);
    e["num_ground_truth"] = c.num_ground_truth;
    e["num_predictions"] = c.num_predictions;
    e["max_recall"] = number_or_null(c.max_recall);
    e["precision_at_max_recall"] = number_or_null(c.precision_at_max_recall);
    cls[c.name] = std::move(e);
  }
  j["classes"] = std::move(cls);
  return j;
}

std::string DetectionEvaluation::format() const {
  std::ostringstream s;
  s << std::fixed << std::setprecision(4);
  s << "frames " << num_frames << "   mAP " << mean_ap << "   NDS " << nd_score << "\n";
  s << "class        ";
  for (double t : distance_thresholds) s << " AP@" << std::setw(3) << std::left << threshold_key(t) << std::right << " ";
  s << " meanAP   ATE    ASE    AOE   AP3D_R40 APBEV_R40   GT  pred\n";
  for (const ClassEvaluation& c : classes) {
    s << std::left << std::setw(13) << c.name << std::right;
    for (double ap : c.ap_by_distance) s << std::setw(8) << ap;
    s << std::setw(8) << c.mean_distance_ap << std::setw(7) << std::setprecision(3) << c.ate << std::setw(7) << c.ase
      << std::setw(7) << c.aoe << std::setprecision(4) << std::setw(10) << c.kitti_ap3d_r40 << std::setw(10)
      << c.kitti_apbev_r40 << std::setw(6) << c.num_ground_truth << std::setw(6) << c.num_predictions << "\n";
  }
  return s.str();
}

std::vector<std::vector<toda::data::Box3D>> predict_frames(toda::model::CenterPointImpl& model,
                                                           const std::vector<toda::data::Frame>& frames,
                                                           const EvaluationOptions& options) {
  if (options.batch_size < 1)
    throw std::invalid_argument("evaluation: batch_size must be positive, got " + std::to_string(options.batch_size));
  std::vector<std::vector<toda::data::Box3D>> out;
  out.reserve(frames.size());
  const std::vector<std::string> class_names = model.config().class_names();
  const toda::model::Bf16CastCacheScope cast_weights_once(options.bf16_autocast, model.device());
  for (std::size_t begin = 0; begin < frames.size(); begin += static_cast<std::size_t>(options.batch_size)) {
    const std::size_t end = std::min(frames.size(), begin + static_cast<std::size_t>(options.batch_size));
    const std::vector<toda::data::Frame> chunk(frames.begin() + static_cast<std::ptrdiff_t>(begin),
                                               frames.begin() + static_cast<std::ptrdiff_t>(end));
    const toda::model::DetectionBatch batch = toda::model::make_detection_batch(chunk, class_names);
    for (auto& boxes : toda::model::predict_boxes(model, batch, options.bf16_autocast)) out.push_back(std::move(boxes));
  }
  return out;
}

DetectionEvaluation evaluate_predictions(const std::vector<toda::data::Frame>& frames,
                                         const std::vector<std::vector<toda::data::Box3D>>& predictions,
                                         const std::vector<std::string>& class_names) {
  if (frames.empty()) throw std::invalid_argument("evaluation: no frames to evaluate on");
  if (predictions.size() != frames.size())
    throw std::invalid_argument("evaluation: " + std::to_string(predictions.size()) + " prediction lists for " +
                                std::to_string(frames.size()) + " frames");
  if (class_names.empty()) throw std::invalid_argument("evaluation: no classes to evaluate");
  std::set<std::string> ids;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].frame_id.empty()) throw std::invalid_argument("evaluation: frame " + std::to_string(i) + " has no id");
    if (!ids.insert(frames[i].frame_id).second)
      throw std::invalid_argument("evaluation: frame id '" + frames[i].frame_id + "' appears twice");
  }

  // nuScenes-style, restricted to the detector's classes.
  std::vector<std::string> detection_names;
  for (const std::string& c : class_names) detection_names.push_back(detection_name_of(c));
  const nus::DetectionConfig config = nus::detection_cvpr_2019().restricted_to(detection_names);
  toda::data::nuscenes::Results gt_results, pred_results;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const std::string& token = frames[i].frame_id;
    gt_results.detections[token] = sample_detections(token, frames[i].boxes, class_names);
    pred_results.detections[token] = sample_detections(token, predictions[i], class_names);
  }
  nus::DetectionMetricDetails details;
  const nus::DetectionMetrics metrics =
      nus::evaluate_detection(nus::eval_boxes_from_results(gt_results, "ground truth"),
                              nus::eval_boxes_from_results(pred_results, "predictions"), config, nullptr, &details);
  const auto tp_threshold =
      std::find(config.dist_ths.begin(), config.dist_ths.end(), config.dist_th_tp) - config.dist_ths.begin();

  DetectionEvaluation result;
  result.num_frames = frames.size();
  result.distance_thresholds = config.dist_ths;
  result.mean_ap = metrics.mean_ap();
  result.nd_score = metrics.nd_score();

  for (std::size_t c = 0; c < class_names.size(); ++c) {
    ClassEvaluation e;
    e.name = class_names[c];
    e.ap_by_distance = metrics.label_aps[c];
    e.mean_distance_ap = metrics.mean_dist_ap(c);
    e.ate = metrics.label_tp_errors[c][0];
    e.ase = metrics.label_tp_errors[c][1];
    e.aoe = metrics.label_tp_errors[c][2];
    if (c < details.size() && static_cast<std::size_t>(tp_threshold) < details[c].size()) {
      const nus::DetectionMetricData& md = details[c][static_cast<std::size_t>(tp_threshold)];
      const int last = md.max_recall_ind();
      if (md.confidence[static_cast<std::size_t>(last)] != 0) {
        e.max_recall = md.recall[static_cast<std::size_t>(last)];
        e.precision_at_max_recall = md.precision[static_cast<std::size_t>(last)];
      }
    }
    const double range = config.range_of(detection_names[c]);

    // KITTI-style on the same boxes: GT in range with points, every object easy.
    const std::string kitti_name = kitti_name_of(class_names[c]);
    std::vector<kit::EvalFrame> kitti_frames(frames.size());
    const toda::data::KittiCalib calib = toda::data::default_kitti_calib();
    const toda::data::ObjectClass cls = toda::data::parse_object_class(class_names[c]);
    for (std::size_t i = 0; i < frames.size(); ++i) {
      kitti_frames[i].id = frames[i].frame_id;
      for (const toda::data::Box3D& b : frames[i].boxes) {
        if (b.cls != cls || b.num_points == 0 || bev_distance(b) >= range) continue;
        ++e.num_ground_truth;
        toda::data::KittiObject o = toda::data::box_to_kitti_object(b, calib);
        o.type = kitti_name.empty() ? "Car" : toda::data::kitti_type_for(b);
        kitti_frames[i].ground_truth.push_back(std::move(o));
      }
      for (const toda::data::Box3D& b : predictions[i]) {
        if (b.cls != cls) continue;
        ++e.num_predictions;
        if (bev_distance(b) >= range) continue;
        toda::data::KittiObject o = toda::data::box_to_kitti_object(b, calib);
        o.type = kitti_name.empty() ? "Car" : toda::data::kitti_type_for(b);
        o.score = b.score;
        kitti_frames[i].detections.push_back(std::move(o));
      }
    }
    e.kitti_ap3d_r40 = e.kitti_apbev_r40 = e.kitti_ap3d_r11 = e.kitti_apbev_r11 =
        std::numeric_limits<double>::quiet_NaN();
    if (!kitti_name.empty()) {
      kit::EvalOptions options;
      options.difficulty_mode = toda::eval::kitti::DifficultyMode::kAllEasy;
      options.classes = {kitti_name};
      const kit::EvalResult k = kit::evaluate_kitti(kitti_frames, options);
      for (const kit::ClassResult& r : k.classes) {
        if (r.name != kitti_name) continue;
        e.kitti_ap3d_r40 = r.box3d.ap_r40[0];
        e.kitti_apbev_r40 = r.bev.ap_r40[0];
        e.kitti_ap3d_r11 = r.box3d.ap_r11[0];
        e.kitti_apbev_r11 = r.bev.ap_r11[0];
      }
    }
    result.classes.push_back(std::move(e));
  }
  return result;
}

DetectionEvaluation evaluate_detector(toda::model::CenterPointImpl& model, const std::vector<toda::data::Frame>& frames,
                                      const EvaluationOptions& options) {
  if (frames.empty()) throw std::invalid_argument("evaluation: no frames to evaluate on");
  return evaluate_predictions(frames, predict_frames(model, frames, options), model.config().class_names());
}

}  // namespace toda::stages
