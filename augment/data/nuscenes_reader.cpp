#include "augment/data/nuscenes_reader.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>
#include <optional>

#include "augment/data/nuscenes_box_transform.h"
#include "augment/data/nuscenes_categories.h"
#include "augment/data/nuscenes_file_io.h"
#include "augment/data/nuscenes_json_fields.h"

namespace toda::data {

namespace {

using namespace nuscenes;

// The devkit's limit on the time between the two annotations of a velocity
// estimate (doubled for a centred difference).
constexpr double kMaxVelocityTimeDiff = 1.5;

std::string trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return "";
  const auto last = s.find_last_not_of(" \t\r\n");
  return std::string(s.substr(first, last - first + 1));
}

// The scenes (indices into the scene table) that `split` selects.
std::vector<std::size_t> select_scenes(const Database& db, const std::string& split) {
  const std::vector<Scene>& scenes = db.tables().scene;
  std::vector<std::size_t> out;
  if (split == "all") {
    for (std::size_t i = 0; i < scenes.size(); ++i) out.push_back(i);
    return out;
  }
  std::unordered_map<std::string, std::size_t> by_name;
  for (std::size_t i = 0; i < scenes.size(); ++i) by_name.emplace(scenes[i].name, i);
  const std::string text = read_file_bytes(split, kMaxSplitBytes);
  std::unordered_map<std::size_t, std::size_t> listed_on;  // scene index -> line
  std::size_t line_no = 0, start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    ++line_no;
    const std::string name = trim(std::string_view(text).substr(start, end - start));
    start = end + 1;
    if (name.empty() || name[0] == '#') continue;
    const auto it = by_name.find(name);
    if (it == by_name.end())
      throw DatasetError(split + ": line " + std::to_string(line_no) + ": no scene named " + quote_for_error(name) +
                         " in " + db.table_file<Scene>());
    const auto [seen, inserted] = listed_on.emplace(it->second, line_no);
    if (!inserted)
      throw DatasetError(split + ": line " + std::to_string(line_no) + ": scene " + quote_for_error(name) +
                         " is already listed on line " + std::to_string(seen->second));
    out.push_back(it->second);
  }
  return out;
}

std::optional<Eigen::Vector3d> annotation_velocity(const Database& db, const SampleAnnotation& a) {
  const bool has_prev = !a.prev.empty(), has_next = !a.next.empty();
  if (!has_prev && !has_next) return std::nullopt;
  const SampleAnnotation& first = has_prev ? db.get<SampleAnnotation>(a.prev) : a;
  const SampleAnnotation& last = has_next ? db.get<SampleAnnotation>(a.next) : a;
  const double dt =
      1e-6 * double(db.get<Sample>(last.sample_token).timestamp - db.get<Sample>(first.sample_token).timestamp);
  const double max_dt = kMaxVelocityTimeDiff * (has_prev && has_next ? 2 : 1);
  if (!(dt > 0) || dt > max_dt) return std::nullopt;
  return (last.translation - first.translation) / dt;
}

// Applies `t` to the xyz of every point, in place.
void transform_points(PointCloud& cloud, const Eigen::Isometry3d& t) {
  const Eigen::Matrix3f r = t.linear().cast<float>();
  const Eigen::Vector3f d = t.translation().cast<float>();
  float* p = cloud.xyzi.data();
  for (Eigen::Index i = 0; i < cloud.xyzi.rows(); ++i, p += 4) {
    const Eigen::Vector3f q = r * Eigen::Map<const Eigen::Vector3f>(p) + d;
    p[0] = q.x(); p[1] = q.y(); p[2] = q.z();
  }
}

}  // namespace

NuScenesReader::NuScenesReader(std::string root, const std::string& version, const std::string& split,
                               NuScenesReaderOptions options)
    : root_(std::move(root)), options_(std::move(options)) {
  if (options_.num_sweeps < 0) throw DatasetError("nuScenes reader: num_sweeps must be >= 0");
  db_ = Database::load((std::filesystem::path(root_) / version).string());
  for (std::size_t scene : select_scenes(*db_, split))
    for (const Sample* s : db_->scene_samples(db_->tables().scene[scene].token)) {
      frame_index_.emplace(s->token, frame_ids_.size());
      frame_ids_.push_back(s->token);
    }
  spdlog::debug("nuScenes {} ({}): {} frames", db_->version_dir(), split, frame_ids_.size());
}

const SampleData& NuScenesReader::key_frame(const std::string& sample_token) const {
  if (!frame_index_.count(sample_token))
    throw DatasetError(db_->version_dir() + ": no sample " + quote_for_error(sample_token) + " in the opened split");
  const SampleData* key = db_->lidar_top(sample_token);
  if (!key)
    throw DatasetError(db_->table_file<SampleData>() + ": sample " + quote_for_error(sample_token) +
                       " has no LIDAR_TOP key frame");
  return *key;
}

