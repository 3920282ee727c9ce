// Conversion between LibTorch tensors and toda.v1.Tensor messages.
//
// Decoding validates everything it receives (dtype, shape, byte count) and
// throws std::invalid_argument naming the problem; a malformed message never
// produces a tensor.
#pragma once

#include <ATen/core/Tensor.h>

#include "toda/v1/tensor.pb.h"
#include "worker/tensor_wire.h"

namespace toda::worker {

// Copies `tensor` (any device, any layout of a supported dtype) into `out`.
void encode_tensor(const at::Tensor& tensor, v1::Tensor* out);

// A new CPU tensor holding a copy of the message's data.
at::Tensor decode_tensor(const v1::Tensor& message);

// The wire dtype of a LibTorch dtype (DTYPE_UNSPECIFIED where it has none).
v1::DType wire_dtype(at::ScalarType type);

// A new CPU tensor of the given dtype and shape holding a copy of `view`'s bytes
// (a view assemble_wire_batch checked).
at::Tensor tensor_from_wire(const WireTensorView& view);

}  // namespace toda::worker
