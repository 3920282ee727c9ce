#include "worker/frame_batch_codec.h"

#include <ATen/ops/empty.h>

#include <cstring>
#include <stdexcept>
#include <string>

#include "augment/pipeline_sample_codec.h"

namespace toda::worker {

namespace {

std::string encode_view(const data::Frame& frame) {
  return augment::encode_sample(augment::make_sample(frame, augment::Origin::kSource));
}

const at::Tensor& named(const NamedTensors& tensors, const char* name, at::ScalarType dtype, int dims) {
  for (const auto& [n, t] : tensors) {
    if (n != name) continue;
    if (t.scalar_type() != dtype)
      throw std::invalid_argument(std::string("frame batch: tensor '") + name + "' has dtype " +
                                  c10::toString(t.scalar_type()) + ", expected " + c10::toString(dtype));
    if (t.dim() != dims)
      throw std::invalid_argument(std::string("frame batch: tensor '") + name + "' has " + std::to_string(t.dim()) +
                                  " dimensions, expected " + std::to_string(dims));
    return t;
  }
  throw std::invalid_argument(std::string("frame batch: no tensor '") + name + "'");
}

}  // namespace

NamedTensors encode_frame_batch(const FrameBatch& batch) {
  const auto n = static_cast<std::int64_t>(batch.samples.size());
  at::Tensor header = at::empty({3}, at::kLong);
  header[0] = static_cast<std::int64_t>(batch.stage);
  header[1] = static_cast<std::int64_t>(batch.dataset_size);
  header[2] = batch.step;
  at::Tensor keys = at::empty({n, 2}, at::kLong);
  at::Tensor lengths = at::empty({n, 2}, at::kLong);
  auto* k = keys.data_ptr<std::int64_t>();
  auto* l = lengths.data_ptr<std::int64_t>();
  std::vector<std::string> parts;
  parts.reserve(static_cast<std::size_t>(2 * n));
  std::int64_t total = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    const KeyedViews& s = batch.samples[static_cast<std::size_t>(i)];
    k[2 * i] = static_cast<std::int64_t>(s.epoch);
    k[2 * i + 1] = static_cast<std::int64_t>(s.index);
    parts.push_back(encode_view(s.views.view));
    parts.push_back(s.views.second_view ? encode_view(*s.views.second_view) : std::string());
    l[2 * i] = static_cast<std::int64_t>(parts[parts.size() - 2].size());
    l[2 * i + 1] = static_cast<std::int64_t>(parts.back().size());
    total += l[2 * i] + l[2 * i + 1];
  }
  at::Tensor payload = at::empty({total}, at::kByte);
  auto* p = payload.data_ptr<std::uint8_t>();
  for (const auto& part : parts) {
    std::memcpy(p, part.data(), part.size());
    p += part.size();
  }
  return {{"header", header}, {"keys", keys}, {"lengths", lengths}, {"payload", payload}};
}

FrameBatch decode_frame_batch(const NamedTensors& tensors) {
  const at::Tensor header = named(tensors, "header", at::kLong, 1).contiguous();
  const at::Tensor keys = named(tensors, "keys", at::kLong, 2).contiguous();
  const at::Tensor lengths = named(tensors, "lengths", at::kLong, 2).contiguous();
  const at::Tensor payload = named(tensors, "payload", at::kByte, 1).contiguous();
  if (header.size(0) != 3) throw std::invalid_argument("frame batch: 'header' must hold 3 values");
  if (keys.size(1) != 2 || lengths.size(1) != 2 || keys.size(0) != lengths.size(0))
    throw std::invalid_argument("frame batch: 'keys' and 'lengths' must both be [n, 2]");
  const auto* h = header.data_ptr<std::int64_t>();
  if (h[1] < 0) throw std::invalid_argument("frame batch: negative dataset size");
  FrameBatch batch;
  batch.stage = static_cast<int>(h[0]);
  batch.dataset_size = static_cast<std::uint64_t>(h[1]);
  batch.step = h[2];
  const auto n = keys.size(0);
  const auto* k = keys.data_ptr<std::int64_t>();
  const auto* l = lengths.data_ptr<std::int64_t>();
  const char* bytes = reinterpret_cast<const char*>(payload.data_ptr<std::uint8_t>());
  const std::int64_t total = payload.size(0);
  std::int64_t offset = 0;
  const auto take = [&](std::int64_t length, std::int64_t i, const char* which) {
    if (length < 0 || length > total - offset)
      throw std::invalid_argument("frame batch: sample " + std::to_string(i) + "'s " + which + " length " +
                                  std::to_string(length) + " runs past the payload (" + std::to_string(total) +
                                  " bytes)");
    std::string part(bytes + offset, static_cast<std::size_t>(length));
    offset += length;
    return part;
  };
  for (std::int64_t i = 0; i < n; ++i) {
    if (k[2 * i] < 0 || k[2 * i + 1] < 0)
      throw std::invalid_argument("frame batch: sample " + std::to_string(i) + " has a negative key");
    if (l[2 * i] == 0) throw std::invalid_argument("frame batch: sample " + std::to_string(i) + " has no view");
    KeyedViews s;
    s.epoch = static_cast<std::uint64_t>(k[2 * i]);
    s.index = static_cast<std::uint64_t>(k[2 * i + 1]);
    const std::string where = "frame batch sample " + std::to_string(i);
    try {
      s.views.view = augment::decode_sample(take(l[2 * i], i, "view"), where).frame;
      if (l[2 * i + 1] > 0)
        s.views.second_view = augment::decode_sample(take(l[2 * i + 1], i, "second view"), where + " (second view)").frame;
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

std::int64_t tensor_bytes(const NamedTensors& tensors) {
  std::int64_t bytes = 0;
  for (const auto& [name, t] : tensors) bytes += t.numel() * static_cast<std::int64_t>(t.element_size());
  return bytes;
}

}  // namespace toda::worker
