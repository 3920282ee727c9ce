// Launcher of the CUDA kernel of rotated NMS (model/rotated_nms.h): the
// pairwise suppression bitmask. Plain pointers and a stream, so the .cu file
// does not compile LibTorch headers.
#pragma once

#include <cstdint>

namespace toda::model::cuda {

// Boxes per bitmask word: one CUDA block compares 64 row boxes with 64
// column boxes.
constexpr int kNmsBlockSize = 64;

// boxes: device float [n, stride] rows (x, y, z, dx, dy, dz, heading, ...),
// sorted by descending score. mask: device uint64 [n, ceil(n / 64)]; bit j of
// word w of row i is set when box 64 w + j comes after box i and their BEV
// IoU exceeds iou_threshold (words of column blocks before row i's block are
// zero). Returns the launch's cudaError_t as int.
int launch_rotated_nms_mask(const float* boxes, std::int64_t n, std::int64_t stride, double iou_threshold,
                            std::uint64_t* mask, void* stream);

}  // namespace toda::model::cuda
