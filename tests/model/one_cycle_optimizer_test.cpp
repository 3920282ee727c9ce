#include "model/one_cycle_optimizer.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/full.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/tensor.h>
#include <ATen/ops/zeros.h>
#include <ATen/ops/randn.h>
#include <gtest/gtest.h>
#include <torch/cuda.h>
#include <torch/nn/modules/linear.h>

#include <cmath>
#include <stdexcept>

namespace toda::model {
namespace {

constexpr double kPi = 3.14159265358979323846;

OptimizerConfig paper_config() {
  OptimizerConfig c;  // the TODA / OpenPCDet values
  c.lr = 1e-3;
  c.weight_decay = 0.01;
  c.moms = {0.95, 0.85};
  c.pct_start = 0.4;
  c.div_factor = 10;
  c.final_div_factor = 1e4;
  return c;
}

TEST(OneCycleSchedule, HitsTheClosedFormValuesAtStartPeakAndEnd) {
  const OneCycleSchedule s(paper_config(), 100);
  EXPECT_EQ(s.peak_step(), 40);
  EXPECT_DOUBLE_EQ(s.learning_rate(0), 1e-4);  // lr / div_factor
  EXPECT_DOUBLE_EQ(s.beta1(0), 0.95);
  // Half-way up: the cosine is at its midpoint.
  EXPECT_NEAR(s.learning_rate(20), (1e-4 + 1e-3) / 2, 1e-15);
  EXPECT_NEAR(s.beta1(20), 0.90, 1e-15);
  EXPECT_DOUBLE_EQ(s.learning_rate(40), 1e-3);  // peak
  EXPECT_DOUBLE_EQ(s.beta1(40), 0.85);
  // Half-way down, then the end: lr / div_factor / final_div_factor = 1e-8.
  EXPECT_NEAR(s.learning_rate(70), (1e-3 + 1e-8) / 2, 1e-15);
  EXPECT_NEAR(s.beta1(70), 0.90, 1e-15);
  EXPECT_NEAR(s.learning_rate(100), 1e-8, 1e-20);
  EXPECT_NEAR(s.beta1(100), 0.95, 1e-15);
  EXPECT_NEAR(s.learning_rate(1000), 1e-8, 1e-20);  // past the end: stays
  // The last real step, 99: pct 59/60 of the way down.
  const double pct = 59.0 / 60;
  EXPECT_NEAR(s.learning_rate(99), 1e-8 + (1e-3 - 1e-8) / 2 * (std::cos(kPi * pct) + 1), 1e-18);
  EXPECT_NEAR(s.beta1(99), 0.95 + (0.85 - 0.95) / 2 * (std::cos(kPi * pct) + 1), 1e-15);
}

TEST(OneCycleSchedule, IsMonotoneOnEachSideOfThePeak) {
  const OneCycleSchedule s(paper_config(), 250);
  EXPECT_EQ(s.peak_step(), 100);
  for (int k = 1; k <= 100; ++k) {
    EXPECT_GT(s.learning_rate(k), s.learning_rate(k - 1));
    EXPECT_LT(s.beta1(k), s.beta1(k - 1));
  }
  for (int k = 101; k < 250; ++k) {
    EXPECT_LT(s.learning_rate(k), s.learning_rate(k - 1));
    EXPECT_GT(s.beta1(k), s.beta1(k - 1));
  }
}

TEST(OneCycleSchedule, RejectsBadSettings) {
  EXPECT_THROW(OneCycleSchedule(paper_config(), 0), std::invalid_argument);
  OptimizerConfig c = paper_config();
  c.pct_start = 1.0;
  EXPECT_THROW(OneCycleSchedule(c, 100), std::invalid_argument);
  c = paper_config();
  c.lr = -1;
  EXPECT_THROW(OneCycleSchedule(c, 100), std::invalid_argument);
  c = paper_config();
  c.moms = {0.95, 1.0};
  EXPECT_THROW(OneCycleSchedule(c, 100), std::invalid_argument);
  c = paper_config();
  c.div_factor = 0;
  EXPECT_THROW(OneCycleSchedule(c, 100), std::invalid_argument);
  c = paper_config();
  c.weight_decay = std::nan("");
  EXPECT_THROW(OneCycleSchedule(c, 100), std::invalid_argument);
}

// One AdamW step written out, for a scalar.
struct HandAdam {
  double p, m = 0, v = 0;
  int step = 0;
  void update(double g, double lr, double beta1, double wd) {
    ++step;
    p *= 1 - lr * wd;
    m = m + (1 - beta1) * (g - m);
    v = v * kOneCycleAdamBeta2 + (1 - kOneCycleAdamBeta2) * g * g;
    const double bc1 = 1 - std::pow(beta1, step), bc2 = 1 - std::pow(kOneCycleAdamBeta2, step);
    p -= lr / bc1 * m / (std::sqrt(v) / std::sqrt(bc2) + kOneCycleAdamEps);
  }
};

TEST(OneCycleOptimizer, TakesTheHandComputedAdamWSteps) {
  OptimizerConfig c = paper_config();
  c.lr = 0.1;
  c.weight_decay = 0.05;
  at::Tensor w = at::tensor({1.0, -2.0, 0.5}, at::kDouble).set_requires_grad(true);
  OneCycleOptimizer opt({{"w", w}}, c, 10);
  std::vector<HandAdam> hand{{1.0}, {-2.0}, {0.5}};
  const std::vector<std::vector<double>> grads{{0.5, -0.25, 0.0}, {-1.0, 2.0, 1e-3}, {0.3, 0.3, -0.3}};
  for (const auto& g : grads) {
    const double lr = opt.current_learning_rate(), beta1 = opt.current_beta1();
    w.mutable_grad() = at::tensor(g, at::kDouble);
    opt.step();
    for (std::size_t i = 0; i < hand.size(); ++i) hand[i].update(g[i], lr, beta1, c.weight_decay);
    for (std::size_t i = 0; i < hand.size(); ++i)
      EXPECT_NEAR(w[std::int64_t(i)].item<double>(), hand[i].p, 1e-14) << "element " << i << " at step " << opt.schedule_step();
  }
  EXPECT_EQ(opt.schedule_step(), 3);
  EXPECT_EQ(opt.states()[0].step, 3);
  // The first step moves by about lr0 = 0.01 against the gradient's sign (Adam's unit step).
  EXPECT_NEAR(opt.schedule().learning_rate(0), 0.01, 1e-15);
}

TEST(OneCycleOptimizer, LeavesParametersWithoutAGradientAlone) {
  at::Tensor a = at::tensor({1.f, 2.f}).set_requires_grad(true);
  at::Tensor b = at::tensor({3.f}).set_requires_grad(true);
  OneCycleOptimizer opt({{"a", a}, {"b", b}}, paper_config(), 100);
  a.mutable_grad() = at::tensor({1.f, 1.f});
  opt.step();
  EXPECT_FLOAT_EQ(b.item<float>(), 3.f);  // no decay either
  EXPECT_EQ(opt.states()[1].step, 0);
  EXPECT_EQ(opt.states()[0].step, 1);
  EXPECT_LT(a[0].item<float>(), 1.f);
  opt.zero_grad();
  EXPECT_FALSE(a.grad().defined());
  opt.step();  // nothing has a gradient: only the schedule moves
  EXPECT_EQ(opt.states()[0].step, 1);
  EXPECT_EQ(opt.schedule_step(), 2);
}

TEST(OneCycleOptimizer, TakesAModulesParametersByName) {
  torch::nn::Linear linear(3, 2);
  OneCycleOptimizer opt(*linear, paper_config(), 10);
  ASSERT_EQ(opt.parameters().size(), 2u);
  EXPECT_EQ(opt.parameters()[0].name, "weight");
  EXPECT_EQ(opt.parameters()[1].name, "bias");
  EXPECT_EQ(opt.states()[0].exp_avg.sizes(), linear->weight.sizes());
}

TEST(OneCycleOptimizer, RejectsBadParametersAndStates) {
  const at::Tensor a = at::zeros({2}).set_requires_grad(true);
  EXPECT_THROW(OneCycleOptimizer(std::vector<NamedParameter>{}, paper_config(), 10), std::invalid_argument);
  EXPECT_THROW(OneCycleOptimizer({{"a", a}, {"a", a}}, paper_config(), 10), std::invalid_argument);
  EXPECT_THROW(OneCycleOptimizer({{"i", at::zeros({2}, at::kLong)}}, paper_config(), 10), std::invalid_argument);
  EXPECT_THROW(OneCycleOptimizer({{"u", at::Tensor()}}, paper_config(), 10), std::invalid_argument);
  EXPECT_THROW(OneCycleOptimizer({{"view", a * 2}}, paper_config(), 10), std::invalid_argument);

  OneCycleOptimizer opt({{"a", a}}, paper_config(), 10);
  EXPECT_THROW(opt.restore(0, {}), std::invalid_argument);
  EXPECT_THROW(opt.restore(0, {{at::zeros({3}), at::zeros({3}), 1}}), std::invalid_argument);
  EXPECT_THROW(opt.restore(0, {{at::zeros({2}, at::kDouble), at::zeros({2}, at::kDouble), 1}}),
               std::invalid_argument);
  EXPECT_THROW(opt.restore(-1, {{at::zeros({2}), at::zeros({2}), 1}}), std::invalid_argument);
  opt.restore(4, {{at::ones({2}), at::full({2}, 2.f), 3}});
  EXPECT_EQ(opt.schedule_step(), 4);
  EXPECT_EQ(opt.states()[0].step, 3);
  EXPECT_FLOAT_EQ(opt.states()[0].exp_avg_sq[1].item<float>(), 2.f);
}

TEST(ClipGradNorm, ScalesOnlyWhenTheTotalNormExceedsTheLimit) {
  at::Tensor a = at::zeros({2}).set_requires_grad(true);
  at::Tensor b = at::zeros({1}).set_requires_grad(true);
  at::Tensor c = at::zeros({1}).set_requires_grad(true);  // no gradient: ignored
  a.mutable_grad() = at::tensor({3.f, 0.f});
  b.mutable_grad() = at::tensor({4.f});
  const std::vector<NamedParameter> params{{"a", a}, {"b", b}, {"c", c}};
  EXPECT_FLOAT_EQ(clip_grad_norm(params, 10).item<float>(), 5.f);
  EXPECT_FLOAT_EQ(a.grad()[0].item<float>(), 3.f);  // under the limit: untouched
  EXPECT_FLOAT_EQ(clip_grad_norm(params, 1).item<float>(), 5.f);
  EXPECT_NEAR(a.grad()[0].item<float>(), 3 / (5 + 1e-6), 1e-6);
  EXPECT_NEAR(b.grad()[0].item<float>(), 4 / (5 + 1e-6), 1e-6);
  EXPECT_NEAR(clip_grad_norm(params, 10).item<float>(), 1.f, 1e-6);
  EXPECT_EQ(clip_grad_norm({{"c", c}}, 10).item<float>(), 0.f);
  EXPECT_THROW(clip_grad_norm(params, 0), std::invalid_argument);
}

TEST(OneCycleOptimizerCuda, StepsLikeTheCpu) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  const at::Tensor start = at::randn({64, 33});
  at::Tensor cpu = start.clone().set_requires_grad(true);
  at::Tensor gpu = start.cuda().set_requires_grad(true);
  OneCycleOptimizer cpu_opt({{"w", cpu}}, paper_config(), 20), gpu_opt({{"w", gpu}}, paper_config(), 20);
  for (int k = 0; k < 5; ++k) {
    const at::Tensor g = at::randn({64, 33}) * 20;
    cpu.mutable_grad() = g.clone();
    gpu.mutable_grad() = g.cuda();
    EXPECT_NEAR(clip_grad_norm(gpu_opt.parameters(), 10).item<float>(),
                clip_grad_norm(cpu_opt.parameters(), 10).item<float>(), 1e-2);
    cpu_opt.step();
    gpu_opt.step();
  }
  EXPECT_TRUE(gpu.detach().cpu().allclose(cpu.detach(), 1e-5, 1e-6));
  EXPECT_TRUE(gpu_opt.states()[0].exp_avg_sq.cpu().allclose(cpu_opt.states()[0].exp_avg_sq, 1e-5, 1e-9));
}

}  // namespace
}  // namespace toda::model
