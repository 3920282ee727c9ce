// The boxes the nuScenes detection evaluation works on: the devkit's
// DetectionBox (ground truth or prediction) grouped by sample token, as its
// EvalBoxes class holds them, and their JSON serialisation
//
//   {"meta": {...} (optional),
//    "results": {sample_token: [{"sample_token", "translation" [3],
//                "size" [3] (w, l, h), "rotation" [4] (w, x, y, z),
//                "velocity" [2], "ego_translation" [3] (optional),
//                "num_pts" (optional integer), "detection_name",
//                "detection_score" (optional), "attribute_name"}, ...]}}
//
// which is both the results format of the detection challenge and what
// DetectionBox.serialize() writes for ground truth. Everything is in the
// global frame.
//
// Guarantees:
//  - Samples keep the order of the file (or of add_boxes calls), and boxes
//    their order within a sample: the evaluation breaks score ties by this
//    order exactly as the devkit does.
//  - Optional keys get the devkit's defaults (num_pts -1, detection_score
//    -1); ego_translation stays unset (the evaluation either requires it or
//    computes it from ego poses). Unknown keys are ignored.
//  - A velocity component may be NaN (written NaN, as Python's json module
//    writes it, or null): the devkit's ground truth has NaN velocities where
//    an annotation has no neighbours. Python's Infinity / -Infinity and
//    numbers beyond double's range read as Python reads them (inf), and are
//    then rejected as not finite.
//  - parse_eval_boxes validates everything and throws toda::data::DatasetError
//    naming the source, the sample token, the box index and the key: bad
//    JSON, a missing required key, a wrong type or array length, a key given
//    twice, a sample token listed twice or differing from the key it is
//    listed under, an unknown detection_name or attribute_name, a
//    non-finite number (other than a NaN velocity), a size that is not
//    positive (the devkit's scale IoU asserts it), a zero rotation, or
//    num_pts below -1. Syntax errors name the line and column. Parsing is
//    one pass over the bytes with no document tree (about 4x faster than
//    nlohmann's SAX parser alone; ~200 MB/s on the development machine).
//  - parse_eval_boxes(serialise_eval_boxes(b)) == b.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "augment/data/nuscenes_results.h"

namespace toda::eval::nuscenes {

struct EvalBox {
  std::string sample_token;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d size = Eigen::Vector3d::Ones();          // width, length, height (m)
  Eigen::Vector4d rotation = Eigen::Vector4d(1, 0, 0, 0);  // quaternion w, x, y, z
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();      // vx, vy (m/s); NaN when unknown
  std::optional<Eigen::Vector3d> ego_translation;          // translation - ego position
  int num_pts = -1;                                        // LiDAR + radar points; -1 unknown
  std::string detection_name = "car";
  double detection_score = -1;
  std::string attribute_name;  // "" or a detection attribute

  // BEV distance from the ego vehicle: |ego_translation.xy|. Requires ego_translation.
  double ego_dist() const;
};

bool operator==(const EvalBox& a, const EvalBox& b);  // NaN velocities compare equal

class EvalBoxes {
 public:
  // Names these boxes in error messages (a file name, "ground truth").
  std::string source;
  // The results file's "meta" object; null when absent.
  nlohmann::ordered_json meta;

  const std::vector<std::string>& sample_tokens() const { return tokens_; }
  std::size_t num_samples() const { return tokens_.size(); }
  std::size_t num_boxes() const;
  // Index of the sample, if present.
  std::optional<std::size_t> find(std::string_view sample_token) const;
  const std::vector<EvalBox>& boxes(std::size_t sample_index) const { return boxes_[sample_index]; }
  std::vector<EvalBox>& boxes(std::size_t sample_index) { return boxes_[sample_index]; }
  // Appends to the sample's boxes, adding the sample at the end if it is new
  // (an empty list still adds the sample).
  void add_boxes(const std::string& sample_token, std::vector<EvalBox> boxes);

 private:
  std::vector<std::string> tokens_;
  std::vector<std::vector<EvalBox>> boxes_;
  std::unordered_map<std::string, std::size_t> index_;
};

bool operator==(const EvalBoxes& a, const EvalBoxes& b);  // samples, order and boxes (not source/meta)

// The checks parse_eval_boxes applies to one box; `where` prefixes the
// DatasetError ("<where>: key '<key>': <problem>").
void check_eval_box(const EvalBox& box, const std::string& where);
// "<source>: results['<token>'][<index>]".
std::string box_location(const std::string& source, std::string_view sample_token, std::size_t index);

// The data layer's results (what `toda detect` writes) as EvalBoxes, in
// the same order as serialise_results writes them (by sample token); meta
// as its five flags; unset num_pts become -1. Validated like a parsed file.
EvalBoxes eval_boxes_from_results(const data::nuscenes::Results& results, const std::string& source);

EvalBoxes parse_eval_boxes(std::string_view json_text, const std::string& source);
EvalBoxes read_eval_boxes(const std::string& path);
// Every key of every box (ego_translation only when set); meta when not null.
std::string serialise_eval_boxes(const EvalBoxes& boxes);
void write_eval_boxes(const std::string& path, const EvalBoxes& boxes);

}  // namespace toda::eval::nuscenes
