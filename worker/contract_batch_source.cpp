#include "worker/contract_batch_source.h"

#include <chrono>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

#include "worker/frame_batch_codec.h"
#include "worker/stages/sample_order.h"

namespace toda::worker {

ContractBatchSource::ContractBatchSource(std::shared_ptr<const stages::SampleSource> source,
                                         ContractBatchOptions options)
    : source_(std::move(source)), options_(options) {
  if (!source_) throw std::invalid_argument("contract batches: null sample source");
  if (options_.epochs < 1) throw std::invalid_argument("contract batches: epochs must be >= 1");
  if (options_.threads < 1) throw std::invalid_argument("contract batches: threads must be >= 1");
  stages::validate_sample_order({source_->size(), options_.global_batch, 0, 1});
  per_epoch_ = stages::steps_per_epoch({source_->size(), options_.global_batch, 0, 1});
  total_steps_ = per_epoch_ * options_.epochs;
}

NamedTensors ContractBatchSource::batch(std::int64_t step, int rank, int world_size) const {
  if (step < 0 || step >= total_steps_)
    throw std::invalid_argument("contract batches: step " + std::to_string(step) + " outside [0, " +
                                std::to_string(total_steps_) + ")");
  const stages::SampleOrder order{source_->size(), options_.global_batch, rank, world_size};
  stages::validate_sample_order(order);
  const auto epoch = static_cast<std::uint64_t>(step / per_epoch_);
  const auto indices = stages::rank_batch_indices(options_.seed, epoch, step % per_epoch_, order);

  const auto start = std::chrono::steady_clock::now();
  FrameBatch batch;
  batch.stage = options_.stage;
  batch.dataset_size = source_->size();
  batch.step = step;
  batch.samples.resize(indices.size());
  std::exception_ptr failure;
  std::mutex failure_mutex;
  const auto build = [&](std::size_t first) {
    for (std::size_t i = first; i < indices.size(); i += static_cast<std::size_t>(options_.threads)) {
      try {
        auto& s = batch.samples[i];
        s.epoch = epoch;
        s.index = indices[i];
        s.views = options_.two_views ? source_->sample_views(epoch, indices[i])
                                     : stages::SampleViews{source_->sample(epoch, indices[i]), std::nullopt};
        if (options_.two_views && !s.views.second_view)
          throw std::invalid_argument("contract batches: sample " + std::to_string(indices[i]) +
                                      " has no second view");
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
      }
    }
  };
  const std::size_t threads = std::min<std::size_t>(static_cast<std::size_t>(options_.threads), indices.size());
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(build, t);
  build(0);
  for (auto& t : pool) t.join();
  augment_micros_ += std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - start).count();
  if (failure) std::rethrow_exception(failure);
  return encode_frame_batch(batch);
}

}  // namespace toda::worker
