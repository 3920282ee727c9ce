#include "worker/data_plane_reader.h"

#include <stdexcept>

#include "worker/data_plane_service.h"
#include "worker/tensor_wire.h"

namespace toda::worker {

DataPlaneReader::DataPlaneReader(std::shared_ptr<grpc::Channel> channel,
                                 const v1::StreamBatchesRequest& request)
    : stub_(v1::DataPlane::NewStub(std::move(channel))) {
  reader_ = stub_->StreamBatches(&context_, request);
}

DataPlaneReader::~DataPlaneReader() {
  if (!finished_) {
    context_.TryCancel();
    reader_->Finish();
  }
}

std::optional<StepBatch> DataPlaneReader::next() {
  if (finished_) return std::nullopt;
  std::vector<v1::BatchChunk> chunks;
  v1::BatchChunk chunk;
  while (reader_->Read(&chunk)) {
    chunks.push_back(std::move(chunk));
    chunk = v1::BatchChunk();
    // A chunk out of place (or a count below 1) fails here, not after the
    // stream has buffered chunks that can never make a batch.
    check_chunk_position(chunks.back(), chunks.front(), static_cast<int>(chunks.size() - 1));
    if (chunks.size() == static_cast<std::size_t>(chunks.front().chunk_count())) {
      StepBatch batch;
      batch.step = chunks.front().step();
      batch.tensors = assemble_batch(chunks);
      return batch;
    }
  }
  finished_ = true;
  const grpc::Status status = reader_->Finish();
  if (!status.ok())
    throw std::runtime_error("data plane stream failed: " + status.error_message());
  if (!chunks.empty()) throw std::runtime_error("data plane stream ended inside a batch");
  return std::nullopt;
}

at::Tensor tensor_named(const NamedTensors& tensors, const std::string& name) {
  for (const auto& [n, t] : tensors)
    if (n == name) return t;
  throw std::invalid_argument("batch has no tensor named '" + name + "'");
}

}  // namespace toda::worker
