#include "worker/streamed_sample_source.h"

#include <spdlog/spdlog.h>

#include <limits>
#include <stdexcept>

#include "proto/rpc_host.h"
#include "worker/data_plane_reader.h"
#include "worker/frame_batch_codec.h"
#include "worker/stages/experiment_runner.h"

namespace toda::worker {

namespace {

using Clock = std::chrono::steady_clock;

std::string key_name(std::uint64_t epoch, std::uint64_t index) {
  return "(epoch " + std::to_string(epoch) + ", index " + std::to_string(index) + ")";
}

}  // namespace

bool streams_step(std::int64_t step, std::int64_t start_step, int block_steps, int k, int augmenters) {
  if (step < start_step || block_steps < 1 || augmenters < 1) return false;
  return ((step - start_step) / block_steps) % augmenters == k;
}

StreamedSampleSource::StreamedSampleSource(StreamedSourceOptions options) : options_(std::move(options)) {
  if (options_.endpoints.empty()) throw std::invalid_argument("streamed samples: no augmenter endpoints");
  if (options_.world_size < 1 || options_.rank < 0 || options_.rank >= options_.world_size)
    throw std::invalid_argument("streamed samples: rank " + std::to_string(options_.rank) + " outside world size " +
                                std::to_string(options_.world_size));
  if (options_.global_batch < 1 || options_.global_batch % options_.world_size != 0)
    throw std::invalid_argument("streamed samples: global batch " + std::to_string(options_.global_batch) +
                                " is not a positive multiple of the world size");
  if (options_.epochs < 1) throw std::invalid_argument("streamed samples: epochs must be >= 1");
  if (options_.start_step < 0 || options_.end_step < 0)
    throw std::invalid_argument("streamed samples: start_step and end_step must be >= 0");
  if (options_.block_steps < 1 || options_.max_steps_ahead < 1)
    throw std::invalid_argument("streamed samples: block_steps and max_steps_ahead must be >= 1");
  if (options_.cancel_poll.count() < 1) throw std::invalid_argument("streamed samples: cancel_poll must be >= 1 ms");
  consumed_through_ = options_.start_step;
  open_calls_.assign(options_.endpoints.size(), nullptr);
  for (std::size_t k = 0; k < options_.endpoints.size(); ++k) readers_.emplace_back([this, k] { reader_loop(k); });
  if (options_.cancelled) watcher_ = std::thread([this] { watch_cancellation(); });

  std::unique_lock<std::mutex> lock(mutex_);
  const bool known = changed_.wait_for(lock, options_.connect_timeout + std::chrono::seconds(5),
                                       [this] { return dataset_size_ > 0 || error_.has_value() || stopping_; });
  if (known && !error_ && !stopping_) return;
  const std::string why = error_      ? *error_
                          : stopping_ ? stopped_why_locked()
                                      : "no augmenter answered within the connect timeout";
  lock.unlock();
  stop();
  throw std::runtime_error("streamed samples: " + why);
}

StreamedSampleSource::~StreamedSampleSource() { stop(); }

void StreamedSampleSource::stop_locked() {
  stopping_ = true;
  for (DataPlaneReader* call : open_calls_)
    if (call) call->cancel();
}

std::string StreamedSampleSource::stopped_why_locked() const {
  return cancelled_ ? "cancelled (the assignment was aborted or the worker is stopping)" : "the source was stopped";
}

void StreamedSampleSource::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_locked();
  }
  changed_.notify_all();
  for (auto& t : readers_)
    if (t.joinable()) t.join();
  if (watcher_.joinable()) watcher_.join();
}

void StreamedSampleSource::watch_cancellation() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    changed_.wait_for(lock, options_.cancel_poll, [this] { return stopping_; });
    if (stopping_) return;
    lock.unlock();
    const bool cancel = options_.cancelled();  // the caller's state, outside our lock
    lock.lock();
    if (cancel && !stopping_) {
      cancelled_ = true;
      stop_locked();
      spdlog::warn("streamed samples (rank {}): cancelled; the streams are closed", options_.rank);
      lock.unlock();
      changed_.notify_all();
      return;
    }
  }
}

void StreamedSampleSource::fail(const std::string& why) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!error_) error_ = why;
  }
  spdlog::error("streamed samples (rank {}): {}", options_.rank, why);
  changed_.notify_all();
}

std::int64_t StreamedSampleSource::end_step_locked() const {
  if (options_.end_step > 0) return options_.end_step;
  if (dataset_size_ == 0) return std::numeric_limits<std::int64_t>::max();
  return static_cast<std::int64_t>(dataset_size_ / static_cast<std::size_t>(options_.global_batch)) *
         options_.epochs;
}

