// StepPrefetcher: builds the samples of upcoming training steps on
// background threads while the current step trains, so augmentation
// overlaps compute.
//
// Guarantees: take() returns the steps in the order they were queued, each
// holding exactly the views source.sample_views(epoch, index) gives for its
// indices, in index order: since samples are pure functions of (epoch,
// index), results do not depend on the thread count (0 threads builds in
// take() itself). An exception thrown while building a sample is rethrown
// by the take() of its step. The destructor waits for the running builds
// and drops the rest.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <mutex>
#include <thread>
#include <vector>

#include "worker/stages/sample_source.h"
#include "worker/stages/training_objective.h"

namespace toda::stages {

struct StepRequest {
  std::uint64_t epoch = 0;
  std::int64_t step = 0;               // global step
  std::vector<std::uint64_t> indices;  // this rank's samples of the step
};

class StepPrefetcher {
 public:
  // `threads` background builders (0: none). Requires two views from every
  // sample when `two_views`, and fails the step naming the sample otherwise.
  StepPrefetcher(const SampleSource& source, int threads, bool two_views);
  ~StepPrefetcher();
  StepPrefetcher(const StepPrefetcher&) = delete;
  StepPrefetcher& operator=(const StepPrefetcher&) = delete;

  // Queues a step's samples for building.
  void enqueue(StepRequest request);
  // Steps queued and not yet taken.
  std::size_t pending() const { return steps_.size(); }
  // The oldest queued step's input, waiting for its samples. Throws
  // std::logic_error when nothing is queued.
  StepInput take();

 private:
  struct PendingStep {
    StepRequest request;
    std::vector<std::future<SampleViews>> views;
  };
  void worker_loop();
  SampleViews build(std::uint64_t epoch, std::uint64_t index) const;

  const SampleSource& source_;
  bool two_views_;
  std::deque<PendingStep> steps_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::packaged_task<SampleViews()>> tasks_;
  bool stopping_ = false;
};

}  // namespace toda::stages
