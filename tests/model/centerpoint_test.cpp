// The CenterPoint-pillar detector end to end: batch collation, module and
// parameter names, output shapes for the tiny config, head initialisation,
// input errors, and the gradient with respect to every point's xyz against
// central finite differences in double precision.
#include "model/centerpoint.h"

#include <ATen/Context.h>
#include <ATen/Parallel.h>
#include <ATen/ops/allclose.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/full.h>
#include <ATen/ops/randint.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/tensor.h>
#include <c10/core/GradMode.h>
#include <gtest/gtest.h>
#include <torch/cuda.h>

#include <cmath>
#include <limits>
#include <string>

namespace toda::model {
namespace {

using toda::data::Box3D;
using toda::data::Frame;
using toda::data::ObjectClass;

// One intra-op thread: on a loaded 2-core machine extra threads only wait.
class SingleThread : public ::testing::Environment {
 public:
  void SetUp() override { at::set_num_threads(1); }
};
const auto* const kSingleThread = ::testing::AddGlobalTestEnvironment(new SingleThread);

DetectorConfig tiny_config() {
  return load_detector_config(std::string(TODA_SOURCE_DIR) + "/configs/models/centerpoint_pillar_tiny.yaml");
}

Box3D box(double x, double y, ObjectClass cls) {
  Box3D b;
  b.center = {x, y, 0.8};
  b.size = {4.5, 1.9, 1.6};
  b.heading = 0.3;
  b.cls = cls;
  return b;
}

Frame frame_with(std::int64_t num_points, std::vector<Box3D> boxes, const std::string& id) {
  Frame f;
  f.frame_id = id;
  f.points.xyzi = toda::data::PointMatrix::Random(num_points, 4) * 20.f;
  f.points.xyzi.col(3) = f.points.xyzi.col(3).cwiseAbs() / 20.f;
  f.boxes = std::move(boxes);
  return f;
}

// ---- DetectionBatch -------------------------------------------------------

TEST(DetectionBatch, ConcatenatesFramesOfAnySizeAndPadsBoxes) {
  const std::vector<std::string> classes{"car", "pedestrian"};
  std::vector<Frame> frames{
      frame_with(5, {box(1, 2, ObjectClass::kCar), box(3, 4, ObjectClass::kTruck), box(5, 6, ObjectClass::kPedestrian)},
                 "a"),
      frame_with(0, {}, "b"),
      frame_with(3, {box(-1, -2, ObjectClass::kCar)}, "c")};
  frames[0].points.xyzi(1, 2) = std::numeric_limits<float>::quiet_NaN();
  frames[2].points.xyzi(0, 3) = std::numeric_limits<float>::infinity();
  const DetectionBatch b = make_detection_batch(frames, classes);
  EXPECT_EQ(b.batch_size, 3);
  EXPECT_EQ(b.frame_ids, (std::vector<std::string>{"a", "b", "c"}));
  // 4 + 0 + 2 finite points, with their frame index first.
  ASSERT_EQ(b.points.sizes(), (at::IntArrayRef{6, 5}));
  EXPECT_TRUE(b.points.select(1, 0).equal(at::tensor({0.f, 0.f, 0.f, 0.f, 2.f, 2.f})));
  EXPECT_EQ(b.points[1][1].item<float>(), frames[0].points.xyzi(2, 0));  // row 1 of frame 0 was dropped
  EXPECT_EQ(b.points[4][4].item<float>(), frames[2].points.xyzi(1, 3));
  // Trucks are not a class of this detector: 2 boxes in frame 0, padded to 2.
  ASSERT_EQ(b.gt_boxes.sizes(), (at::IntArrayRef{3, 2, 8}));
  const at::Tensor first = at::tensor({1.f, 2.f, 0.8f, 4.5f, 1.9f, 1.6f, 0.3f, 1.f});
  EXPECT_TRUE(at::allclose(b.gt_boxes[0][0], first));
  EXPECT_EQ(b.gt_boxes[0][1][7].item<float>(), 2.f);  // pedestrian: class index 2
  EXPECT_EQ(b.gt_boxes[1].abs().sum().item<float>(), 0.f);  // padding only
  EXPECT_EQ(b.gt_boxes[2][0][0].item<float>(), -1.f);
  EXPECT_EQ(b.gt_boxes[2][1].abs().sum().item<float>(), 0.f);

  const DetectionBatch copy = to_device(b, at::kCPU);
  EXPECT_TRUE(copy.points.equal(b.points));
  EXPECT_NE(copy.points.data_ptr(), b.points.data_ptr());
}

TEST(DetectionBatch, RejectsEmptyBatchesAndBadBoxes) {
  EXPECT_THROW(make_detection_batch({}, {"car"}), std::invalid_argument);
  EXPECT_THROW(make_detection_batch({frame_with(2, {}, "a")}, {}), std::invalid_argument);
  EXPECT_THROW(make_detection_batch({frame_with(2, {}, "a")}, {"car", "car"}), std::invalid_argument);
  Box3D flat = box(0, 0, ObjectClass::kCar);
  flat.size.z() = 0;
  try {
    make_detection_batch({frame_with(2, {flat}, "frame-7")}, {"car"});
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("frame-7"), std::string::npos) << e.what();
  }
  Box3D nan = box(0, 0, ObjectClass::kCar);
  nan.heading = std::nan("");
  EXPECT_THROW(make_detection_batch({frame_with(2, {nan}, "x")}, {"car"}), std::invalid_argument);
  // A bad box of a class the detector ignores does not matter.
  nan.cls = ObjectClass::kSign;
  EXPECT_EQ(make_detection_batch({frame_with(2, {nan}, "x")}, {"car"}).gt_boxes.size(1), 0);
}

// ---- The module ------------------------------------------------------------

TEST(CenterPoint, NamesParametersAsOpenPcdetWithTheNuScenesShapes) {
  DetectorConfig config =
      load_detector_config(std::string(TODA_SOURCE_DIR) + "/configs/models/centerpoint_pillar_nuscenes.yaml");
  CenterPoint model(config);
  EXPECT_EQ(model->grid_size(), (std::array<int, 2>{512, 512}));
  EXPECT_EQ(model->out_grid_size(), (std::array<int, 2>{128, 128}));
  const auto params = model->named_parameters();
  const std::pair<const char*, std::vector<int64_t>> expected[] = {
      {"vfe.pfn_layers.0.linear.weight", {32, 10}},
      {"vfe.pfn_layers.1.linear.weight", {64, 64}},
      {"backbone_2d.blocks.0.1.weight", {64, 64, 3, 3}},     // the strided conv after ZeroPad
      {"backbone_2d.blocks.0.4.weight", {64, 64, 3, 3}},     // first extra conv
      {"backbone_2d.blocks.2.16.weight", {256, 256, 3, 3}},  // 5th extra conv of level 2
      {"backbone_2d.deblocks.0.0.weight", {128, 64, 2, 2}},  // upsample 0.5: a strided conv
      {"backbone_2d.deblocks.1.0.weight", {128, 128, 1, 1}}, // ConvTranspose (in, out, k, k)
      {"backbone_2d.deblocks.2.0.weight", {256, 128, 2, 2}},
      {"backbone_2d.deblocks.2.1.weight", {128}},
      {"dense_head.shared_conv.0.weight", {64, 384, 3, 3}},
      {"dense_head.shared_conv.0.bias", {64}},
      {"dense_head.heads_list.0.hm.0.0.weight", {64, 64, 3, 3}},
      {"dense_head.heads_list.0.hm.0.1.weight", {64}},
      {"dense_head.heads_list.0.hm.1.weight", {1, 64, 3, 3}},
      {"dense_head.heads_list.0.center.1.weight", {2, 64, 3, 3}},
      {"dense_head.heads_list.0.center_z.1.weight", {1, 64, 3, 3}},
      {"dense_head.heads_list.0.dim.1.weight", {3, 64, 3, 3}},
      {"dense_head.heads_list.0.rot.1.bias", {2}},
  };
  for (const auto& [name, shape] : expected) {
    ASSERT_TRUE(params.contains(name)) << name;
    EXPECT_EQ(params[name].sizes(), at::IntArrayRef(shape)) << name;
  }
  EXPECT_FALSE(params.contains("backbone_2d.blocks.0.1.bias"));  // convs before BN carry no bias
  EXPECT_FALSE(params.contains("dense_head.heads_list.0.vel.1.weight"));
  const auto buffers = model->named_buffers();
  EXPECT_TRUE(buffers.contains("backbone_2d.blocks.0.2.running_mean"));
  EXPECT_TRUE(buffers.contains("dense_head.heads_list.0.hm.0.1.running_var"));
  EXPECT_TRUE(buffers.contains("vfe.pfn_layers.0.norm.num_batches_tracked"));
}

TEST(CenterPoint, InitialisesTheHeatmapBiasAndKaimingBranches) {
  at::manual_seed(3);
  DetectorConfig config = tiny_config();
  config.head.head_conv_channels = 64;  // enough weights for a tight std estimate
  config.head.shared_conv_channels = 64;
  CenterPoint model(config);
  const auto params = model->named_parameters();
  EXPECT_TRUE(params["dense_head.heads_list.0.hm.1.bias"].equal(at::full({1}, -2.19f)));
  for (const char* branch : {"center", "center_z", "dim", "rot"}) {
    const std::string prefix = std::string("dense_head.heads_list.0.") + branch;
    EXPECT_EQ(params[prefix + ".1.bias"].abs().sum().item<float>(), 0.f) << branch;
    EXPECT_EQ(params[prefix + ".0.0.bias"].abs().sum().item<float>(), 0.f) << branch;
    // Kaiming normal, fan-in 64 * 9: std sqrt(2 / 576) = 0.0589.
    const double std = params[prefix + ".0.0.weight"].std().item<double>();
    EXPECT_NEAR(std, std::sqrt(2.0 / 576), 0.003) << branch;
  }
  // The heatmap's hidden conv keeps PyTorch's default (uniform, bound 1/sqrt(fan_in)).
  EXPECT_LT(params["dense_head.heads_list.0.hm.0.0.weight"].abs().max().item<double>(), 1 / std::sqrt(576.0) + 1e-6);
}

TEST(CenterPoint, TinyConfigGivesHeadMapsOnTheOutputGrid) {
  at::manual_seed(0);
  CenterPoint model(tiny_config());
  std::vector<Frame> frames{frame_with(3000, {box(1, 2, ObjectClass::kCar)}, "a"), frame_with(1500, {}, "b")};
  const DetectionBatch batch = make_detection_batch(frames, model->config().class_names());
  const CenterPointTrace t = model->forward_trace(batch);
  EXPECT_EQ(t.bev.sizes(), (at::IntArrayRef{2, 32, 128, 128}));
  EXPECT_EQ(t.features.sizes(), (at::IntArrayRef{2, 64, 64, 64}));
  ASSERT_EQ(t.head.size(), 1u);
  const TaskOutput& out = t.head[0];
  EXPECT_EQ(out.heatmap.sizes(), (at::IntArrayRef{2, 1, 64, 64}));
  EXPECT_EQ(out.center.sizes(), (at::IntArrayRef{2, 2, 64, 64}));
  EXPECT_EQ(out.center_z.sizes(), (at::IntArrayRef{2, 1, 64, 64}));
  EXPECT_EQ(out.dim.sizes(), (at::IntArrayRef{2, 3, 64, 64}));
  EXPECT_EQ(out.rot.sizes(), (at::IntArrayRef{2, 2, 64, 64}));
  EXPECT_FALSE(out.vel.defined());
  EXPECT_TRUE(out.heatmap.isfinite().all().item<bool>());
  // Each frame's pillars land in its own canvas: the points of frame 1 fill
  // fewer cells than those of frame 0.
  const at::Tensor filled = t.bev.abs().sum(1).gt(0).sum({1, 2});
  EXPECT_GT(filled[0].item<int64_t>(), filled[1].item<int64_t>());
  EXPECT_GT(filled[1].item<int64_t>(), 0);
}

TEST(CenterPoint, VelocityAndSeveralTasks) {
  DetectorConfig config = tiny_config();
  config.head.tasks = {{"car"}, {"truck", "bus"}};
  config.head.with_velocity = true;
  config.loss.code_weights = {1, 1, 1, 1, 1, 1, 0.2, 0.2, 1, 1};
  CenterPoint model(config);
  model->eval();
  const DetectionBatch batch = make_detection_batch({frame_with(500, {}, "a")}, config.class_names());
  const HeadOutput out = model->forward(batch);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[1].heatmap.sizes(), (at::IntArrayRef{1, 2, 64, 64}));
  EXPECT_EQ(out[0].vel.sizes(), (at::IntArrayRef{1, 2, 64, 64}));
}

