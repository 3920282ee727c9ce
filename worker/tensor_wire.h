// The data plane's tensors as they arrive on the wire, without LibTorch: the
// checks every received toda.v1.Tensor and BatchChunk sequence passes before
// anything is allocated, and the per-name concatenation of a step's chunks
// along dimension 0. tensor_codec.h and data_plane_service.h turn the result
// into at::Tensors; the fuzz build (tests/fuzz/frame_batch_fuzz.cpp) runs the
// same code on arbitrary bytes.
//
// Guarantees: every function throws std::invalid_argument naming the problem
// (never another exception, never reads past a message's bytes); a view it
// returns describes exactly the bytes it refers to (product of the shape
// times the element size).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "toda/v1/data_plane.pb.h"
#include "toda/v1/tensor.pb.h"

namespace toda::worker {

// Element size in bytes of a wire dtype; throws for DTYPE_UNSPECIFIED or
// values this build does not know.
std::size_t wire_element_size(v1::DType dtype);

// The number of elements of a message whose dtype, shape and byte count
// agree (see tensor.proto).
std::uint64_t checked_element_count(const v1::Tensor& message);

// One tensor of a step: its dtype and shape, and its row-major bytes as the
// concatenation of `parts` (views into the chunks it came from).
struct WireTensorView {
  v1::DType dtype = v1::DTYPE_UNSPECIFIED;
  std::vector<std::int64_t> shape;
  std::vector<std::string_view> parts;
  std::size_t byte_size() const;
  // Copies the bytes to `out` (byte_size() bytes).
  void copy_to(void* out) const;
};

// A step's tensors, in the order of their first appearance.
using WireBatch = std::vector<std::pair<std::string, WireTensorView>>;

// Checks one chunk's position fields against the first chunk of its step:
// chunk_count >= 1 and equal, chunk_index == index, the same step.
void check_chunk_position(const v1::BatchChunk& chunk, const v1::BatchChunk& first, int index);

// Reassembles the chunks of one step (views into `chunks`, which must
// outlive the result). Tensors of one name in several chunks must share the
// dtype and every dimension after the first (at least one dimension).
WireBatch assemble_wire_batch(const std::vector<v1::BatchChunk>& chunks);

}  // namespace toda::worker
