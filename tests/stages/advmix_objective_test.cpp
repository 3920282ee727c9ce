#include "worker/stages/advmix_objective.h"

#include <ATen/ops/allclose.h>
#include <ATen/ops/tensor.h>
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "augment/global_augment.h"
#include "model/box_decoding.h"
#include "model/detection_batch.h"
#include "model/detector_training.h"
#include "worker/stages/advmix_student_boxes.h"
#include "experiment_test_support.h"

namespace toda::stages {
namespace {

using toda::data::Frame;
using namespace toda::stages::testing;

// The view of `frame` after `t`, with the pose AdvMix's sampler gives it
// (augmented -> scan frame).
Frame view_of(const Frame& frame, const toda::augment::GlobalTransform& t) {
  Frame v = frame;
  toda::augment::apply_to_frame(v, t);
  Frame probe;
  probe.boxes.resize(4);
  probe.boxes[1].center = Eigen::Vector3d::UnitX();
  probe.boxes[2].center = Eigen::Vector3d::UnitY();
  probe.boxes[3].center = Eigen::Vector3d::UnitZ();
  toda::augment::apply_to_boxes(probe.boxes, t);
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int k = 0; k < 3; ++k) m.block<3, 1>(0, k) = probe.boxes[k + 1].center - probe.boxes[0].center;
  m.block<3, 1>(0, 3) = probe.boxes[0].center;
  v.pose.matrix() = m.inverse();
  return v;
}

toda::augment::GlobalTransform some_transform() {
  toda::augment::GlobalTransform t;
  t.flip_x = true;
  t.rotation = 0.3;
  t.scale = 1.05;
  t.translation = Eigen::Vector3d(0.4, -0.2, 0.1);
  return t;
}

TEST(AdvMixStudentBoxes, CommonFrameHandCase) {
  // x -> 2 * R(90 deg) x + (1, 2, 3): (1, 0, 0) -> (1, 4, 3); size doubles.
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() << 0, -2, 0, 2, 0, 0, 0, 0, 2;
  m.topRightCorner<3, 1>() << 1, 2, 3;
  const at::Tensor boxes = at::tensor({1.f, 0.f, 0.f, 4.f, 2.f, 1.5f, 0.7f}).reshape({1, 7});
  const at::Tensor out = boxes_in_common_frame(boxes, m);
  const at::Tensor expected = at::tensor({1.f, 4.f, 3.f, 8.f, 4.f, 3.f}).reshape({1, 6});
  EXPECT_TRUE(at::allclose(out, expected, 1e-6, 1e-6)) << out;
  Eigen::Matrix4d skew = m;
  skew(0, 1) = -3;  // not a similarity
  EXPECT_THROW(boxes_in_common_frame(boxes, skew), std::invalid_argument);
  EXPECT_THROW(boxes_in_common_frame(boxes.slice(1, 0, 4), m), std::invalid_argument);
}

TEST(AdvMixStudentBoxes, MatchDecodeDetectionsAndCarryGradients) {
  auto model = tiny_model(0.5);
  model->train();
  const auto batch = toda::model::make_detection_batch({tiny_street(1, "a"), tiny_street(2, "b")},
                                                       model->config().class_names());
  const auto head = model->forward(batch);
  const auto& pp = model->config().post_process;
  const auto reference = toda::model::decode_detections(head, model->classes_per_task(), model->head_grid(), pp);
  const StudentBoxes live = differentiable_detections(head, model->classes_per_task(), model->head_grid(), pp);
  ASSERT_EQ(live.boxes.size(), 2u);
  for (std::size_t b = 0; b < 2; ++b) {
    ASSERT_GT(reference[b].boxes.size(0), 0);
    ASSERT_EQ(live.boxes[b].sizes(), reference[b].boxes.sizes());
    EXPECT_TRUE(at::allclose(live.boxes[b].detach(), reference[b].boxes, 1e-5, 1e-5));
    EXPECT_TRUE(live.boxes[b].requires_grad());
  }
}

TEST(AdvMixObjective, ConsistencyLossCarriesAGradientToTheStudent) {
  auto model = tiny_model(0.5);
  model->train();
  const Frame scan = tiny_street(4, "s");
  StepInput input;
  input.frames = {view_of(scan, toda::augment::GlobalTransform{})};
  input.second_views = {view_of(scan, some_transform())};
  const AdvMixLoss loss = advmix_loss(*model, input, {});
  ASSERT_GT(loss.boxes_am, 0);
  ASSERT_GT(loss.boxes_pm, 0);
  ASSERT_GT(loss.cons.item<double>(), 0.0);
  ASSERT_TRUE(loss.cons.requires_grad());
  loss.cons.backward();
  double grad_sum = 0;
  int with_grad = 0;
  for (const auto& p : model->named_parameters()) {
    if (!p.value().grad().defined()) continue;
    const double g = p.value().grad().abs().sum().item<double>();
    grad_sum += g;
    with_grad += g > 0;
  }
  EXPECT_GT(grad_sum, 0.0);
  EXPECT_GT(with_grad, 5);  // through the head into the backbone and encoder
  bool encoder = false;
  for (const auto& p : model->named_parameters()) {
    if (p.key().rfind("vfe.", 0) == 0 && p.value().grad().defined() && p.value().grad().abs().sum().item<double>() > 0)
      encoder = true;
  }
  EXPECT_TRUE(encoder);
}

TEST(AdvMixObjective, IdenticalViewsUnderTheirPosesHaveZeroConsistencyLoss) {
  auto model = tiny_model(0.5);
  model->eval();  // BN on running stats: the two views' maps are computed alike
  const Frame scan = tiny_street(5, "s");
  StepInput input;
  input.frames = {view_of(scan, toda::augment::GlobalTransform{})};
  input.second_views = {view_of(scan, toda::augment::GlobalTransform{})};
  const AdvMixLoss loss = advmix_loss(*model, input, {});
  ASSERT_GT(loss.boxes_am, 0);
  // Each matched pair adds sqrt(0 + 1e-12) (the L2 term's floor at 0).
  EXPECT_LT(loss.cons.item<double>(), 2e-6);
  EXPECT_NEAR(loss.det_am.item<double>(), loss.det_pm.item<double>(), 1e-5);
}

TEST(AdvMixObjective, StepsDecreaseTheLossOnAFixedBatch) {
  auto model = tiny_model(-2.19, 7);
  const toda::model::DetectorConfig config = model->config();
  std::vector<Frame> scans{tiny_street(21, "a", 6), tiny_street(22, "b", 6)};
  StepInput input;
  for (const auto& s : scans) {
    input.frames.push_back(view_of(s, toda::augment::GlobalTransform{}));
    input.second_views.push_back(view_of(s, some_transform()));
  }
  toda::model::OneCycleOptimizer optimizer(*model, config.optimizer, 40);
  AdvMixObjective objective;
  EXPECT_TRUE(objective.needs_second_views());
  int hook_calls = 0;
  StepHooks hooks;
  hooks.after_backward = [&] { ++hook_calls; };
  std::vector<double> totals;
  for (int s = 0; s < 12; ++s) {
    input.step = s;
    const LossReport r = objective.step(*model, optimizer, input, hooks);
    ASSERT_TRUE(std::isfinite(r.total));
    EXPECT_GT(r.part("det_am"), 0);
    EXPECT_GT(r.part("det_pm"), 0);
    EXPECT_EQ(r.samples, 2);
    totals.push_back(r.total);
  }
  EXPECT_EQ(hook_calls, 12);
  EXPECT_EQ(optimizer.schedule_step(), 12);
  EXPECT_LT(totals.back(), 0.8 * totals.front()) << totals.front() << " -> " << totals.back();
}

TEST(AdvMixObjective, SingleViewWithoutConsistency) {
  auto model = tiny_model();
  AdvMixObjectiveOptions o;
  o.consistency = false;
  AdvMixObjective objective(o);
  EXPECT_FALSE(objective.needs_second_views());
  StepInput input;
  input.frames = {tiny_street(3, "a")};
  toda::model::OneCycleOptimizer optimizer(*model, model->config().optimizer, 4);
  const LossReport r = objective.step(*model, optimizer, input, {});
  EXPECT_EQ(r.part("det_pm"), 0.0);
  EXPECT_EQ(r.part("cons"), 0.0);
  // The single view's L_det is the supervised loss.
  auto fresh = tiny_model();
  const auto batch = toda::model::make_detection_batch(input.frames, fresh->config().class_names());
  fresh->train();
  EXPECT_NEAR(r.total, toda::model::compute_loss(*fresh, batch, false).total.item<double>(), 1e-4);
}

TEST(AdvMixObjective, RejectsBadInput) {
  auto model = tiny_model();
  toda::model::OneCycleOptimizer optimizer(*model, model->config().optimizer, 4);
  AdvMixObjective objective;
  StepInput input;
  EXPECT_THROW(objective.step(*model, optimizer, input, {}), std::invalid_argument);
  input.frames = {tiny_street(3, "a")};
  EXPECT_THROW(objective.step(*model, optimizer, input, {}), std::invalid_argument);  // no D_PM view
  input.second_views = {tiny_street(3, "a"), tiny_street(4, "b")};
  EXPECT_THROW(objective.step(*model, optimizer, input, {}), std::invalid_argument);
  AdvMixObjectiveOptions bad;
  bad.lambda = -1;
  EXPECT_THROW(AdvMixObjective{bad}, std::invalid_argument);
  bad = {};
  bad.cons_max_boxes = 0;
  EXPECT_THROW(AdvMixObjective{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace toda::stages
