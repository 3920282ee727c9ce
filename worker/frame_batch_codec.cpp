#include "worker/frame_batch_codec.h"

#include <ATen/ops/empty.h>

#include <cstring>
#include <stdexcept>
#include <string>

#include "augment/pipeline_sample_codec.h"
#include "worker/tensor_codec.h"

namespace toda::worker {

namespace {

std::string encode_view(const data::Frame& frame) {
  return augment::encode_sample(augment::make_sample(frame, augment::Origin::kSource));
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
  std::vector<at::Tensor> contiguous;  // keeps the bytes alive
  std::vector<std::pair<std::string, TensorBytes>> wire;
  contiguous.reserve(tensors.size());
  for (const auto& [name, t] : tensors) {
    if (!t.defined()) continue;
    contiguous.push_back(t.contiguous());
    const at::Tensor& c = contiguous.back();
    wire.emplace_back(name, TensorBytes{wire_dtype(c.scalar_type()), c.sizes().vec(),
                                        static_cast<const char*>(c.data_ptr())});
  }
  return decode_frame_batch_bytes(wire);
}

std::int64_t tensor_bytes(const NamedTensors& tensors) {
  std::int64_t bytes = 0;
  for (const auto& [name, t] : tensors) bytes += t.numel() * static_cast<std::int64_t>(t.element_size());
  return bytes;
}

}  // namespace toda::worker
