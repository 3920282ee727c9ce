#include "worker/frame_batch_wire.h"

#include <cstring>
#include <stdexcept>

#include "augment/pipeline_sample_codec.h"

namespace toda::worker {

namespace {

const TensorBytes& named(const std::vector<std::pair<std::string, TensorBytes>>& tensors, const char* name,
                         v1::DType dtype, std::size_t dims) {
  for (const auto& [n, t] : tensors) {
    if (n != name) continue;
    if (t.dtype != dtype)
      throw std::invalid_argument(std::string("frame batch: tensor '") + name + "' has dtype " +
                                  v1::DType_Name(t.dtype) + ", expected " + v1::DType_Name(dtype));
    if (t.shape.size() != dims)
      throw std::invalid_argument(std::string("frame batch: tensor '") + name + "' has " +
                                  std::to_string(t.shape.size()) + " dimensions, expected " + std::to_string(dims));
    return t;
  }
  throw std::invalid_argument(std::string("frame batch: no tensor '") + name + "'");
}

// The i-th int64 of a tensor's bytes (which need not be aligned).
std::int64_t int64_at(const TensorBytes& t, std::int64_t i) {
  std::int64_t v;
  std::memcpy(&v, t.bytes + i * static_cast<std::int64_t>(sizeof v), sizeof v);
  return v;
}

}  // namespace

FrameBatch decode_frame_batch_bytes(const std::vector<std::pair<std::string, TensorBytes>>& tensors) {
  const TensorBytes& header = named(tensors, "header", v1::DTYPE_INT64, 1);
  const TensorBytes& keys = named(tensors, "keys", v1::DTYPE_INT64, 2);
  const TensorBytes& lengths = named(tensors, "lengths", v1::DTYPE_INT64, 2);
  const TensorBytes& payload = named(tensors, "payload", v1::DTYPE_UINT8, 1);
  if (header.shape[0] != 3) throw std::invalid_argument("frame batch: 'header' must hold 3 values");
  if (keys.shape[1] != 2 || lengths.shape[1] != 2 || keys.shape[0] != lengths.shape[0])
    throw std::invalid_argument("frame batch: 'keys' and 'lengths' must both be [n, 2]");
  if (int64_at(header, 1) < 0) throw std::invalid_argument("frame batch: negative dataset size");
  FrameBatch batch;
  batch.stage = static_cast<int>(int64_at(header, 0));
  batch.dataset_size = static_cast<std::uint64_t>(int64_at(header, 1));
  batch.step = int64_at(header, 2);
  const std::int64_t n = keys.shape[0];
  const std::int64_t total = payload.shape[0];
  std::int64_t offset = 0;
  const auto take = [&](std::int64_t length, std::int64_t i, const char* which) {
    if (length < 0 || length > total - offset)
      throw std::invalid_argument("frame batch: sample " + std::to_string(i) + "'s " + which + " length " +
                                  std::to_string(length) + " runs past the payload (" + std::to_string(total) +
                                  " bytes)");
    std::string part(payload.bytes + offset, static_cast<std::size_t>(length));
    offset += length;
    return part;
  };
  for (std::int64_t i = 0; i < n; ++i) {
    const std::int64_t epoch = int64_at(keys, 2 * i), index = int64_at(keys, 2 * i + 1);
    const std::int64_t view_length = int64_at(lengths, 2 * i), second_length = int64_at(lengths, 2 * i + 1);
    if (epoch < 0 || index < 0)
      throw std::invalid_argument("frame batch: sample " + std::to_string(i) + " has a negative key");
    if (view_length == 0) throw std::invalid_argument("frame batch: sample " + std::to_string(i) + " has no view");
    KeyedViews s;
    s.epoch = static_cast<std::uint64_t>(epoch);
    s.index = static_cast<std::uint64_t>(index);
    const std::string where = "frame batch sample " + std::to_string(i);
    try {
      s.views.view = augment::decode_sample(take(view_length, i, "view"), where).frame;
      if (second_length != 0)
        s.views.second_view = augment::decode_sample(take(second_length, i, "second view"), where + " (second view)").frame;
    } catch (const std::invalid_argument&) {
      throw;
    } catch (const std::exception& e) {
      throw std::invalid_argument(e.what());
    }
    batch.samples.push_back(std::move(s));
  }
  if (offset != total)
    throw std::invalid_argument("frame batch: " + std::to_string(total - offset) + " payload bytes left over");
  return batch;
}

}  // namespace toda::worker
