#include "worker/stages/frame_dataset.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <exception>
#include <memory>
#include <string>

#include "augment/data/dataset.h"
#include "augment/intensity_normalization.h"
#include "augment/pipeline_sample.h"
#include "augment/range_crop.h"

namespace toda::stages {

FramePreprocessing preprocessing_for(const toda::model::DetectorConfig& config) {
  FramePreprocessing p;
  p.range = config.point_cloud_range;
  p.class_names = config.class_names();
  return p;
}

void preprocess_frame(toda::data::Frame& frame, const FramePreprocessing& options) {
  frame.points.drop_non_finite();
  if (options.normalize_intensity) toda::augment::normalize_intensity(frame);
  if (options.crop_to_range) {
    toda::augment::PointCloudRange range;
    range.min = Eigen::Vector3d(options.range[0], options.range[1], options.range[2]);
    range.max = Eigen::Vector3d(options.range[3], options.range[4], options.range[5]);
    frame = toda::augment::crop_to_range(frame, range);  // recounts num_points
  } else {
    toda::augment::recount_box_points(frame);
  }
  if (!options.class_names.empty() || options.min_box_points > 0) {
    const auto keep = [&](const toda::data::Box3D& box) {
      if (box.num_points < options.min_box_points) return false;
      if (options.class_names.empty()) return true;
      const std::string name = toda::data::to_string(box.cls);
      return std::find(options.class_names.begin(), options.class_names.end(), name) != options.class_names.end();
    };
    frame.boxes.erase(std::remove_if(frame.boxes.begin(), frame.boxes.end(), [&](const auto& b) { return !keep(b); }),
                      frame.boxes.end());
  }
}

std::vector<toda::data::Frame> load_frames(const toda::data::DatasetLocation& location,
                                           const FramePreprocessing& options, std::size_t limit) {
  const std::unique_ptr<toda::data::DatasetReader> reader = toda::data::open_dataset_reader(location);
  const std::vector<std::string>& ids = reader->frame_ids();
  const std::string where = std::string(toda::data::to_string(location.kind)) + " dataset at " + location.root +
                            (location.split.empty() ? "" : " (split " + location.split + ")");
  if (ids.empty()) throw toda::data::DatasetError(where + " has no frames");
  const std::size_t n = limit == 0 ? ids.size() : std::min(limit, ids.size());
  std::vector<toda::data::Frame> frames;
  frames.reserve(n);
  std::size_t boxes = 0;
  for (std::size_t i = 0; i < n; ++i) {
    toda::data::Frame frame;
    try {
      frame = reader->read(ids[i]);
    } catch (const std::exception& e) {
      throw toda::data::DatasetError(where + ": frame " + std::to_string(i) + " ('" + ids[i] +
                                     "') could not be read: " + e.what());
    }
    preprocess_frame(frame, options);
    if (frame.points.empty())
      throw toda::data::DatasetError(where + ": frame " + std::to_string(i) + " ('" + ids[i] +
                                     "') has no finite points inside the detector's range");
    boxes += frame.boxes.size();
    frames.push_back(std::move(frame));
  }
  spdlog::info("loaded {} frames ({} boxes) from {}", frames.size(), boxes, where);
  return frames;
}

}  // namespace toda::stages
