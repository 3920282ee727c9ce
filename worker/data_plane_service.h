// DataPlaneService: the augmentation worker's side of toda.v1.DataPlane.
// Streams a BatchSource's batches to a trainer, chunked under the message
// limit; gRPC flow control blocks Write while the trainer is behind, which is
// the back-pressure.
#pragma once

#include <memory>
#include <string>

#include "server/access_control.h"
#include "toda/v1/data_plane.grpc.pb.h"
#include "worker/batch_source.h"

namespace toda::worker {

struct DataPlaneOptions {
  std::string experiment_id;           // requests for other experiments are refused
  std::int64_t max_chunk_bytes = 4 << 20;  // tensor bytes per chunk (a tensor is split along dim 0)
  std::int64_t default_num_steps = 0;      // steps sent when a request asks for 0 (until stage end)
  // Who may stream (data_plane_access.h); null serves every caller.
  std::shared_ptr<const server::AccessPolicy> access;
};

class DataPlaneService final : public v1::DataPlane::Service {
 public:
  DataPlaneService(DataPlaneOptions options, std::shared_ptr<const BatchSource> source);

  grpc::Status StreamBatches(grpc::ServerContext* context, const v1::StreamBatchesRequest* request,
                             grpc::ServerWriter<v1::BatchChunk>* writer) override;

 private:
  DataPlaneOptions options_;
  std::shared_ptr<const BatchSource> source_;
};

// Splits one step's tensors into chunks of at most `max_chunk_bytes` tensor
// bytes each (a tensor larger than that is split along dimension 0).
std::vector<v1::BatchChunk> chunk_batch(std::int64_t step, const NamedTensors& tensors,
                                        std::int64_t max_chunk_bytes);

// Reassembles the chunks of one step: per name, concatenation along dim 0.
// Throws std::invalid_argument on inconsistent chunks.
NamedTensors assemble_batch(const std::vector<v1::BatchChunk>& chunks);

}  // namespace toda::worker
