#include "model/checkpoint.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/arange.h>
#include <ATen/ops/sin.h>
#include <ATen/ops/tensor.h>
#include <gtest/gtest.h>
#include <torch/cuda.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/linear.h>
#include <ATen/Context.h>

#include <dirent.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "../data/test_support.h"

namespace toda::model {
namespace {

using toda::data::DatasetError;
using toda::data::testing_support::contains;
using toda::data::testing_support::error_of;

// A scratch folder of plain POSIX calls: in a binary that links LibTorch,
// std::filesystem calls may bind to the copy libtorch.so exports, whose
// remove_all crashes.
struct ScratchDir {
  explicit ScratchDir(const std::string& name) {
    std::string pattern = ::testing::TempDir() + "/toda_" + name + "_XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr) ADD_FAILURE() << "mkdtemp " << pattern;
    path = pattern;
  }
  ~ScratchDir() {
    for (const std::string& f : files()) ::unlink((path + "/" + f).c_str());
    ::rmdir(path.c_str());
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  std::vector<std::string> files() const {
    std::vector<std::string> names;
    if (DIR* d = ::opendir(path.c_str())) {
      while (const dirent* e = ::readdir(d))
        if (std::string(e->d_name) != "." && std::string(e->d_name) != "..") names.emplace_back(e->d_name);
      ::closedir(d);
    }
    return names;
  }
  std::string path;
};

// A small model with parameters and buffers (BatchNorm's running statistics).
struct TinyNetImpl : torch::nn::Module {
  explicit TinyNetImpl(int hidden = 8) {
    fc1 = register_module("fc1", torch::nn::Linear(4, hidden));
    bn = register_module("bn", torch::nn::BatchNorm1d(hidden));
    fc2 = register_module("fc2", torch::nn::Linear(hidden, 1));
  }
  at::Tensor forward(const at::Tensor& x) { return fc2(bn(fc1(x)).relu()); }
  torch::nn::Linear fc1{nullptr}, fc2{nullptr};
  torch::nn::BatchNorm1d bn{nullptr};
};
TORCH_MODULE(TinyNet);

OptimizerConfig optimizer_config() {
  OptimizerConfig c;
  c.lr = 0.05;
  return c;
}

// Step k's batch, the same whichever process or model asks.
std::pair<at::Tensor, at::Tensor> batch_of(int k) {
  const at::Tensor x = at::sin(at::arange(32, at::kFloat).reshape({8, 4}) * (0.37 + 0.11 * k));
  return {x, x.sum(1, true).cos()};
}

void train_steps(TinyNet& net, OneCycleOptimizer& opt, int first, int last) {
  net->train();
  for (int k = first; k < last; ++k) {
    const auto [x, y] = batch_of(k);
    opt.zero_grad();
    (net->forward(x) - y).pow(2).mean().backward();
    clip_grad_norm(opt.parameters(), opt.config().grad_norm_clip);
    opt.step();
  }
}

void expect_same_state(const TinyNet& a, const OneCycleOptimizer& oa, const TinyNet& b, const OneCycleOptimizer& ob) {
  const auto pa = a->named_parameters(), pb = b->named_parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (const auto& item : pa) EXPECT_TRUE(item.value().equal(pb[item.key()])) << item.key();
  const auto ba = a->named_buffers(), bb = b->named_buffers();
  for (const auto& item : ba) EXPECT_TRUE(item.value().equal(bb[item.key()])) << item.key();
  ASSERT_EQ(oa.states().size(), ob.states().size());
  for (std::size_t i = 0; i < oa.states().size(); ++i) {
    EXPECT_TRUE(oa.states()[i].exp_avg.equal(ob.states()[i].exp_avg));
    EXPECT_TRUE(oa.states()[i].exp_avg_sq.equal(ob.states()[i].exp_avg_sq));
    EXPECT_EQ(oa.states()[i].step, ob.states()[i].step);
  }
  EXPECT_EQ(oa.schedule_step(), ob.schedule_step());
}

TEST(Checkpoint, ResumingAfterThreeStepsEqualsFiveStraightStepsBitForBit) {
  ScratchDir dir("checkpoint_resume");
  const std::string path = dir.path + "/tiny.ckpt";
  at::manual_seed(3);
  TinyNet straight;
  at::manual_seed(3);
  TinyNet first;
  at::manual_seed(99);
  TinyNet resumed;  // different initial weights: everything must come from the file

  OneCycleOptimizer straight_opt(*straight, optimizer_config(), 5);
  train_steps(straight, straight_opt, 0, 5);

  OneCycleOptimizer first_opt(*first, optimizer_config(), 5);
  train_steps(first, first_opt, 0, 3);
  save_checkpoint(path, *first, &first_opt, {"tiny", 1});

  OneCycleOptimizer resumed_opt(*resumed, optimizer_config(), 5);
  const CheckpointInfo info = load_checkpoint(path, *resumed, &resumed_opt, "tiny");
  EXPECT_EQ(info.config_name, "tiny");
  EXPECT_EQ(info.epoch, 1);
  EXPECT_EQ(info.schedule_step, 3);
  EXPECT_TRUE(info.has_optimizer);
  expect_same_state(first, first_opt, resumed, resumed_opt);
  train_steps(resumed, resumed_opt, 3, 5);
  expect_same_state(straight, straight_opt, resumed, resumed_opt);
  // And the weights really moved during those steps.
  EXPECT_FALSE(first->fc1->weight.equal(resumed->fc1->weight));
}

TEST(Checkpoint, WritesAtomicallyAndOverwrites) {
  ScratchDir dir("checkpoint_atomic");
  const std::string path = dir.path + "/model.ckpt";
  TinyNet net;
  save_checkpoint(path, *net, nullptr, {"a", 0});
  save_checkpoint(path, *net, nullptr, {"b", 2});
  EXPECT_EQ(dir.files(), std::vector<std::string>{"model.ckpt"});  // no temporary file left behind
  const CheckpointInfo info = read_checkpoint_info(path);
  EXPECT_EQ(info.config_name, "b");
  EXPECT_EQ(info.epoch, 2);
  EXPECT_FALSE(info.has_optimizer);
  EXPECT_TRUE(contains(error_of([&] { save_checkpoint(dir.path + "/missing/x.ckpt", *net, nullptr, {}); }),
                       "missing/x.ckpt"));
}

TEST(Checkpoint, ModelOnlyCheckpointsLoadWeightsButCannotResumeAnOptimizer) {
  ScratchDir dir("checkpoint_model_only");
  const std::string path = dir.path + "/weights.ckpt";
  at::manual_seed(1);
  TinyNet source;
  save_checkpoint(path, *source, nullptr, {"teacher", 20});
  at::manual_seed(2);
  TinyNet student;
  load_checkpoint(path, *student, nullptr);
  EXPECT_TRUE(student->fc2->weight.equal(source->fc2->weight));
  OneCycleOptimizer opt(*student, optimizer_config(), 5);
  EXPECT_TRUE(contains(error_of([&] { load_checkpoint(path, *student, &opt); }), "no optimizer state"));
  EXPECT_TRUE(contains(error_of([&] { load_checkpoint(path, *student, nullptr, "other"); }), "'teacher'"));
}

TEST(Checkpoint, AMismatchedModelIsRejectedAndLeftUntouched) {
  ScratchDir dir("checkpoint_mismatch");
  const std::string path = dir.path + "/m.ckpt";
  TinyNet saved(8);
  OneCycleOptimizer saved_opt(*saved, optimizer_config(), 5);
  save_checkpoint(path, *saved, &saved_opt, {"tiny", 0});

  TinyNet wider(16);
  const at::Tensor before = wider->fc1->weight.clone();
  const std::string message = error_of([&] { load_checkpoint(path, *wider, nullptr); });
  EXPECT_TRUE(contains(message, path));
  EXPECT_TRUE(contains(message, "fc1.weight"));
  EXPECT_TRUE(contains(message, "shape"));
  EXPECT_TRUE(wider->fc1->weight.equal(before));

  torch::nn::Linear other(4, 8);
  EXPECT_TRUE(contains(error_of([&] { load_checkpoint(path, *other, nullptr); }), "no entry for the model's 'weight'"));

  // The optimizer must cover the same parameters.
  TinyNet same(8);
  std::vector<NamedParameter> fewer;
  for (const auto& p : same->named_parameters()) if (p.key() != "fc2.bias") fewer.push_back({p.key(), p.value()});
  OneCycleOptimizer partial(fewer, optimizer_config(), 5);
  const at::Tensor same_before = same->fc2->weight.clone();
  EXPECT_TRUE(contains(error_of([&] { load_checkpoint(path, *same, &partial); }), "fc2.bias"));
  EXPECT_TRUE(same->fc2->weight.equal(same_before));  // nothing was applied
}

TEST(Checkpoint, CorruptFilesGiveAClearError) {
  ScratchDir dir("checkpoint_corrupt");
  TinyNet net;
  const std::string good = dir.path + "/good.ckpt";
  save_checkpoint(good, *net, nullptr, {"tiny", 0});

  const std::string garbage = dir.path + "/garbage.ckpt";
  std::ofstream(garbage) << "this is not a checkpoint";
  EXPECT_TRUE(contains(error_of([&] { load_checkpoint(garbage, *net, nullptr); }), garbage));

  const std::string truncated = dir.path + "/truncated.ckpt";
  {
    std::ifstream in(good, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  EXPECT_TRUE(contains(error_of([&] { load_checkpoint(truncated, *net, nullptr); }), truncated));
  EXPECT_TRUE(contains(error_of([&] { read_checkpoint_info(dir.path + "/none.ckpt"); }), "cannot open"));
}

// Writes the file tests/python/checkpoint_load_check.py reads (to the path in
// TODA_CHECKPOINT_EXPORT, else to a scratch folder): a Linear(3, 2) with known
// weights after two optimizer steps with known gradients.
TEST(CheckpointExport, WritesTheFileThePythonCheckLoads) {
  ScratchDir dir("checkpoint_export");
  const char* env = std::getenv("TODA_CHECKPOINT_EXPORT");
  const std::string path = env != nullptr ? std::string(env) : dir.path + "/export.ckpt";
  torch::nn::Linear linear(3, 2);
  {
    const c10::NoGradGuard no_grad;
    linear->weight.copy_(at::tensor({0.5f, -1.25f, 2.f, 0.125f, 3.f, -0.75f}).reshape({2, 3}));
    linear->bias.copy_(at::tensor({0.25f, -0.5f}));
  }
  OptimizerConfig c;
  c.lr = 0.1;
  c.weight_decay = 0.01;
  OneCycleOptimizer opt(*linear, c, 10);
  const at::Tensor grads[2][2] = {{at::tensor({0.1f, -0.2f, 0.3f, -0.4f, 0.5f, -0.6f}).reshape({2, 3}),
                                   at::tensor({1.f, -1.f})},
                                  {at::tensor({-0.3f, 0.2f, 0.1f, 0.6f, -0.5f, 0.4f}).reshape({2, 3}),
                                   at::tensor({0.5f, 0.25f})}};
  for (const auto& g : grads) {
    linear->weight.mutable_grad() = g[0];
    linear->bias.mutable_grad() = g[1];
    opt.step();
  }
  save_checkpoint(path, *linear, &opt, {"python-check", 7});
  const CheckpointInfo info = read_checkpoint_info(path);
  EXPECT_EQ(info.epoch, 7);
  EXPECT_EQ(info.schedule_step, 2);
}

TEST(CheckpointCuda, SavesFromTheGpuAndLoadsOnEitherDevice) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device on this machine";
  ScratchDir dir("checkpoint_cuda");
  const std::string path = dir.path + "/gpu.ckpt";
  at::manual_seed(5);
  TinyNet net;
  net->to(at::kCUDA);
  OneCycleOptimizer opt(*net, optimizer_config(), 5);
  const auto [x, y] = batch_of(0);
  (net->forward(x.cuda()) - y.cuda()).pow(2).mean().backward();
  opt.step();
  save_checkpoint(path, *net, &opt, {"tiny", 0});
  TinyNet on_cpu;
  OneCycleOptimizer cpu_opt(*on_cpu, optimizer_config(), 5);
  load_checkpoint(path, *on_cpu, &cpu_opt);
  EXPECT_TRUE(on_cpu->fc1->weight.equal(net->fc1->weight.cpu()));
  EXPECT_TRUE(cpu_opt.states()[0].exp_avg.equal(opt.states()[0].exp_avg.cpu()));
  TinyNet on_gpu;
  on_gpu->to(at::kCUDA);
  OneCycleOptimizer gpu_opt(*on_gpu, optimizer_config(), 5);
  load_checkpoint(path, *on_gpu, &gpu_opt);
  EXPECT_TRUE(on_gpu->fc2->bias.equal(net->fc2->bias));
  EXPECT_TRUE(gpu_opt.states()[0].exp_avg.is_cuda());
}

}  // namespace
}  // namespace toda::model
