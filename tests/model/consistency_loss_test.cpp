// L_cons on a hand case, its gradient, the gate, and empty views.
#include "model/consistency_loss.h"

#include <ATen/ops/tensor.h>
#include <ATen/ops/zeros.h>
#include <gtest/gtest.h>
#include <torch/autograd.h>

#include <cmath>

namespace toda::model {
namespace {

at::Tensor boxes(std::vector<double> values) {
  const auto n = static_cast<std::int64_t>(values.size() / 7);
  return at::tensor(values, at::kDouble).reshape({n, 7}).clone().set_requires_grad(true);
}

TEST(ConsistencyLoss, HandCasePaperTerm) {
  // AM: one car. PM: the same car moved by (0.3, 0.4) and a far car with no
  // partner within 1 m^2. Pairs: a->p1 (0.5) and p1->a (0.5); p2 is unmatched
  // but counts in N_AM + N_PM = 3.
  at::Tensor am = boxes({0, 0, 0, 4, 2, 1.5, 0});
  at::Tensor pm = boxes({0.3, 0.4, 0, 4, 2, 1.5, 0, 20, 0, 0, 4, 2, 1.5, 0});
  const at::Tensor loss = consistency_loss({am}, {pm});
  EXPECT_NEAR(loss.item<double>(), 1.0 / 3.0, 1e-9);

  loss.backward();
  // d/d(a.x): both terms pull a towards p1: 2 * (-0.3 / 0.5) / 3.
  EXPECT_NEAR(am.grad()[0][0].item<double>(), -0.4, 1e-6);
  EXPECT_NEAR(am.grad()[0][1].item<double>(), -1.6 / 3.0, 1e-6);
  EXPECT_NEAR(pm.grad()[0][0].item<double>(), 0.4, 1e-6);
  // The unmatched far box gets no gradient; heading is not part of the term.
  EXPECT_EQ(pm.grad()[1].abs().sum().item<double>(), 0.0);
  EXPECT_EQ(am.grad()[0][6].item<double>(), 0.0);
}

TEST(ConsistencyLoss, ReferenceTermAndSizes) {
  at::Tensor am = boxes({0, 0, 0, 4, 2, 1.5, 0});
  at::Tensor pm = boxes({0.3, 0.4, 0, 4.5, 2, 1.0, 0});
  ConsistencyLossOptions o;
  o.term = ConsistencyTerm::kReferenceL1Sq;
  // Each direction: |0.3| + |0.4| + 0.5^2 + 0.5^2 = 1.2; two directions / 2 boxes.
  EXPECT_NEAR(consistency_loss({am}, {pm}, o).item<double>(), 1.2, 1e-9);
}

TEST(ConsistencyLoss, GateAndMeanOverSamples) {
  at::Tensor a0 = boxes({0, 0, 0, 4, 2, 1.5, 0});
  at::Tensor p0 = boxes({0.6, 0.9, 0, 4, 2, 1.5, 0});  // d^2 = 1.17 > 1: no match
  at::Tensor a1 = boxes({5, 5, 0, 4, 2, 1.5, 0});
  at::Tensor p1 = boxes({5, 5, 0.5, 4, 2, 1.5, 0});  // term 0.5 each way
  EXPECT_NEAR(consistency_loss({a0}, {p0}).item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(consistency_loss({a0, a1}, {p0, p1}).item<double>(), (0.0 + 0.5) / 2, 1e-9);
  ConsistencyLossOptions ungated;
  ungated.match_gate_m2 = std::numeric_limits<double>::infinity();
  EXPECT_NEAR(consistency_loss({a0}, {p0}, ungated).item<double>(), std::sqrt(0.36 + 0.81), 1e-9);
}

TEST(ConsistencyLoss, EmptyViewsGiveZeroNotNan) {
  const at::Tensor none = at::zeros({0, 7}, at::kDouble);
  EXPECT_EQ(consistency_loss({none}, {none}).item<double>(), 0.0);
  at::Tensor a = boxes({0, 0, 0, 4, 2, 1.5, 0});
  const at::Tensor l = consistency_loss({a}, {none});
  EXPECT_EQ(l.item<double>(), 0.0);
  l.backward();  // connected graph, zero gradient
  EXPECT_EQ(a.grad().abs().sum().item<double>(), 0.0);
  EXPECT_EQ(consistency_loss({}, {}).item<double>(), 0.0);
}

TEST(ConsistencyLoss, IdenticalViewsHaveFiniteZeroGradient) {
  at::Tensor a = boxes({1, 2, 0, 4, 2, 1.5, 0});
  at::Tensor p = boxes({1, 2, 0, 4, 2, 1.5, 0});
  consistency_loss({a}, {p}).backward();
  EXPECT_TRUE(std::isfinite(a.grad().abs().sum().item<double>()));
  EXPECT_NEAR(a.grad().abs().sum().item<double>(), 0.0, 1e-5);
}

TEST(ConsistencyLoss, RejectsBadShapes) {
  EXPECT_THROW(consistency_loss({at::zeros({3, 4})}, {at::zeros({3, 7})}), c10::Error);
  EXPECT_THROW(consistency_loss({at::zeros({3, 7})}, {}), c10::Error);
}

}  // namespace
}  // namespace toda::model
