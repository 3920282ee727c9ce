// SharedSceneScanner: one synthetic scene scanned by several sensors at the
// same instant, for experiments that compare sensors on identical content
// (LiDAR distribution matching fidelity: a source-sensor scan converted to
// the target sensor against the target sensor's own scan).
//
// Each sensor gets a FrameSynthesizer over `domain` with its own sensor and
// the whole sensor list as scene_sensors (frame_synthesizer.h), so frame
// (split, index) of every sensor shows the same scene at the same time, with
// exact per-box point counts for each. The domain's format and frame
// convention apply to every frame; each sensor keeps its own mount (set the
// mounts equal to compare sampling patterns from one viewpoint). Each frame
// lists the scene's objects within its own sensor's range, in scene order,
// with ids shared across frames; with equal mounts (or vehicle-frame
// output) a shared id has the same box pose in every frame.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "augment/data/frame.h"
#include "augment/data/sensor_model.h"
#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/synth_config.h"

namespace toda::data::synth {

class SharedSceneScanner {
 public:
  // Throws std::invalid_argument for an empty sensor list or an invalid
  // domain or sensor (see FrameSynthesizer).
  SharedSceneScanner(const SynthDomain& domain, const std::vector<SensorModel>& sensors);

  int sensors() const { return static_cast<int>(synthesizers_.size()); }

  // Frame (split, index) as each sensor records it, in the order of the
  // sensor list. `point_boxes` (optional) receives FrameSynthesizer's
  // per-point box indices for each frame.
  std::vector<Frame> scan(const std::string& split, std::int64_t index,
                          std::vector<std::vector<std::int32_t>>* point_boxes = nullptr);

  // The scene behind the last scan (the same for every sensor).
  const Scene& scene() const { return synthesizers_.front().scene(); }

 private:
  std::vector<FrameSynthesizer> synthesizers_;
};

}  // namespace toda::data::synth
