// Training steps and prediction helpers: a step lowers the loss on a fixed
// batch and follows the one-cycle schedule; predictions come back per frame
// as Box3D; modes and autocast state are restored; on CUDA the bf16 step
// trains too, and a cast-cache scope casts the weights to bf16 once per pass.
#include "model/detector_training.h"

#include <ATen/Context.h>
#include <ATen/Parallel.h>
#include <ATen/autocast_mode.h>
#include <ATen/record_function.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/full.h>
#include <ATen/ops/mm.h>
#include <ATen/ops/zeros.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/tensor.h>
#include <gtest/gtest.h>
#include <torch/cuda.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <thread>
#include <string>
#include <vector>

#include "model/bf16_autocast.h"
#include "small_detector_config.h"

namespace toda::model {
namespace {

class SingleThread : public ::testing::Environment {
 public:
  void SetUp() override { at::set_num_threads(1); }
};
const auto* const kSingleThread = ::testing::AddGlobalTestEnvironment(new SingleThread);

DetectorConfig small_config() {
  return testing::small_training_config(
      "training", {.encoder = 16, .backbone_block1 = 16, .backbone_block2 = 32, .upsample = 16, .head = 16});
}

// Two frames, each with points filling two car boxes and a flat ground.
DetectionBatch fixed_batch() {
  at::manual_seed(4);
  const float cars[2][2][2] = {{{3, 2}, {-6, 5}}, {{-4, -5}, {7, -7}}};
  std::vector<at::Tensor> points;
  at::Tensor boxes = at::zeros({2, 2, 8});
  for (int f = 0; f < 2; ++f) {
    for (int k = 0; k < 2; ++k) {
      const float x = cars[f][k][0], y = cars[f][k][1];
      const at::Tensor xyz = (at::rand({250, 3}) - 0.5) * at::tensor({4.4f, 1.8f, 1.5f}) + at::tensor({x, y, 0.8f});
      points.push_back(at::cat({at::full({250, 1}, float(f)), xyz, at::rand({250, 1})}, 1));
      boxes[f][k].copy_(at::tensor({x, y, 0.8f, 4.5f, 1.9f, 1.6f, 0.3f * float(k), 1.f}));
    }
    at::Tensor ground = (at::rand({1000, 3}) * 2 - 1) * 12;
    ground.select(1, 2).zero_();
    points.push_back(at::cat({at::full({1000, 1}, float(f)), ground, at::rand({1000, 1})}, 1));
  }
  DetectionBatch batch;
  batch.batch_size = 2;
  batch.points = at::cat(points);
  batch.gt_boxes = boxes;
  batch.frame_ids = {"f0", "f1"};
  return batch;
}

TEST(TrainStep, LowersTheLossOnAFixedBatchAndFollowsTheSchedule) {
  at::manual_seed(0);
  CenterPoint model(small_config());
  OneCycleOptimizer optimizer(*model, model->config().optimizer, /*total_steps=*/8);
  const DetectionBatch batch = fixed_batch();
  std::vector<double> losses;
  for (int step = 0; step < 8; ++step) {
    const double expected_lr = optimizer.schedule().learning_rate(step);
    const TrainStepResult r = train_step(*model, optimizer, batch);
    EXPECT_DOUBLE_EQ(r.learning_rate, expected_lr);
    EXPECT_TRUE(r.grad_norm.isfinite().item<bool>());
    EXPECT_GT(r.grad_norm.item<double>(), 0);
    EXPECT_NEAR(r.loss.total.item<double>(),
                r.loss.heatmap.item<double>() * model->config().loss.cls_weight + r.loss.loc.item<double>(), 1e-5);
    EXPECT_FALSE(r.loss.total.requires_grad());
    losses.push_back(r.loss.total.item<double>());
  }
  EXPECT_EQ(optimizer.schedule_step(), 8);
  EXPECT_LT(losses[1], losses[0]);  // the first step already helps
  EXPECT_LT(losses.back(), 0.8 * losses.front()) << losses.front() << " -> " << losses.back();
  EXPECT_TRUE(model->is_training());
}

TEST(TrainStep, ClipsTheGradientNorm) {
  at::manual_seed(0);
  DetectorConfig config = small_config();
  config.optimizer.grad_norm_clip = 1e-3;  // far below the first step's norm
  CenterPoint model(config);
  OneCycleOptimizer optimizer(*model, config.optimizer, 4);
  const TrainStepResult r = train_step(*model, optimizer, fixed_batch());
  EXPECT_GT(r.grad_norm.item<double>(), 1e-3);
  // The grads the optimizer used were scaled to the clip norm.
  double sum = 0;
  for (const NamedParameter& p : optimizer.parameters())
    if (p.tensor.grad().defined()) sum += p.tensor.grad().pow(2).sum().item<double>();
  EXPECT_NEAR(std::sqrt(sum), 1e-3, 1e-5);
}

TEST(Predict, GivesBoxesPerFrameAndRestoresTheModes) {
  at::manual_seed(0);
  CenterPoint model(small_config());
  model->dense_head->eval();  // a mixed state that must survive
  const DetectionBatch batch = fixed_batch();
  const std::vector<FrameDetections> raw = predict(*model, batch);
  ASSERT_EQ(raw.size(), 2u);
  const auto boxes = predict_boxes(*model, batch);
  ASSERT_EQ(boxes.size(), 2u);
  for (std::size_t f = 0; f < 2; ++f) {
    ASSERT_EQ(boxes[f].size(), static_cast<std::size_t>(raw[f].boxes.size(0)));
    for (const toda::data::Box3D& b : boxes[f]) {
      EXPECT_EQ(b.cls, toda::data::ObjectClass::kCar);
      EXPECT_GT(b.score, model->config().post_process.score_threshold);
      EXPECT_TRUE((b.size.array() > 0).all());
    }
  }
  EXPECT_TRUE(model->is_training());
  EXPECT_TRUE(model->backbone_2d->is_training());
  EXPECT_FALSE(model->dense_head->is_training());
  const DetectionLoss eval_loss = evaluation_loss(*model, batch);
  EXPECT_TRUE(eval_loss.total.isfinite().item<bool>());
  EXPECT_FALSE(model->dense_head->is_training());
}

TEST(ToBoxes, ConvertsDetectionsWithClassesScoresAndVelocity) {
  FrameDetections d;
  d.boxes = at::tensor({1.f, 2.f, 0.5f, 4.f, 2.f, 1.5f, 3.5f, 0.3f, -0.1f,  //
                        -3.f, 4.f, 1.f, 0.8f, 0.6f, 1.7f, -0.2f, 0.f, 0.f})
                .reshape({2, 9});
  d.scores = at::tensor({0.9f, 0.4f});
  d.labels = at::tensor({1, 2}, at::kLong);
  const auto out = to_boxes({d, FrameDetections{at::zeros({0, 7}), at::zeros({0}), at::zeros({0}, at::kLong)}},
                            {"car", "pedestrian"});
  ASSERT_EQ(out.size(), 2u);
  ASSERT_EQ(out[0].size(), 2u);
  EXPECT_TRUE(out[1].empty());
  const toda::data::Box3D& car = out[0][0];
  EXPECT_EQ(car.cls, toda::data::ObjectClass::kCar);
  EXPECT_EQ(car.label, "car");
  EXPECT_FLOAT_EQ(car.score, 0.9f);
  EXPECT_NEAR(car.center.x(), 1.0, 1e-6);
  EXPECT_NEAR(car.size.z(), 1.5, 1e-6);
  EXPECT_NEAR(car.heading, 3.5 - 2 * M_PI, 1e-6);  // wrapped into [-pi, pi)
  ASSERT_TRUE(car.velocity.has_value());
  EXPECT_NEAR(car.velocity->x(), 0.3, 1e-6);
  EXPECT_EQ(out[0][1].cls, toda::data::ObjectClass::kPedestrian);
  d.labels = at::tensor({1, 3}, at::kLong);
  EXPECT_THROW(to_boxes({d}, {"car", "pedestrian"}), std::invalid_argument);
}

TEST(TrainStep, HookRunsAfterBackwardAndBeforeTheClipAndTheStep) {
  at::manual_seed(0);
  DetectorConfig config = small_config();
  config.optimizer.grad_norm_clip = 1e-3;
  CenterPoint model(config);
  OneCycleOptimizer optimizer(*model, config.optimizer, 4);
  const at::Tensor weight_before = optimizer.parameters().front().tensor.detach().clone();
  int calls = 0;
  double norm_seen = 0;
  TrainStepOptions options;
  options.after_backward = [&] {
    ++calls;
    // Gradients exist, are not clipped yet, and the parameters have not moved.
    double sum = 0;
    for (const NamedParameter& p : optimizer.parameters()) {
      ASSERT_TRUE(p.tensor.grad().defined()) << p.name;
      sum += p.tensor.grad().pow(2).sum().item<double>();
    }
    norm_seen = std::sqrt(sum);
    EXPECT_TRUE(optimizer.parameters().front().tensor.equal(weight_before));
    EXPECT_EQ(optimizer.schedule_step(), 0);
    // What an all-reduce would do: change the gradients the clip then sees.
    for (const NamedParameter& p : optimizer.parameters()) p.tensor.mutable_grad().mul_(2);
  };
  const TrainStepResult r = train_step(*model, optimizer, fixed_batch(), options);
  EXPECT_EQ(calls, 1);
  EXPECT_GT(norm_seen, 1e-3);
  EXPECT_NEAR(r.grad_norm.item<double>(), 2 * norm_seen, 1e-4 * norm_seen);  // the clip saw the hook's gradients
  EXPECT_EQ(optimizer.schedule_step(), 1);
  EXPECT_FALSE(optimizer.parameters().front().tensor.equal(weight_before));
}

TEST(TrainStep, ThePiecesMakeTheSameStepBitwise) {
  const DetectionBatch batch = fixed_batch();
  at::manual_seed(0);
  CenterPoint whole(small_config());
  at::manual_seed(0);
  CenterPoint pieces(small_config());
  OneCycleOptimizer whole_opt(*whole, whole->config().optimizer, 4);
  OneCycleOptimizer pieces_opt(*pieces, pieces->config().optimizer, 4);
  for (int step = 0; step < 2; ++step) {
    const TrainStepResult a = train_step(*whole, whole_opt, batch);
    const StepStart start = begin_step(*pieces, pieces_opt);
    const HeadOutput head = forward_head(*pieces, batch);
    const DetectionLoss loss = loss_from_head(*pieces, head, batch);
    loss.total.backward();
    const TrainStepResult b = finish_step(pieces_opt, start, {});
    EXPECT_FALSE(b.loss.total.defined());
    EXPECT_EQ(a.learning_rate, b.learning_rate);
    EXPECT_EQ(a.beta1, b.beta1);
    EXPECT_TRUE(a.grad_norm.equal(b.grad_norm));
    EXPECT_TRUE(a.loss.total.equal(loss.total.detach()));
    EXPECT_TRUE(compute_loss(*pieces, batch).total.defined());
  }
  for (std::size_t i = 0; i < whole_opt.parameters().size(); ++i)
    EXPECT_TRUE(whole_opt.parameters()[i].tensor.equal(pieces_opt.parameters()[i].tensor))
        << whole_opt.parameters()[i].name;
}

// The host-clock timeline (the CPU path): phases partition the step's span,
// a phase marked twice adds up, and a step is read when it ends.
TEST(StepTimeline, PhasesPartitionTheStepAndRepeatedPhasesAddUp) {
  StepTimeline timeline(c10::Device(c10::kCPU));
  const auto sleep_ms = [](int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); };
  const auto start = std::chrono::steady_clock::now();
  timeline.begin(StepPhase::kDataWait);
  sleep_ms(20);
  timeline.begin(StepPhase::kForward);
  sleep_ms(10);
  timeline.begin(StepPhase::kDataWait);
  sleep_ms(10);
  timeline.end_step();
  const double span = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(timeline.steps_read(), 1);
  EXPECT_FALSE(timeline.on_device());
  const PhaseSeconds& t = timeline.totals();
  EXPECT_GE(t[static_cast<std::size_t>(StepPhase::kDataWait)], 0.030);
  EXPECT_GE(t[static_cast<std::size_t>(StepPhase::kForward)], 0.010);
  EXPECT_LT(t[static_cast<std::size_t>(StepPhase::kForward)], t[static_cast<std::size_t>(StepPhase::kDataWait)]);
  double sum = 0;
  for (const double v : t) sum += v;
  EXPECT_LE(sum, span);
  EXPECT_GT(sum, 0.9 * span);
  // Time between steps belongs to no phase.
  sleep_ms(15);
  timeline.begin(StepPhase::kOptimizer);
  timeline.end_step();
  timeline.finish();
  EXPECT_EQ(timeline.steps_read(), 2);
  double after = 0;
  for (const double v : timeline.totals()) after += v;
  EXPECT_LT(after - sum, 0.010);
  EXPECT_STREQ(to_string(StepPhase::kHostToDevice), "host_to_device");
  EXPECT_STREQ(to_string(StepPhase::kAllReduce), "all_reduce");
  EXPECT_THROW(timeline.begin(StepPhase::kCount), std::invalid_argument);
  EXPECT_EQ(peak_device_memory_bytes(c10::Device(c10::kCPU)), 0);
}

// train_step marks copy, forward, backward, all-reduce (the hook) and the
// optimizer, and profiling changes no bit of the step.
TEST(TrainStep, MarksItsPhasesOnTheTimelineWithoutChangingTheStep) {
  at::manual_seed(0);
  CenterPoint plain(small_config());
  at::manual_seed(0);
  CenterPoint profiled(small_config());
  OneCycleOptimizer plain_opt(*plain, plain->config().optimizer, 4);
  OneCycleOptimizer profiled_opt(*profiled, profiled->config().optimizer, 4);
  const DetectionBatch batch = fixed_batch();
  const TrainStepResult a = train_step(*plain, plain_opt, batch, {});
  StepTimeline timeline(c10::Device(c10::kCPU));
  TrainStepOptions options;
  options.timeline = &timeline;
  options.after_backward = [] { std::this_thread::sleep_for(std::chrono::milliseconds(15)); };
  const TrainStepResult b = train_step(*profiled, profiled_opt, batch, options);
  timeline.end_step();
  EXPECT_TRUE(a.loss.total.equal(b.loss.total));
  for (std::size_t i = 0; i < plain_opt.parameters().size(); ++i)
    EXPECT_TRUE(plain_opt.parameters()[i].tensor.equal(profiled_opt.parameters()[i].tensor));
  const PhaseSeconds& t = timeline.totals();
  for (const StepPhase p : {StepPhase::kHostToDevice, StepPhase::kForward, StepPhase::kBackward,
                            StepPhase::kAllReduce, StepPhase::kOptimizer})
    EXPECT_GT(t[static_cast<std::size_t>(p)], 0.0) << to_string(p);
  EXPECT_GE(t[static_cast<std::size_t>(StepPhase::kAllReduce)], 0.015);  // the hook's sleep
  EXPECT_EQ(t[static_cast<std::size_t>(StepPhase::kDataWait)], 0.0);    // the trainer marks it, not the step
  EXPECT_EQ(t[static_cast<std::size_t>(StepPhase::kCollate)], 0.0);
}

TEST(HostScalars, ReadsEveryValueInOrderAndRefusesNonScalars) {
  const std::vector<double> v =
      host_scalars({at::tensor(1.5f), at::tensor(std::vector<double>{-2.25}), at::full({}, 7, at::kLong)});
  EXPECT_EQ(v, (std::vector<double>{1.5, -2.25, 7.0}));
  EXPECT_TRUE(host_scalars({}).empty());
  EXPECT_THROW(host_scalars({at::zeros({2})}), std::invalid_argument);
  EXPECT_THROW(host_scalars({at::Tensor()}), std::invalid_argument);
}

// On the GPU the marks are events: the forward phase holds the queued
// kernels' time although the host only launched them.
TEST(StepTimelineCuda, DeviceEventsTimeTheQueuedWorkWithoutWaiting) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  const c10::Device cuda(c10::kCUDA, 0);
  reset_peak_device_memory(cuda);
  StepTimeline timeline(cuda);
  const at::Tensor a = at::rand({4096, 4096}, at::TensorOptions().device(cuda));
  // The first matmul of a process initialises cuBLAS (over 0.5 s on the
  // host on an H200), and CUDA loads each kernel's module at its first
  // launch (the division's cost 23 ms there): run the timed ops once first.
  (void)(at::mm(a, a) / 4096.0).sum().item<double>();
  timeline.begin(StepPhase::kCollate);
  timeline.begin(StepPhase::kForward);
  const auto launch = std::chrono::steady_clock::now();
  at::Tensor c = a;
  for (int i = 0; i < 20; ++i) c = at::mm(c, a) / 4096.0;
  const double launched = std::chrono::duration<double>(std::chrono::steady_clock::now() - launch).count();
  timeline.begin(StepPhase::kOptimizer);
  timeline.end_step();
  timeline.finish();
  EXPECT_TRUE(timeline.on_device());
  EXPECT_EQ(timeline.steps_read(), 1);
  const PhaseSeconds& t = timeline.totals();
  // 20 matmuls of 4096^3 take milliseconds on any GPU; launching them, microseconds.
  EXPECT_GT(t[static_cast<std::size_t>(StepPhase::kForward)], 5 * launched);
  EXPECT_GT(t[static_cast<std::size_t>(StepPhase::kForward)], 0.001);
  EXPECT_LT(t[static_cast<std::size_t>(StepPhase::kCollate)], 0.001);
  EXPECT_GE(peak_device_memory_bytes(cuda), 3 * 4096 * 4096 * 4);
}

