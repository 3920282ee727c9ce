#include "model/synced_batch_norm.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/full.h>
#include <ATen/ops/rsqrt.h>
#include <ATen/ops/var_mean.h>
#include <c10/core/GradMode.h>

#include <vector>

namespace toda::model {
namespace detail {

at::Tensor synced_batch_norm(const at::Tensor& input, torch::nn::BatchNormOptions const& options,
                             const at::Tensor& weight, const at::Tensor& bias, at::Tensor& running_mean,
                             at::Tensor& running_var, at::Tensor& num_batches_tracked, const RankSum& sum) {
  const std::int64_t channels = input.size(1);
  std::vector<std::int64_t> reduce_dims{0};
  for (std::int64_t d = 2; d < input.dim(); ++d) reduce_dims.push_back(d);
  // Normalisation in float32 (bf16 inputs are upcast; float64 stays), the
  // moments summed and combined in float64.
  const at::ScalarType compute = input.scalar_type() == at::kDouble ? at::kDouble : at::kFloat;
  const at::Tensor x = input.to(compute);
  const double local_count = channels > 0 ? static_cast<double>(input.numel() / channels) : 0.0;
  // Local moments [2C + 1]: sum, sum of squares, count. They come from a
  // fused (Welford) variance and mean, formed into sums in float64: a float32
  // sum of x * x loses the variance of activations whose mean is large next
  // to their spread (absolute coordinates through the first PFN layer), and
  // would cost a temporary the size of the input.
  at::Tensor local_sum, local_sum_sq;
  if (local_count > 0) {
    const auto [var, mean] = at::var_mean(x, reduce_dims, /*correction=*/0, /*keepdim=*/false);
    const at::Tensor mean64 = mean.to(at::kDouble);
    local_sum = mean64 * local_count;
    local_sum_sq = (var.to(at::kDouble) + mean64 * mean64) * local_count;
  } else {  // an empty share: zero sums that still carry (empty) gradients
    local_sum = x.sum(reduce_dims).to(at::kDouble);
    local_sum_sq = (x * x).sum(reduce_dims).to(at::kDouble);
  }
  const at::Tensor local =
      at::cat({local_sum, local_sum_sq, at::full({1}, local_count, x.options().dtype(at::kDouble))});
  at::Tensor global = local.detach().clone();
  sum(global);
  // The global count stays on the device (no host synchronisation per layer);
  // an all-empty global batch normalises nothing and leaves zeros.
  const at::Tensor count = global.slice(0, 2 * channels, 2 * channels + 1).clamp_min(1);
  // The forward value is the global moments; the gradient reaching them is
  // summed over the ranks and handed to this rank's local moments.
  const at::Tensor moments = local + (global - local).detach();
  if (local.requires_grad()) {
    local.register_hook([sum](const at::Tensor& grad) {
      at::Tensor g = grad.detach().clone();
      sum(g);
      return g;
    });
  }
  const at::Tensor mean = moments.slice(0, 0, channels) / count;
  const at::Tensor var = (moments.slice(0, channels, 2 * channels) / count - mean * mean).clamp_min(0);
  std::vector<std::int64_t> shape(static_cast<std::size_t>(input.dim()), 1);
  shape[1] = channels;
  const at::Tensor scale = at::rsqrt(var + options.eps()).to(compute);
  at::Tensor y = (x - mean.to(compute).view(shape)) * scale.view(shape);
  if (weight.defined()) y = y * weight.to(compute).view(shape) + bias.to(compute).view(shape);

  if (options.track_running_stats() && running_mean.defined()) {
    const c10::NoGradGuard no_grad;
    double factor = options.momentum().value_or(0.0);
    if (num_batches_tracked.defined()) {
      num_batches_tracked += 1;
      if (!options.momentum().has_value()) factor = 1.0 / num_batches_tracked.item<double>();
    }
    const at::Tensor unbiased = var.detach() * (count / (count - 1).clamp_min(1));
    running_mean.mul_(1 - factor).add_(mean.detach().to(running_mean.scalar_type()), factor);
    running_var.mul_(1 - factor).add_(unbiased.to(running_var.scalar_type()), factor);
  }
  return y.to(input.scalar_type());
}

}  // namespace detail

int enable_batch_norm_sync(torch::nn::Module& model, RankSum sum) {
  const auto shared = sum ? std::make_shared<const RankSum>(std::move(sum)) : nullptr;
  int layers = 0;
  for (const auto& m : model.modules(/*include_self=*/true)) {
    if (auto* one = m->as<SyncedBatchNorm1dImpl>()) {
      one->set_rank_sum(shared);
      ++layers;
    } else if (auto* two = m->as<SyncedBatchNorm2dImpl>()) {
      two->set_rank_sum(shared);
      ++layers;
    }
  }
  return layers;
}

}  // namespace toda::model
