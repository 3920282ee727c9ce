#include "model/eval/kitti_average_precision.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <stdexcept>

#include "augment/data/geometry.h"

namespace toda::eval::kitti {

namespace {

constexpr double kNoDetection = -10000000;  // the devkits' NO_DETECTION

struct Counts {
  long tp = 0, fp = 0, fn = 0;
};

// One frame's overlaps, shared by every class and difficulty.
struct FrameOverlaps {
  const EvalFrame* frame = nullptr;
  Eigen::MatrixXd bev, box3d;  // [detections, ground truth]
  std::vector<double> scores;
};

// compute_statistics_jit of the Python port (the BEV/3D path: DontCare
// regions play no part). Appends the scores of true positives to tp_scores
// when given.
Counts compute_statistics(const Eigen::MatrixXd& overlaps, const std::vector<int>& ignored_gt,
                          const std::vector<int>& ignored_det, const std::vector<double>& scores, double min_overlap,
                          double thresh, bool compute_fp, std::vector<double>* tp_scores) {
  const std::size_t n_det = ignored_det.size(), n_gt = ignored_gt.size();
  std::vector<char> assigned(n_det, 0), below_threshold(n_det, 0);
  if (compute_fp)
    for (std::size_t j = 0; j < n_det; ++j) below_threshold[j] = scores[j] < thresh;
  Counts c;
  for (std::size_t i = 0; i < n_gt; ++i) {
    if (ignored_gt[i] == -1) continue;
    std::ptrdiff_t det_idx = -1;
    double valid_detection = kNoDetection;
    double max_overlap = 0;
    bool assigned_ignored_det = false;
    for (std::size_t j = 0; j < n_det; ++j) {
      if (ignored_det[j] == -1 || assigned[j] || below_threshold[j]) continue;
      const double overlap = overlaps(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i));
      const double score = scores[j];
      if (!compute_fp && overlap > min_overlap && score > valid_detection) {
        det_idx = static_cast<std::ptrdiff_t>(j);
        valid_detection = score;
      } else if (compute_fp && overlap > min_overlap && (overlap > max_overlap || assigned_ignored_det) &&
                 ignored_det[j] == 0) {
        max_overlap = overlap;
        det_idx = static_cast<std::ptrdiff_t>(j);
        valid_detection = 1;
        assigned_ignored_det = false;
      } else if (compute_fp && overlap > min_overlap && valid_detection == kNoDetection && ignored_det[j] == 1) {
        det_idx = static_cast<std::ptrdiff_t>(j);
        valid_detection = 1;
        assigned_ignored_det = true;
      }
    }
    if (valid_detection == kNoDetection && ignored_gt[i] == 0) {
      ++c.fn;
    } else if (valid_detection != kNoDetection && (ignored_gt[i] == 1 || ignored_det[det_idx] == 1)) {
      assigned[det_idx] = 1;
    } else if (valid_detection != kNoDetection) {
      ++c.tp;
      if (tp_scores) tp_scores->push_back(scores[det_idx]);
      assigned[det_idx] = 1;
    }
  }
  if (compute_fp)
    for (std::size_t j = 0; j < n_det; ++j)
      if (!(assigned[j] || ignored_det[j] == -1 || ignored_det[j] == 1 || below_threshold[j])) ++c.fp;
  return c;
}

// Envelope and AP of one class, difficulty and overlap kind.
void evaluate_metric(const std::vector<FrameOverlaps>& frames, const std::vector<std::vector<int>>& gt_flags,
                     const std::vector<std::vector<int>>& det_flags, int num_valid_gt, double min_overlap,
                     const std::function<const Eigen::MatrixXd&(const FrameOverlaps&)>& overlaps_of,
                     std::array<double, kNumSamplePoints>& precision) {
  std::vector<double> tp_scores;
  for (std::size_t f = 0; f < frames.size(); ++f)
    compute_statistics(overlaps_of(frames[f]), gt_flags[f], det_flags[f], frames[f].scores, min_overlap, 0.0, false,
                       &tp_scores);
  std::vector<double> thresholds = get_thresholds(std::move(tp_scores), num_valid_gt);
  if (thresholds.size() > static_cast<std::size_t>(kNumSamplePoints)) thresholds.resize(kNumSamplePoints);
  precision.fill(0);
  for (std::size_t t = 0; t < thresholds.size(); ++t) {
    Counts total;
    for (std::size_t f = 0; f < frames.size(); ++f) {
      const Counts c = compute_statistics(overlaps_of(frames[f]), gt_flags[f], det_flags[f], frames[f].scores,
                                          min_overlap, thresholds[t], true, nullptr);
      total.tp += c.tp;
      total.fp += c.fp;
      total.fn += c.fn;
    }
    precision[t] = static_cast<double>(total.tp) / static_cast<double>(total.tp + total.fp);
  }
  // numpy.max(precision[i:]): NaN wins.
  double running = precision[kNumSamplePoints - 1];
  for (int i = kNumSamplePoints - 1; i >= 0; --i) {
    running = (std::isnan(running) || std::isnan(precision[i])) ? std::numeric_limits<double>::quiet_NaN()
                                                                : std::max(running, precision[i]);
    precision[i] = running;
  }
}

void append_row(std::string& out, const char* label, const std::array<double, 3>& aps) {
  char line[160];
  std::snprintf(line, sizeof line, "  %-8s %9.4f %9.4f %9.4f\n", label, 100 * aps[0], 100 * aps[1], 100 * aps[2]);
  out += line;
}

}  // namespace

