#include "worker/data_plane_service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <map>
#include <stdexcept>

#include "worker/data_plane_access.h"
#include "worker/data_plane_request.h"
#include "worker/tensor_codec.h"

namespace toda::worker {

DataPlaneService::DataPlaneService(DataPlaneOptions options, std::shared_ptr<const BatchSource> source)
    : options_(std::move(options)), source_(std::move(source)) {
  if (!source_) throw std::invalid_argument("DataPlaneService: null batch source");
  if (options_.max_chunk_bytes <= 0) throw std::invalid_argument("DataPlaneService: max_chunk_bytes <= 0");
}

grpc::Status DataPlaneService::StreamBatches(grpc::ServerContext* context,
                                             const v1::StreamBatchesRequest* request,
                                             grpc::ServerWriter<v1::BatchChunk>* writer) {
  if (auto refused = check_data_plane_caller(*context, options_.access); !refused.ok()) return refused;
  StreamScope scope;
  scope.experiment_id = options_.experiment_id;
  scope.default_num_steps = options_.default_num_steps;
  StepRange range;
  try {
    range = check_stream_request(*request, scope);
  } catch (const StreamRequestError& e) {
    return {e.not_found() ? grpc::StatusCode::NOT_FOUND : grpc::StatusCode::INVALID_ARGUMENT, e.what()};
  }
  const std::int64_t num_steps = range.count;

  for (std::int64_t i = 0; i < num_steps; ++i) {
    if (context->IsCancelled()) return {grpc::StatusCode::CANCELLED, "trainer went away"};
    const std::int64_t step = request->start_step() + i;
    NamedTensors batch;
    try {
      batch = source_->batch(step, request->rank(), request->world_size());
    } catch (const std::exception& e) {
      spdlog::error("data plane: batch {} for rank {} failed: {}", step, request->rank(), e.what());
      return {grpc::StatusCode::INTERNAL, std::string("building batch failed: ") + e.what()};
    }
    for (const auto& chunk : chunk_batch(step, batch, options_.max_chunk_bytes)) {
      if (!writer->Write(chunk)) return {grpc::StatusCode::CANCELLED, "stream closed by trainer"};
    }
  }
  return grpc::Status::OK;
}

std::vector<v1::BatchChunk> chunk_batch(std::int64_t step, const NamedTensors& tensors,
                                        std::int64_t max_chunk_bytes) {
  std::vector<v1::BatchChunk> chunks(1);
  std::int64_t used = 0;
  for (const auto& [name, tensor] : tensors) {
    const at::Tensor t = tensor.dim() == 0 ? tensor.reshape({1}) : tensor;
    const std::int64_t rows = t.size(0);
    const std::int64_t row_bytes = std::max<std::int64_t>(
        1, rows > 0 ? static_cast<std::int64_t>(t.numel() / rows * t.element_size()) : 1);
    std::int64_t begin = 0;
    do {
      if (used >= max_chunk_bytes) {
        chunks.emplace_back();
        used = 0;
      }
      const std::int64_t fit = std::max<std::int64_t>(1, (max_chunk_bytes - used) / row_bytes);
      const std::int64_t end = std::min(rows, begin + fit);
      auto* named = chunks.back().add_tensors();
      named->set_name(name);
      encode_tensor(t.slice(0, begin, end), named->mutable_tensor());
      used += (end - begin) * row_bytes;
      begin = end;
    } while (begin < rows);
  }
  for (std::size_t i = 0; i < chunks.size(); ++i) {
    chunks[i].set_step(step);
    chunks[i].set_chunk_index(static_cast<int>(i));
    chunks[i].set_chunk_count(static_cast<int>(chunks.size()));
  }
  return chunks;
}

NamedTensors assemble_batch(const std::vector<v1::BatchChunk>& chunks) {
  NamedTensors out;
  for (const auto& [name, view] : assemble_wire_batch(chunks)) out.emplace_back(name, tensor_from_wire(view));
  return out;
}

}  // namespace toda::worker