Eigen::Isometry3d NuScenesReader::sensor_to_frame(const CalibratedSensor& cs) const {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (options_.ego_aligned_axes) {
    const Eigen::Vector3d x_in_ego = cs.rotation.normalized() * Eigen::Vector3d::UnitX();
    t.linear() = Eigen::AngleAxisd(std::atan2(x_in_ego.y(), x_in_ego.x()), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  }
  return t;
}

Eigen::Isometry3d NuScenesReader::frame_to_global(const SampleData& data) const {
  const CalibratedSensor& cs = db_->get<CalibratedSensor>(data.calibrated_sensor_token);
  return sensor_to_global(db_->get<EgoPose>(data.ego_pose_token), cs) * sensor_to_frame(cs).inverse();
}

Eigen::Isometry3d NuScenesReader::lidar_to_global(const std::string& sample_token) const {
  return frame_to_global(key_frame(sample_token));
}

PointCloud NuScenesReader::read_points(const SampleData& key, const Eigen::Isometry3d& key_to_global) const {
  const Eigen::Isometry3d global_to_key = key_to_global.inverse();
  std::vector<PointCloud> clouds;
  std::vector<float> times;
  const SampleData* data = &key;
  for (int k = 0; k <= options_.num_sweeps && data; ++k) {
    const std::string path = (std::filesystem::path(root_) / data->filename).string();
    PointCloud cloud = read_pcd_bin(path, options_.non_finite);
    if (k > 0 && options_.sweep_min_distance > 0) {
      std::vector<bool> keep(static_cast<std::size_t>(cloud.size()));
      const float d = static_cast<float>(options_.sweep_min_distance);
      for (Eigen::Index i = 0; i < cloud.xyzi.rows(); ++i)
        keep[static_cast<std::size_t>(i)] = !(std::abs(cloud.xyzi(i, 0)) < d && std::abs(cloud.xyzi(i, 1)) < d);
      cloud = cloud.select(keep);
    }
    const CalibratedSensor& cs = db_->get<CalibratedSensor>(data->calibrated_sensor_token);
    // The key scan only turns (when ego_aligned_axes); a sweep goes through the global frame.
    const Eigen::Isometry3d to_key =
        k == 0 ? sensor_to_frame(cs) : global_to_key * sensor_to_global(db_->get<EgoPose>(data->ego_pose_token), cs);
    if (!to_key.matrix().isIdentity(0)) transform_points(cloud, to_key);
    times.push_back(static_cast<float>(1e-6 * double(key.timestamp - data->timestamp)));
    clouds.push_back(std::move(cloud));
    data = data->prev.empty() ? nullptr : &db_->get<SampleData>(data->prev);
  }
  PointCloud out;
  if (clouds.size() == 1) {  // no sweeps asked for, or none before this scan
    out = std::move(clouds[0]);
    if (options_.num_sweeps > 0) out.time.assign(static_cast<std::size_t>(out.size()), 0.f);
  } else {
    Eigen::Index total = 0;
    bool ring = true;
    for (const auto& c : clouds) {
      total += c.size();
      ring = ring && (c.has_ring() || c.empty());
    }
    out.xyzi.resize(total, 4);
    out.time.reserve(static_cast<std::size_t>(total));
    if (ring) out.ring.reserve(static_cast<std::size_t>(total));
    Eigen::Index row = 0;
    for (std::size_t k = 0; k < clouds.size(); ++k) {
      const PointCloud& c = clouds[k];
      out.xyzi.middleRows(row, c.size()) = c.xyzi;
      row += c.size();
      out.time.insert(out.time.end(), static_cast<std::size_t>(c.size()), times[k]);
      if (ring) out.ring.insert(out.ring.end(), c.ring.begin(), c.ring.end());
    }
    if (static_cast<Eigen::Index>(out.ring.size()) != total) out.ring.clear();
  }
  const double shift = ground_shift_z(DatasetKind::kNuScenes);
  for (Eigen::Index i = 0; i < out.xyzi.rows(); ++i)
    out.xyzi(i, 2) = static_cast<float>(double(out.xyzi(i, 2)) + shift);
  return out;
}

std::vector<Box3D> NuScenesReader::read_boxes(const Sample& sample, const Eigen::Isometry3d& key_to_global) const {
  std::vector<Box3D> boxes;
  for (const SampleAnnotation* a : db_->annotations(sample.token)) {
    if (a->num_lidar_pts < options_.min_lidar_points) continue;
    Box3D box = global_to_unified(GlobalBox{a->translation, a->size, a->rotation}, key_to_global);
    const Category& category = db_->category(*a);
    box.cls = class_of_category(category.name);
    box.label = category.name;
    box.num_points = a->num_lidar_pts;
    box.id = a->instance_token;
    box.score = 1.f;
    if (options_.compute_velocity)
      if (const auto v = annotation_velocity(*db_, *a)) box.velocity = velocity_global_to_unified(*v, key_to_global);
    boxes.push_back(std::move(box));
  }
  return boxes;
}

Frame NuScenesReader::read(const std::string& frame_id) const {
  const SampleData& key = key_frame(frame_id);
  const Sample& sample = db_->get<Sample>(frame_id);
  Frame frame;
  frame.dataset = DatasetKind::kNuScenes;
  frame.frame_id = frame_id;
  frame.sequence_id = sample.scene_token;
  frame.timestamp_us = key.timestamp;
  frame.sensor = options_.sensor_name;
  frame.pose = frame_to_global(key);
  try {
    frame.points = read_points(key, frame.pose);
  } catch (const DatasetError& e) {
    throw DatasetError(std::string(e.what()) + " (sample " + quote_for_error(frame_id) + ")");
  }
  frame.boxes = read_boxes(sample, frame.pose);
  return frame;
}

}  // namespace toda::data