const std::vector<std::string>& kitti_class_names() {
  static const std::vector<std::string> names = {"car", "pedestrian", "cyclist", "van", "person_sitting", "truck"};
  return names;
}

double default_min_overlap(const std::string& class_name) {
  if (class_name == "car" || class_name == "van" || class_name == "truck") return 0.7;
  if (class_name == "pedestrian" || class_name == "cyclist" || class_name == "person_sitting") return 0.5;
  throw std::invalid_argument("KITTI evaluation: unknown class '" + class_name +
                              "' (car, pedestrian, cyclist, van, person_sitting, truck)");
}

data::Box3D camera_box(const data::KittiObject& o) {
  data::Box3D b;
  const double h = o.dimensions[0], w = o.dimensions[1], l = o.dimensions[2];
  b.center = Eigen::Vector3d(o.location.x(), o.location.z(), -o.location.y() + h / 2);
  b.size = Eigen::Vector3d(l, w, h);
  b.heading = -o.rotation_y;
  b.label = o.type;
  return b;
}

std::vector<double> get_thresholds(std::vector<double> scores, int num_gt) {
  std::vector<double> thresholds;
  if (scores.empty()) return thresholds;
  if (num_gt <= 0) throw std::invalid_argument("get_thresholds: true positives without ground truth");
  std::sort(scores.begin(), scores.end(), std::greater<double>());
  double current_recall = 0;
  const std::size_t n = scores.size();
  for (std::size_t i = 0; i < n; ++i) {
    const double l_recall = static_cast<double>(i + 1) / num_gt;
    const double r_recall = i + 1 < n ? static_cast<double>(i + 2) / num_gt : l_recall;
    if ((r_recall - current_recall) < (current_recall - l_recall) && i + 1 < n) continue;
    thresholds.push_back(scores[i]);
    current_recall += 1 / (kNumSamplePoints - 1.0);
  }
  return thresholds;
}

double ap_r40(const std::array<double, kNumSamplePoints>& precision) {
  double sum = 0;
  for (int i = 1; i < kNumSamplePoints; ++i) sum += precision[i];
  return sum / 40;
}

double ap_r11(const std::array<double, kNumSamplePoints>& precision) {
  double sum = 0;
  for (int i = 0; i < kNumSamplePoints; i += 4) sum += precision[i];
  return sum / 11;
}

