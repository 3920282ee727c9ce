// A step's training samples (frame_batch_codec.h's wire form) decoded from
// plain arrays, without LibTorch: frame_batch_codec.h's decoder hands it the
// tensors' bytes, and the fuzz build (tests/fuzz/frame_batch_fuzz.cpp) the
// views of an assembled chunk sequence.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "toda/v1/tensor.pb.h"
#include "worker/stages/sample_source.h"

namespace toda::worker {

struct KeyedViews {
  std::uint64_t epoch = 0;
  std::uint64_t index = 0;
  stages::SampleViews views;
};

struct FrameBatch {
  int stage = 0;                  // toda.v1.Stage value
  std::uint64_t dataset_size = 0; // the sample source's size(): samples per epoch
  std::int64_t step = 0;          // global step
  std::vector<KeyedViews> samples;
};

// One named tensor's contiguous row-major bytes: `bytes` holds exactly the
// product of `shape` times the dtype's size (no alignment is assumed).
struct TensorBytes {
  v1::DType dtype = v1::DTYPE_UNSPECIFIED;
  std::vector<std::int64_t> shape;
  const char* bytes = nullptr;
};

// Throws std::invalid_argument naming what failed (frame_batch_codec.h).
FrameBatch decode_frame_batch_bytes(const std::vector<std::pair<std::string, TensorBytes>>& tensors);

}  // namespace toda::worker
