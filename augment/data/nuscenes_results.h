// The nuScenes detection results format (what the official detection
// evaluation and the leaderboard take):
//   {"meta": {"use_camera": b, "use_lidar": b, "use_radar": b, "use_map": b,
//             "use_external": b},
//    "results": {sample_token: [{"sample_token", "translation" [3],
//                "size" [3] (w, l, h), "rotation" [4] (w, x, y, z),
//                "velocity" [2] (vx, vy), "detection_name",
//                "detection_score", "attribute_name"}, ...], ...}}
// with every box in the global frame, plus conversions between those boxes
// and Box3Ds in a scan's unified frame. Two optional keys of the devkit's
// DetectionBox serialisation are kept when present (and written only when
// set): "ego_translation" [3] (translation minus the ego position, which
// toda's evaluation needs without a dataroot) and "num_pts" (an integer,
// -1 for unknown).
//
// Guarantees:
//  - parse_results validates everything: a missing key, a wrong JSON type, a
//    non-finite number, a non-unit rotation, a negative size, an unknown
//    detection_name or attribute_name, a box whose sample_token differs from
//    the key it is listed under, or a sample token listed twice throws
//    DatasetError naming the source, the sample token, the box index and the
//    key. It streams (one box materialised at a time).
//  - serialise_results checks the same rules (so what it writes parses) and
//    always writes detection_score as a JSON float, which the official
//    evaluation insists on.
//  - parse_results(serialise_results(r)) == r.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "augment/data/box.h"
#include "augment/data/nuscenes_box_transform.h"
#include "augment/data/nuscenes_tables.h"

namespace toda::data::nuscenes {

struct ResultsMeta {
  bool use_camera = false;
  bool use_lidar = true;
  bool use_radar = false;
  bool use_map = false;
  bool use_external = false;
};

struct Detection {
  Token sample_token;
  GlobalBox box;                                          // global frame, size (w, l, h)
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();     // global vx, vy in m/s
  std::string detection_name;                             // one of detection_names()
  double detection_score = 0;
  std::string attribute_name;                             // "" or one of detection_attributes()
  std::optional<Eigen::Vector3d> ego_translation;         // translation - ego position (global axes)
  std::optional<int> num_pts;                             // points inside; -1 unknown
};

struct Results {
  ResultsMeta meta;
  std::map<Token, std::vector<Detection>> detections;  // by sample token; an empty list is kept
};

bool operator==(const ResultsMeta& a, const ResultsMeta& b);
bool operator==(const Detection& a, const Detection& b);
bool operator==(const Results& a, const Results& b);

// `source` names the file in errors.
Results parse_results(std::string_view json_text, const std::string& source);
std::string serialise_results(const Results& results);
// read_results_file refuses a file over kMaxResultsBytes before reading it
// (the devkit's cap of 500 boxes x 6019 val samples is about 1 GiB of JSON).
inline constexpr std::size_t kMaxResultsBytes = std::size_t{2} << 30;
Results read_results_file(const std::string& path);
void write_results_file(const std::string& path, const Results& results);

// Boxes of one scan (unified frame, ground shift applied) as detections of
// `sample_token`, through `lidar_to_global` (the scan's Frame::pose).
// detection_name from detection_name_for_box (DatasetError naming the box
// when it has none), detection_score = score, velocity rotated to global
// ((0, 0) when absent), attribute_name = default_attribute(name, speed).
std::vector<Detection> detections_from_boxes(const Token& sample_token, const std::vector<Box3D>& boxes,
                                             const Eigen::Isometry3d& lidar_to_global);
// The inverse: cls from the detection name, label = detection name,
// score, velocity in the scan's frame.
std::vector<Box3D> boxes_from_detections(const std::vector<Detection>& detections,
                                         const Eigen::Isometry3d& lidar_to_global);

}  // namespace toda::data::nuscenes