EvalResult evaluate_kitti(const std::vector<EvalFrame>& frames, const EvalOptions& options) {
  for (const EvalFrame& f : frames)
    for (const data::KittiObject& d : f.detections)
      if (!d.score || !std::isfinite(*d.score))
        throw std::invalid_argument("frame " + f.id + (d.line ? ":" + std::to_string(d.line) : std::string()) +
                                    ": a detection needs a finite score (the 16th value)");

  std::vector<std::string> classes = options.classes;
  for (std::string& name : classes)  // "Car" and "car" alike
    for (char& ch : name) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (classes.empty()) {
    for (const std::string& name : kitti_class_names()) {
      bool present = false;
      for (const EvalFrame& f : frames) {
        for (const auto* list : {&f.ground_truth, &f.detections})
          for (const data::KittiObject& o : *list) present = present || same_class(o.type, name);
        if (present) break;
      }
      if (present) classes.push_back(name);
    }
  }
  for (const std::string& name : classes) default_min_overlap(name);  // validates the name

  std::vector<const std::vector<data::KittiObject>*> gt_lists;
  for (const EvalFrame& f : frames) gt_lists.push_back(&f.ground_truth);
  EvalResult result;
  result.difficulty_mode = resolve_difficulty_mode(options.difficulty_mode, gt_lists);

  std::vector<FrameOverlaps> overlaps(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const EvalFrame& f = frames[i];
    std::vector<data::Box3D> dets, gts;
    for (const auto& d : f.detections) dets.push_back(camera_box(d));
    // DontCare's -1 / -1000 fillers make empty boxes: IoU 0, and the flags skip them anyway.
    for (const auto& g : f.ground_truth) gts.push_back(camera_box(g));
    overlaps[i].frame = &f;
    overlaps[i].bev = data::bev_iou_matrix(dets, gts);
    overlaps[i].box3d = data::iou_3d_matrix(dets, gts);
    for (const auto& d : f.detections) overlaps[i].scores.push_back(*d.score);
  }

  for (const std::string& name : classes) {
    ClassResult cr;
    cr.name = name;
    cr.min_overlap = options.min_overlap > 0 ? options.min_overlap : default_min_overlap(name);
    for (Difficulty d : kDifficulties) {
      const int k = static_cast<int>(d);
      std::vector<std::vector<int>> gt_flags(frames.size()), det_flags(frames.size());
      int num_valid = 0;
      for (std::size_t i = 0; i < frames.size(); ++i) {
        for (const auto& g : frames[i].ground_truth) {
          gt_flags[i].push_back(ground_truth_flag(g, name, d, result.difficulty_mode));
          num_valid += gt_flags[i].back() == 0;
        }
        for (const auto& det : frames[i].detections)
          det_flags[i].push_back(detection_flag(det, name, d, result.difficulty_mode));
      }
      cr.num_ground_truth[k] = num_valid;
      evaluate_metric(
          overlaps, gt_flags, det_flags, num_valid, cr.min_overlap,
          [](const FrameOverlaps& o) -> const Eigen::MatrixXd& { return o.bev; }, cr.bev.precision[k]);
      evaluate_metric(
          overlaps, gt_flags, det_flags, num_valid, cr.min_overlap,
          [](const FrameOverlaps& o) -> const Eigen::MatrixXd& { return o.box3d; }, cr.box3d.precision[k]);
      for (MetricResult* m : {&cr.bev, &cr.box3d}) {
        m->ap_r40[k] = ap_r40(m->precision[k]);
        m->ap_r11[k] = ap_r11(m->precision[k]);
      }
    }
    result.classes.push_back(std::move(cr));
  }
  return result;
}

nlohmann::ordered_json EvalResult::to_json() const {
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  for (const ClassResult& c : classes) {
    nlohmann::ordered_json per_class = nlohmann::ordered_json::object();
    for (const auto& [key, metric] : {std::pair<const char*, const MetricResult*>{"3d", &c.box3d}, {"bev", &c.bev}}) {
      nlohmann::ordered_json values = nlohmann::ordered_json::object();
      for (Difficulty d : kDifficulties)
        values[std::string(difficulty_name(d)) + "_R40"] = 100 * metric->ap_r40[static_cast<int>(d)];
      for (Difficulty d : kDifficulties)
        values[std::string(difficulty_name(d)) + "_R11"] = 100 * metric->ap_r11[static_cast<int>(d)];
      per_class[key] = std::move(values);
    }
    out[c.name] = std::move(per_class);
  }
  return out;
}

std::string EvalResult::format() const {
  std::string out;
  char line[200];
  std::snprintf(line, sizeof line, "KITTI AP in percent (difficulties: %s)\n",
                difficulty_mode == DifficultyMode::kAllEasy ? "every object easy" : "KITTI");
  out += line;
  for (const ClassResult& c : classes) {
    std::snprintf(line, sizeof line, "%s  IoU > %.2f  (ground truth easy/moderate/hard: %d/%d/%d)\n", c.name.c_str(),
                  c.min_overlap, c.num_ground_truth[0], c.num_ground_truth[1], c.num_ground_truth[2]);
    out += line;
    std::snprintf(line, sizeof line, "  %-8s %9s %9s %9s\n", "", "easy", "moderate", "hard");
    out += line;
    append_row(out, "3d R40", c.box3d.ap_r40);
    append_row(out, "bev R40", c.bev.ap_r40);
    append_row(out, "3d R11", c.box3d.ap_r11);
    append_row(out, "bev R11", c.bev.ap_r11);
  }
  return out;
}

}  // namespace toda::eval::kitti