TEST(CenterPoint, RejectsBadInput) {
  CenterPoint model(tiny_config());
  model->eval();
  DetectionBatch batch = make_detection_batch({frame_with(100, {}, "a")}, {"car"});
  DetectionBatch wrong_frame = batch;
  wrong_frame.points = batch.points.clone();
  wrong_frame.points.select(1, 0).fill_(1);  // frame 1 of a batch of 1
  wrong_frame.points.select(1, 1).fill_(0);  // in range, so that the pillar exists
  EXPECT_THROW(model->forward(wrong_frame), std::invalid_argument);
  DetectionBatch wrong_shape = batch;
  wrong_shape.points = batch.points.slice(1, 0, 4);
  EXPECT_THROW(model->forward(wrong_shape), std::invalid_argument);
  DetectionBatch no_frames = batch;
  no_frames.batch_size = 0;
  EXPECT_THROW(model->forward(no_frames), std::invalid_argument);
  DetectorConfig bad = tiny_config();
  bad.targets.out_size_factor = 4;
  EXPECT_THROW(CenterPoint{bad}, std::invalid_argument);
}

// ---- d(outputs)/d(xyz) against finite differences ---------------------------

// A model small enough for dozens of forward passes: 8 x 8 pillars of 1 m.
DetectorConfig small_config() {
  DetectorConfig c;
  c.name = "finite-differences";
  c.point_cloud_range = {-4.f, -4.f, -2.f, 4.f, 4.f, 2.f};
  c.encoder.pillar_size = {1.f, 1.f};
  c.encoder.filters = {8, 8};
  c.backbone.layer_nums = {1, 1};
  c.backbone.layer_strides = {1, 2};
  c.backbone.num_filters = {8, 8};
  c.backbone.upsample_strides = {1, 2};
  c.backbone.num_upsample_filters = {4, 4};
  c.head.shared_conv_channels = 8;
  c.head.head_conv_channels = 8;
  c.targets.out_size_factor = 1;
  return c;
}

