// SampleSource: what a training stage draws its samples from. A sample is
// the Frame the detector trains on for (epoch, index), already augmented;
// two-view objectives (AdvMix's D_AM and D_PM) also get a second view of
// the same index.
//
// Guarantees (every implementation must keep them):
//  - sample(epoch, index) and sample_views(epoch, index) are pure functions
//    of (epoch, index) and the source's construction arguments: any process,
//    any thread, in any call order, builds the same frames. The trainer's
//    prefetching, a resumed run and every rank of a data-parallel group rely
//    on it.
//  - They are const and thread-safe.
//  - index < size(); out of range throws std::out_of_range.
//
// FrameListSource serves frames held in memory, optionally run through an
// augment::AugmentPipeline keyed by SampleKey{seed, epoch, index}.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "augment/augment_pipeline.h"
#include "augment/data/frame.h"

namespace toda::stages {

// One index's views. `second_view` is set only by two-view sources.
struct SampleViews {
  toda::data::Frame view;
  std::optional<toda::data::Frame> second_view;
};

class SampleSource {
 public:
  virtual ~SampleSource() = default;
  // Samples per epoch.
  virtual std::size_t size() const = 0;
  // The training frame of (epoch, index); see the guarantees above.
  virtual toda::data::Frame sample(std::uint64_t epoch, std::uint64_t index) const = 0;
  // Both views of (epoch, index). The default has one view: sample().
  virtual SampleViews sample_views(std::uint64_t epoch, std::uint64_t index) const {
    return {sample(epoch, index), std::nullopt};
  }
};

class FrameListSource : public SampleSource {
 public:
  // The frames as they are (every epoch the same).
  explicit FrameListSource(std::vector<toda::data::Frame> frames);
  // Each frame through `pipeline` with SampleKey{seed, epoch, index}; the
  // pipeline must not read a partner (std::invalid_argument otherwise).
  FrameListSource(std::vector<toda::data::Frame> frames, std::shared_ptr<const toda::augment::AugmentPipeline> pipeline,
                  std::uint64_t seed);

  std::size_t size() const override { return frames_.size(); }
  toda::data::Frame sample(std::uint64_t epoch, std::uint64_t index) const override;

  const std::vector<toda::data::Frame>& frames() const { return frames_; }

 private:
  std::vector<toda::data::Frame> frames_;
  std::shared_ptr<const toda::augment::AugmentPipeline> pipeline_;
  std::uint64_t seed_ = 0;
};

}  // namespace toda::stages
