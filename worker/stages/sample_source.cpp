#include "worker/stages/sample_source.h"

#include <stdexcept>
#include <string>
#include <utility>

namespace toda::stages {

FrameListSource::FrameListSource(std::vector<toda::data::Frame> frames) : frames_(std::move(frames)) {}

FrameListSource::FrameListSource(std::vector<toda::data::Frame> frames,
                                 std::shared_ptr<const toda::augment::AugmentPipeline> pipeline, std::uint64_t seed)
    : frames_(std::move(frames)), pipeline_(std::move(pipeline)), seed_(seed) {
  if (pipeline_ && pipeline_->needs_partner())
    throw std::invalid_argument(
        "FrameListSource: the augmentation pipeline reads a partner frame; a frame list has none");
}

toda::data::Frame FrameListSource::sample(std::uint64_t epoch, std::uint64_t index) const {
  if (index >= frames_.size())
    throw std::out_of_range("FrameListSource: sample " + std::to_string(index) + " of " +
                            std::to_string(frames_.size()));
  const toda::data::Frame& frame = frames_[static_cast<std::size_t>(index)];
  if (!pipeline_) return frame;
  toda::augment::SampleInputs inputs;
  inputs.primary = toda::augment::make_sample(frame, toda::augment::Origin::kSource);
  return pipeline_->run(std::move(inputs), {seed_, epoch, index}).sample.frame;
}

}  // namespace toda::stages