// Random BN statistics and affine parameters, so that eval-mode BN is not the
// identity.
void randomise_batch_norms(CenterPointImpl& model) {
  const c10::NoGradGuard no_grad;
  for (auto& item : model.named_buffers()) {
    if (item.key().find("running_mean") != std::string::npos) item.value().copy_(at::randn(item.value().sizes()) * 0.1);
    if (item.key().find("running_var") != std::string::npos) item.value().copy_(at::rand(item.value().sizes()) + 0.5);
  }
  for (auto& item : model.named_parameters()) {
    const std::string& name = item.key();
    const bool bn = name.find("norm.") != std::string::npos || item.value().dim() == 1;
    if (bn && name.find("hm.1.bias") == std::string::npos)
      item.value().add_(at::randn(item.value().sizes()) * 0.1);
  }
}

// The objective: a fixed random weighting of every head map.
double objective(CenterPointImpl& model, const DetectionBatch& batch, const std::vector<at::Tensor>& weights,
                 at::Tensor* out = nullptr) {
  const HeadOutput head = model.forward(batch);
  const TaskOutput& t = head[0];
  const at::Tensor total = (t.heatmap * weights[0]).sum() + (t.center * weights[1]).sum() +
                           (t.center_z * weights[2]).sum() + (t.dim * weights[3]).sum() +
                           (t.rot * weights[4]).sum();
  if (out) *out = total;
  return total.item<double>();
}

