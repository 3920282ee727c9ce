#include "worker/augmenter_data_plane.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <deque>
#include <optional>
#include <stdexcept>
#include <thread>

#include "worker/data_plane_access.h"
#include "worker/data_plane_service.h"
#include "worker/frame_batch_codec.h"

namespace toda::worker {

AugmenterDataPlane::AugmenterDataPlane(AugmenterMetrics* metrics, std::int64_t max_chunk_bytes, int build_ahead,
                                       std::shared_ptr<const server::AccessPolicy> access)
    : metrics_(metrics), max_chunk_bytes_(max_chunk_bytes), build_ahead_(build_ahead), access_(std::move(access)) {
  if (max_chunk_bytes_ <= 0) throw std::invalid_argument("augmenter data plane: max_chunk_bytes must be > 0");
  if (build_ahead_ < 1) throw std::invalid_argument("augmenter data plane: build_ahead must be >= 1");
}

void AugmenterDataPlane::serve(ServedStage stage) {
  if (!stage.source) throw std::invalid_argument("augmenter data plane: stage without a batch source");
  std::lock_guard<std::mutex> lock(mutex_);
  stage_ = std::make_shared<const ServedStage>(std::move(stage));
  sent_.clear();
}

void AugmenterDataPlane::clear() {
  std::lock_guard<std::mutex> lock(mutex_);
  stage_.reset();
  sent_.clear();
}

bool AugmenterDataPlane::sent_all() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!stage_) return false;
  for (const auto& share : stage_->ranks) {
    const auto it = sent_.find(share.rank);
    for (std::int64_t step = stage_->start_step; step < stage_->source->total_steps(); ++step) {
      if (!streams_step(step, stage_->start_step, stage_->block_steps, share.k, share.augmenters)) continue;
      if (it == sent_.end() || !it->second.count(step)) return false;
    }
  }
  return true;
}

grpc::Status AugmenterDataPlane::StreamBatches(grpc::ServerContext* context, const v1::StreamBatchesRequest* request,
                                               grpc::ServerWriter<v1::BatchChunk>* writer) {
  const OpenStream open(metrics_);  // toda_rpc_open_streams while the call runs
  if (auto refused = check_data_plane_caller(*context, access_); !refused.ok()) return refused;
  const std::string peer = rpc::peer_host(context->peer());
  const auto slot = streams_.try_open(peer);
  if (!slot)
    return {grpc::StatusCode::RESOURCE_EXHAUSTED, peer + " already holds " + std::to_string(kMaxStreamsPerPeerHost) +
                                                      " open streams to this augmenter, the most one host may"};
  std::shared_ptr<const ServedStage> stage;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stage = stage_;
  }
  if (!stage) return {grpc::StatusCode::UNAVAILABLE, "this augmenter serves no stage right now"};
  StreamScope scope;
  scope.experiment_id = stage->experiment_id;
  scope.world_size = stage->world_size;
  for (const auto& share : stage->ranks) scope.ranks.push_back(share.rank);
  scope.total_steps = stage->source->total_steps();
  StepRange range;
  try {
    range = check_stream_request(*request, scope);
  } catch (const StreamRequestError& e) {
    return {e.not_found() ? grpc::StatusCode::NOT_FOUND : grpc::StatusCode::INVALID_ARGUMENT, e.what()};
  }
  const std::int64_t first = range.first;
  const std::int64_t count = range.count;

  // Builder thread: batches [first, first + count) into a bounded queue.
  std::mutex queue_mutex;
  std::condition_variable queue_changed;
  std::deque<NamedTensors> queue;
  bool stop = false;
  std::optional<std::string> build_error;
  std::thread builder([&] {
    for (std::int64_t step = first; step < first + count; ++step) {
      {
        std::unique_lock<std::mutex> lock(queue_mutex);
        queue_changed.wait(lock, [&] { return stop || static_cast<int>(queue.size()) < build_ahead_; });
        if (stop) return;
      }
      NamedTensors batch;
      try {
        const auto t0 = std::chrono::steady_clock::now();
        batch = stage->source->batch(step, request->rank(), request->world_size());
        if (metrics_)
          metrics_->augment_seconds->Observe(
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(queue_mutex);
        build_error = "building step " + std::to_string(step) + " for rank " + std::to_string(request->rank()) +
                      " failed: " + e.what();
        queue_changed.notify_all();
        return;
      }
      std::lock_guard<std::mutex> lock(queue_mutex);
      queue.push_back(std::move(batch));
      if (metrics_) metrics_->queue_depth->Increment();
      queue_changed.notify_all();
    }
  });
  const auto finish = [&](grpc::Status status) {
    {
      std::lock_guard<std::mutex> lock(queue_mutex);
      stop = true;
      if (metrics_) metrics_->queue_depth->Decrement(static_cast<double>(queue.size()));
      queue.clear();
    }
    queue_changed.notify_all();
    builder.join();
    return status;
  };

  for (std::int64_t step = first; step < first + count; ++step) {
    NamedTensors batch;
    {
      std::unique_lock<std::mutex> lock(queue_mutex);
      while (queue.empty() && !build_error) {
        if (context->IsCancelled()) break;
        queue_changed.wait_for(lock, std::chrono::milliseconds(200));
      }
      if (queue.empty()) {
        const std::string why = build_error.value_or("trainer went away");
        lock.unlock();
        if (build_error) spdlog::error("augmenter data plane: {}", why);
        return finish({build_error ? grpc::StatusCode::INTERNAL : grpc::StatusCode::CANCELLED, why});
      }
      batch = std::move(queue.front());
      queue.pop_front();
      if (metrics_) metrics_->queue_depth->Decrement();
    }
    queue_changed.notify_all();
    const std::int64_t bytes = tensor_bytes(batch);
    for (const auto& chunk : chunk_batch(step, batch, max_chunk_bytes_)) {
      if (!writer->Write(chunk)) return finish({grpc::StatusCode::CANCELLED, "stream closed by the trainer"});
    }
    if (metrics_) {
      metrics_->batches->Increment();
      metrics_->stream_bytes->Increment(static_cast<double>(bytes));
    }
    std::lock_guard<std::mutex> lock(mutex_);
    if (stage_ == stage) sent_[request->rank()].insert(step);
  }
  return finish(grpc::Status::OK);
}

}  // namespace toda::worker
