#include "model/bev_backbone.h"

#include <ATen/ops/cat.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/padding.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "model/synced_batch_norm.h"

namespace toda::model {

namespace {

SyncedBatchNorm2d batch_norm(int channels, const BevBackboneConfig& c) {
  return SyncedBatchNorm2d(torch::nn::BatchNormOptions(channels).eps(c.bn_eps).momentum(c.bn_momentum));
}

torch::nn::Conv2d conv(int in, int out, int kernel, int stride, int padding) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, kernel).stride(stride).padding(padding).bias(false));
}

}  // namespace

BevBackboneImpl::BevBackboneImpl(const BevBackboneConfig& c, int input_channels) {
  const std::size_t levels = c.layer_nums.size();
  if (levels == 0 || c.layer_strides.size() != levels || c.num_filters.size() != levels ||
      c.upsample_strides.size() != levels || c.num_upsample_filters.size() != levels)
    throw std::invalid_argument(
        "BevBackbone: backbone.layer_nums, layer_strides, num_filters, upsample_strides and num_upsample_filters "
        "must have one entry per level");
  blocks_ = register_module("blocks", torch::nn::ModuleList());
  deblocks_ = register_module("deblocks", torch::nn::ModuleList());
  int in = input_channels;
  for (std::size_t i = 0; i < levels; ++i) {
    const int filters = c.num_filters[i];
    torch::nn::Sequential block;
    block->push_back(torch::nn::ZeroPad2d(torch::nn::ZeroPad2dOptions(1)));
    block->push_back(conv(in, filters, 3, c.layer_strides[i], 0));
    block->push_back(batch_norm(filters, c));
    block->push_back(torch::nn::ReLU());
    for (int k = 0; k < c.layer_nums[i]; ++k) {
      block->push_back(conv(filters, filters, 3, 1, 1));
      block->push_back(batch_norm(filters, c));
      block->push_back(torch::nn::ReLU());
    }
    blocks_->push_back(block);

    const double s = c.upsample_strides[i];
    const int up_filters = c.num_upsample_filters[i];
    torch::nn::Sequential deblock;
    if (s >= 1) {
      const int k = static_cast<int>(std::lround(s));
      deblock->push_back(torch::nn::ConvTranspose2d(
          torch::nn::ConvTranspose2dOptions(filters, up_filters, k).stride(k).bias(false)));
    } else {
      const int k = static_cast<int>(std::lround(1 / s));
      deblock->push_back(conv(filters, up_filters, k, k, 0));
    }
    deblock->push_back(batch_norm(up_filters, c));
    deblock->push_back(torch::nn::ReLU());
    deblocks_->push_back(deblock);
    output_channels_ += up_filters;
    in = filters;
  }
}

at::Tensor BevBackboneImpl::forward(const at::Tensor& bev) {
  std::vector<at::Tensor> ups;
  ups.reserve(blocks_->size());
  at::Tensor x = bev;
  for (std::size_t i = 0; i < blocks_->size(); ++i) {
    x = blocks_->ptr<torch::nn::SequentialImpl>(i)->forward(x);
    ups.push_back(deblocks_->ptr<torch::nn::SequentialImpl>(i)->forward(x));
  }
  return ups.size() == 1 ? ups.front() : at::cat(ups, 1);
}

}  // namespace toda::model
