// SyncedBatchNorm: without a synchronisation it is LibTorch's BatchNorm bit
// for bit; with one, ranks running in threads (an in-process sum stands in
// for the all-reduce) normalise with the global batch's statistics, and
// their gradients and running statistics equal those of one BatchNorm over
// the whole batch, also for uneven and empty shares.
#include "model/synced_batch_norm.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/allclose.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/equal.h>
#include <ATen/ops/randn.h>
#include <gtest/gtest.h>
#include <torch/nn/modules/container/sequential.h>

#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

namespace toda::model {
namespace {

// A sum over `world` threads: each caller blocks until all have added their
// tensor, then receives the total (the semantics of an all-reduce).
class InProcessSum {
 public:
  explicit InProcessSum(int world) : world_(world) {}
  void operator()(at::Tensor& t) {
    std::unique_lock<std::mutex> lock(mutex_);
    const long generation = generation_;
    total_ = arrived_ == 0 ? t.clone() : total_ + t;
    if (++arrived_ == world_) {
      result_ = total_;
      arrived_ = 0;
      ++generation_;
      done_.notify_all();
    } else {
      done_.wait(lock, [&] { return generation_ != generation; });
    }
    t.copy_(result_);
  }

 private:
  const int world_;
  std::mutex mutex_;
  std::condition_variable done_;
  int arrived_ = 0;
  long generation_ = 0;
  at::Tensor total_, result_;
};

torch::nn::BatchNormOptions options(int channels) { return torch::nn::BatchNormOptions(channels).eps(1e-3).momentum(0.1); }

// Gives the BN a non-trivial affine part, the same in every copy.
template <typename Bn>
void set_affine(Bn& bn) {
  const c10::NoGradGuard no_grad;
  const auto c = bn->weight.size(0);
  for (std::int64_t i = 0; i < c; ++i) {
    bn->weight[i].fill_(0.5 + 0.25 * static_cast<double>(i));
    bn->bias[i].fill_(0.1 * static_cast<double>(i) - 0.2);
  }
}

TEST(SyncedBatchNorm, WithoutASyncIsLibTorchsBatchNormBitForBit) {
  at::manual_seed(1);
  const at::Tensor x = at::randn({3, 4, 5, 6});
  torch::nn::BatchNorm2d plain(options(4));
  SyncedBatchNorm2d synced(options(4));
  set_affine(plain);
  set_affine(synced);
  EXPECT_FALSE(synced->synchronised());
  EXPECT_TRUE(at::equal(synced->forward(x), plain->forward(x)));
  EXPECT_TRUE(at::equal(synced->running_mean, plain->running_mean));
  EXPECT_TRUE(at::equal(synced->running_var, plain->running_var));
  synced->eval();
  plain->eval();
  EXPECT_TRUE(at::equal(synced->forward(x), plain->forward(x)));
  // The same parameter and buffer names: checkpoints do not change.
  std::vector<std::string> a, b;
  for (const auto& item : synced->named_parameters()) a.push_back(item.key());
  for (const auto& item : synced->named_buffers()) a.push_back(item.key());
  for (const auto& item : plain->named_parameters()) b.push_back(item.key());
  for (const auto& item : plain->named_buffers()) b.push_back(item.key());
  EXPECT_EQ(a, b);
}

// One BatchNorm over `x` against ranks holding the rows [bounds[r], bounds[r+1]);
// `loosen` scales every tolerance (inputs far from zero round in float32).
void expect_ranks_match_the_global_batch(const at::Tensor& x, const std::vector<std::int64_t>& bounds,
                                         double loosen = 1) {
  const int world = static_cast<int>(bounds.size()) - 1;
  const at::Tensor probe = at::randn(x.sizes());  // loss = sum(y * probe)

  torch::nn::BatchNorm2d full(options(x.size(1)));
  set_affine(full);
  const at::Tensor x_full = x.clone().set_requires_grad(true);
  const at::Tensor y_full = full->forward(x_full);
  (y_full * probe).sum().backward();

  InProcessSum sum(world);
  std::vector<SyncedBatchNorm2d> ranks;
  for (int r = 0; r < world; ++r) {
    ranks.emplace_back(options(x.size(1)));
    set_affine(ranks.back());
    EXPECT_EQ(enable_batch_norm_sync(*ranks.back(), [&sum](at::Tensor& t) { sum(t); }), 1);
    EXPECT_TRUE(ranks.back()->synchronised());
  }
  std::vector<at::Tensor> inputs(world), outputs(world);
  std::vector<std::thread> threads;
  for (int r = 0; r < world; ++r) {
    threads.emplace_back([&, r] {
      inputs[r] = x.slice(0, bounds[r], bounds[r + 1]).clone().set_requires_grad(true);
      outputs[r] = ranks[r]->forward(inputs[r]);
      (outputs[r] * probe.slice(0, bounds[r], bounds[r + 1])).sum().backward();
    });
  }
  for (auto& t : threads) t.join();

  EXPECT_TRUE(at::allclose(at::cat(outputs, 0), y_full, 1e-5 * loosen, 1e-5 * loosen));
  std::vector<at::Tensor> input_grads;
  for (const at::Tensor& in : inputs) input_grads.push_back(in.grad());
  EXPECT_TRUE(at::allclose(at::cat(input_grads, 0), x_full.grad(), 1e-4 * loosen, 1e-5 * loosen));
  at::Tensor weight_grad = ranks[0]->weight.grad().clone(), bias_grad = ranks[0]->bias.grad().clone();
  for (int r = 1; r < world; ++r) {
    weight_grad += ranks[r]->weight.grad();
    bias_grad += ranks[r]->bias.grad();
  }
  // The ranks' gradients add up to the full batch's (DDP averages them
  // against a loss that is the mean of the ranks' losses).
  EXPECT_TRUE(at::allclose(weight_grad, full->weight.grad(), 1e-4 * loosen, 1e-5 * loosen));
  EXPECT_TRUE(at::allclose(bias_grad, full->bias.grad(), 1e-4 * loosen, 1e-5 * loosen));
  for (int r = 0; r < world; ++r) {
    EXPECT_TRUE(at::allclose(ranks[r]->running_mean, full->running_mean, 1e-5 * loosen, 1e-6 * loosen)) << "rank " << r;
    EXPECT_TRUE(at::allclose(ranks[r]->running_var, full->running_var, 1e-5 * loosen, 1e-6 * loosen)) << "rank " << r;
    EXPECT_EQ(ranks[r]->num_batches_tracked.item<std::int64_t>(), 1);
  }
}

TEST(SyncedBatchNorm, TwoEqualRanksGiveTheGlobalBatchOutputGradientsAndStatistics) {
  at::manual_seed(2);
  expect_ranks_match_the_global_batch(at::randn({4, 3, 5, 4}) * 2 + 1, {0, 2, 4});
}

TEST(SyncedBatchNorm, UnevenSharesAreWeightedByTheirCounts) {
  at::manual_seed(3);
  expect_ranks_match_the_global_batch(at::randn({4, 3, 5, 4}) * 3 - 2, {0, 1, 4});
}

TEST(SyncedBatchNorm, AnEmptyRankTakesPartWithZeroCounts) {
  at::manual_seed(4);
  expect_ranks_match_the_global_batch(at::randn({3, 2, 4, 4}), {0, 0, 3});
}

TEST(SyncedBatchNorm, ActivationsWithALargeMeanKeepTheirVariance) {
  // Mean 3000, spread 0.5, 4096 values per channel and rank: a float32 sum
  // of squares (about 3.7e10) rounds away more than the whole variance.
  at::manual_seed(6);
  expect_ranks_match_the_global_batch(at::randn({8, 3, 32, 32}) * 0.5 + 3000, {0, 4, 8}, /*loosen=*/100);
}

TEST(SyncedBatchNorm, LocalRanksWithoutSyncWouldDiffer) {
  // The control: per-rank statistics of an uneven split do not give the
  // global batch's output.
  at::manual_seed(5);
  const at::Tensor x = at::randn({4, 3, 5, 4}) * 3 - 2;
  torch::nn::BatchNorm2d full(options(3)), left(options(3)), right(options(3));
  const at::Tensor y = full->forward(x);
  const at::Tensor local = at::cat({left->forward(x.slice(0, 0, 1)), right->forward(x.slice(0, 1, 4))}, 0);
  EXPECT_FALSE(at::allclose(local, y, 1e-3, 1e-3));
}

TEST(SyncedBatchNorm, EnableFindsEveryLayerAndCanBeUndone) {
  torch::nn::Sequential net(SyncedBatchNorm2d(options(2)), SyncedBatchNorm2d(options(2)),
                            torch::nn::BatchNorm2d(options(2)));
  EXPECT_EQ(enable_batch_norm_sync(*net, [](at::Tensor&) {}), 2);
  EXPECT_TRUE(net[0]->as<SyncedBatchNorm2dImpl>()->synchronised());
  // A SyncedBatchNorm is still a BatchNorm2d to code that looks for one.
  EXPECT_NE(net[0]->as<torch::nn::BatchNorm2dImpl>(), nullptr);
  EXPECT_EQ(enable_batch_norm_sync(*net, {}), 2);
  EXPECT_FALSE(net[1]->as<SyncedBatchNorm2dImpl>()->synchronised());
}

}  // namespace
}  // namespace toda::model
