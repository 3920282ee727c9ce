#include "model/detection_loss.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/allclose.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/equal.h>
#include <ATen/ops/full.h>
#include <ATen/ops/randint.h>
#include <ATen/ops/tensor.h>
#include <ATen/ops/zeros.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randn.h>
#include <gtest/gtest.h>
#include <torch/cuda.h>

#include <cmath>
#include <stdexcept>

namespace toda::model {
namespace {

// The terms of the CornerNet focal loss, written out.
double positive_term(double p) { return -std::log(p) * (1 - p) * (1 - p); }
double negative_term(double p, double target) { return -std::log(1 - p) * p * p * std::pow(1 - target, 4); }
double sigmoid(double x) { return 1 / (1 + std::exp(-x)); }

TEST(FocalLoss, MatchesAHandComputedCase) {
  // One positive cell (target 1, p 0.5), one near a peak (target 0.5, p 0.5),
  // one background cell (target 0, p 0.25).
  const at::Tensor logits = at::tensor({0.f, 0.f, float(std::log(1.0 / 3))}).reshape({1, 1, 1, 3});
  const at::Tensor target = at::tensor({1.f, 0.5f, 0.f}).reshape({1, 1, 1, 3});
  const double expected = positive_term(0.5) + negative_term(0.5, 0.5) + negative_term(0.25, 0.0);
  EXPECT_NEAR(expected, 0.173287 + 0.0108304 + 0.0179801, 1e-6);
  EXPECT_NEAR(center_focal_loss(logits, target).item<float>(), expected, 1e-6);
}

TEST(FocalLoss, DividesByThePositiveCountOrOne) {
  const at::Tensor logits = at::tensor({1.f, -1.f, 2.f, -3.f}).reshape({1, 2, 1, 2});
  const at::Tensor two_positive = at::tensor({1.f, 0.f, 1.f, 0.2f}).reshape({1, 2, 1, 2});
  const double sum = positive_term(sigmoid(1)) + negative_term(sigmoid(-1), 0) + positive_term(sigmoid(2)) +
                     negative_term(sigmoid(-3), 0.2);
  EXPECT_NEAR(center_focal_loss(logits, two_positive).item<float>(), sum / 2, 1e-6);
  const at::Tensor none_positive = at::tensor({0.f, 0.f, 0.5f, 0.f}).reshape({1, 2, 1, 2});
  const double background = negative_term(sigmoid(1), 0) + negative_term(sigmoid(-1), 0) +
                            negative_term(sigmoid(2), 0.5) + negative_term(sigmoid(-3), 0);
  EXPECT_NEAR(center_focal_loss(logits, none_positive).item<float>(), background, 1e-6);
}

TEST(FocalLoss, ClampsProbabilitiesAwayFromZeroAndOne) {
  const at::Tensor logits = at::tensor({100.f, -100.f}).reshape({1, 1, 1, 2});
  const at::Tensor target = at::tensor({0.f, 1.f}).reshape({1, 1, 1, 2});
  const double p_high = 1 - 1e-4, p_low = 1e-4;
  const double expected = negative_term(p_high, 0) + positive_term(p_low);
  EXPECT_NEAR(center_focal_loss(logits, target).item<float>(), expected, 1e-3);
  EXPECT_TRUE(std::isfinite(center_focal_loss(logits, target).item<float>()));
}

TEST(FocalLoss, BackpropagatesToTheLogits) {
  const at::Tensor logits = at::tensor({0.3f, -0.2f}).reshape({1, 1, 1, 2}).set_requires_grad(true);
  const at::Tensor target = at::tensor({1.f, 0.f}).reshape({1, 1, 1, 2});
  center_focal_loss(logits, target).backward();
  ASSERT_TRUE(logits.grad().defined());
  EXPECT_LT(logits.grad()[0][0][0][0].item<float>(), 0.f);  // raise the positive
  EXPECT_GT(logits.grad()[0][0][0][1].item<float>(), 0.f);  // lower the background
  EXPECT_THROW(center_focal_loss(logits, at::zeros({1, 1, 2, 1})), std::invalid_argument);
  EXPECT_THROW(center_focal_loss(at::zeros({1, 2}), at::zeros({1, 2})), std::invalid_argument);
}

TEST(RegressionL1, GathersAtTheIndicesAndAveragesOverObjects) {
  // prediction [1, 2, 2, 2]: channel c at cell (h, w) holds 10 c + 2 h + w.
  const at::Tensor prediction = at::tensor({0.f, 1.f, 2.f, 3.f, 10.f, 11.f, 12.f, 13.f}).reshape({1, 2, 2, 2});
  const at::Tensor indices = at::tensor({3L, 1L, 0L}).reshape({1, 3});
  const at::Tensor mask = at::tensor({1, 1, 0}).to(at::kBool).reshape({1, 3});
  const at::Tensor targets = at::tensor({2.5f, 14.f, 1.f, 11.f, 99.f, 99.f}).reshape({1, 3, 2});
  const at::Tensor l1 = center_regression_l1(prediction, indices, mask, targets);
  ASSERT_EQ(l1.sizes(), (at::IntArrayRef{2}));
  // Channel 0: |3 - 2.5| + |1 - 1| = 0.5; channel 1: |13 - 14| + |11 - 11| = 1; two objects.
  EXPECT_FLOAT_EQ(l1[0].item<float>(), 0.25f);
  EXPECT_FLOAT_EQ(l1[1].item<float>(), 0.5f);
  // No object: zero, divided by one.
  EXPECT_FLOAT_EQ(center_regression_l1(prediction, indices, at::zeros({1, 3}, at::kBool), targets).sum().item<float>(), 0.f);
  EXPECT_THROW(center_regression_l1(prediction, indices, mask, at::zeros({1, 3, 3})), std::invalid_argument);
  EXPECT_THROW(center_regression_l1(prediction, indices.to(at::kInt), mask, targets), std::invalid_argument);
  EXPECT_THROW(center_regression_l1(prediction, indices, at::zeros({1, 2}, at::kBool), targets), std::invalid_argument);
}

// A one-task head output on a 2 x 2 grid whose regression maps are constant
// per channel (channel k holds value k / 10).
TaskOutput constant_output(bool velocity) {
  TaskOutput out;
  out.heatmap = at::zeros({1, 1, 2, 2});
  auto channel_maps = [](int first, int count) {
    at::Tensor t = at::zeros({1, count, 2, 2});
    for (int k = 0; k < count; ++k) t[0][k].fill_(double(first + k) / 10);
    return t;
  };
  out.center = channel_maps(0, 2);
  out.center_z = channel_maps(2, 1);
  out.dim = channel_maps(3, 3);
  out.rot = channel_maps(6, 2);
  if (velocity) out.vel = channel_maps(8, 2);
  return out;
}

TaskTargets one_object_targets(int channels) {
  TaskTargets t;
  t.heatmap = at::zeros({1, 1, 2, 2});
  t.heatmap[0][0][1][0] = 1.f;
  t.indices = at::tensor({2L, 0L}).reshape({1, 2});
  t.mask = at::tensor({1, 0}).to(at::kBool).reshape({1, 2});
  t.box_targets = at::zeros({1, 2, channels});
  return t;
}

TEST(DetectionLoss, WeightsTheChannelsAndCombinesTheParts) {
  LossConfig config;
  config.cls_weight = 2.0;
  config.loc_weight = 0.25;
  config.code_weights = {1, 1, 1, 1, 1, 1, 0.2, 0.2};
  const HeadOutput output{constant_output(false)};
  const std::vector<TaskTargets> targets{one_object_targets(8)};
  const DetectionLoss loss = detection_loss(output, targets, config);
  // Targets are 0, so channel k costs k / 10: sum (k / 10) w_k = 0.1 + 0.2 + 0.3 + 0.4 + 0.5 + 0.2 (0.6 + 0.7).
  const double weighted = 0.1 + 0.2 + 0.3 + 0.4 + 0.5 + 0.2 * (0.6 + 0.7);
  EXPECT_NEAR(loss.loc.item<float>(), 0.25 * weighted, 1e-6);
  // Heatmap logits 0 (p = 0.5): one positive and three background cells.
  const double hm = positive_term(0.5) + 3 * negative_term(0.5, 0);
  EXPECT_NEAR(loss.heatmap.item<float>(), hm, 1e-6);
  EXPECT_NEAR(loss.total.item<float>(), 2.0 * hm + 0.25 * weighted, 1e-6);
}

TEST(DetectionLoss, SumsOverTasksAndIncludesVelocity) {
  LossConfig config;
  config.code_weights = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
  config.loc_weight = 1;
  const HeadOutput output{constant_output(true), constant_output(true)};
  const std::vector<TaskTargets> targets{one_object_targets(10), one_object_targets(10)};
  const DetectionLoss loss = detection_loss(output, targets, config);
  EXPECT_NEAR(loss.loc.item<float>(), 2 * 4.5, 1e-5);  // 2 x (0 + 0.1 + ... + 0.9)
  // Eight code weights for ten channels is a configuration error.
  config.code_weights.resize(8);
  EXPECT_THROW(detection_loss(output, targets, config), std::invalid_argument);
}

TEST(DetectionLoss, BackpropagatesIntoEveryHeadMapAndAcceptsBf16) {
  TaskOutput out = constant_output(false);
  for (at::Tensor* t : {&out.heatmap, &out.center, &out.center_z, &out.dim, &out.rot}) t->set_requires_grad(true);
  const LossConfig config;
  const DetectionLoss loss = detection_loss({out}, {one_object_targets(8)}, config);
  loss.total.backward();
  for (at::Tensor* t : {&out.heatmap, &out.center, &out.center_z, &out.dim, &out.rot}) {
    ASSERT_TRUE(t->grad().defined());
    EXPECT_GT(t->grad().abs().sum().item<float>(), 0.f);
  }
  // Only the object's cell (index 2 = h 1, w 0) receives a regression gradient.
  EXPECT_EQ(out.dim.grad()[0][0][0][0].item<float>(), 0.f);
  EXPECT_NE(out.dim.grad()[0][0][1][0].item<float>(), 0.f);

  TaskOutput half = constant_output(false);
  for (at::Tensor* t : {&half.heatmap, &half.center, &half.center_z, &half.dim, &half.rot}) *t = t->to(at::kBFloat16);
  const DetectionLoss bf = detection_loss({half}, {one_object_targets(8)}, config);
  EXPECT_EQ(bf.total.scalar_type(), at::kFloat);
  EXPECT_NEAR(bf.total.item<float>(), loss.total.item<float>(), 1e-2);
}

TEST(DetectionLoss, RejectsMismatchedInputs) {
  const LossConfig config;
  const TaskOutput out = constant_output(false);
  EXPECT_THROW(detection_loss({}, {}, config), std::invalid_argument);
  EXPECT_THROW(detection_loss({out}, {}, config), std::invalid_argument);
  EXPECT_THROW(detection_loss({out}, {one_object_targets(10)}, config), std::invalid_argument);
  TaskOutput missing = out;
  missing.rot = at::Tensor();
  EXPECT_THROW(detection_loss({missing}, {one_object_targets(8)}, config), std::invalid_argument);
  TaskOutput other_grid = out;
  other_grid.center_z = at::zeros({1, 1, 3, 2});
  EXPECT_THROW(detection_loss({other_grid}, {one_object_targets(8)}, config), std::invalid_argument);
}

// A random two-sample-per-rank batch whose ranks hold different numbers of
// positive cells and objects, so the local normalisers disagree.
struct RandomLossCase {
  std::vector<TaskOutput> outputs;
  std::vector<TaskTargets> targets;
};

RandomLossCase random_case(std::int64_t batch) {
  RandomLossCase c;
  for (int task = 0; task < 2; ++task) {
    TaskOutput out;
    out.heatmap = at::randn({batch, 2, 8, 8});
    out.center = at::rand({batch, 2, 8, 8});
    out.center_z = at::randn({batch, 1, 8, 8});
    out.dim = at::randn({batch, 3, 8, 8});
    out.rot = at::randn({batch, 2, 8, 8});
    TaskTargets t;
    t.heatmap = at::rand({batch, 2, 8, 8}).pow(4);
    for (std::int64_t b = 0; b < batch; ++b)
      for (std::int64_t k = 0; k <= b * 2 + task; ++k) t.heatmap[b][k % 2][k][(3 * k + b) % 8] = 1.f;
    t.indices = at::randint(0, 64, {batch, 6});
    t.mask = at::zeros({batch, 6}, at::kBool);
    for (std::int64_t b = 0; b < batch; ++b) t.mask[b].slice(0, 0, 1 + (b + task) % 6).fill_(true);
    t.box_targets = at::randn({batch, 6, 8});
    c.outputs.push_back(out);
    c.targets.push_back(t);
  }
  return c;
}

TaskOutput rows_of(const TaskOutput& o, std::int64_t begin, std::int64_t end) {
  return {o.heatmap.slice(0, begin, end), o.center.slice(0, begin, end), o.center_z.slice(0, begin, end),
          o.dim.slice(0, begin, end),     o.rot.slice(0, begin, end),    {}};
}

TaskTargets rows_of(const TaskTargets& t, std::int64_t begin, std::int64_t end) {
  return {t.heatmap.slice(0, begin, end), t.indices.slice(0, begin, end), t.mask.slice(0, begin, end),
          t.box_targets.slice(0, begin, end)};
}

TEST(DetectionLoss, DataParallelNormalisationGivesTheGlobalBatchLossAndGradient) {
  at::manual_seed(7);
  const RandomLossCase c = random_case(4);
  LossConfig config;
  config.loc_weight = 0.25;
  for (const TaskOutput& o : c.outputs)
    for (const at::Tensor& t : {o.heatmap, o.center, o.center_z, o.dim, o.rot}) t.set_requires_grad(true);
  const HeadOutput full_output(c.outputs.begin(), c.outputs.end());
  const DetectionLoss full = detection_loss(full_output, c.targets, config);
  full.total.backward();
  std::vector<at::Tensor> full_grads;
  for (const TaskOutput& o : c.outputs)
    for (const at::Tensor& t : {o.heatmap, o.center, o.center_z, o.dim, o.rot}) full_grads.push_back(t.grad().clone());

  // Two ranks of two samples each. A rank's sum_over_ranks adds the other
  // rank's counts, as the all-reduce would.
  const std::int64_t halves[2][2] = {{0, 2}, {2, 4}};
  std::vector<std::vector<TaskTargets>> rank_targets(2);
  for (int r = 0; r < 2; ++r)
    for (const TaskTargets& t : c.targets) rank_targets[r].push_back(rows_of(t, halves[r][0], halves[r][1]));
  const at::Tensor probe = at::zeros({});
  const at::Tensor counts[2] = {normalisation_counts(rank_targets[0], probe),
                                normalisation_counts(rank_targets[1], probe)};
  ASSERT_EQ(counts[0].numel(), 4);
  ASSERT_FALSE(at::equal(counts[0], counts[1]));  // the local normalisers differ

  double mean_with = 0, mean_without = 0;
  std::vector<at::Tensor> rank_grads;  // per rank, per task and map
  for (int r = 0; r < 2; ++r) {
    std::vector<TaskOutput> leaves;
    for (const TaskOutput& o : c.outputs) {
      TaskOutput part = rows_of(o, halves[r][0], halves[r][1]);
      for (at::Tensor* t : {&part.heatmap, &part.center, &part.center_z, &part.dim, &part.rot})
        *t = t->detach().clone().set_requires_grad(true);
      leaves.push_back(part);
    }
    LossNormalisation normalisation;
    normalisation.world_size = 2;
    normalisation.sum_over_ranks = [&, other = 1 - r](at::Tensor& local) { local.add_(counts[other]); };
    const HeadOutput rank_output(leaves.begin(), leaves.end());
    const DetectionLoss with = detection_loss(rank_output, rank_targets[r], config, normalisation);
    with.total.backward();
    mean_with += with.total.item<double>() / 2;
    mean_without += detection_loss(rank_output, rank_targets[r], config).total.item<double>() / 2;
    for (const TaskOutput& o : leaves)
      for (const at::Tensor& t : {o.heatmap, o.center, o.center_z, o.dim, o.rot}) rank_grads.push_back(t.grad());
  }
  EXPECT_NEAR(mean_with, full.total.item<double>(), 1e-5 * std::abs(full.total.item<double>()));
  // The local normalisers do not give the global loss (the reason for all of this).
  EXPECT_GT(std::abs(mean_without - full.total.item<double>()), 1e-2 * std::abs(full.total.item<double>()));
  // The data-parallel gradient (the mean over ranks) of every head map equals the full batch's.
  const std::size_t maps = full_grads.size();
  ASSERT_EQ(rank_grads.size(), 2 * maps);
  for (std::size_t i = 0; i < maps; ++i) {
    const at::Tensor averaged = at::cat({rank_grads[i], rank_grads[maps + i]}, 0) / 2;
    EXPECT_TRUE(at::allclose(averaged, full_grads[i], 1e-5, 1e-7)) << "map " << i;
  }
}

TEST(DetectionLoss, DataParallelNormalisationOfOneRankIsTheLocalLoss) {
  at::manual_seed(3);
  const RandomLossCase c = random_case(2);
  const LossConfig config;
  LossNormalisation alone;
  alone.sum_over_ranks = [](at::Tensor&) {};
  const HeadOutput output(c.outputs.begin(), c.outputs.end());
  EXPECT_EQ(detection_loss(output, c.targets, config, alone).total.item<float>(),
            detection_loss(output, c.targets, config).total.item<float>());
  alone.world_size = 0;
  EXPECT_THROW(detection_loss(output, c.targets, config, alone), std::invalid_argument);
}

TEST(DetectionLossCuda, MatchesTheCpu) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  TaskOutput out;
  out.heatmap = at::randn({2, 3, 16, 16});
  out.center = at::rand({2, 2, 16, 16});
  out.center_z = at::randn({2, 1, 16, 16});
  out.dim = at::randn({2, 3, 16, 16});
  out.rot = at::randn({2, 2, 16, 16});
  TaskTargets t;
  t.heatmap = at::rand({2, 3, 16, 16}).pow(4);
  t.heatmap[0][1][3][4] = 1.f;
  t.heatmap[1][2][9][9] = 1.f;
  t.indices = at::randint(0, 256, {2, 5});
  t.mask = at::rand({2, 5}).gt(0.3);
  t.box_targets = at::randn({2, 5, 8});
  const LossConfig config;
  const DetectionLoss cpu = detection_loss({out}, {t}, config);
  TaskOutput gpu_out{out.heatmap.cuda(), out.center.cuda(), out.center_z.cuda(), out.dim.cuda(), out.rot.cuda(), {}};
  TaskTargets gpu_t{t.heatmap.cuda(), t.indices.cuda(), t.mask.cuda(), t.box_targets.cuda()};
  const DetectionLoss gpu = detection_loss({gpu_out}, {gpu_t}, config);
  EXPECT_TRUE(gpu.total.is_cuda());
  EXPECT_NEAR(gpu.heatmap.item<float>(), cpu.heatmap.item<float>(), 1e-4 * std::abs(cpu.heatmap.item<float>()));
  EXPECT_NEAR(gpu.loc.item<float>(), cpu.loc.item<float>(), 1e-5 * std::abs(cpu.loc.item<float>()));
}

}  // namespace
}  // namespace toda::model
