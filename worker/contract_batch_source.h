// ContractBatchSource: the augmentation worker's BatchSource for a training
// stage. The batch of global step s for trainer rank r of W holds the
// samples the sample-order contract (stages/sample_order.h) gives that rank
// at that step, built by the stage's SampleSource (both views when it has
// two), in the wire form of frame_batch_codec.h.
//
// Guarantees: batch(s, r, W) is a pure function of (s, r, W) and the
// construction arguments, so any augmenter builds the same bytes for the
// same key; the samples of one batch are built on up to `threads` threads
// and kept in contract order. A step outside [0, total_steps()) or a world
// size the global batch does not divide throws std::invalid_argument.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>

#include "worker/batch_source.h"
#include "worker/stages/sample_source.h"

namespace toda::worker {

struct ContractBatchOptions {
  int stage = 0;            // toda.v1.Stage written into each batch's header
  int global_batch = 1;     // G
  std::uint64_t seed = 0;   // of the sample order
  int epochs = 1;
  bool two_views = false;   // stream sample_views()' second view too
  int threads = 1;          // builders per batch
};

class ContractBatchSource final : public BatchSource {
 public:
  ContractBatchSource(std::shared_ptr<const stages::SampleSource> source, ContractBatchOptions options);

  NamedTensors batch(std::int64_t step, int rank, int world_size) const override;

  std::int64_t total_steps() const { return total_steps_; }
  std::int64_t steps_per_epoch() const { return per_epoch_; }
  // Seconds spent building samples, summed over batches (for metrics).
  double augment_seconds() const { return augment_micros_.load() / 1e6; }

 private:
  std::shared_ptr<const stages::SampleSource> source_;
  ContractBatchOptions options_;
  std::int64_t per_epoch_ = 0;
  std::int64_t total_steps_ = 0;
  mutable std::atomic<std::int64_t> augment_micros_{0};
};

}  // namespace toda::worker
