#include "augment/data/synth/shared_scene_scanner.h"

#include <stdexcept>

namespace toda::data::synth {

SharedSceneScanner::SharedSceneScanner(const SynthDomain& domain, const std::vector<SensorModel>& sensors) {
  if (sensors.empty())
    throw std::invalid_argument("SharedSceneScanner over domain '" + domain.name + "': no sensors given");
  synthesizers_.reserve(sensors.size());
  for (const SensorModel& sensor : sensors) {
    SynthDomain d = domain;
    d.sensor = sensor;
    synthesizers_.emplace_back(std::move(d), sensors);
  }
}

std::vector<Frame> SharedSceneScanner::scan(const std::string& split, std::int64_t index,
                                            std::vector<std::vector<std::int32_t>>* point_boxes) {
  std::vector<Frame> frames;
  frames.reserve(synthesizers_.size());
  if (point_boxes) point_boxes->assign(synthesizers_.size(), {});
  for (std::size_t s = 0; s < synthesizers_.size(); ++s)
    frames.push_back(synthesizers_[s].generate(split, index, point_boxes ? &(*point_boxes)[s] : nullptr));
  return frames;
}

}  // namespace toda::data::synth
