// AugmenterDataPlane: the toda.v1.DataPlane service of an augmentation
// worker. It serves one stage at a time (serve() swaps it when a new
// assignment arrives, clear() stops serving): each StreamBatches call gets
// the contract batches (contract_batch_source.h) of the requested steps,
// built ahead on a thread of the call while earlier ones are written, so the
// trainer finds the next batch ready.
//
// Guarantees:
// - A request is clamped to the stage's end. One for another experiment,
//   another world size, a rank this augmenter does not serve, or starting
//   outside the stage gets
//   INVALID_ARGUMENT / NOT_FOUND; with no stage served, UNAVAILABLE (the
//   trainer retries). Nothing is sent for a refused request.
// - Back-pressure: at most `build_ahead` batches are built beyond the one
//   being written; gRPC flow control blocks the writer while the trainer is
//   behind, and the builder then waits too.
// - With principals, only a `worker` (or admin) principal is served
//   (data_plane_access.h): PERMISSION_DENIED / UNAUTHENTICATED otherwise.
// - One peer host holds at most kMaxStreamsPerPeerHost streams open at
//   once; a further one gets RESOURCE_EXHAUSTED (a trainer opens a few).
// - sent_all() tells when every served rank has been sent, at least once,
//   every step of the stage that is this augmenter's share (streams_step).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "proto/open_stream_limit.h"
#include "toda/v1/data_plane.grpc.pb.h"
#include "server/access_control.h"
#include "worker/contract_batch_source.h"
#include "worker/data_plane_request.h"
#include "worker/streamed_sample_source.h"
#include "worker/worker_metrics.h"

namespace toda::worker {

struct ServedStage {
  struct Share {
    int rank = 0;        // a trainer rank this augmenter streams to
    int k = 0;           // this augmenter's position among that rank's augmenters
    int augmenters = 1;  // how many augmenters that rank reads from
  };
  std::string experiment_id;
  int world_size = 1;
  std::vector<Share> ranks;      // the trainer ranks this augmenter streams to
  int block_steps = kStreamBlockSteps;
  std::int64_t start_step = 0;   // first step of the attempt
  std::shared_ptr<const ContractBatchSource> source;
};

class AugmenterDataPlane final : public v1::DataPlane::Service {
 public:
  static constexpr int kMaxStreamsPerPeerHost = 64;

  // `access`: who may stream (data_plane_access.h); null serves every caller.
  AugmenterDataPlane(AugmenterMetrics* metrics, std::int64_t max_chunk_bytes = 4 << 20, int build_ahead = 2,
                     std::shared_ptr<const server::AccessPolicy> access = nullptr);

  void serve(ServedStage stage);
  void clear();
  // True once every served rank was sent every step in [start_step, total).
  bool sent_all() const;

  grpc::Status StreamBatches(grpc::ServerContext* context, const v1::StreamBatchesRequest* request,
                             grpc::ServerWriter<v1::BatchChunk>* writer) override;

 private:
  AugmenterMetrics* metrics_;
  std::int64_t max_chunk_bytes_;
  int build_ahead_;
  std::shared_ptr<const server::AccessPolicy> access_;
  mutable std::mutex mutex_;
  std::shared_ptr<const ServedStage> stage_;
  std::map<int, std::set<std::int64_t>> sent_;  // rank -> steps sent
  rpc::OpenStreamLimit streams_{kMaxStreamsPerPeerHost};  // by peer host
};

}  // namespace toda::worker
