#include "worker/stages/step_prefetcher.h"

#include <stdexcept>
#include <string>
#include <utility>

namespace toda::stages {

StepPrefetcher::StepPrefetcher(const SampleSource& source, int threads, bool two_views)
    : source_(source), two_views_(two_views) {
  for (int t = 0; t < threads; ++t) workers_.emplace_back([this] { worker_loop(); });
}

StepPrefetcher::~StepPrefetcher() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    tasks_.clear();  // broken promises for what never ran; nobody waits on them
  }
  wake_.notify_all();
  for (std::thread& w : workers_) w.join();
}

SampleViews StepPrefetcher::build(std::uint64_t epoch, std::uint64_t index) const {
  SampleViews views = source_.sample_views(epoch, index);
  if (two_views_ && !views.second_view)
    throw std::invalid_argument("training: the objective needs two views, but sample " + std::to_string(index) +
                                " of epoch " + std::to_string(epoch) + " has one");
  return views;
}

void StepPrefetcher::worker_loop() {
  for (;;) {
    std::packaged_task<SampleViews()> task;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || !tasks_.empty(); });
      if (stopping_) return;
      task = std::move(tasks_.front());
      tasks_.pop_front();
    }
    task();  // exceptions land in the future
  }
}

void StepPrefetcher::enqueue(StepRequest request) {
  PendingStep pending;
  pending.request = std::move(request);
  if (!workers_.empty()) {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      for (const std::uint64_t index : pending.request.indices) {
        const std::uint64_t epoch = pending.request.epoch;
        std::packaged_task<SampleViews()> task([this, epoch, index] { return build(epoch, index); });
        pending.views.push_back(task.get_future());
        tasks_.push_back(std::move(task));
      }
    }
    wake_.notify_all();
  }
  steps_.push_back(std::move(pending));
}

StepInput StepPrefetcher::take() {
  if (steps_.empty()) throw std::logic_error("StepPrefetcher::take: no step queued");
  PendingStep pending = std::move(steps_.front());
  steps_.pop_front();
  StepInput input;
  input.epoch = pending.request.epoch;
  input.step = pending.request.step;
  const std::size_t n = pending.request.indices.size();
  input.frames.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    SampleViews views =
        workers_.empty() ? build(pending.request.epoch, pending.request.indices[i]) : pending.views[i].get();
    input.frames.push_back(std::move(views.view));
    if (views.second_view) input.second_views.push_back(std::move(*views.second_view));
  }
  if (!input.second_views.empty() && input.second_views.size() != input.frames.size())
    throw std::invalid_argument("training: step " + std::to_string(input.step) + " has " +
                                std::to_string(input.second_views.size()) + " second views for " +
                                std::to_string(n) + " samples");
  return input;
}

}  // namespace toda::stages