TEST(TrainStepCuda, Bf16StepTrainsAndLeavesAutocastOff) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  const DetectionBatch batch = fixed_batch();
  at::manual_seed(0);
  CenterPoint fp32(small_config());
  at::manual_seed(0);
  CenterPoint bf16(small_config());
  fp32->to(at::kCUDA);
  bf16->to(at::kCUDA);
  OneCycleOptimizer opt32(*fp32, fp32->config().optimizer, 8);
  OneCycleOptimizer opt16(*bf16, bf16->config().optimizer, 8);
  const double first32 = train_step(*fp32, opt32, batch, {/*bf16_autocast=*/false}).loss.total.item<double>();
  std::vector<double> losses;
  for (int step = 0; step < 8; ++step) losses.push_back(train_step(*bf16, opt16, batch).loss.total.item<double>());
  EXPECT_FALSE(at::autocast::is_autocast_enabled(at::kCUDA));
  // Same weights, same batch: bf16 changes the first loss a little, not much.
  EXPECT_NE(losses[0], first32);
  EXPECT_NEAR(losses[0], first32, 0.05 * first32);
  EXPECT_LT(losses.back(), 0.8 * losses.front());
}

// Counts the dtype/device copies (aten::_to_copy) the dispatcher runs on this
// thread while it lives.
class CopyCounter {
 public:
  CopyCounter() {
    handle_ = at::addThreadLocalCallback(
        at::RecordFunctionCallback([](const at::RecordFunction& fn) -> std::unique_ptr<at::ObserverContext> {
          if (std::string(fn.name()) == "aten::_to_copy") ++copies();
          return nullptr;
        }).scopes({at::RecordScope::FUNCTION}));
  }
  ~CopyCounter() { at::removeCallback(handle_); }
  static std::atomic<int>& copies() {
    static std::atomic<int> n{0};
    return n;
  }