TEST(CenterPointGradient, XyzGradientMatchesFiniteDifferencesInDouble) {
  at::manual_seed(11);
  CenterPoint model(small_config());
  randomise_batch_norms(*model);
  model->to(at::kDouble);
  model->eval();

  // Two frames of points, each at least 0.05 m inside its pillar so that the
  // +-1e-6 perturbation never changes the pillar assignment.
  const int64_t n = 60;
  at::Tensor points = at::zeros({n, 5}, at::kDouble);
  const at::Tensor cell = at::randint(-4, 4, {n, 2}, at::kLong).to(at::kDouble);
  points.slice(1, 1, 3).copy_(cell + 0.05 + at::rand({n, 2}, at::kDouble) * 0.9);
  points.select(1, 3).copy_(at::rand({n}, at::kDouble) * 3.0 - 1.5);
  points.select(1, 4).copy_(at::rand({n}, at::kDouble));
  points.slice(0, n / 2).select(1, 0).fill_(1);
  points.index_put_({5, 1}, 7.5);  // outside the range: no features, zero gradient
  DetectionBatch batch;
  batch.batch_size = 2;
  batch.points = points.clone().requires_grad_(true);

  const std::array<int, 2> grid = model->out_grid_size();
  std::vector<at::Tensor> weights;
  for (int64_t channels : {1, 2, 1, 3, 2}) weights.push_back(at::randn({2, channels, grid[1], grid[0]}, at::kDouble));

  at::Tensor total;
  objective(*model, batch, weights, &total);
  total.backward();
  const at::Tensor grad = batch.points.grad().clone();
  EXPECT_EQ(grad.select(1, 0).abs().sum().item<double>(), 0.0);
  EXPECT_EQ(grad[5].abs().sum().item<double>(), 0.0);

  const c10::NoGradGuard no_grad;
  const double h = 1e-6;
  int checked_nonzero = 0;
  for (int64_t i : {0, 3, 5, 17, 29, 30, 42, 59}) {
    for (int64_t axis = 1; axis <= 3; ++axis) {
      DetectionBatch plus{points.clone(), {}, 2, {}};
      DetectionBatch minus{points.clone(), {}, 2, {}};
      plus.points.index_put_({i, axis}, points[i][axis].item<double>() + h);
      minus.points.index_put_({i, axis}, points[i][axis].item<double>() - h);
      const double fd = (objective(*model, plus, weights) - objective(*model, minus, weights)) / (2 * h);
      const double g = grad[i][axis].item<double>();
      EXPECT_NEAR(g, fd, 1e-6 + 1e-5 * std::abs(fd)) << "point " << i << " axis " << axis;
      checked_nonzero += std::abs(g) > 1e-6 ? 1 : 0;
    }
  }
  EXPECT_GE(checked_nonzero, 18);  // the gradients compared are real, not all zero
}

