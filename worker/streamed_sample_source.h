// StreamedSampleSource: a trainer rank's SampleSource whose samples come
// from augmentation workers over the data plane instead of being built
// locally. The trainer loop (stages/detector_trainer.h) asks it for
// (epoch, index) in the sample-order contract (stages/sample_order.h); it
// answers with the frames the augmenters streamed for that key.
//
// How: the rank's augmenters share its steps in blocks of `block_steps`
// (augmenter k of K serves blocks k, k+K, ...); one thread per augmenter
// opens a StreamBatches call per block and files each decoded sample under
// its key. Every streamed batch is checked against the contract: its stage,
// its step, the dataset size, and each sample's (epoch, index) must be
// exactly those this rank's step takes (rank_batch_indices); anything else
// fails the source.
//
// Guarantees:
// - sample_views(epoch, index) blocks until that key has arrived and hands
//   it out once (a key is streamed once, so a second request for it waits
//   for `sample_timeout`); it throws std::runtime_error naming the key and
//   the cause when a stream broke for good, a batch broke the contract, or
//   `sample_timeout` passed.
// - Back-pressure: a reader does not read step s until fewer than
//   `max_steps_ahead` steps are buffered ahead of the consumer; gRPC flow
//   control then stalls the augmenter.
// - A stream that fails (the augmenter not yet serving, a dropped
//   connection) is reopened at its first missing step, since augmenters
//   build every batch as a pure function of its key; `connect_timeout`
//   bounds how long that is retried.
// - size() is the augmenters' dataset size, learned from the first batch
//   (the constructor waits for it).
// - Cancellation: when `cancelled` is set, a watcher polls it every
//   `cancel_poll`; once it answers true the source stops as stop() does,
//   cancelling the open StreamBatches calls, and every waiter (the
//   constructor, sample_views) throws std::runtime_error saying
//   "cancelled" at once, instead of reopening a dead stream until
//   `connect_timeout` (an aborted assignment, a stopping worker).
// - stop() cancels the open StreamBatches calls, so it returns even while
//   an augmenter holds a stream open without sending.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "worker/stages/sample_order.h"
#include "worker/stages/sample_source.h"

namespace toda::worker {

class DataPlaneReader;

// Steps per StreamBatches call; trainers and augmenters must agree on it.
constexpr int kStreamBlockSteps = 8;

// Whether the k-th of a rank's K augmenters streams global `step` of an
// attempt that starts at `start_step` (blocks k, k+K, ... of `block_steps`).
bool streams_step(std::int64_t step, std::int64_t start_step, int block_steps, int k, int augmenters);

struct StreamedSourceOptions {
  std::string experiment_id;
  int stage = 0;                       // toda.v1.Stage the batches must carry
  std::vector<std::string> endpoints;  // "host:port" of this rank's augmenters; >= 1
  int rank = 0;
  int world_size = 1;
  int global_batch = 1;                // the stage's batch_size (stages::fitted_global_batch applies)
  std::uint64_t seed = 0;              // of the sample order
  int epochs = 1;
  std::int64_t start_step = 0;         // first global step streamed
  std::int64_t end_step = 0;           // one past the last; 0: epochs * steps per epoch
  int block_steps = kStreamBlockSteps; // steps per StreamBatches call
  int max_steps_ahead = 4;             // buffered steps beyond the consumer
  std::chrono::milliseconds connect_timeout{120000};
  std::chrono::milliseconds sample_timeout{300000};
  int max_message_bytes = 64 << 20;
  std::function<bool()> cancelled;     // polled off the caller's thread; unset: never
  std::chrono::milliseconds cancel_poll{100};
};

// Counters of the data plane as this rank saw it.
struct StreamStats {
  std::int64_t batches = 0;         // step batches received
  std::int64_t bytes = 0;           // tensor bytes received
  double wait_seconds = 0;          // the trainer's time blocked in sample_views (data wait)
  std::int64_t buffered_samples = 0;  // received and not yet handed out
  int reconnects = 0;
};

class StreamedSampleSource final : public stages::SampleSource {
 public:
  // Starts the readers and waits until the first batch tells the dataset
  // size. Throws std::invalid_argument for bad options, std::runtime_error
  // when no augmenter answered within connect_timeout.
  explicit StreamedSampleSource(StreamedSourceOptions options);
  ~StreamedSampleSource() override;
  StreamedSampleSource(const StreamedSampleSource&) = delete;
  StreamedSampleSource& operator=(const StreamedSampleSource&) = delete;

  std::size_t size() const override { return dataset_size_; }
  toda::data::Frame sample(std::uint64_t epoch, std::uint64_t index) const override;
  stages::SampleViews sample_views(std::uint64_t epoch, std::uint64_t index) const override;

  StreamStats stats() const;
  // Steps of the stream: [start_step, end_step()).
  std::int64_t end_step() const;
  // The global batch in use (fitted to the dataset size).
  int global_batch() const { return options_.global_batch; }
  // Stops the readers (idempotent; the destructor calls it).
  void stop();

 private:
  using Key = std::pair<std::uint64_t, std::uint64_t>;
  void reader_loop(std::size_t endpoint);
  void watch_cancellation();
  // Under mutex_: stopping_, and the open calls cancelled.
  void stop_locked();
  std::string stopped_why_locked() const;
  void fail(const std::string& why);
  std::int64_t end_step_locked() const;

  StreamedSourceOptions options_;
  std::size_t dataset_size_ = 0;

  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  mutable std::map<Key, std::pair<stages::SampleViews, std::int64_t>> ready_;  // key -> (views, step)
  mutable std::map<std::int64_t, int> taken_per_step_;                  // step -> samples handed out
  mutable std::int64_t consumed_through_ = 0;  // steps below it are fully handed out
  std::optional<std::string> error_;
  bool stopping_ = false;
  bool cancelled_ = false;
  std::vector<DataPlaneReader*> open_calls_;  // per reader: its StreamBatches call, or null
  mutable StreamStats stats_;
  std::vector<std::thread> readers_;
  std::thread watcher_;
};

}  // namespace toda::worker
