// DataPlaneReader: the trainer's side of toda.v1.DataPlane. Opens one
// StreamBatches call and hands out whole batches, one step at a time.
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <optional>

#include "toda/v1/data_plane.grpc.pb.h"
#include "worker/batch_source.h"

namespace toda::worker {

struct StepBatch {
  std::int64_t step = 0;
  NamedTensors tensors;
};

class DataPlaneReader {
 public:
  DataPlaneReader(std::shared_ptr<grpc::Channel> channel, const v1::StreamBatchesRequest& request);
  ~DataPlaneReader();

  // The next batch, or nullopt when the stream ended cleanly. Throws
  // std::runtime_error with the server's status when the stream failed.
  std::optional<StepBatch> next();
  // Cancels the call from another thread: a blocked next() returns with a
  // CANCELLED error (grpc::ClientContext::TryCancel; safe at any time).
  void cancel() { context_.TryCancel(); }

 private:
  std::unique_ptr<v1::DataPlane::Stub> stub_;
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReader<v1::BatchChunk>> reader_;
  bool finished_ = false;
};

// Returns the tensor called `name`; throws std::invalid_argument if absent.
at::Tensor tensor_named(const NamedTensors& tensors, const std::string& name);

}  // namespace toda::worker
