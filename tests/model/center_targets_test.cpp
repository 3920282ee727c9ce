#include "model/center_targets.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/tensor.h>
#include <ATen/ops/zeros.h>
#include <gtest/gtest.h>
#include <torch/cuda.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace toda::model {
namespace {

// A 20 x 20 grid of 1 m cells over [-10, 10) in x and y.
HeadGrid unit_grid() { return make_head_grid({-10.f, -10.f, -3.f, 10.f, 10.f, 3.f}, {0.5f, 0.5f}, 2); }

TargetConfig target_config(int max_objects = 500) {
  TargetConfig c;
  c.out_size_factor = 2;
  c.gaussian_overlap = 0.1;
  c.min_radius = 2;
  c.max_objects = max_objects;
  return c;
}

// gt_boxes [1, M, 8] from rows of 8 values.
at::Tensor boxes_of(const std::vector<std::vector<float>>& rows) {
  std::vector<float> flat;
  for (const auto& r : rows) flat.insert(flat.end(), r.begin(), r.end());
  return at::tensor(flat).reshape({1, std::int64_t(rows.size()), std::int64_t(rows.empty() ? 8 : rows[0].size())});
}

TEST(HeadGrid, DividesThePillarGridByTheOutSizeFactor) {
  const HeadGrid g = make_head_grid({-51.2f, -51.2f, -5.f, 51.2f, 51.2f, 3.f}, {0.2f, 0.2f}, 4);
  EXPECT_EQ(g.width, 128);
  EXPECT_EQ(g.height, 128);
  EXPECT_NEAR(g.cell_x, 0.8, 1e-6);
  EXPECT_DOUBLE_EQ(g.x_min, -51.2f);
  // 1440 pillars of 0.075 m over 108 m, stride 8: 180 cells (OpenPCDet's nuScenes voxel grid).
  EXPECT_EQ(make_head_grid({-54.f, -54.f, -5.f, 54.f, 54.f, 4.8f}, {0.075f, 0.075f}, 8).width, 180);
  EXPECT_THROW(make_head_grid({-1.f, -1.f, -1.f, 1.f, 1.f, 1.f}, {0.f, 0.2f}, 4), std::invalid_argument);
  EXPECT_THROW(make_head_grid({-1.f, -1.f, -1.f, 1.f, 1.f, 1.f}, {0.2f, 0.2f}, 0), std::invalid_argument);
  EXPECT_THROW(make_head_grid({1.f, -1.f, -1.f, -1.f, 1.f, 1.f}, {0.2f, 0.2f}, 1), std::invalid_argument);
}

TEST(GaussianRadius, MatchesTheCornerNetFormulaByHand) {
  // 10 x 20 cells at overlap 0.1:
  //   case 1: b = 30, c = 200 * 0.9 / 1.1, (30 + sqrt(900 - 4c)) / 2 = 22.83
  //   case 2: b = 60, c = 180, (60 + sqrt(3600 - 2880)) / 2 = 43.42
  //   case 3: a = 0.4, b = -6, c = -180, (-6 + sqrt(36 + 288)) / 2 = (-6 + 18) / 2 = 6
  EXPECT_NEAR(gaussian_radius(10.f, 20.f, 0.1f), 6.0f, 1e-5f);
  EXPECT_NEAR(gaussian_radius(20.f, 10.f, 0.1f), 6.0f, 1e-5f);
  // 2 x 2 cells: case 3 (a = 0.4, b = -0.8, c = -3.6) gives (-0.8 + sqrt(0.64 + 5.76)) / 2 = 0.8649.
  EXPECT_NEAR(gaussian_radius(2.f, 2.f, 0.1f), (-0.8 + std::sqrt(6.4)) / 2, 1e-6);
  // 30 x 30 cells: (-12 + sqrt(144 + 1296)) / 2 = 12.9737.
  EXPECT_NEAR(gaussian_radius(30.f, 30.f, 0.1f), (-12 + std::sqrt(1440.0)) / 2, 1e-5);
  // At overlap 0.7 (CenterNet's default), 10 x 10 cells:
  //   case 1: (20 + sqrt(400 - 4 * 100 * 0.3 / 1.7)) / 2 = 19.07; case 2: (40 + sqrt(1600 - 480)) / 2 = 36.73;
  //   case 3: a = 2.8, b = -28, c = -30: (-28 + sqrt(784 + 336)) / 2 = 2.7332.
  EXPECT_NEAR(gaussian_radius(10.f, 10.f, 0.7f), (-28 + std::sqrt(1120.0)) / 2, 1e-5);
}

TEST(DrawGaussian, PeaksAtOneAndFollowsSigmaOfDiameterOverSix) {
  at::Tensor map = at::zeros({11, 11});
  draw_gaussian(map, 5, 5, 2);
  auto m = map.accessor<float, 2>();
  const double two_sigma_sq = 2 * (5.0 / 6) * (5.0 / 6);
  EXPECT_FLOAT_EQ(m[5][5], 1.f);
  EXPECT_FLOAT_EQ(m[5][6], float(std::exp(-1 / two_sigma_sq)));
  EXPECT_FLOAT_EQ(m[4][5], float(std::exp(-1 / two_sigma_sq)));
  EXPECT_FLOAT_EQ(m[7][7], float(std::exp(-8 / two_sigma_sq)));
  EXPECT_FLOAT_EQ(m[3][5], float(std::exp(-4 / two_sigma_sq)));
  EXPECT_EQ(m[5][8], 0.f);  // outside the radius
  EXPECT_EQ(m[2][5], 0.f);
  EXPECT_EQ(map.gt(0).sum().item<int64_t>(), 25);
}

TEST(DrawGaussian, CropsAtTheBorderAndMergesByMax) {
  at::Tensor map = at::zeros({6, 6});
  draw_gaussian(map, 0, 0, 2);
  EXPECT_FLOAT_EQ(map[0][0].item<float>(), 1.f);
  EXPECT_EQ(map.gt(0).sum().item<int64_t>(), 9);  // 3 x 3 of the 5 x 5 patch fit
  const float before = map[0][1].item<float>();
  draw_gaussian(map, 1, 0, 2);  // a second peak next to the first: max, not sum
  EXPECT_FLOAT_EQ(map[0][0].item<float>(), 1.f);
  EXPECT_FLOAT_EQ(map[0][1].item<float>(), 1.f);
  EXPECT_GT(map[0][1].item<float>(), before);
  EXPECT_LE(map.max().item<float>(), 1.f);
  draw_gaussian(map, 5, 5, 0);  // radius 0: a single cell
  EXPECT_FLOAT_EQ(map[5][5].item<float>(), 1.f);
  EXPECT_EQ(map[4][5].item<float>(), 0.f);

  EXPECT_THROW(draw_gaussian(map, 6, 0, 2), std::invalid_argument);
  EXPECT_THROW(draw_gaussian(map, 0, 0, -1), std::invalid_argument);
  at::Tensor wrong = at::zeros({2, 6, 6});
  EXPECT_THROW(draw_gaussian(wrong, 0, 0, 1), std::invalid_argument);
}

TEST(CenterTargets, OneCarGivesItsCellOffsetsAndLogSizes) {
  const at::Tensor gt = boxes_of({{2.3f, -4.6f, 0.5f, 4.2f, 1.8f, 1.5f, 0.3f, 1.f}, {0, 0, 0, 0, 0, 0, 0, 0}});
  const auto targets = build_center_targets(gt, {1}, unit_grid(), target_config(), false);
  ASSERT_EQ(targets.size(), 1u);
  const TaskTargets& t = targets[0];
  EXPECT_EQ(t.heatmap.sizes(), (at::IntArrayRef{1, 1, 20, 20}));
  EXPECT_EQ(t.indices.sizes(), (at::IntArrayRef{1, 500}));
  EXPECT_EQ(t.box_targets.sizes(), (at::IntArrayRef{1, 500, 8}));
  // Centre (2.3, -4.6) is cell x 12.3, y 5.4 of the grid from -10.
  EXPECT_EQ(t.indices[0][0].item<int64_t>(), 5 * 20 + 12);
  EXPECT_TRUE(t.mask[0][0].item<bool>());
  EXPECT_EQ(t.mask.sum().item<int64_t>(), 1);
  EXPECT_FLOAT_EQ(t.heatmap[0][0][5][12].item<float>(), 1.f);
  EXPECT_EQ(t.heatmap.eq(1).sum().item<int64_t>(), 1);
  const auto r = t.box_targets[0][0];
  EXPECT_NEAR(r[0].item<float>(), 0.3f, 1e-5);
  EXPECT_NEAR(r[1].item<float>(), 0.4f, 1e-5);
  EXPECT_FLOAT_EQ(r[2].item<float>(), 0.5f);
  EXPECT_FLOAT_EQ(r[3].item<float>(), std::log(4.2f));
  EXPECT_FLOAT_EQ(r[4].item<float>(), std::log(1.8f));
  EXPECT_FLOAT_EQ(r[5].item<float>(), std::log(1.5f));
  EXPECT_FLOAT_EQ(r[6].item<float>(), std::cos(0.3f));
  EXPECT_FLOAT_EQ(r[7].item<float>(), std::sin(0.3f));
  EXPECT_EQ(t.box_targets[0].slice(0, 1).abs().sum().item<float>(), 0.f);
  // 4.2 x 1.8 cells: radius 0.8 -> the minimum 2; the Gaussian spans 5 x 5 cells.
  EXPECT_EQ(t.heatmap.gt(0).sum().item<int64_t>(), 25);
}

TEST(CenterTargets, LargeBoxesGetTheCornerNetRadius) {
  // 30 x 30 cells: radius 12.97 -> 12. The heatmap reaches 12 cells out, not 13.
  const HeadGrid grid = make_head_grid({-40.f, -40.f, -3.f, 40.f, 40.f, 3.f}, {0.5f, 0.5f}, 2);
  const at::Tensor gt = boxes_of({{0.5f, 0.5f, 0.f, 30.f, 30.f, 2.f, 0.f, 1.f}});
  const at::Tensor hm = build_center_targets(gt, {1}, grid, target_config(), false)[0].heatmap[0][0];
  EXPECT_FLOAT_EQ(hm[40][40].item<float>(), 1.f);
  const double sigma = 25.0 / 6;
  EXPECT_FLOAT_EQ(hm[40][52].item<float>(), float(std::exp(-144 / (2 * sigma * sigma))));
  EXPECT_EQ(hm[40][53].item<float>(), 0.f);
  EXPECT_EQ(hm[27][40].item<float>(), 0.f);
}

TEST(CenterTargets, SplitsClassesIntoTasksAndSkipsWhatCannotBeATarget) {
  const at::Tensor gt = boxes_of({
      {0.5f, 0.5f, 0.f, 2.f, 2.f, 1.f, 0.f, 2.f},    // task 1, its class 0
      {-5.5f, 3.5f, 0.f, 2.f, 2.f, 1.f, 0.f, 3.f},   // task 1, its class 1
      {5.5f, 5.5f, 0.f, 2.f, 2.f, 1.f, 0.f, 1.f},    // task 0
      {10.5f, 0.5f, 0.f, 2.f, 2.f, 1.f, 0.f, 1.f},   // centre outside the grid: skipped
      {0.5f, 8.5f, 0.f, 0.f, 2.f, 1.f, 0.f, 1.f},    // zero length: skipped
      {0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f},      // padding
      {-8.5f, -8.5f, 0.f, 2.f, 2.f, 1.f, 0.f, 1.f},  // task 0, after the skipped ones
  });
  const auto targets = build_center_targets(gt, {1, 2}, unit_grid(), target_config(), false);
  ASSERT_EQ(targets.size(), 2u);
  EXPECT_EQ(targets[0].heatmap.size(1), 1);
  EXPECT_EQ(targets[1].heatmap.size(1), 2);
  EXPECT_EQ(targets[0].mask.sum().item<int64_t>(), 2);
  EXPECT_EQ(targets[1].mask.sum().item<int64_t>(), 2);
  EXPECT_EQ(targets[0].indices[0][0].item<int64_t>(), 15 * 20 + 15);
  EXPECT_EQ(targets[0].indices[0][1].item<int64_t>(), 1 * 20 + 1);
  EXPECT_EQ(targets[1].indices[0][0].item<int64_t>(), 10 * 20 + 10);
  EXPECT_EQ(targets[1].indices[0][1].item<int64_t>(), 13 * 20 + 4);
  EXPECT_FLOAT_EQ(targets[1].heatmap[0][0][10][10].item<float>(), 1.f);
  EXPECT_EQ(targets[1].heatmap[0][1][10][10].item<float>(), 0.f);
  EXPECT_FLOAT_EQ(targets[1].heatmap[0][1][13][4].item<float>(), 1.f);
  EXPECT_EQ(targets[0].heatmap.eq(1).sum().item<int64_t>(), 2);
}

TEST(CenterTargets, KeepsAtMostMaxObjectsPerFrameAndTask) {
  std::vector<std::vector<float>> rows;
  for (int i = 0; i < 5; ++i) rows.push_back({-9.5f + 4 * i, 0.5f, 0.f, 2.f, 2.f, 1.f, 0.f, 1.f});
  const auto t = build_center_targets(boxes_of(rows), {1}, unit_grid(), target_config(3), false)[0];
  EXPECT_EQ(t.mask.sizes(), (at::IntArrayRef{1, 3}));
  EXPECT_EQ(t.mask.sum().item<int64_t>(), 3);
  EXPECT_EQ(t.heatmap.eq(1).sum().item<int64_t>(), 3);
  EXPECT_EQ(t.indices[0][2].item<int64_t>(), 10 * 20 + 8);
}

TEST(CenterTargets, BatchesFramesIndependentlyAndCarriesVelocity) {
  at::Tensor gt = at::zeros({2, 2, 10});
  gt[0][0] = at::tensor({1.5f, 1.5f, 0.f, 2.f, 2.f, 1.f, 0.f, 3.f, -1.f, 1.f});
  gt[1][1] = at::tensor({-2.5f, 1.5f, 0.f, 2.f, 2.f, 1.f, 0.f, 0.5f, 0.25f, 1.f});
  const auto t = build_center_targets(gt, {1}, unit_grid(), target_config(), true)[0];
  EXPECT_EQ(t.box_targets.size(2), 10);
  EXPECT_EQ(t.mask[0].sum().item<int64_t>(), 1);
  EXPECT_EQ(t.mask[1].sum().item<int64_t>(), 1);
  EXPECT_FLOAT_EQ(t.box_targets[0][0][8].item<float>(), 3.f);
  EXPECT_FLOAT_EQ(t.box_targets[0][0][9].item<float>(), -1.f);
  EXPECT_FLOAT_EQ(t.box_targets[1][0][8].item<float>(), 0.5f);
  EXPECT_FLOAT_EQ(t.heatmap[0][0][11][11].item<float>(), 1.f);
  EXPECT_EQ(t.heatmap[1][0][11][11].item<float>(), 0.f);
  EXPECT_FLOAT_EQ(t.heatmap[1][0][11][7].item<float>(), 1.f);
  // Without velocity the same boxes give 8 channels.
  EXPECT_EQ(build_center_targets(gt, {1}, unit_grid(), target_config(), false)[0].box_targets.size(2), 8);
}

TEST(CenterTargets, RejectsBadInputWithClearErrors) {
  const HeadGrid grid = unit_grid();
  const TargetConfig config = target_config();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  auto message = [&](const at::Tensor& gt, std::vector<int> tasks, bool velocity) -> std::string {
    try {
      build_center_targets(gt, tasks, grid, config, velocity);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message(boxes_of({{nan, 0, 0, 1, 1, 1, 0, 1}}), {1}, false).find("frame 0, box 0"), std::string::npos);
  EXPECT_NE(message(boxes_of({{0, 0, 0, 1, 1, 1, 0, 2}}), {1}, false).find("class"), std::string::npos);
  EXPECT_NE(message(boxes_of({{0, 0, 0, 1, 1, 1, 0, 1.5f}}), {1}, false).find("class"), std::string::npos);
  EXPECT_NE(message(boxes_of({{0, 0, 0, 1, 1, 1, 0, -1}}), {1}, false).find("class"), std::string::npos);
  EXPECT_NE(message(at::zeros({1, 2, 7}), {1}, false).find("[B, M, 8]"), std::string::npos);
  EXPECT_NE(message(at::zeros({2, 8}), {1}, false).find("[B, M, 8]"), std::string::npos);
  EXPECT_NE(message(at::zeros({1, 2, 8}), {1}, true).find("velocity"), std::string::npos);
  EXPECT_NE(message(at::zeros({1, 2, 8}, at::kLong), {1}, false).find("floating"), std::string::npos);
  EXPECT_NE(message(at::zeros({1, 2, 8}), {}, false).find("task"), std::string::npos);
  EXPECT_NE(message(at::zeros({1, 2, 8}), {1, 0}, false).find("task 1"), std::string::npos);
  // NaN in padding rows is ignored: they are not boxes.
  EXPECT_EQ(message(boxes_of({{nan, nan, nan, nan, nan, nan, nan, 0}}), {1}, false), "");
  TargetConfig bad = config;
  bad.gaussian_overlap = 1.5;
  EXPECT_THROW(build_center_targets(at::zeros({1, 1, 8}), {1}, grid, bad, false), std::invalid_argument);
  bad = config;
  bad.max_objects = 0;
  EXPECT_THROW(build_center_targets(at::zeros({1, 1, 8}), {1}, grid, bad, false), std::invalid_argument);
  HeadGrid bad_grid = grid;
  bad_grid.cell_x = 0;
  EXPECT_THROW(build_center_targets(at::zeros({1, 1, 8}), {1}, bad_grid, config, false), std::invalid_argument);
}

TEST(CenterTargetsCuda, ComeBackOnTheBoxesDevice) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  const at::Tensor gt = boxes_of({{2.3f, -4.6f, 0.5f, 4.2f, 1.8f, 1.5f, 0.3f, 1.f}});
  const TaskTargets cpu = build_center_targets(gt, {1}, unit_grid(), target_config(), false)[0];
  const TaskTargets gpu = build_center_targets(gt.cuda(), {1}, unit_grid(), target_config(), false)[0];
  EXPECT_TRUE(gpu.heatmap.is_cuda());
  EXPECT_TRUE(gpu.heatmap.cpu().equal(cpu.heatmap));
  EXPECT_TRUE(gpu.indices.cpu().equal(cpu.indices));
  EXPECT_TRUE(gpu.mask.cpu().equal(cpu.mask));
  EXPECT_TRUE(gpu.box_targets.cpu().equal(cpu.box_targets));
}

}  // namespace
}  // namespace toda::model