TEST(CenterPointGradient, ReachesPointsInTrainModeInFloat) {
  at::manual_seed(5);
  CenterPoint model(small_config());
  DetectionBatch batch;
  batch.batch_size = 1;
  const at::Tensor xyz = (at::rand({200, 3}) * 2 - 1) * at::tensor({3.9f, 3.9f, 1.9f});  // all in range
  batch.points = at::cat({at::zeros({200, 1}), xyz, at::rand({200, 1})}, 1).requires_grad_(true);
  const HeadOutput out = model->forward(batch);
  (out[0].heatmap.sigmoid().sum() + out[0].dim.pow(2).sum()).backward();
  const at::Tensor per_point = batch.points.grad().slice(1, 1, 4).abs().sum(1);
  EXPECT_TRUE(per_point.gt(0).all().item<bool>()) << per_point;
}

TEST(CenterPointCuda, MatchesTheCpuForward) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  at::manual_seed(1);
  CenterPoint model(tiny_config());
  model->eval();
  const DetectionBatch batch = make_detection_batch({frame_with(4000, {}, "a"), frame_with(2000, {}, "b")}, {"car"});
  const HeadOutput cpu = model->forward(batch);
  model->to(at::kCUDA);
  const HeadOutput gpu = model->forward(to_device(batch, at::kCUDA));
  EXPECT_TRUE(gpu[0].heatmap.is_cuda());
  EXPECT_TRUE(at::allclose(gpu[0].heatmap.cpu(), cpu[0].heatmap, 1e-3, 1e-3));
  EXPECT_TRUE(at::allclose(gpu[0].dim.cpu(), cpu[0].dim, 1e-3, 1e-3));
}

}  // namespace
}  // namespace toda::model
