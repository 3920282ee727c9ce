// BevBackbone: OpenPCDet's BaseBEVBackbone ("backbone_2d"), the 2D conv
// pyramid over the BEV canvas.
//
// Level i: ZeroPad(1) + Conv3x3(stride layer_strides[i]) + BN + ReLU, then
// layer_nums[i] x (Conv3x3 + BN + ReLU). Each level is brought to the common
// output stride by a deblock: ConvTranspose(k = s, stride = s) for an
// upsample stride s >= 1, or Conv(k = 1/s, stride = 1/s) for s < 1, + BN +
// ReLU; the deblocks' outputs are concatenated along channels. Convs before
// a BN carry no bias. Parameter names follow OpenPCDet
// ("blocks.0.1.weight", "deblocks.2.0.weight", ...).
#pragma once

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/pimpl.h>

#include "model/detector_config.h"

namespace toda::model {

class BevBackboneImpl : public torch::nn::Module {
 public:
  // Throws std::invalid_argument when the config's lists disagree in length.
  BevBackboneImpl(const BevBackboneConfig& config, int input_channels);

  // bev [B, input_channels, ny, nx] -> [B, output_channels(), H, W].
  at::Tensor forward(const at::Tensor& bev);

  int output_channels() const { return output_channels_; }

 private:
  int output_channels_ = 0;
  torch::nn::ModuleList blocks_{nullptr};
  torch::nn::ModuleList deblocks_{nullptr};
};
TORCH_MODULE(BevBackbone);

}  // namespace toda::model
