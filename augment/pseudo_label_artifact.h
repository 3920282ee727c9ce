// The pseudo-label artifact: what the frozen teacher computes once per
// experiment for every unlabelled target scan -- its filtered pseudo-boxes
// and d(L_det)/d(xyz) for every point of the scan -- and what AdvMix's
// augmenters read on every load of a pseudo-labelled frame. Torch-free, so
// CPU-only augmentation workers read it without the model.
//
// File layout (little-endian):
//   "TODAPL01"  u32 header_len  header JSON (format_version, experiment,
//                                teacher, created_by, options, ...)
//   records:    u32 body_len  u32 crc32c(body)  body
//     body:     u32 id_len id  u64 points_fingerprint  i64 num_points
//               u32 num_boxes  num_boxes x {f64 x y z dx dy dz heading,
//               f32 score, i32 class}  num_points x 3 f32 gradient
//   index:      u32 count  count x {u32 id_len id  u64 offset}
//   footer:     u64 index_offset  "TODAPLIX"
//
// Guarantees:
//  - The writer writes to "<path>.partial.<pid>.<n>" (a name of its own, so
//    two passes over one path never share a file); finish() flushes it to
//    disk and renames it into place. A crashed pseudo-labelling pass never
//    leaves a file that looks complete, a failed one leaves the earlier
//    artifact in place, and a finished one survives a power loss.
//  - Every record is CRC-checked on read; a truncated or corrupt file, an
//    unknown frame id or a frame whose points no longer match the
//    fingerprint (the scan changed since the teacher saw it) throws
//    toda::data::DatasetError naming the file and the frame.
//  - Gradient row i belongs to point i of the scan as the dataset reader
//    returns it (before any augmentation).
#pragma once

#include <cstdint>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "augment/adversarial_points.h"
#include "augment/data/frame.h"

namespace toda::augment {

struct PseudoLabelRecord {
  std::string frame_id;
  std::uint64_t points_fingerprint = 0;
  std::vector<toda::data::Box3D> boxes;  // center, size, heading, score, cls
  PointGradient gradient;                // [num_points, 3]
};

// FNV-1a 64 over the bit patterns of the scan's x, y, z (row order).
std::uint64_t points_fingerprint(const toda::data::PointCloud& points);

class PseudoLabelArtifactWriter {
 public:
  // header_json: a JSON object (text) stored verbatim with format_version added.
  PseudoLabelArtifactWriter(std::string path, const std::string& header_json);
  ~PseudoLabelArtifactWriter();
  PseudoLabelArtifactWriter(const PseudoLabelArtifactWriter&) = delete;
  PseudoLabelArtifactWriter& operator=(const PseudoLabelArtifactWriter&) = delete;

  // Throws std::invalid_argument for a duplicate frame id, a gradient whose
  // row count is not points.size(), or non-finite values.
  void add(const std::string& frame_id, const toda::data::PointCloud& points,
           const std::vector<toda::data::Box3D>& boxes, const PointGradient& gradient);
  // Writes the index and moves the file into place. Without it, the
  // destructor removes the partial file.
  void finish();
  std::size_t frames() const { return offsets_.size(); }

 private:
  std::string path_;
  std::string partial_;  // where the records go until finish() renames it to path_
  std::ofstream out_;
  std::map<std::string, std::uint64_t> offsets_;
  bool finished_ = false;
};

class PseudoLabelArtifactReader {
 public:
  // Reads the header and the index. Throws DatasetError.
  explicit PseudoLabelArtifactReader(std::string path);

  const std::string& header_json() const { return header_json_; }
  std::vector<std::string> frame_ids() const;
  bool contains(const std::string& frame_id) const { return offsets_.count(frame_id) > 0; }
  // The record of one frame. Thread-safe (each call opens its own stream).
  PseudoLabelRecord read(const std::string& frame_id) const;
  // read(), then checks the record against the scan it is applied to.
  PseudoLabelRecord read_for(const toda::data::Frame& scan) const;

 private:
  std::string path_;
  std::string header_json_;
  std::map<std::string, std::uint64_t> offsets_;
};

}  // namespace toda::augment
