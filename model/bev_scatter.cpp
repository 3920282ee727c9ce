#include "model/bev_scatter.h"

#include <ATen/ops/aminmax.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/zeros.h>

#include <sstream>
#include <stdexcept>

namespace toda::model {

at::Tensor scatter_to_bev(const at::Tensor& features, const at::Tensor& coords, std::int64_t batch_size,
                          const std::array<int, 2>& grid) {
  if (batch_size < 1) throw std::invalid_argument("scatter_to_bev: batch_size must be >= 1");
  if (grid[0] < 1 || grid[1] < 1) throw std::invalid_argument("scatter_to_bev: the grid must be at least 1x1");
  if (!features.defined() || !coords.defined() || features.dim() != 2 || coords.dim() != 2 || coords.size(1) != 3 ||
      coords.size(0) != features.size(0) || coords.scalar_type() != at::kLong) {
    std::ostringstream s;
    s << "scatter_to_bev: expected features [P, C] and int64 coords [P, 3], got ";
    if (features.defined()) s << features.sizes(); else s << "undefined";
    s << " and ";
    if (coords.defined()) s << coords.sizes() << " " << coords.scalar_type(); else s << "undefined";
    throw std::invalid_argument(s.str());
  }
  const std::int64_t nx = grid[0];
  const std::int64_t ny = grid[1];
  const std::int64_t channels = features.size(1);
  if (coords.size(0) > 0) {
    // One small transfer: the per-column minimum and maximum.
    const auto [lo, hi] = at::aminmax(coords, 0);
    const at::Tensor bounds = at::stack({lo, hi}).cpu();
    const auto b = bounds.accessor<std::int64_t, 2>();
    if (b[0][0] < 0 || b[1][0] >= batch_size)
      throw std::invalid_argument("scatter_to_bev: frame indices span [" + std::to_string(b[0][0]) + ", " +
                                  std::to_string(b[1][0]) + "], outside the batch of " + std::to_string(batch_size));
    if (b[0][1] < 0 || b[1][1] >= ny || b[0][2] < 0 || b[1][2] >= nx)
      throw std::invalid_argument("scatter_to_bev: a pillar lies outside the " + std::to_string(nx) + "x" +
                                  std::to_string(ny) + " grid");
  }
  const at::Tensor flat = (coords.select(1, 0) * ny + coords.select(1, 1)) * nx + coords.select(1, 2);
  const at::Tensor canvas =
      at::zeros({batch_size * ny * nx, channels}, features.options()).index_copy(0, flat, features);
  return canvas.view({batch_size, ny, nx, channels}).permute({0, 3, 1, 2}).contiguous();
}

}  // namespace toda::model