std::int64_t StreamedSampleSource::end_step() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return end_step_locked();
}

void StreamedSampleSource::reader_loop(std::size_t endpoint) {
  const std::string& address = options_.endpoints[endpoint];
  const auto channel = rpc::make_channel(address, options_.max_message_bytes);
  const std::int64_t stride = static_cast<std::int64_t>(options_.endpoints.size());
  std::uint64_t permutation_epoch = std::numeric_limits<std::uint64_t>::max();
  std::vector<std::uint64_t> permutation;

  for (std::int64_t block = static_cast<std::int64_t>(endpoint);; block += stride) {
    std::int64_t end = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stopping_ || error_) return;
      end = end_step_locked();
    }
    const std::int64_t begin = options_.start_step + block * options_.block_steps;
    if (begin >= end) return;
    std::int64_t next = begin;
    auto give_up_at = Clock::now() + options_.connect_timeout;
    while (true) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        end = end_step_locked();
      }
      const std::int64_t block_end = std::min(begin + options_.block_steps, end);
      if (next >= block_end) break;
      v1::StreamBatchesRequest request;
      request.set_experiment_id(options_.experiment_id);
      request.set_rank(options_.rank);
      request.set_world_size(options_.world_size);
      request.set_start_step(next);
      request.set_num_steps(block_end - next);
      try {
        DataPlaneReader reader(channel, request);
        struct OpenCall {  // registers the call for stop(), and takes it back before it closes
          StreamedSampleSource& self;
          std::size_t k;
          ~OpenCall() {
            std::lock_guard<std::mutex> lock(self.mutex_);
            self.open_calls_[k] = nullptr;
          }
        } open{*this, endpoint};
        {
          std::lock_guard<std::mutex> lock(mutex_);
          if (stopping_) return;
          open_calls_[endpoint] = &reader;
        }
        while (next < block_end) {
          {  // back-pressure: read step `next` only when the consumer is close enough
            std::unique_lock<std::mutex> lock(mutex_);
            changed_.wait(lock, [&] {
              return stopping_ || error_ || next < consumed_through_ + options_.max_steps_ahead;
            });
            if (stopping_ || error_) return;
          }
          auto step_batch = reader.next();
          if (!step_batch) {
            // The augmenter clamps a request to the stage's end, which the
            // first batch tells; anything shorter is a broken stream.
            std::int64_t known_end = 0;
            {
              std::lock_guard<std::mutex> lock(mutex_);
              known_end = end_step_locked();
            }
            if (next >= known_end) break;
            throw std::runtime_error("stream ended at step " + std::to_string(next) + " of [" +
                                     std::to_string(begin) + ", " + std::to_string(block_end) + ")");
          }
          const std::int64_t bytes = tensor_bytes(step_batch->tensors);
          FrameBatch batch;
          try {
            batch = decode_frame_batch(step_batch->tensors);
          } catch (const std::exception& e) {
            fail("augmenter " + address + " sent an undecodable batch for step " + std::to_string(next) + ": " +
                 e.what());
            return;
          }
          // The contract: stage, step, dataset size and every key.
          std::string broken;
          if (batch.stage != options_.stage)
            broken = "stage " + std::to_string(batch.stage) + " (expected " + std::to_string(options_.stage) + ")";
          else if (batch.step != next || step_batch->step != next)
            broken = "step " + std::to_string(batch.step) + " (expected " + std::to_string(next) + ")";
          std::size_t size = 0;
          if (broken.empty()) {
            std::lock_guard<std::mutex> lock(mutex_);
            if (dataset_size_ == 0) {
              try {
                const auto n = static_cast<std::size_t>(batch.dataset_size);
                const int fitted = stages::fitted_global_batch(options_.global_batch, n, options_.world_size);
                stages::validate_sample_order({n, fitted, options_.rank, options_.world_size});
                if (fitted != options_.global_batch)
                  spdlog::warn("streamed samples: {} samples, fewer than batch_size {}; batches of {}", n,
                               options_.global_batch, fitted);
                options_.global_batch = fitted;
                dataset_size_ = n;
              } catch (const std::invalid_argument& e) {
                broken = std::string("dataset size: ") + e.what();
              }
            }
            size = dataset_size_;
            if (broken.empty() && batch.dataset_size != size)
              broken = "dataset size " + std::to_string(batch.dataset_size) + " (expected " + std::to_string(size) + ")";
          }
          if (broken.empty()) {
            const stages::SampleOrder order{size, options_.global_batch, options_.rank, options_.world_size};
            const std::int64_t per_epoch = stages::steps_per_epoch(order);
            const auto epoch = static_cast<std::uint64_t>(next / per_epoch);
            if (epoch != permutation_epoch) {
              permutation = stages::epoch_permutation(options_.seed, epoch, size);
              permutation_epoch = epoch;
            }
            const auto expected = stages::rank_batch_indices(permutation, next % per_epoch, order);
            const std::size_t per_rank = static_cast<std::size_t>(options_.global_batch / options_.world_size);
            if (batch.samples.size() != per_rank) {
              broken = std::to_string(batch.samples.size()) + " samples (expected " + std::to_string(per_rank) + ")";
            } else {
              for (std::size_t i = 0; i < expected.size() && broken.empty(); ++i)
                if (batch.samples[i].epoch != epoch || batch.samples[i].index != expected[i])
                  broken = "sample " + std::to_string(i) + " keyed " +
                           key_name(batch.samples[i].epoch, batch.samples[i].index) + " (expected " +
                           key_name(epoch, expected[i]) + ")";
            }
          }
          if (!broken.empty()) {
            fail("augmenter " + address + " broke the sample order at step " + std::to_string(next) + ": " + broken);
            return;
          }
          {
            std::lock_guard<std::mutex> lock(mutex_);
            for (auto& s : batch.samples) {
              const Key key{s.epoch, s.index};
              if (ready_.count(key)) {
                error_ = "augmenter " + address + " sent " + key_name(s.epoch, s.index) + " twice";
                break;
              }
              ready_.emplace(key, std::make_pair(std::move(s.views), next));
            }
            ++stats_.batches;
            stats_.bytes += bytes;
          }
          changed_.notify_all();
          ++next;
          give_up_at = Clock::now() + options_.connect_timeout;
        }
      } catch (const std::exception& e) {
        {
          std::lock_guard<std::mutex> lock(mutex_);
          if (stopping_) return;  // stop() cancelled the call
        }
        if (Clock::now() > give_up_at) {
          fail("augmenter " + address + " failed at step " + std::to_string(next) + ": " + e.what());
          return;
        }
        int tries = 0;
        {
          std::unique_lock<std::mutex> lock(mutex_);
          tries = ++stats_.reconnects;
          changed_.wait_for(lock, std::chrono::milliseconds(200), [this] { return stopping_; });
          if (stopping_) return;
        }
        if (tries == 1 || tries % 50 == 0)
          spdlog::warn("streamed samples: reopening {} at step {} ({} tries): {}", address, next, tries, e.what());
      }
    }
  }
}

