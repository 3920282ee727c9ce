#include "model/center_head.h"

#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/conv.h>

#include <stdexcept>

#include "model/synced_batch_norm.h"

namespace toda::model {

namespace {

torch::nn::Conv2d conv3x3(int in, int out, bool bias) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, 3).stride(1).padding(1).bias(bias));
}

SyncedBatchNorm2d batch_norm(int channels, const CenterHeadConfig& c) {
  return SyncedBatchNorm2d(torch::nn::BatchNormOptions(channels).eps(c.bn_eps).momentum(c.bn_momentum));
}

// Conv + BN + ReLU as one Sequential child (LibTorch cannot nest a plain
// Sequential, whose forward is a template); its children are named 0, 1, 2.
class ConvBnReluImpl : public torch::nn::SequentialImpl {
 public:
  using SequentialImpl::SequentialImpl;
  at::Tensor forward(const at::Tensor& x) { return SequentialImpl::forward(x); }
};
TORCH_MODULE(ConvBnRelu);

}  // namespace

torch::nn::Sequential SeparateHeadImpl::make_branch(const CenterHeadConfig& c, int input_channels,
                                                    int output_channels) {
  torch::nn::Sequential branch;
  int in = input_channels;
  for (int k = 0; k + 1 < c.num_head_convs; ++k) {
    branch->push_back(ConvBnRelu(conv3x3(in, c.head_conv_channels, c.use_bias_before_norm),
                                 batch_norm(c.head_conv_channels, c), torch::nn::ReLU()));
    in = c.head_conv_channels;
  }
  branch->push_back(conv3x3(in, output_channels, /*bias=*/true));
  return branch;
}

SeparateHeadImpl::SeparateHeadImpl(const CenterHeadConfig& c, int input_channels, int num_classes) {
  if (c.num_head_convs < 1) throw std::invalid_argument("CenterHead: head.num_head_convs must be >= 1");
  // Registration order is OpenPCDet's HEAD_ORDER followed by hm.
  center_ = register_module("center", make_branch(c, input_channels, 2));
  center_z_ = register_module("center_z", make_branch(c, input_channels, 1));
  dim_ = register_module("dim", make_branch(c, input_channels, 3));
  rot_ = register_module("rot", make_branch(c, input_channels, 2));
  if (c.with_velocity) vel_ = register_module("vel", make_branch(c, input_channels, 2));
  hm_ = register_module("hm", make_branch(c, input_channels, num_classes));

  const c10::NoGradGuard no_grad;
  for (torch::nn::Sequential* branch : {&center_, &center_z_, &dim_, &rot_, &vel_}) {
    if (!*branch) continue;
    for (const auto& m : (*branch)->modules(/*include_self=*/false)) {
      if (auto* conv = m->as<torch::nn::Conv2dImpl>()) {
        torch::nn::init::kaiming_normal_(conv->weight);
        if (conv->bias.defined()) conv->bias.zero_();
      }
    }
  }
  const auto last = hm_->ptr<torch::nn::Conv2dImpl>(hm_->size() - 1);
  last->bias.fill_(c.heatmap_init_bias);
}

TaskOutput SeparateHeadImpl::forward(const at::Tensor& x) {
  TaskOutput out;
  out.center = center_->forward(x);
  out.center_z = center_z_->forward(x);
  out.dim = dim_->forward(x);
  out.rot = rot_->forward(x);
  if (vel_) out.vel = vel_->forward(x);
  out.heatmap = hm_->forward(x);
  return out;
}

CenterHeadImpl::CenterHeadImpl(const CenterHeadConfig& c, int input_channels) {
  if (c.tasks.empty()) throw std::invalid_argument("CenterHead: head.tasks must hold at least one task");
  shared_conv_ = register_module(
      "shared_conv", torch::nn::Sequential(conv3x3(input_channels, c.shared_conv_channels, c.use_bias_before_norm),
                                           batch_norm(c.shared_conv_channels, c), torch::nn::ReLU()));
  heads_list_ = register_module("heads_list", torch::nn::ModuleList());
  for (const auto& task : c.tasks) {
    if (task.empty()) throw std::invalid_argument("CenterHead: a task in head.tasks has no classes");
    heads_list_->push_back(SeparateHead(c, c.shared_conv_channels, static_cast<int>(task.size())));
  }
}

HeadOutput CenterHeadImpl::forward(const at::Tensor& features) {
  const at::Tensor x = shared_conv_->forward(features);
  HeadOutput out;
  out.reserve(heads_list_->size());
  for (std::size_t t = 0; t < heads_list_->size(); ++t) out.push_back(heads_list_->ptr<SeparateHeadImpl>(t)->forward(x));
  return out;
}

}  // namespace toda::model
