#include "model/pillar_encoder.h"

#include <ATen/ops/_unique2.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/floor.h>
#include <ATen/ops/isfinite.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/zeros.h>
#include <c10/core/GradMode.h>

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>

namespace toda::model {

namespace {

void check_points(const at::Tensor& points, const char* where) {
  if (!points.defined() || points.dim() != 2 || points.size(1) != 5) {
    std::ostringstream s;
    s << where << ": points must be [N, 5] (frame, x, y, z, intensity), got ";
    if (points.defined()) s << points.sizes();
    else s << "an undefined tensor";
    throw std::invalid_argument(s.str());
  }
  if (!at::isFloatingType(points.scalar_type()))
    throw std::invalid_argument(std::string(where) + ": points must be a floating-point tensor, got " +
                                std::string(c10::toString(points.scalar_type())));
}

}  // namespace

PillarAssignment assign_pillars(const at::Tensor& points, const PointCloudRange& range,
                                const std::array<float, 2>& pillar_size, const std::array<int, 2>& grid) {
  check_points(points, "assign_pillars");
  const c10::NoGradGuard no_grad;
  const at::Tensor p = points.detach();
  const at::Tensor x = p.select(1, 1);
  const at::Tensor y = p.select(1, 2);
  const at::Tensor z = p.select(1, 3);
  const at::Tensor cx = at::floor((x - range[0]) / pillar_size[0]);
  const at::Tensor cy = at::floor((y - range[1]) / pillar_size[1]);
  // NaN fails every comparison, so a NaN coordinate drops out here too.
  const at::Tensor keep = at::isfinite(p).all(1)
                              .logical_and(x.ge(range[0])).logical_and(x.lt(range[3]))
                              .logical_and(y.ge(range[1])).logical_and(y.lt(range[4]))
                              .logical_and(z.ge(range[2])).logical_and(z.lt(range[5]))
                              .logical_and(cx.ge(0)).logical_and(cx.lt(grid[0]))
                              .logical_and(cy.ge(0)).logical_and(cy.lt(grid[1]));
  PillarAssignment out;
  out.point_rows = keep.nonzero().squeeze(1);
  const std::int64_t cells = static_cast<std::int64_t>(grid[0]) * grid[1];
  const at::Tensor frame = p.select(1, 0).index_select(0, out.point_rows).floor().to(at::kLong);
  const at::Tensor key = frame * cells + cy.index_select(0, out.point_rows).to(at::kLong) * grid[0] +
                         cx.index_select(0, out.point_rows).to(at::kLong);
  at::Tensor unique_keys;
  std::tie(unique_keys, out.inverse, out.counts) =
      at::_unique2(key, /*sorted=*/true, /*return_inverse=*/true, /*return_counts=*/true);
  out.inverse = out.inverse.reshape({-1});
  // Floor division keeps the decoding consistent for any frame index; the
  // BEV scatter rejects frames outside the batch.
  const at::Tensor pillar_frame = unique_keys.div(cells, "floor");
  const at::Tensor cell = unique_keys - pillar_frame * cells;
  out.coords = at::stack({pillar_frame, cell.div(grid[0], "floor"), cell.remainder(grid[0])}, 1);
  return out;
}

at::Tensor pillar_point_features(const at::Tensor& points, const PillarAssignment& pillars,
                                 const PointCloudRange& range, const std::array<float, 2>& pillar_size,
                                 bool use_absolute_xyz) {
  check_points(points, "pillar_point_features");
  const at::Tensor kept = points.index_select(0, pillars.point_rows);
  const at::Tensor xyz = kept.slice(1, 1, 4);
  const std::int64_t num_pillars = pillars.num_pillars();
  const at::Tensor counts = pillars.counts.to(xyz.scalar_type()).unsqueeze(1);
  const at::Tensor mean = at::zeros({num_pillars, 3}, xyz.options()).index_add(0, pillars.inverse, xyz) / counts;
  // Pillar centres: x, y of the cell centre, z of the range centre.
  const at::Tensor coords = pillars.coords.to(xyz.scalar_type());
  const at::Tensor centre = at::stack(
      {coords.select(1, 2) * pillar_size[0] + (range[0] + 0.5 * pillar_size[0]),
       coords.select(1, 1) * pillar_size[1] + (range[1] + 0.5 * pillar_size[1]),
       at::zeros({num_pillars}, xyz.options()) + 0.5 * (static_cast<double>(range[2]) + range[5])},
      1);
  const at::Tensor per_point = at::cat({mean, centre}, 1).index_select(0, pillars.inverse);
  const at::Tensor f_cluster = xyz - per_point.slice(1, 0, 3);
  const at::Tensor f_center = xyz - per_point.slice(1, 3, 6);
  if (use_absolute_xyz) return at::cat({kept.slice(1, 1, 5), f_cluster, f_center}, 1);
  return at::cat({kept.slice(1, 4, 5), f_cluster, f_center}, 1);
}

PfnLayerImpl::PfnLayerImpl(int in_channels, int out_channels, bool last_layer, double bn_eps, double bn_momentum)
    : last_layer_(last_layer) {
  const int width = last_layer ? out_channels : out_channels / 2;
  linear_ = register_module("linear", torch::nn::Linear(torch::nn::LinearOptions(in_channels, width).bias(false)));
  norm_ = register_module(
      "norm", SyncedBatchNorm1d(torch::nn::BatchNormOptions(width).eps(bn_eps).momentum(bn_momentum)));
}

at::Tensor PfnLayerImpl::forward(const at::Tensor& point_features, const at::Tensor& inverse,
                                 std::int64_t num_pillars) {
  const at::Tensor x = norm_->forward(linear_->forward(point_features)).relu();
  const at::Tensor index = inverse.unsqueeze(1).expand({-1, x.size(1)});
  const at::Tensor x_max =
      at::zeros({num_pillars, x.size(1)}, x.options()).scatter_reduce(0, index, x, "amax", /*include_self=*/false);
  if (last_layer_) return x_max;
  return at::cat({x, x_max.index_select(0, inverse)}, 1);
}

PillarEncoderImpl::PillarEncoderImpl(const PillarEncoderConfig& config, const PointCloudRange& range)
    : config_(config), range_(range) {
  if (config.filters.empty()) throw std::invalid_argument("PillarEncoder: encoder.filters must not be empty");
  for (int a = 0; a < 2; ++a) {
    if (!(config.pillar_size[a] > 0)) throw std::invalid_argument("PillarEncoder: encoder.pillar_size must be > 0");
    grid_[a] = static_cast<int>(std::lround((range[a + 3] - range[a]) / config.pillar_size[a]));
  }
  input_channels_ = config.use_absolute_xyz ? 10 : 7;
  pfn_layers_ = register_module("pfn_layers", torch::nn::ModuleList());
  int in = input_channels_;
  for (std::size_t i = 0; i < config.filters.size(); ++i) {
    const bool last = i + 1 == config.filters.size();
    if (!last && config.filters[i] % 2 != 0)
      throw std::invalid_argument("PillarEncoder: encoder.filters[" + std::to_string(i) +
                                  "] must be even (a layer before the last concatenates the pillar max)");
    pfn_layers_->push_back(PfnLayer(in, config.filters[i], last, config.bn_eps, config.bn_momentum));
    in = config.filters[i];
  }
}

PillarFeatures PillarEncoderImpl::forward(const at::Tensor& points) {
  check_points(points, "PillarEncoder");
  // The features follow the parameters' dtype (float64 for gradient checks);
  // the cast is differentiable, so gradients still reach `points`.
  const at::Tensor weight = pfn_layers_->ptr<PfnLayerImpl>(0)->parameters().front();
  const at::Tensor pts = points.to(weight.device(), weight.scalar_type());
  PillarFeatures out;
  out.pillars = assign_pillars(pts, range_, config_.pillar_size, grid_);
  const bool empty = out.pillars.num_points() == 0;
  if (empty && !pfn_layers_->ptr<PfnLayerImpl>(0)->batch_norm_synchronised()) {
    out.features = at::zeros({0, output_channels()}, pts.options());
    return out;
  }
  // An empty batch under a synchronised BN still runs the layers on zero
  // points: the other ranks wait for this rank's (empty) statistics.
  at::Tensor x = empty ? at::zeros({0, input_channels_}, pts.options())
                       : pillar_point_features(pts, out.pillars, range_, config_.pillar_size,
                                               config_.use_absolute_xyz);
  for (std::size_t i = 0; i < pfn_layers_->size(); ++i)
    x = pfn_layers_->ptr<PfnLayerImpl>(i)->forward(x, out.pillars.inverse, out.pillars.num_pillars());
  out.features = x;
  return out;
}

}  // namespace toda::model
