// BevScatter: pillar features onto the dense bird's-eye-view canvas
// (OpenPCDet's PointPillarScatter, "map_to_bev_module").
//
// Pillar p with coords (frame b, row y, column x) lands at
// canvas[b, :, y, x]; cells without points stay zero. The scatter is a
// differentiable index_copy into the flattened grid, so gradients flow back
// to the pillar features. No parameters.
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <cstdint>

namespace toda::model {

// features [P, C]; coords int64 [P, 3] (frame, y, x) with unique rows, as
// assign_pillars returns them; grid {nx, ny}. Returns [B, C, ny, nx] in the
// features' dtype and device. Throws std::invalid_argument when a shape does
// not match or a frame index or cell lies outside the batch or grid.
at::Tensor scatter_to_bev(const at::Tensor& features, const at::Tensor& coords, std::int64_t batch_size,
                          const std::array<int, 2>& grid);

}  // namespace toda::model
