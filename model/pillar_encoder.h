// PillarEncoder: the dynamic pillar feature net (OpenPCDet's DynamicPillarVFE
// with PFNLayerV2), the detector's first stage ("vfe").
//
// Every in-range point is kept (no per-pillar point cap). Points are
// assigned to pillars by floor((xy - range_min) / pillar_size); the unique
// (frame, pillar) ids and the inverse index come from one sort of a linear
// key. Per point the features are
//   [x, y, z (optional), intensity, xyz - mean of the pillar's points,
//    xyz - pillar centre (x, y of the cell centre; z of the range centre)],
// and each PFN layer is Linear (no bias) -> BatchNorm1d -> ReLU followed by
// a per-pillar max (scatter_reduce "amax"); a layer before the last
// concatenates that max back onto its points.
//
// Guarantees: the pillar features are differentiable functions of every
// kept point's xyz (the pillar assignment itself is piecewise constant), so
// the gradient of any loss reaches each input point; points that are not
// finite or fall outside the range get no features and a zero gradient.
// Dtype- and device-generic: the same ops on CPU and CUDA, in float32,
// bfloat16 (autocast) or float64.
#pragma once

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include <array>
#include <cstdint>

#include "model/detector_config.h"
#include "model/synced_batch_norm.h"

namespace toda::model {

// Which pillar each input point went to.
struct PillarAssignment {
  at::Tensor point_rows;  // int64 [K]: rows of the input points that were kept (in range, finite)
  at::Tensor inverse;     // int64 [K]: pillar of each kept point, in [0, P)
  at::Tensor counts;      // int64 [P]: points per pillar (>= 1)
  at::Tensor coords;      // int64 [P, 3]: frame, y cell, x cell; sorted by (frame, y, x)

  std::int64_t num_points() const { return point_rows.size(0); }
  std::int64_t num_pillars() const { return counts.size(0); }
};

// Pillar ids of `points` ([N, 5]: frame, x, y, z, intensity); no gradients.
// `grid` is {nx, ny}. Points outside `range` (min <= p < max on each axis,
// and inside the grid) or with a non-finite value are left out. Throws
// std::invalid_argument for a bad shape.
PillarAssignment assign_pillars(const at::Tensor& points, const PointCloudRange& range,
                                const std::array<float, 2>& pillar_size, const std::array<int, 2>& grid);

// Per-point input features [K, 10] (or [K, 7] without absolute xyz) for the
// kept points, in the order the header comment gives. Differentiable in
// points' xyz.
at::Tensor pillar_point_features(const at::Tensor& points, const PillarAssignment& pillars,
                                 const PointCloudRange& range, const std::array<float, 2>& pillar_size,
                                 bool use_absolute_xyz);

// One PFN layer: Linear(bias=false) -> BN1d -> ReLU -> per-pillar max.
class PfnLayerImpl : public torch::nn::Module {
 public:
  PfnLayerImpl(int in_channels, int out_channels, bool last_layer, double bn_eps, double bn_momentum);
  // point_features [K, in]; returns [P, out] for the last layer, else
  // [K, out] (half the points' own features, half their pillar's max).
  at::Tensor forward(const at::Tensor& point_features, const at::Tensor& inverse, std::int64_t num_pillars);
  // Whether the BN takes part in a cross-rank synchronisation (then it must
  // run every training step, also on an empty batch).
  bool batch_norm_synchronised() const { return norm_->synchronised() && is_training(); }

 private:
  bool last_layer_;
  torch::nn::Linear linear_{nullptr};
  SyncedBatchNorm1d norm_{nullptr};
};
TORCH_MODULE(PfnLayer);

struct PillarFeatures {
  at::Tensor features;  // [P, C]: one row per non-empty pillar
  PillarAssignment pillars;
};

class PillarEncoderImpl : public torch::nn::Module {
 public:
  PillarEncoderImpl(const PillarEncoderConfig& config, const PointCloudRange& range);

  // points: [N, 5] (frame, x, y, z, intensity), any float dtype; the
  // features follow the parameters' dtype (or autocast's).
  PillarFeatures forward(const at::Tensor& points);

  int input_channels() const { return input_channels_; }
  int output_channels() const { return config_.filters.back(); }
  std::array<int, 2> grid_size() const { return grid_; }

 private:
  PillarEncoderConfig config_;
  PointCloudRange range_;
  std::array<int, 2> grid_{};
  int input_channels_ = 0;
  torch::nn::ModuleList pfn_layers_{nullptr};
};
TORCH_MODULE(PillarEncoder);

}  // namespace toda::model
