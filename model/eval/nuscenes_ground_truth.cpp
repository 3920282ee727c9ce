#include "model/eval/nuscenes_ground_truth.h"

#include <limits>

#include "augment/data/dataset.h"
#include "augment/data/nuscenes_categories.h"
#include "augment/data/nuscenes_json_fields.h"

namespace toda::eval::nuscenes {

namespace {

using data::DatasetError;
using data::nuscenes::Database;
using data::nuscenes::quote_for_error;
using data::nuscenes::SampleAnnotation;

// The devkit's limit between the two annotations of a velocity estimate.
constexpr double kMaxTimeDiff = 1.5;

const data::nuscenes::Sample& sample_of(const Database& db, const std::string& token) {
  const auto* sample = db.find<data::nuscenes::Sample>(token);
  if (!sample) throw DatasetError(db.table_file<data::nuscenes::Sample>() + ": no sample " + quote_for_error(token));
  return *sample;
}

Eigen::Vector3d ego_position(const Database& db, const std::string& sample_token) {
  sample_of(db, sample_token);
  const auto* lidar = db.lidar_top(sample_token);
  if (!lidar) throw DatasetError("sample " + quote_for_error(sample_token) + " has no LIDAR_TOP key frame");
  return db.get<data::nuscenes::EgoPose>(lidar->ego_pose_token).translation;
}

// nuScenes.box_velocity, step for step (timestamps in seconds first).
Eigen::Vector2d box_velocity(const Database& db, const SampleAnnotation& current) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const bool has_prev = !current.prev.empty(), has_next = !current.next.empty();
  if (!has_prev && !has_next) return {nan, nan};
  const SampleAnnotation& first = has_prev ? db.get<SampleAnnotation>(current.prev) : current;
  const SampleAnnotation& last = has_next ? db.get<SampleAnnotation>(current.next) : current;
  const Eigen::Vector3d pos_diff = last.translation - first.translation;
  const double time_last = 1e-6 * static_cast<double>(sample_of(db, last.sample_token).timestamp);
  const double time_first = 1e-6 * static_cast<double>(sample_of(db, first.sample_token).timestamp);
  const double time_diff = time_last - time_first;
  const double max_time_diff = has_prev && has_next ? 2 * kMaxTimeDiff : kMaxTimeDiff;
  if (time_diff > max_time_diff) return {nan, nan};
  return (pos_diff / time_diff).head<2>();
}

Eigen::Vector4d wxyz(const Eigen::Quaterniond& q) { return {q.w(), q.x(), q.y(), q.z()}; }

}  // namespace

EvalBoxes load_ground_truth(const Database& db, const std::vector<std::string>& sample_tokens) {
  EvalBoxes out;
  out.source = db.version_dir() + " (ground truth)";
  for (const std::string& token : sample_tokens) {
    const Eigen::Vector3d ego = ego_position(db, token);
    std::vector<EvalBox> boxes;
    for (const SampleAnnotation* a : db.annotations(token)) {
      const auto name = data::nuscenes::detection_name_of_category(db.category(*a).name);
      if (!name) continue;
      if (a->attribute_tokens.size() > 1)
        throw DatasetError(db.table_file<SampleAnnotation>() + ": annotation " + quote_for_error(a->token) +
                           ": a ground-truth box may have at most one attribute, it has " +
                           std::to_string(a->attribute_tokens.size()));
      EvalBox b;
      b.sample_token = token;
      b.translation = a->translation;
      b.size = a->size;
      b.rotation = wxyz(a->rotation);
      b.velocity = box_velocity(db, *a);
      b.ego_translation = a->translation - ego;
      b.num_pts = a->num_lidar_pts + a->num_radar_pts;
      b.detection_name = *name;
      b.detection_score = -1;
      b.attribute_name =
          a->attribute_tokens.empty() ? std::string() : db.get<data::nuscenes::Attribute>(a->attribute_tokens[0]).name;
      check_eval_box(b, db.table_file<SampleAnnotation>() + ": annotation " + quote_for_error(a->token));
      boxes.push_back(std::move(b));
    }
    out.add_boxes(token, std::move(boxes));
  }
  return out;
}

void add_center_dist(const Database& db, EvalBoxes& boxes) {
  for (std::size_t s = 0; s < boxes.num_samples(); ++s) {
    const Eigen::Vector3d ego = ego_position(db, boxes.sample_tokens()[s]);
    for (EvalBox& b : boxes.boxes(s)) b.ego_translation = b.translation - ego;
  }
}

BikeRacks load_bike_racks(const Database& db, const std::vector<std::string>& sample_tokens) {
  BikeRacks out;
  for (const std::string& token : sample_tokens) {
    sample_of(db, token);
    for (const SampleAnnotation* a : db.annotations(token)) {
      if (db.category(*a).name != "static_object.bicycle_rack") continue;
      out[token].push_back(OrientedBox{a->translation, a->size, a->rotation});
    }
  }
  return out;
}

}  // namespace toda::eval::nuscenes
