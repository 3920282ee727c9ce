// CenterHead: CenterPoint's dense head ("dense_head"), as OpenPCDet builds it.
//
// A shared Conv3x3 + BN + ReLU, then per task (a group of classes) one
// branch per output map: heatmap (one channel per class), center (2),
// center_z (1), dim (3), rot (2) and, optionally, vel (2). A branch is
// (num_head_convs - 1) x (Conv3x3 + BN + ReLU) and a final Conv3x3 with
// bias. The heatmap's final bias starts at heatmap_init_bias (-2.19, a
// prior score of 0.1); every conv of the other branches is Kaiming-normal
// initialised with zero bias. Names follow OpenPCDet
// ("shared_conv.0.weight", "heads_list.0.hm.1.bias", ...). The outputs are
// the raw maps of head_output.h (heatmap logits; no sigmoid here).
#pragma once

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>

#include <string>
#include <utility>
#include <vector>

#include "model/detector_config.h"
#include "model/head_output.h"

namespace toda::model {

// One task's branches.
class SeparateHeadImpl : public torch::nn::Module {
 public:
  SeparateHeadImpl(const CenterHeadConfig& config, int input_channels, int num_classes);
  TaskOutput forward(const at::Tensor& x);

 private:
  torch::nn::Sequential make_branch(const CenterHeadConfig& config, int input_channels, int output_channels);

  torch::nn::Sequential hm_{nullptr}, center_{nullptr}, center_z_{nullptr}, dim_{nullptr}, rot_{nullptr},
      vel_{nullptr};
};
TORCH_MODULE(SeparateHead);

class CenterHeadImpl : public torch::nn::Module {
 public:
  CenterHeadImpl(const CenterHeadConfig& config, int input_channels);

  // features [B, input_channels, H, W] -> one TaskOutput per task, each map
  // [B, C, H, W].
  HeadOutput forward(const at::Tensor& features);

  std::size_t num_tasks() const { return heads_list_->size(); }

 private:
  torch::nn::Sequential shared_conv_{nullptr};
  torch::nn::ModuleList heads_list_{nullptr};
};
TORCH_MODULE(CenterHead);

}  // namespace toda::model