stages::SampleViews StreamedSampleSource::sample_views(std::uint64_t epoch, std::uint64_t index) const {
  const auto start = Clock::now();
  std::unique_lock<std::mutex> lock(mutex_);
  const Key key{epoch, index};
  const bool arrived = changed_.wait_for(lock, options_.sample_timeout, [&] {
    return ready_.count(key) > 0 || error_.has_value() || stopping_;
  });
  stats_.wait_seconds += std::chrono::duration<double>(Clock::now() - start).count();
  const auto it = ready_.find(key);
  if (it == ready_.end()) {
    if (error_) throw std::runtime_error("streamed sample " + key_name(epoch, index) + ": " + *error_);
    if (stopping_) throw std::runtime_error("streamed sample " + key_name(epoch, index) + ": " + stopped_why_locked());
    throw std::runtime_error("streamed sample " + key_name(epoch, index) + ": " +
                             (arrived ? "not streamed" : "nothing arrived within the sample timeout"));
  }
  stages::SampleViews views = std::move(it->second.first);
  const std::int64_t step = it->second.second;
  ready_.erase(it);
  if (++taken_per_step_[step] == options_.global_batch / options_.world_size) {
    taken_per_step_[step] = -1;  // complete
    while (true) {
      const auto done = taken_per_step_.find(consumed_through_);
      if (done == taken_per_step_.end() || done->second != -1) break;
      taken_per_step_.erase(done);
      ++consumed_through_;
    }
  }
  lock.unlock();
  changed_.notify_all();
  return views;
}

toda::data::Frame StreamedSampleSource::sample(std::uint64_t epoch, std::uint64_t index) const {
  return sample_views(epoch, index).view;
}

StreamStats StreamedSampleSource::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  StreamStats s = stats_;
  s.buffered_samples = static_cast<std::int64_t>(ready_.size());
  return s;
}

}  // namespace toda::worker
