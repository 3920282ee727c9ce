#include "model/rotated_nms.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randint.h>
#include <ATen/ops/tensor.h>
#include <ATen/ops/zeros.h>
#include <gtest/gtest.h>
#include <torch/cuda.h>
#include <ATen/Context.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace toda::model {
namespace {

constexpr double kPi = 3.14159265358979323846;

at::Tensor boxes_of(const std::vector<std::vector<float>>& rows) {
  std::vector<float> flat;
  for (const auto& r : rows) flat.insert(flat.end(), r.begin(), r.end());
  return at::tensor(flat).reshape({std::int64_t(rows.size()), 7});
}

std::vector<int64_t> as_vector(const at::Tensor& t) {
  const at::Tensor c = t.cpu().contiguous();
  return std::vector<int64_t>(c.data_ptr<int64_t>(), c.data_ptr<int64_t>() + c.numel());
}

// Greedy NMS written out over a precomputed IoU matrix: the reference.
std::vector<int64_t> reference_nms(const at::Tensor& boxes, const at::Tensor& scores, double threshold) {
  const at::Tensor iou_matrix = rotated_bev_iou(boxes, boxes);
  const auto iou = iou_matrix.accessor<double, 2>();
  const auto n = boxes.size(0);
  std::vector<int64_t> order(static_cast<std::size_t>(n));
  for (int64_t i = 0; i < n; ++i) order[std::size_t(i)] = i;
  const at::Tensor score_values = scores.to(at::kDouble).contiguous();
  const double* s = score_values.data_ptr<double>();
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return s[a] > s[b]; });
  std::vector<int64_t> keep;
  for (int64_t i : order) {
    bool ok = true;
    for (int64_t k : keep) ok = ok && iou[k][i] <= threshold;
    if (ok) keep.push_back(i);
  }
  return keep;
}

TEST(RotatedBevIou, MatchesHandComputedOverlaps) {
  const at::Tensor a = boxes_of({{0, 0, 0, 2, 2, 1, 0}});
  // Shifted by 1 m in x: intersection 2, union 6.
  EXPECT_NEAR(rotated_bev_iou(a, boxes_of({{1, 0, 0, 2, 2, 1, 0}}))[0][0].item<double>(), 1.0 / 3, 1e-9);
  // The same square turned by 45 degrees: a regular octagon of area 8 (sqrt 2 - 1).
  const double octagon = 8 * (std::sqrt(2.0) - 1);
  EXPECT_NEAR(rotated_bev_iou(a, boxes_of({{0, 0, 0, 2, 2, 1, float(kPi / 4)}}))[0][0].item<double>(),
              octagon / (8 - octagon), 1e-6);
  // A 4 x 1 bar and its copy turned by 90 degrees: a 1 x 1 cross centre.
  EXPECT_NEAR(rotated_bev_iou(boxes_of({{0, 0, 0, 4, 1, 1, 0}}), boxes_of({{0, 0, 0, 4, 1, 1, float(kPi / 2)}}))[0][0]
                  .item<double>(),
              1.0 / 7, 1e-6);
  // z plays no part in the BEV IoU.
  EXPECT_NEAR(rotated_bev_iou(a, boxes_of({{0, 0, 9, 2, 2, 1, 0}}))[0][0].item<double>(), 1.0, 1e-12);
}

TEST(RotatedNms, KeepsTheBestOfEachOverlappingGroup) {
  const at::Tensor boxes = boxes_of({{0, 0, 0, 2, 2, 1, 0},
                                     {1, 0, 0, 2, 2, 1, 0},  // IoU 1/3 with box 0
                                     {10, 10, 0, 4, 1, 1, 0},
                                     {10, 10, 0, 4, 1, 1, float(kPi / 2)}});  // IoU 1/7 with box 2
  const at::Tensor scores = at::tensor({0.5f, 0.9f, 0.3f, 0.8f});
  // Visiting order 1, 3, 0, 2.
  EXPECT_EQ(as_vector(rotated_nms(boxes, scores, 0.3)), (std::vector<int64_t>{1, 3, 2}));
  EXPECT_EQ(as_vector(rotated_nms(boxes, scores, 0.34)), (std::vector<int64_t>{1, 3, 0, 2}));
  EXPECT_EQ(as_vector(rotated_nms(boxes, scores, 0.1)), (std::vector<int64_t>{1, 3}));
  EXPECT_EQ(as_vector(rotated_nms(boxes, scores, 0.15)), (std::vector<int64_t>{1, 3, 2}));
  EXPECT_EQ(as_vector(rotated_nms(boxes, scores, 0.15, 2)), (std::vector<int64_t>{1, 3}));
  EXPECT_EQ(rotated_nms(boxes, scores, 0.15, 0).size(0), 0);
}

TEST(RotatedNms, SuppressesTurnedCopiesByTheirExactOverlap) {
  // IoU of a square with its 45-degree copy is 0.7071.
  const at::Tensor boxes = boxes_of({{0, 0, 0, 2, 2, 1, 0}, {0, 0, 0, 2, 2, 1, float(kPi / 4)}});
  const at::Tensor scores = at::tensor({0.4f, 0.6f});
  EXPECT_EQ(as_vector(rotated_nms(boxes, scores, 0.70)), (std::vector<int64_t>{1}));
  EXPECT_EQ(as_vector(rotated_nms(boxes, scores, 0.71)), (std::vector<int64_t>{1, 0}));
}

