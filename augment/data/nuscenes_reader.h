// NuScenesReader: the key frames (samples) of a nuScenes dataset as toda
// Frames: the LIDAR_TOP scan, optionally with earlier sweeps, and the
// annotations of the sample as boxes in the same frame.
//
// Layout: <root>/<version>/*.json (the 13 tables), <root>/samples/LIDAR_TOP/
// and <root>/sweeps/LIDAR_TOP/*.pcd.bin, as sample_data.filename names them.
//
// Split: "all" (every scene, in scene-table order), or the path of a text
// file with one scene name per line ("scene-0061"; blank lines and lines
// starting with '#' are skipped; an unknown name is an error naming the
// file and line; a file over kMaxSplitBytes is refused before reading). Frames are the split's samples, scene by scene, first to
// last; a frame id is a sample token.
//
// Frame contents:
//  - points: the LIDAR_TOP frame (x, y, z, intensity, ring), z raised by the
//    1.8 m ground shift. With num_sweeps = k > 0, the k previous LIDAR_TOP
//    sweeps (sample_data prev chain, fewer at the start of a log) are moved
//    into the key frame through their ego poses and calibrations and
//    appended, and every point has a time = key timestamp - sweep timestamp
//    in seconds (0 for the key frame's own points; a time channel of zeros
//    when no earlier sweep exists).
//  - boxes: each sample_annotation with num_lidar_pts >= min_lidar_points,
//    global -> ego (inverse ego_pose) -> LIDAR_TOP (inverse
//    calibrated_sensor) via nuscenes_box_transform.h; class from the
//    category (nuscenes_categories.h), label = category name, num_points =
//    num_lidar_pts, id = instance token, velocity (optional) by the
//    devkit's rule: centred difference of the prev / next annotations of the
//    instance, at most 1.5 s apart (3 s centred).
//  - pose: LIDAR_TOP (before the ground shift) -> global.
//  - timestamp_us: the LIDAR_TOP key frame's; sequence_id: the scene token.
// Real nuScenes LIDAR_TOP has x pointing right and y forward. By default
// (ego_aligned_axes) the frame is turned about z by the yaw of the
// calibration so that x points forward, as toda's unified frame requires
// (points, boxes and pose alike); turn the option off to keep the raw
// LIDAR_TOP axes.
//
// Errors: the constructor loads and validates every table (see
// nuscenes_database.h); read() throws DatasetError for an unknown frame id,
// a sample without a LIDAR_TOP key frame, or a bad .pcd.bin, naming the
// sample token and the file. A Frame is returned whole or not at all.
#pragma once

#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Geometry>

#include "augment/data/dataset.h"
#include "augment/data/nuscenes_database.h"
#include "augment/data/nuscenes_pointcloud.h"

namespace toda::data {

// A split file lists scene names (nuScenes has 1000 scenes): 1 MiB is
// thousands of times more than any real one.
inline constexpr std::size_t kMaxSplitBytes = std::size_t{1} << 20;

struct NuScenesReaderOptions {
  int min_lidar_points = 1;          // drop annotations with fewer LiDAR points (0 keeps all)
  int num_sweeps = 0;                // earlier LIDAR_TOP sweeps merged into each frame
  double sweep_min_distance = 1.0;   // sweep points with |x| and |y| below this (m, own frame) are
                                     // the ego vehicle's own returns and are dropped
  bool compute_velocity = true;      // Box3D::velocity from neighbouring annotations
  bool ego_aligned_axes = true;      // turn the frame so that x points along the ego's heading
  nuscenes::NonFinitePoints non_finite = nuscenes::NonFinitePoints::kReject;
  std::string sensor_name = "nuscenes_hdl32e";  // Frame::sensor (configs/sensors/<name>.yaml)
};

class NuScenesReader : public DatasetReader {
 public:
  NuScenesReader(std::string root, const std::string& version, const std::string& split,
                 NuScenesReaderOptions options = {});

  const std::vector<std::string>& frame_ids() const override { return frame_ids_; }
  Frame read(const std::string& frame_id) const override;

  const nuscenes::Database& database() const { return *db_; }
  // Frame::pose of a sample: its scan's frame (before the ground shift) -> global.
  Eigen::Isometry3d lidar_to_global(const std::string& sample_token) const;

 private:
  const nuscenes::SampleData& key_frame(const std::string& sample_token) const;
  // LIDAR_TOP -> the frame's axes: identity, or the ego_aligned_axes turn.
  Eigen::Isometry3d sensor_to_frame(const nuscenes::CalibratedSensor& cs) const;
  Eigen::Isometry3d frame_to_global(const nuscenes::SampleData& data) const;
  PointCloud read_points(const nuscenes::SampleData& key, const Eigen::Isometry3d& key_to_global) const;
  std::vector<Box3D> read_boxes(const nuscenes::Sample& sample, const Eigen::Isometry3d& key_to_global) const;

  std::string root_;
  NuScenesReaderOptions options_;
  std::unique_ptr<nuscenes::Database> db_;
  std::vector<std::string> frame_ids_;
  std::unordered_map<std::string, std::size_t> frame_index_;
};

}  // namespace toda::data