 private:
  at::CallbackHandle handle_;
};

TEST(PredictCuda, CastCacheScopeCastsTheWeightsOncePerPassAndChangesNoBox) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  at::manual_seed(0);
  CenterPoint model(small_config());
  model->to(at::kCUDA);
  const DetectionBatch batch = fixed_batch();
  int weights = 0;  // the conv and linear weights autocast casts to bf16
  for (const at::Tensor& p : model->parameters()) weights += p.dim() >= 2 ? 1 : 0;
  ASSERT_GT(weights, 5);
  const CopyCounter counter;
  const auto copies_of_one_predict = [&](std::vector<std::vector<toda::data::Box3D>>& boxes) {
    const int before = CopyCounter::copies().load();
    boxes = predict_boxes(*model, batch, /*bf16_autocast=*/true);
    return CopyCounter::copies().load() - before;
  };
  std::vector<std::vector<toda::data::Box3D>> plain, first, second, after;
  const int plain_copies = copies_of_one_predict(plain);
  int first_copies = 0, second_copies = 0;
  {
    const Bf16CastCacheScope cast_once(true, model->device());
    first_copies = copies_of_one_predict(first);
    second_copies = copies_of_one_predict(second);
  }
  const int after_copies = copies_of_one_predict(after);
  EXPECT_EQ(first_copies, plain_copies);
  EXPECT_LE(second_copies, plain_copies - weights) << "the second forward in the scope cast the weights again";
  EXPECT_EQ(after_copies, plain_copies) << "the cache outlived its scope";
  EXPECT_FALSE(at::autocast::is_autocast_enabled(at::kCUDA));
  for (const auto* boxes : {&first, &second, &after}) {
    ASSERT_EQ(boxes->size(), plain.size());
    for (std::size_t f = 0; f < plain.size(); ++f) {
      ASSERT_EQ((*boxes)[f].size(), plain[f].size());
      for (std::size_t k = 0; k < plain[f].size(); ++k) {
        EXPECT_EQ((*boxes)[f][k].center, plain[f][k].center);
        EXPECT_EQ((*boxes)[f][k].score, plain[f][k].score);
      }
    }
  }
}

}  // namespace
}  // namespace toda::model
