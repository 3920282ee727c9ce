// Augmentation can leave a training sample with no point (every point cropped,
// dropped or moved out of range). Both stage samplers then redraw it with a
// fresh key, draw index + attempt * dataset size, so the redraw is as
// reproducible as the first draw; after kMaxEmptySampleAttempts they give up
// with an error naming the sample.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>

#include "augment/data/frame.h"

namespace toda::stages {

inline constexpr int kMaxEmptySampleAttempts = 8;

// `build(draw_index)` makes one candidate; `sampler` and `origin` (the
// pipeline's file) name the sample in the error.
template <class Build>
toda::data::Frame redraw_until_nonempty(const std::string& sampler, const std::string& origin, std::uint64_t epoch,
                                        std::uint64_t index, std::uint64_t dataset_size, Build&& build) {
  for (int attempt = 0; attempt < kMaxEmptySampleAttempts; ++attempt) {
    toda::data::Frame frame = build(index + static_cast<std::uint64_t>(attempt) * dataset_size);
    if (frame.points.size() > 0) return frame;
  }
  throw std::runtime_error(sampler + " sample " + std::to_string(index) + " of epoch " + std::to_string(epoch) + " (" +
                           origin + ") came out empty " + std::to_string(kMaxEmptySampleAttempts) + " times");
}

}  // namespace toda::stages
