#include "worker/tensor_codec.h"

#include <ATen/ops/empty.h>

#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

namespace toda::worker {

namespace {

struct DTypePair {
  v1::DType wire;
  at::ScalarType torch;
  std::size_t size;
};

constexpr DTypePair kDTypes[] = {
    {v1::DTYPE_FLOAT32, at::kFloat, 4},    {v1::DTYPE_FLOAT64, at::kDouble, 8},
    {v1::DTYPE_INT32, at::kInt, 4},        {v1::DTYPE_INT64, at::kLong, 8},
    {v1::DTYPE_UINT8, at::kByte, 1},       {v1::DTYPE_BOOL, at::kBool, 1},
    {v1::DTYPE_BFLOAT16, at::kBFloat16, 2}, {v1::DTYPE_FLOAT16, at::kHalf, 2},
    {v1::DTYPE_INT8, at::kChar, 1},
};

const DTypePair& by_wire(v1::DType dtype) {
  for (const auto& p : kDTypes)
    if (p.wire == dtype) return p;
  throw std::invalid_argument("tensor: unsupported wire dtype " + std::to_string(dtype));
}

const DTypePair& by_torch(at::ScalarType type) {
  for (const auto& p : kDTypes)
    if (p.torch == type) return p;
  throw std::invalid_argument(std::string("tensor: dtype ") + c10::toString(type) +
                              " has no wire encoding");
}

}  // namespace

v1::DType wire_dtype(at::ScalarType type) {
  for (const auto& p : kDTypes)
    if (p.torch == type) return p.wire;
  return v1::DTYPE_UNSPECIFIED;
}

at::Tensor tensor_from_wire(const WireTensorView& view) {
  at::Tensor tensor = at::empty(view.shape, at::TensorOptions().dtype(by_wire(view.dtype).torch));
  if (tensor.numel() > 0) view.copy_to(tensor.data_ptr());
  return tensor;
}

void encode_tensor(const at::Tensor& tensor, v1::Tensor* out) {
  if (!tensor.defined()) throw std::invalid_argument("tensor: cannot encode an undefined tensor");
  if (tensor.is_sparse()) throw std::invalid_argument("tensor: cannot encode a sparse tensor");
  const DTypePair& type = by_torch(tensor.scalar_type());
  const at::Tensor cpu = tensor.to(at::kCPU).contiguous();
  out->Clear();
  out->set_dtype(type.wire);
  for (const auto d : cpu.sizes()) out->add_shape(d);
  out->set_data(static_cast<const char*>(cpu.data_ptr()), cpu.numel() * type.size);
}

at::Tensor decode_tensor(const v1::Tensor& message) {
  const DTypePair& type = by_wire(message.dtype());
  const std::uint64_t numel = checked_element_count(message);
  std::vector<int64_t> shape(message.shape().begin(), message.shape().end());
  at::Tensor tensor = at::empty(shape, at::TensorOptions().dtype(type.torch));
  if (numel > 0) std::memcpy(tensor.data_ptr(), message.data().data(), message.data().size());
  return tensor;
}

}  // namespace toda::worker
