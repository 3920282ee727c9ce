#include "worker/tensor_wire.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <map>
#include <stdexcept>

namespace toda::worker {

std::size_t wire_element_size(v1::DType dtype) {
  switch (dtype) {
    case v1::DTYPE_FLOAT32: return 4;
    case v1::DTYPE_FLOAT64: return 8;
    case v1::DTYPE_INT32: return 4;
    case v1::DTYPE_INT64: return 8;
    case v1::DTYPE_UINT8: return 1;
    case v1::DTYPE_BOOL: return 1;
    case v1::DTYPE_BFLOAT16: return 2;
    case v1::DTYPE_FLOAT16: return 2;
    case v1::DTYPE_INT8: return 1;
    default: break;
  }
  throw std::invalid_argument("tensor: unsupported wire dtype " + std::to_string(static_cast<int>(dtype)));
}

std::uint64_t checked_element_count(const v1::Tensor& message) {
  const std::size_t size = wire_element_size(message.dtype());
  std::uint64_t numel = 1;
  for (const std::int64_t d : message.shape()) {
    if (d < 0) throw std::invalid_argument("tensor: negative dimension " + std::to_string(d));
    if (d != 0 && numel > std::numeric_limits<std::uint64_t>::max() / static_cast<std::uint64_t>(d))
      throw std::invalid_argument("tensor: shape overflows");
    numel *= static_cast<std::uint64_t>(d);
  }
  if (numel > std::numeric_limits<std::uint64_t>::max() / size || numel * size != message.data().size()) {
    throw std::invalid_argument("tensor: " + std::to_string(message.data().size()) +
                                " data bytes do not match shape of " + std::to_string(numel) + " elements of " +
                                std::to_string(size) + " bytes");
  }
  return numel;
}

std::size_t WireTensorView::byte_size() const {
  std::size_t bytes = 0;
  for (const auto& p : parts) bytes += p.size();
  return bytes;
}

void WireTensorView::copy_to(void* out) const {
  auto* dst = static_cast<char*>(out);
  for (const auto& p : parts) {
    if (!p.empty()) std::memcpy(dst, p.data(), p.size());
    dst += p.size();
  }
}

void check_chunk_position(const v1::BatchChunk& chunk, const v1::BatchChunk& first, int index) {
  if (first.chunk_count() < 1)
    throw std::invalid_argument("batch: chunk_count " + std::to_string(first.chunk_count()) + " is not >= 1");
  if (chunk.chunk_index() != index || chunk.chunk_count() != first.chunk_count() || chunk.step() != first.step())
    throw std::invalid_argument("batch: chunk " + std::to_string(index) + " is out of sequence");
}

WireBatch assemble_wire_batch(const std::vector<v1::BatchChunk>& chunks) {
  if (chunks.empty()) throw std::invalid_argument("batch: no chunks");
  const auto count = chunks.front().chunk_count();
  if (count != static_cast<int>(chunks.size()))
    throw std::invalid_argument("batch: expected " + std::to_string(count) + " chunks, got " +
                                std::to_string(chunks.size()));
  WireBatch out;
  std::map<std::string, std::size_t> slot;  // name -> index in out
  for (int i = 0; i < count; ++i) {
    const auto& chunk = chunks[static_cast<std::size_t>(i)];
    check_chunk_position(chunk, chunks.front(), i);
    for (const auto& named : chunk.tensors()) {
      if (named.name().empty()) throw std::invalid_argument("batch: tensor without a name");
      const v1::Tensor& t = named.tensor();
      checked_element_count(t);
      const std::vector<std::int64_t> shape(t.shape().begin(), t.shape().end());
      const auto [it, fresh] = slot.emplace(named.name(), out.size());
      if (fresh) {
        WireTensorView view;
        view.dtype = t.dtype();
        view.shape = shape;
        view.parts.emplace_back(t.data());
        out.emplace_back(named.name(), std::move(view));
        continue;
      }
      WireTensorView& view = out[it->second].second;
      if (t.dtype() != view.dtype)
        throw std::invalid_argument("batch: tensor '" + named.name() + "' changes dtype between chunks");
      if (shape.empty() || view.shape.empty() || shape.size() != view.shape.size() ||
          !std::equal(shape.begin() + 1, shape.end(), view.shape.begin() + 1))
        throw std::invalid_argument("batch: the parts of tensor '" + named.name() +
                                    "' differ in shape beyond dimension 0");
      if (shape[0] > std::numeric_limits<std::int64_t>::max() - view.shape[0])
        throw std::invalid_argument("batch: tensor '" + named.name() + "' has too many rows");
      view.shape[0] += shape[0];
      view.parts.emplace_back(t.data());
    }
  }
  return out;
}

}  // namespace toda::worker
