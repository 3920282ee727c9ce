#include "augment/pipeline_sample.h"

#include <cmath>
#include <stdexcept>

#include "augment/data/dataset.h"
#include "augment/data/geometry.h"

namespace toda::augment {

using toda::data::DatasetError;

const char* to_string(Origin origin) {
  switch (origin) {
    case Origin::kSource: return "source";
    case Origin::kTarget: return "target";
    case Origin::kPasted: return "pasted";
    case Origin::kAdded: return "added";
  }
  return "unknown";
}

const char* to_string(InputSlot slot) { return slot == InputSlot::kPrimary ? "primary" : "partner"; }

InputSlot parse_input_slot(const std::string& name) {
  if (name == "primary") return InputSlot::kPrimary;
  if (name == "partner") return InputSlot::kPartner;
  throw std::invalid_argument("unknown input '" + name + "' (expected primary or partner)");
}

Sample make_sample(toda::data::Frame frame, Origin origin, FrameLabels labels, std::optional<PointGradient> gradient) {
  Sample s;
  s.point_origin.assign(static_cast<std::size_t>(frame.points.size()), origin);
  s.box_origin.assign(frame.boxes.size(), origin);
  s.frame = std::move(frame);
  s.labels = labels;
  s.gradient = std::move(gradient);
  return s;
}

Sample& SampleInputs::at(InputSlot slot) {
  if (slot == InputSlot::kPrimary) return primary;
  if (!partner) throw std::invalid_argument("the pipeline needs a partner frame and none was given");
  return *partner;
}

const Sample& SampleInputs::at(InputSlot slot) const { return const_cast<SampleInputs*>(this)->at(slot); }

void check_sample(const Sample& sample, const std::string& where, bool allow_empty) {
  const auto& f = sample.frame;
  const std::string prefix = where + " frame '" + f.frame_id + "': ";
  const std::int64_t n = f.points.size();
  if (n == 0 && !allow_empty) throw DatasetError(prefix + "the scan has no points");
  try {
    f.points.check_consistent(prefix);
  } catch (const std::invalid_argument& e) {
    throw DatasetError(e.what());
  }
  const auto& p = f.points.xyzi;
  for (std::int64_t i = 0; i < n; ++i)
    if (!p.row(i).allFinite()) throw DatasetError(prefix + "point " + std::to_string(i) + " has a non-finite value");
  if (f.points.has_time())
    for (std::int64_t i = 0; i < n; ++i)
      if (!std::isfinite(f.points.time[static_cast<std::size_t>(i)]))
        throw DatasetError(prefix + "point " + std::to_string(i) + " has a non-finite time");
  if (sample.gradient) {
    if (sample.gradient->rows() != n)
      throw DatasetError(prefix + "gradient has " + std::to_string(sample.gradient->rows()) + " rows for " +
                         std::to_string(n) + " points");
    for (std::int64_t i = 0; i < n; ++i)
      if (!sample.gradient->row(i).allFinite())
        throw DatasetError(prefix + "gradient row " + std::to_string(i) + " is not finite");
  }
  if (static_cast<std::int64_t>(sample.point_origin.size()) != n)
    throw DatasetError(prefix + std::to_string(sample.point_origin.size()) + " point origins for " +
                       std::to_string(n) + " points");
  if (sample.box_origin.size() != f.boxes.size())
    throw DatasetError(prefix + std::to_string(sample.box_origin.size()) + " box origins for " +
                       std::to_string(f.boxes.size()) + " boxes");
  for (std::size_t b = 0; b < f.boxes.size(); ++b) {
    const auto& box = f.boxes[b];
    if (!box.center.allFinite() || !box.size.allFinite() || !std::isfinite(box.heading) ||
        !std::isfinite(box.score) || (box.size.array() < 0).any())
      throw DatasetError(prefix + "box " + std::to_string(b) + " has a non-finite or negative parameter");
  }
}

void recount_box_points(toda::data::Frame& frame) {
  const auto counts = toda::data::count_points_in_boxes(frame.points.xyzi, frame.boxes);
  for (std::size_t b = 0; b < frame.boxes.size(); ++b) frame.boxes[b].num_points = counts[b];
}

}  // namespace toda::augment
