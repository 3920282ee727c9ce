#include "model/box_decoding.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/full.h>
#include <ATen/ops/tensor.h>
#include <ATen/ops/zeros.h>
#include <ATen/ops/randn.h>
#include <gtest/gtest.h>
#include <torch/cuda.h>

#include <cmath>
#include <stdexcept>

namespace toda::model {
namespace {

// 20 x 20 cells of 1 m from (-10, -10).
HeadGrid unit_grid() { return make_head_grid({-10.f, -10.f, -3.f, 10.f, 10.f, 3.f}, {0.5f, 0.5f}, 2); }

PostProcessConfig post_process() {
  PostProcessConfig c;
  c.max_pre_nms = 100;
  c.score_threshold = 0.1;
  c.nms_iou_threshold = 0.2;
  c.max_post_nms = 83;
  c.post_center_range = {-10.f, -10.f, -5.f, 10.f, 10.f, 5.f};
  return c;
}

// A head output whose heatmap is background (logit -10) everywhere.
TaskOutput empty_output(std::int64_t batch, std::int64_t classes, bool velocity) {
  TaskOutput out;
  out.heatmap = at::full({batch, classes, 20, 20}, -10.f);
  out.center = at::zeros({batch, 2, 20, 20});
  out.center_z = at::zeros({batch, 1, 20, 20});
  out.dim = at::zeros({batch, 3, 20, 20});
  out.rot = at::zeros({batch, 2, 20, 20});
  out.rot.select(1, 0).fill_(1.f);
  if (velocity) out.vel = at::zeros({batch, 2, 20, 20});
  return out;
}

// Plants box (x, y, z, dx, dy, dz, heading) at its centre cell with logit `logit`.
void plant(TaskOutput& out, std::int64_t frame, std::int64_t cls, const std::vector<double>& box, float logit,
           const HeadGrid& grid) {
  const double cx = (box[0] - grid.x_min) / grid.cell_x, cy = (box[1] - grid.y_min) / grid.cell_y;
  const auto w = std::int64_t(std::floor(cx)), h = std::int64_t(std::floor(cy));
  out.heatmap[frame][cls][h][w] = logit;
  out.center[frame][0][h][w] = cx - double(w);
  out.center[frame][1][h][w] = cy - double(h);
  out.center_z[frame][0][h][w] = box[2];
  for (int k = 0; k < 3; ++k) out.dim[frame][k][h][w] = std::log(box[3 + k]);
  out.rot[frame][0][h][w] = std::cos(box[6]);
  out.rot[frame][1][h][w] = std::sin(box[6]);
}

void expect_box(const at::Tensor& row, const std::vector<double>& box) {
  ASSERT_GE(row.size(0), 7);
  for (int k = 0; k < 7; ++k) EXPECT_NEAR(row[k].item<float>(), box[std::size_t(k)], 1e-5) << "column " << k;
}

TEST(BoxDecoding, APlantedPeakGivesBackItsBox) {
  const HeadGrid grid = unit_grid();
  TaskOutput out = empty_output(1, 1, false);
  const std::vector<double> box{2.3, -4.6, 0.5, 4.2, 1.8, 1.5, 0.3};
  plant(out, 0, 0, box, 3.f, grid);
  const auto frames = decode_detections({out}, {1}, grid, post_process());
  ASSERT_EQ(frames.size(), 1u);
  ASSERT_EQ(frames[0].boxes.sizes(), (at::IntArrayRef{1, 7}));
  expect_box(frames[0].boxes[0], box);
  EXPECT_FLOAT_EQ(frames[0].scores[0].item<float>(), float(1 / (1 + std::exp(-3.0))));
  EXPECT_EQ(frames[0].labels[0].item<int64_t>(), 1);
  EXPECT_EQ(frames[0].labels.scalar_type(), at::kLong);
}

TEST(BoxDecoding, RoundTripsTheTargetsOfManyBoxes) {
  // Targets built from boxes, written into a head output, decode to the boxes.
  const HeadGrid grid = unit_grid();
  const std::vector<std::vector<double>> boxes{{2.3, -4.6, 0.5, 4.2, 1.8, 1.5, 0.3},
                                               {-7.9, 6.2, -0.4, 3.9, 1.7, 1.4, -2.9},
                                               {8.05, 8.7, 1.1, 0.8, 0.6, 1.8, 3.0}};
  at::Tensor gt = at::zeros({1, 3, 8});
  for (std::size_t i = 0; i < boxes.size(); ++i)
    for (int k = 0; k < 7; ++k) gt[0][std::int64_t(i)][k] = boxes[i][std::size_t(k)];
  gt.select(2, 7).fill_(1.f);
  TargetConfig tc;
  tc.out_size_factor = 2;
  const TaskTargets t = build_center_targets(gt, {1}, grid, tc, false)[0];
  TaskOutput out;
  out.heatmap = t.heatmap.eq(1).to(at::kFloat) * 20 - 10;  // peaks -> logit 10, elsewhere <= -10
  at::Tensor maps = at::zeros({1, 8, 400});
  for (std::int64_t m = 0; m < 3; ++m)
    maps[0].select(1, t.indices[0][m].item<int64_t>()).copy_(t.box_targets[0][m]);
  maps = maps.reshape({1, 8, 20, 20});
  out.center = maps.slice(1, 0, 2);
  out.center_z = maps.slice(1, 2, 3);
  out.dim = maps.slice(1, 3, 6);
  out.rot = maps.slice(1, 6, 8);
  const FrameDetections d = decode_detections({out}, {1}, grid, post_process())[0];
  ASSERT_EQ(d.boxes.size(0), 3);
  // All scores tie; decoding keeps the three, in some order: match by x.
  for (const auto& box : boxes) {
    const at::Tensor hit = (d.boxes.select(1, 0) - float(box[0])).abs().lt(1e-4).nonzero();
    ASSERT_EQ(hit.size(0), 1) << "box at x = " << box[0];
    expect_box(d.boxes[hit[0][0].item<int64_t>()], box);
  }
}

TEST(BoxDecoding, FiltersByScoreAndRangeThenSuppressesOverlaps) {
  const HeadGrid grid = unit_grid();
  TaskOutput out = empty_output(1, 1, false);
  plant(out, 0, 0, {0.5, 0.5, 0.0, 4.0, 2.0, 1.5, 0.0}, 2.f, grid);     // kept
  plant(out, 0, 0, {1.4, 0.6, 0.0, 4.0, 2.0, 1.5, 0.05}, 1.f, grid);    // overlaps the first: suppressed
  plant(out, 0, 0, {-6.5, -6.5, 0.0, 4.0, 2.0, 1.5, 1.0}, 0.5f, grid);  // kept
  plant(out, 0, 0, {6.5, -6.5, 0.0, 4.0, 2.0, 1.5, 0.0}, -2.5f, grid);  // score 0.076 < 0.1
  plant(out, 0, 0, {6.5, 6.5, 7.0, 4.0, 2.0, 1.5, 0.0}, 3.f, grid);     // z outside the range
  FrameDetections d = decode_detections({out}, {1}, grid, post_process())[0];
  ASSERT_EQ(d.boxes.size(0), 2);
  EXPECT_NEAR(d.boxes[0][0].item<float>(), 0.5, 1e-5);
  EXPECT_NEAR(d.boxes[1][0].item<float>(), -6.5, 1e-5);
  EXPECT_GT(d.scores[0].item<float>(), d.scores[1].item<float>());

  PostProcessConfig one = post_process();
  one.max_post_nms = 1;
  EXPECT_EQ(decode_detections({out}, {1}, grid, one)[0].boxes.size(0), 1);
  PostProcessConfig no_nms = post_process();
  no_nms.nms_iou_threshold = 1.0;
  EXPECT_EQ(decode_detections({out}, {1}, grid, no_nms)[0].boxes.size(0), 3);
  PostProcessConfig top_two = no_nms;
  top_two.max_pre_nms = 2;  // only the two best cells are candidates: the out-of-range one and the first
  EXPECT_EQ(decode_detections({out}, {1}, grid, top_two)[0].boxes.size(0), 1);
}

TEST(BoxDecoding, LabelsFollowTheTasksAndVelocityIsCarried) {
  const HeadGrid grid = unit_grid();
  TaskOutput first = empty_output(2, 1, true), second = empty_output(2, 2, true);
  plant(first, 0, 0, {-5.5, 0.5, 0.0, 4.0, 2.0, 1.5, 0.0}, 2.f, grid);
  plant(second, 1, 1, {5.5, 0.5, 0.0, 0.8, 0.8, 1.8, 0.0}, 2.f, grid);
  second.vel[1][0][10][15] = 1.25f;
  second.vel[1][1][10][15] = -0.5f;
  const auto frames = decode_detections({first, second}, {1, 2}, grid, post_process());
  ASSERT_EQ(frames.size(), 2u);
  ASSERT_EQ(frames[0].boxes.size(0), 1);
  ASSERT_EQ(frames[1].boxes.size(0), 1);
  EXPECT_EQ(frames[0].boxes.size(1), 9);
  EXPECT_EQ(frames[0].labels[0].item<int64_t>(), 1);
  EXPECT_EQ(frames[1].labels[0].item<int64_t>(), 3);  // task 1's second class: global class 3
  EXPECT_FLOAT_EQ(frames[1].boxes[0][7].item<float>(), 1.25f);
  EXPECT_FLOAT_EQ(frames[1].boxes[0][8].item<float>(), -0.5f);
}

TEST(BoxDecoding, AnEmptyHeatmapGivesNoBoxes) {
  const auto frames = decode_detections({empty_output(3, 1, false)}, {1}, unit_grid(), post_process());
  ASSERT_EQ(frames.size(), 3u);
  for (const auto& f : frames) {
    EXPECT_EQ(f.boxes.sizes(), (at::IntArrayRef{0, 7}));
    EXPECT_EQ(f.scores.size(0), 0);
    EXPECT_EQ(f.labels.size(0), 0);
  }
}

TEST(BoxDecoding, DropsNonFiniteBoxes) {
  const HeadGrid grid = unit_grid();
  TaskOutput out = empty_output(1, 1, false);
  plant(out, 0, 0, {0.5, 0.5, 0.0, 4.0, 2.0, 1.5, 0.0}, 2.f, grid);
  out.dim[0][0][10][10] = 1e5f;  // exp overflows to inf
  EXPECT_EQ(decode_detections({out}, {1}, grid, post_process())[0].boxes.size(0), 0);
}

TEST(BoxDecoding, RejectsMismatchedInputs) {
  const HeadGrid grid = unit_grid();
  const TaskOutput out = empty_output(1, 1, false);
  EXPECT_THROW(decode_detections({out}, {2}, grid, post_process()), std::invalid_argument);
  EXPECT_THROW(decode_detections({out}, {1, 1}, grid, post_process()), std::invalid_argument);
  EXPECT_THROW(decode_detections({}, {}, grid, post_process()), std::invalid_argument);
  HeadGrid other = grid;
  other.width = 10;
  EXPECT_THROW(decode_detections({out}, {1}, other, post_process()), std::invalid_argument);
  PostProcessConfig bad = post_process();
  bad.max_pre_nms = 0;
  EXPECT_THROW(decode_detections({out}, {1}, grid, bad), std::invalid_argument);
  bad = post_process();
  bad.nms_iou_threshold = -0.1;
  EXPECT_THROW(decode_detections({out}, {1}, grid, bad), std::invalid_argument);
  bad = post_process();
  bad.post_center_range = {1.f, 0.f, 0.f, 0.f, 1.f, 1.f};
  EXPECT_THROW(decode_detections({out}, {1}, grid, bad), std::invalid_argument);
}

TEST(BoxDecodingCuda, MatchesTheCpu) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  TaskOutput out = empty_output(2, 2, true);
  out.heatmap = at::randn({2, 2, 20, 20}) * 3 - 4;
  out.center = at::rand({2, 2, 20, 20});
  out.center_z = at::randn({2, 1, 20, 20});
  out.dim = at::randn({2, 3, 20, 20}) * 0.3 + 0.7;
  out.rot = at::randn({2, 2, 20, 20});
  out.vel = at::randn({2, 2, 20, 20});
  const auto cpu = decode_detections({out}, {2}, unit_grid(), post_process());
  TaskOutput gpu_out{out.heatmap.cuda(), out.center.cuda(), out.center_z.cuda(),
                     out.dim.cuda(),     out.rot.cuda(),    out.vel.cuda()};
  const auto gpu = decode_detections({gpu_out}, {2}, unit_grid(), post_process());
  ASSERT_EQ(gpu.size(), cpu.size());
  for (std::size_t b = 0; b < cpu.size(); ++b) {
    EXPECT_GT(cpu[b].boxes.size(0), 0);
    EXPECT_TRUE(gpu[b].boxes.is_cuda());
    ASSERT_EQ(gpu[b].boxes.sizes(), cpu[b].boxes.sizes());
    EXPECT_TRUE(gpu[b].boxes.cpu().allclose(cpu[b].boxes, 1e-5, 1e-5));
    EXPECT_TRUE(gpu[b].scores.cpu().allclose(cpu[b].scores, 1e-6, 1e-6));
    EXPECT_TRUE(gpu[b].labels.cpu().equal(cpu[b].labels));
  }
}

}  // namespace
}  // namespace toda::model
