// Synchronised BatchNorm for data-parallel training: in training mode the
// batch statistics (per-channel sum, sum of squares, element count) are
// summed over the ranks before normalising, so every rank normalises with
// the statistics of the global batch, as one process training on all of it
// would. The gradient through the statistics is summed over the ranks too.
//
// SyncedBatchNorm1dImpl / SyncedBatchNorm2dImpl derive from LibTorch's
// BatchNorm1dImpl / BatchNorm2dImpl: the same parameters and buffers (the
// checkpoint layout does not change), and `as<torch::nn::BatchNorm2dImpl>()`
// still finds them.
//
// Guarantees:
//  - Without a synchronisation (the default, a single process) or in eval
//    mode, forward is LibTorch's BatchNorm forward, bit for bit.
//  - With one (enable_batch_norm_sync), training-mode forward normalises by
//    the global mean and biased variance (computed in float64 from the
//    summed moments), updates the running statistics with the global mean
//    and unbiased variance, and returns the input's dtype. The summed
//    gradient makes the ranks' averaged parameter gradient equal the
//    gradient of the global batch.
//  - Every rank must run the same synchronised layers in the same order
//    each step (the sums are collectives); an empty local batch takes part
//    with zero counts. Nothing waits on the host: the global count stays on
//    the device.
#pragma once

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/pimpl.h>

#include <functional>
#include <memory>

namespace toda::model {

// Sums a float64 tensor over the data-parallel group, in place, on the
// tensor's device.
using RankSum = std::function<void(at::Tensor&)>;

namespace detail {
// The synchronised training-mode forward shared by both layer kinds.
at::Tensor synced_batch_norm(const at::Tensor& input, torch::nn::BatchNormOptions const& options,
                             const at::Tensor& weight, const at::Tensor& bias, at::Tensor& running_mean,
                             at::Tensor& running_var, at::Tensor& num_batches_tracked, const RankSum& sum);
}  // namespace detail

template <typename Base>
class SyncedBatchNormImpl : public Base {
 public:
  using Base::Base;

  at::Tensor forward(const at::Tensor& input) {
    if (!sum_ || !this->is_training()) return Base::forward(input);
    this->_check_input_dim(input);
    return detail::synced_batch_norm(input, this->options, this->weight, this->bias, this->running_mean,
                                     this->running_var, this->num_batches_tracked, *sum_);
  }

  // Empty: local statistics (LibTorch's BatchNorm).
  void set_rank_sum(std::shared_ptr<const RankSum> sum) { sum_ = std::move(sum); }
  bool synchronised() const { return static_cast<bool>(sum_); }

 private:
  std::shared_ptr<const RankSum> sum_;
};

using SyncedBatchNorm1dImpl = SyncedBatchNormImpl<torch::nn::BatchNorm1dImpl>;
using SyncedBatchNorm2dImpl = SyncedBatchNormImpl<torch::nn::BatchNorm2dImpl>;
TORCH_MODULE(SyncedBatchNorm1d);
TORCH_MODULE(SyncedBatchNorm2d);

// Synchronises every SyncedBatchNorm layer of `model` with `sum` (empty:
// back to local statistics). Returns how many layers it set.
int enable_batch_norm_sync(torch::nn::Module& model, RankSum sum);

}  // namespace toda::model
