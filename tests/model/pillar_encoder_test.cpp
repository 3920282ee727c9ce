// The dynamic pillar encoder and the BEV scatter on hand-computed cases:
// pillar assignment (range, NaN, frames), the per-point features, the PFN
// layers' max and concatenation, module names, and the scatter's layout and
// gradient.
#include "model/pillar_encoder.h"

#include <ATen/Context.h>
#include <ATen/ops/allclose.h>
#include <ATen/ops/arange.h>
#include <ATen/ops/eye.h>
#include <ATen/ops/ones_like.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/tensor.h>
#include <c10/core/GradMode.h>
#include <gtest/gtest.h>

#include <limits>
#include <set>
#include <string>

#include "model/bev_scatter.h"

namespace toda::model {
namespace {

const PointCloudRange kRange{0.f, 0.f, -1.f, 4.f, 4.f, 3.f};
const std::array<float, 2> kPillar{1.f, 1.f};
const std::array<int, 2> kGrid{4, 4};

at::Tensor rows(std::initializer_list<float> values, int64_t width) {
  return at::tensor(std::vector<float>(values)).reshape({-1, width});
}

// frame, x, y, z, intensity.
at::Tensor hand_points() {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  return rows({0, 0.2f, 0.3f, 0.0f, 0.5f,   // 0: cell (x 0, y 0)
               0, 0.6f, 0.9f, 1.0f, 0.1f,   // 1: same cell
               0, 2.5f, 1.5f, 2.0f, 0.9f,   // 2: cell (x 2, y 1)
               0, 5.0f, 0.0f, 0.0f, 0.0f,   // 3: x beyond the range
               0, nan, 1.0f, 1.0f, 0.0f,    // 4: NaN
               0, 1.0f, 1.0f, 3.0f, 0.0f,   // 5: z on the upper bound (half-open): out
               1, 0.5f, 0.5f, 0.0f, 0.2f,   // 6: frame 1, cell (0, 0): its own pillar
               0, 3.9f, 3.9f, -1.0f, 0.0f,  // 7: last cell, z on the lower bound: in
               0, 1.0f, 2.0f, 0.0f, nan},   // 8: NaN intensity
              5);
}

TEST(AssignPillars, KeepsFiniteInRangePointsAndSortsPillarsByFrameRowColumn) {
  const PillarAssignment a = assign_pillars(hand_points(), kRange, kPillar, kGrid);
  EXPECT_TRUE(a.point_rows.equal(at::tensor({0, 1, 2, 6, 7}, at::kLong)));
  // Keys frame * 16 + y * 4 + x: 0 (pts 0, 1), 6 (pt 2), 15 (pt 7), 16 (pt 6).
  EXPECT_TRUE(a.inverse.equal(at::tensor({0, 0, 1, 3, 2}, at::kLong)));
  EXPECT_TRUE(a.counts.equal(at::tensor({2, 1, 1, 1}, at::kLong)));
  EXPECT_TRUE(a.coords.equal(at::tensor({0, 0, 0, 0, 1, 2, 0, 3, 3, 1, 0, 0}, at::kLong).reshape({4, 3})));
  EXPECT_EQ(a.num_points(), 5);
  EXPECT_EQ(a.num_pillars(), 4);
}

TEST(AssignPillars, HandlesAnEmptyScanAndRejectsBadShapes) {
  const PillarAssignment a = assign_pillars(at::zeros({0, 5}), kRange, kPillar, kGrid);
  EXPECT_EQ(a.num_points(), 0);
  EXPECT_EQ(a.num_pillars(), 0);
  EXPECT_THROW(assign_pillars(at::zeros({3, 4}), kRange, kPillar, kGrid), std::invalid_argument);
  EXPECT_THROW(assign_pillars(at::zeros({5}), kRange, kPillar, kGrid), std::invalid_argument);
  EXPECT_THROW(assign_pillars(at::zeros({3, 5}, at::kLong), kRange, kPillar, kGrid), std::invalid_argument);
}

TEST(PillarPointFeatures, AreXyziThenOffsetsFromThePillarMeanAndCentre) {
  const at::Tensor points = hand_points();
  const PillarAssignment a = assign_pillars(points, kRange, kPillar, kGrid);
  const at::Tensor f = pillar_point_features(points, a, kRange, kPillar, /*use_absolute_xyz=*/true);
  ASSERT_EQ(f.sizes(), (at::IntArrayRef{5, 10}));
  // Pillar 0 holds points 0 and 1: mean (0.4, 0.6, 0.5), centre (0.5, 0.5, 1.0)
  // (z of the range centre). Point 7's cell (3, 3) has centre (3.5, 3.5).
  const at::Tensor expected = rows({0.2f, 0.3f, 0.0f, 0.5f, -0.2f, -0.3f, -0.5f, -0.3f, -0.2f, -1.0f,  //
                                    0.6f, 0.9f, 1.0f, 0.1f, 0.2f, 0.3f, 0.5f, 0.1f, 0.4f, 0.0f,      //
                                    2.5f, 1.5f, 2.0f, 0.9f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 1.0f,      //
                                    0.5f, 0.5f, 0.0f, 0.2f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, -1.0f,     //
                                    3.9f, 3.9f, -1.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.4f, 0.4f, -2.0f},
                                   10);
  EXPECT_TRUE(at::allclose(f, expected, 1e-6, 1e-6)) << f;
  const at::Tensor no_xyz = pillar_point_features(points, a, kRange, kPillar, /*use_absolute_xyz=*/false);
  ASSERT_EQ(no_xyz.sizes(), (at::IntArrayRef{5, 7}));
  EXPECT_TRUE(at::allclose(no_xyz, expected.slice(1, 3, 10)));
}

// A PFN layer with identity weights and a BN that passes values through.
PfnLayer pass_through_layer(bool last) {
  PfnLayer layer(2, last ? 2 : 4, last, /*bn_eps=*/1e-12, /*bn_momentum=*/0.01);
  const c10::NoGradGuard no_grad;
  layer->named_parameters()["linear.weight"].copy_(at::eye(2));
  layer->eval();
  return layer;
}

TEST(PfnLayer, TakesThePerPillarMaxAndConcatenatesItBeforeTheLastLayer) {
  const at::Tensor x = rows({1, -2, 3, 0.5f, -1, 4}, 2);
  const at::Tensor inverse = at::tensor({0, 0, 1}, at::kLong);
  // After ReLU: [1, 0], [3, 0.5], [0, 4]; maxima [3, 0.5] and [0, 4].
  const at::Tensor concatenated = pass_through_layer(false)->forward(x, inverse, 2);
  EXPECT_TRUE(at::allclose(concatenated, rows({1, 0, 3, 0.5f, 3, 0.5f, 3, 0.5f, 0, 4, 0, 4}, 4))) << concatenated;
  const at::Tensor pooled = pass_through_layer(true)->forward(x, inverse, 2);
  EXPECT_TRUE(at::allclose(pooled, rows({3, 0.5f, 0, 4}, 2))) << pooled;
}

TEST(PillarEncoder, NamesItsLayersAsOpenPcdetAndHasTheConfiguredWidths) {
  PillarEncoderConfig config;
  config.pillar_size = {1.f, 1.f};
  config.filters = {64, 64};
  PillarEncoder encoder(config, kRange);
  std::set<std::string> names;
  for (const auto& item : encoder->named_parameters()) names.insert(item.key());
  EXPECT_EQ(names, (std::set<std::string>{"pfn_layers.0.linear.weight", "pfn_layers.0.norm.weight",
                                          "pfn_layers.0.norm.bias", "pfn_layers.1.linear.weight",
                                          "pfn_layers.1.norm.weight", "pfn_layers.1.norm.bias"}));
  const auto params = encoder->named_parameters();
  EXPECT_EQ(params["pfn_layers.0.linear.weight"].sizes(), (at::IntArrayRef{32, 10}));
  EXPECT_EQ(params["pfn_layers.1.linear.weight"].sizes(), (at::IntArrayRef{64, 64}));
  EXPECT_TRUE(encoder->named_buffers().contains("pfn_layers.0.norm.running_mean"));
  EXPECT_EQ(encoder->grid_size(), kGrid);

  const PillarFeatures out = encoder->forward(hand_points());
  EXPECT_EQ(out.features.sizes(), (at::IntArrayRef{4, 64}));
  EXPECT_TRUE(out.pillars.coords.equal(assign_pillars(hand_points(), kRange, kPillar, kGrid).coords));
  // A layer before the last must have an even width.
  config.filters = {63, 64};
  EXPECT_THROW(PillarEncoder(config, kRange), std::invalid_argument);
}

TEST(PillarEncoder, GradientReachesEveryKeptPointAndNoDroppedOne) {
  PillarEncoderConfig config;
  config.pillar_size = {1.f, 1.f};
  config.filters = {8, 8};
  at::manual_seed(7);
  PillarEncoder encoder(config, kRange);  // train mode: BN statistics couple the points of a batch
  at::Tensor points = hand_points();
  points.index_put_({4, 1}, 1.f);  // no NaN in the leaf: NaN * 0 would poison the check
  points.index_put_({8, 4}, 0.f);
  points.requires_grad_(true);
  const PillarFeatures out = encoder->forward(points);
  out.features.mul(at::randn(out.features.sizes())).sum().backward();
  const at::Tensor g = points.grad().slice(1, 1, 4).abs().sum(1);
  // Points 4 and 8 are now finite and in range: kept. 3 and 5 are out of range.
  for (int64_t i : {0, 1, 2, 4, 6, 7, 8}) EXPECT_GT(g[i].item<float>(), 0) << "point " << i;
  for (int64_t i : {3, 5}) EXPECT_EQ(g[i].item<float>(), 0) << "point " << i;
  EXPECT_EQ(points.grad().select(1, 0).abs().sum().item<float>(), 0);  // the frame column is not a feature input
}

TEST(PillarEncoder, ScanWithNoPointInRangeGivesNoPillars) {
  PillarEncoderConfig config;
  config.pillar_size = {1.f, 1.f};
  config.filters = {8};
  PillarEncoder encoder(config, kRange);
  const PillarFeatures out = encoder->forward(rows({0, 10, 10, 0, 0}, 5));
  EXPECT_EQ(out.features.sizes(), (at::IntArrayRef{0, 8}));
}

TEST(BevScatter, PutsEachPillarAtItsFrameRowAndColumn) {
  const at::Tensor features = rows({1, 2, 3, 4}, 2).requires_grad_(true);
  const at::Tensor coords = at::tensor({0, 1, 2, 1, 0, 0}, at::kLong).reshape({2, 3});
  const at::Tensor bev = scatter_to_bev(features, coords, 2, {3, 2});  // nx 3, ny 2
  ASSERT_EQ(bev.sizes(), (at::IntArrayRef{2, 2, 2, 3}));
  at::Tensor expected = at::zeros({2, 2, 2, 3});
  expected.index_put_({0, 0, 1, 2}, 1.f);
  expected.index_put_({0, 1, 1, 2}, 2.f);
  expected.index_put_({1, 0, 0, 0}, 3.f);
  expected.index_put_({1, 1, 0, 0}, 4.f);
  EXPECT_TRUE(bev.equal(expected)) << bev;
  // The gradient of each pillar is the upstream gradient at its cell.
  const at::Tensor w = at::arange(24, at::kFloat).reshape({2, 2, 2, 3});
  bev.mul(w).sum().backward();
  EXPECT_TRUE(features.grad().equal(rows({5, 11, 12, 18}, 2))) << features.grad();
}

TEST(BevScatter, RejectsFramesOutsideTheBatchAndBadShapes) {
  const at::Tensor features = rows({1, 2}, 2);
  EXPECT_THROW(scatter_to_bev(features, at::tensor({2, 0, 0}, at::kLong).reshape({1, 3}), 2, {3, 2}),
               std::invalid_argument);
  EXPECT_THROW(scatter_to_bev(features, at::tensor({-1, 0, 0}, at::kLong).reshape({1, 3}), 2, {3, 2}),
               std::invalid_argument);
  EXPECT_THROW(scatter_to_bev(features, at::tensor({0, 2, 0}, at::kLong).reshape({1, 3}), 2, {3, 2}),
               std::invalid_argument);
  EXPECT_THROW(scatter_to_bev(features, at::tensor({0, 0}, at::kLong).reshape({1, 2}), 2, {3, 2}),
               std::invalid_argument);
  EXPECT_THROW(scatter_to_bev(features, at::tensor({0, 0, 0}, at::kLong).reshape({1, 3}), 0, {3, 2}),
               std::invalid_argument);
  EXPECT_EQ(scatter_to_bev(at::zeros({0, 2}), at::zeros({0, 3}, at::kLong), 1, {3, 2}).sizes(),
            (at::IntArrayRef{1, 2, 2, 3}));
}

}  // namespace
}  // namespace toda::model