TEST(RotatedNms, IsGreedyAlongAChain) {
  // 0 overlaps 1 and 1 overlaps 2, 0 and 2 are apart: 1 goes, so 2 stays.
  const at::Tensor boxes = boxes_of({{0, 0, 0, 2, 2, 1, 0}, {1.2f, 0, 0, 2, 2, 1, 0}, {2.4f, 0, 0, 2, 2, 1, 0}});
  EXPECT_EQ(as_vector(rotated_nms(boxes, at::tensor({0.9f, 0.8f, 0.7f}), 0.1)), (std::vector<int64_t>{0, 2}));
}

TEST(RotatedNms, BreaksScoreTiesByIndexAndIgnoresZeroArea) {
  const at::Tensor boxes = boxes_of({{0, 0, 0, 2, 2, 1, 0}, {0, 0, 0, 2, 2, 1, 0}, {0, 0, 0, 0, 2, 1, 0}});
  EXPECT_EQ(as_vector(rotated_nms(boxes, at::tensor({0.5f, 0.5f, 0.5f}), 0.5)), (std::vector<int64_t>{0, 2}));
}

TEST(RotatedNms, MatchesTheWrittenOutGreedyOnRandomScenes) {
  at::manual_seed(7);
  for (int trial = 0; trial < 5; ++trial) {
    const int64_t n = 150;
    at::Tensor boxes = at::zeros({n, 7});
    boxes.slice(1, 0, 2).copy_(at::rand({n, 2}) * 20 - 10);
    boxes.slice(1, 3, 5).copy_(at::rand({n, 2}) * 4 + 0.5);
    boxes.select(1, 5).fill_(1.5);
    boxes.select(1, 6).copy_(at::rand({n}) * 2 * kPi - kPi);
    const at::Tensor scores = at::rand({n});
    for (double threshold : {0.0, 0.2, 0.5}) {
      EXPECT_EQ(as_vector(rotated_nms(boxes, scores, threshold)), reference_nms(boxes, scores, threshold))
          << "trial " << trial << ", threshold " << threshold;
    }
  }
}

TEST(RotatedNms, HandlesEmptyInputAndRejectsBadInput) {
  EXPECT_EQ(rotated_nms(at::zeros({0, 7}), at::zeros({0}), 0.2).size(0), 0);
  EXPECT_EQ(rotated_nms(at::zeros({0, 7}), at::zeros({0}), 0.2).scalar_type(), at::kLong);
  const at::Tensor boxes = boxes_of({{0, 0, 0, 2, 2, 1, 0}, {1, 0, 0, 2, 2, 1, 0}});
  const at::Tensor scores = at::tensor({0.5f, 0.9f});
  EXPECT_THROW(rotated_nms(boxes.slice(1, 0, 6), scores, 0.2), std::invalid_argument);
  EXPECT_THROW(rotated_nms(boxes, at::tensor({0.5f}), 0.2), std::invalid_argument);
  EXPECT_THROW(rotated_nms(boxes, scores, 1.5), std::invalid_argument);
  EXPECT_THROW(rotated_nms(boxes, scores, std::nan("")), std::invalid_argument);
  at::Tensor nan_box = boxes.clone();
  nan_box[1][6] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(rotated_nms(nan_box, scores, 0.2), std::invalid_argument);
  EXPECT_THROW(rotated_nms(boxes, at::tensor({0.5f, std::numeric_limits<float>::infinity()}), 0.2),
               std::invalid_argument);
  EXPECT_THROW(rotated_nms(boxes.to(at::kLong), scores, 0.2), std::invalid_argument);
}

// Dense clusters of boxes, as a detector's raw candidates look.
std::pair<at::Tensor, at::Tensor> cluttered_scene(int64_t n) {
  at::Tensor boxes = at::zeros({n, 9});
  const at::Tensor centre = at::randint(0, 40, {n, 2}).to(at::kFloat) * 2.5 - 50;
  boxes.slice(1, 0, 2).copy_(centre + at::rand({n, 2}) * 2 - 1);
  boxes.select(1, 2).copy_(at::rand({n}));
  boxes.slice(1, 3, 5).copy_(at::rand({n, 2}) * 3 + 1);
  boxes.select(1, 5).fill_(1.6);
  boxes.select(1, 6).copy_(at::rand({n}) * 2 * kPi - kPi);
  return {boxes, at::rand({n})};
}

TEST(RotatedNmsCuda, KeepsTheSameBoxesAsTheCpu) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  at::manual_seed(11);
  for (int64_t n : {1, 5, 63, 64, 65, 500, 4000}) {
    const auto [boxes, scores] = cluttered_scene(n);
    for (double threshold : {0.0, 0.2, 0.7}) {
      const at::Tensor cpu = rotated_nms(boxes, scores, threshold);
      const at::Tensor gpu = rotated_nms(boxes.cuda(), scores.cuda(), threshold);
      EXPECT_TRUE(gpu.is_cuda());
      EXPECT_EQ(as_vector(gpu), as_vector(cpu)) << n << " boxes, threshold " << threshold;
      EXPECT_EQ(as_vector(rotated_nms(boxes.cuda(), scores.cuda(), threshold, 83)),
                as_vector(rotated_nms(boxes, scores, threshold, 83)));
    }
  }
  // Timing, for the record (not asserted).
  const auto [boxes, scores] = cluttered_scene(4000);
  const at::Tensor b = boxes.cuda(), s = scores.cuda();
  rotated_nms(b, s, 0.2);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 10; ++i) rotated_nms(b, s, 0.2);
  const auto t1 = std::chrono::steady_clock::now();
  rotated_nms(boxes, scores, 0.2);
  const auto t2 = std::chrono::steady_clock::now();
  std::printf("rotated_nms, 4000 boxes: GPU %.2f ms, CPU %.2f ms\n",
              std::chrono::duration<double, std::milli>(t1 - t0).count() / 10,
              std::chrono::duration<double, std::milli>(t2 - t1).count());
}

}  // namespace
}  // namespace toda::model
