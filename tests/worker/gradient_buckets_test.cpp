// GradientBuckets: the bucket layout by hand, input validation, and real
// data-parallel runs: this binary starts itself again as the ranks of a Gloo
// group on loopback (the DISABLED_ rank test, selected through environment
// variables), and the parent checks that the averaged gradients equal the
// single-process full-batch gradient, that every rank ends with bit-identical
// parameters after several Adam steps, and the overlap and timing fields.
#include "worker/gradient_buckets.h"

#include <ATen/ops/allclose.h>
#include <ATen/ops/arange.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/cos.h>
#include <ATen/ops/equal.h>
#include <ATen/ops/linear.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/sin.h>
#include <ATen/ops/tanh.h>
#include <ATen/ops/zeros.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <torch/optim/adam.h>

#include <chrono>
#include <cmath>

#include "client/child_process.h"
#include "server/rendezvous.h"
#include "tests/worker/worker_test_support.h"

namespace toda::worker {
namespace {

using testing::env_or;
using testing::read_floats;
using testing::ScratchDir;
using testing::write_floats;

constexpr int kSamples = 48;
constexpr int kSteps = 4;
constexpr double kExtraWeight = 0.7;

// Registration order: unused, extra (rank 0 only), then a 3-layer MLP.
std::vector<at::Tensor> make_parameters() {
  const std::vector<std::vector<std::int64_t>> shapes = {{7}, {5}, {16, 8}, {16}, {16, 16}, {16}, {1, 16}, {1}};
  std::vector<at::Tensor> params;
  double phase = 0.1;
  for (const auto& shape : shapes) {
    std::int64_t n = 1;
    for (auto d : shape) n *= d;
    at::Tensor p = (at::sin(at::arange(n, at::kFloat) * 0.731 + phase) * 0.4).reshape(shape);
    params.push_back(p.set_requires_grad(true));
    phase += 0.9;
  }
  return params;
}

at::Tensor inputs() { return at::sin(at::arange(kSamples * 8, at::kFloat) * 0.37).reshape({kSamples, 8}); }
at::Tensor targets(const at::Tensor& x) { return at::cos(x.sum(1, true)); }

// Mean squared error over `rows`, plus (when `extra_scale` > 0) a term in
// the `extra` parameter that only rank 0 uses in the data-parallel runs.
at::Tensor loss_of(const std::vector<at::Tensor>& p, const at::Tensor& x, double extra_scale) {
  at::Tensor h = at::tanh(at::linear(x, p[2], p[3]));
  h = at::tanh(at::linear(h, p[4], p[5]));
  const at::Tensor y = at::linear(h, p[6], p[7]);
  at::Tensor loss = (y - targets(x)).pow(2).mean();
  if (extra_scale > 0) loss = loss + p[1].pow(2).sum() * extra_scale;
  return loss;
}

std::vector<float> flatten_grads(const std::vector<at::Tensor>& params) {
  std::vector<float> out;
  for (const auto& p : params) {
    if (!p.grad().defined()) {
      out.insert(out.end(), static_cast<std::size_t>(p.numel()), NAN);
      continue;
    }
    const at::Tensor g = p.grad().contiguous();
    out.insert(out.end(), g.data_ptr<float>(), g.data_ptr<float>() + g.numel());
  }
  return out;
}

std::vector<float> flatten_values(const std::vector<at::Tensor>& params) {
  std::vector<float> out;
  for (const auto& p : params) {
    const at::Tensor v = p.detach().contiguous();
    out.insert(out.end(), v.data_ptr<float>(), v.data_ptr<float>() + v.numel());
  }
  return out;
}

GradientBucketOptions tiny_buckets() {
  GradientBucketOptions o;
  o.first_bucket_bytes = 64;
  o.bucket_bytes = 256;
  return o;
}

// The single-process reference: full batch, the extra term at 1/world.
struct Reference {
  std::vector<float> first_grads;
  std::vector<float> final_params;
};

Reference single_process(int world) {
  auto params = make_parameters();
  torch::optim::Adam adam(params, torch::optim::AdamOptions(1e-2));
  Reference ref;
  for (int step = 0; step < kSteps; ++step) {
    adam.zero_grad();
    loss_of(params, inputs(), kExtraWeight / world).backward();
    if (step == 0) ref.first_grads = flatten_grads(params);
    adam.step();
  }
  ref.final_params = flatten_values(params);
  return ref;
}

// One rank, in a child process: rows [r*N/W, (r+1)*N/W) of the batch.
TEST(GradientBucketsRank, DISABLED_TrainOneRank) {
  const std::string out_dir = env_or("TODA_GB_OUT");
  ASSERT_FALSE(out_dir.empty()) << "run by GradientBucketsGroup only";
  RendezvousSpec spec;
  spec.rank = std::stoi(env_or("TODA_GB_RANK"));
  spec.world_size = std::stoi(env_or("TODA_GB_WORLD"));
  spec.port = std::stoi(env_or("TODA_GB_PORT"));
  spec.prefix = env_or("TODA_GB_PREFIX");
  spec.timeout = std::chrono::seconds(30);
  const bool tiny = env_or("TODA_GB_TINY") == "1";
  auto group = ProcessGroup::join(spec, CollectiveBackend::kGloo);

  auto params = make_parameters();
  GradientBuckets buckets(params, *group, tiny ? tiny_buckets() : GradientBucketOptions{});
  torch::optim::Adam adam(params, torch::optim::AdamOptions(1e-2));
  const std::int64_t per_rank = kSamples / spec.world_size;
  const at::Tensor x = inputs().narrow(0, spec.rank * per_rank, per_rank);
  std::vector<float> stats;
  for (int step = 0; step < kSteps; ++step) {
    adam.zero_grad();
    loss_of(params, x, spec.rank == 0 ? kExtraWeight : 0.0).backward();
    const auto t0 = std::chrono::steady_clock::now();
    buckets.wait();
    const double outside = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (step == 0) write_floats(out_dir + "/grads" + std::to_string(spec.rank), flatten_grads(params));
    adam.step();
    const auto& s = buckets.last_step();
    stats.insert(stats.end(), {float(s.buckets), float(s.launched_during_backward), float(s.bytes),
                               float(s.parameters_without_gradient), float(s.wait_seconds), float(outside)});
    // Bit-identical after every step: compare with rank 0's broadcast copy.
    std::vector<at::Tensor> flat;
    for (const auto& p : params) flat.push_back(p.detach().reshape({-1}));
    const at::Tensor mine = at::cat(flat);
    at::Tensor theirs = mine.clone();
    group->broadcast({theirs}, 0);
    ASSERT_TRUE(at::equal(mine, theirs)) << "rank " << spec.rank << " differs from rank 0 after step " << step;
  }
  write_floats(out_dir + "/params" + std::to_string(spec.rank), flatten_values(params));
  write_floats(out_dir + "/stats" + std::to_string(spec.rank), stats);
}

struct GroupRun {
  std::vector<std::vector<float>> grads, params, stats;
};

GroupRun run_group(int world, bool tiny, const ScratchDir& dir) {
  const auto rdv = server::allocate_group_rendezvous("127.0.0.1", "gb", tiny ? "tiny" : "default", 0, world);
  std::vector<client::ChildProcess> ranks;
  for (int r = 0; r < world; ++r) {
    ::setenv("TODA_GB_OUT", dir.path().c_str(), 1);
    ::setenv("TODA_GB_RANK", std::to_string(r).c_str(), 1);
    ::setenv("TODA_GB_WORLD", std::to_string(world).c_str(), 1);
    ::setenv("TODA_GB_PORT", std::to_string(rdv.port).c_str(), 1);
    ::setenv("TODA_GB_PREFIX", rdv.prefix.c_str(), 1);
    ::setenv("TODA_GB_TINY", tiny ? "1" : "0", 1);
    ranks.emplace_back(std::vector<std::string>{client::self_executable(),
                                                "--gtest_filter=GradientBucketsRank.DISABLED_TrainOneRank",
                                                "--gtest_also_run_disabled_tests"});
  }
  for (const char* name : {"TODA_GB_OUT", "TODA_GB_RANK", "TODA_GB_WORLD", "TODA_GB_PORT", "TODA_GB_PREFIX", "TODA_GB_TINY"})
    ::unsetenv(name);
  GroupRun run;
  for (int r = 0; r < world; ++r) {
    const auto code = ranks[static_cast<std::size_t>(r)].wait_for(std::chrono::seconds(120));
    EXPECT_EQ(code.value_or(-1), 0) << "rank " << r;
    if (code.value_or(-1) != 0) continue;
    run.grads.push_back(read_floats(dir.file("grads" + std::to_string(r))));
    run.params.push_back(read_floats(dir.file("params" + std::to_string(r))));
    run.stats.push_back(read_floats(dir.file("stats" + std::to_string(r))));
  }
  return run;
}

void expect_matches_reference(const GroupRun& run, int world) {
  ASSERT_EQ(run.grads.size(), static_cast<std::size_t>(world));
  const Reference ref = single_process(world);
  for (int r = 0; r < world; ++r) {
    const auto& g = run.grads[static_cast<std::size_t>(r)];
    ASSERT_EQ(g.size(), ref.first_grads.size());
    for (std::size_t i = 0; i < g.size(); ++i) {
      if (std::isnan(ref.first_grads[i])) {
        EXPECT_TRUE(std::isnan(g[i])) << "element " << i << ": the unused parameter got a gradient";
        continue;
      }
      EXPECT_NEAR(g[i], ref.first_grads[i], 1e-6 + 1e-5 * std::abs(ref.first_grads[i])) << "rank " << r << " element " << i;
    }
    // Bit-identical parameters on every rank.
    EXPECT_EQ(run.params[static_cast<std::size_t>(r)], run.params[0]) << "rank " << r;
  }
  // The data-parallel model follows the single-process one.
  for (std::size_t i = 0; i < ref.final_params.size(); ++i)
    EXPECT_NEAR(run.params[0][i], ref.final_params[i], 1e-5) << "parameter element " << i;
}

TEST(GradientBucketsGroup, TwoRanksWithTinyBucketsMatchTheFullBatchGradient) {
  ScratchDir dir("gb_tiny");
  const GroupRun run = run_group(2, true, dir);
  expect_matches_reference(run, 2);
  for (const auto& stats : run.stats) {
    ASSERT_EQ(stats.size(), static_cast<std::size_t>(6 * kSteps));
    for (int step = 0; step < kSteps; ++step) {
      const float* s = &stats[static_cast<std::size_t>(6 * step)];
      EXPECT_EQ(s[0], 6.f);  // the layout of BucketLayout.ReverseOrderWithCaps
      // Every bucket but the last (which holds the unused parameter) went out during backward.
      EXPECT_EQ(s[1], 5.f);
      EXPECT_EQ(s[2], float(4 * (7 + 5 + 128 + 16 + 256 + 16 + 16 + 1)));
      EXPECT_EQ(s[3], 1.f);  // the unused parameter
      EXPECT_GT(s[4], 0.f);
      EXPECT_LE(s[4], s[5] + 1e-4f);  // wait_seconds is time inside wait()
    }
  }
}

TEST(GradientBucketsGroup, ThreeRanksWithOneDefaultBucket) {
  ScratchDir dir("gb_default");
  const GroupRun run = run_group(3, false, dir);
  expect_matches_reference(run, 3);
  for (const auto& stats : run.stats) {
    EXPECT_EQ(stats[0], 1.f);
    EXPECT_EQ(stats[1], 0.f);  // the unused parameter holds the only bucket back until wait()
  }
}

TEST(BucketLayout, ReverseOrderWithCaps) {
  const auto layout = assign_gradient_buckets(make_parameters(), tiny_buckets());
  // Reverse order b3(4 B) | W3(64) b2(64) | W2(1024, over the cap: alone) | b1(64) | W1(512) | extra(20) unused(28)
  EXPECT_EQ(layout, (std::vector<std::vector<int>>{{7}, {6, 5}, {4}, {3}, {2}, {1, 0}}));
  EXPECT_EQ(assign_gradient_buckets(make_parameters(), {}), (std::vector<std::vector<int>>{{7, 6, 5, 4, 3, 2, 1, 0}}));
}

TEST(BucketLayout, SkipsFrozenParametersAndSplitsOnDtype) {
  auto params = make_parameters();
  params[3].set_requires_grad(false);
  params.push_back(at::ones({4}, at::kDouble).set_requires_grad(true));
  const auto layout = assign_gradient_buckets(params, {});
  EXPECT_EQ(layout, (std::vector<std::vector<int>>{{8}, {7, 6, 5, 4, 2, 1, 0}}));
}

TEST(BucketLayout, RejectsBadOptions) {
  GradientBucketOptions bad;
  bad.bucket_bytes = 0;
  EXPECT_THROW(assign_gradient_buckets(make_parameters(), bad), std::invalid_argument);
  bad = {};
  bad.first_bucket_bytes = -1;
  EXPECT_THROW(assign_gradient_buckets(make_parameters(), bad), std::invalid_argument);
  EXPECT_THROW(assign_gradient_buckets({at::Tensor()}, {}), std::invalid_argument);
}

class SingleRank : public ::testing::Test {
 protected:
  void SetUp() override {
    RendezvousSpec spec;
    spec.port = server::pick_free_port();
    spec.prefix = "single/";
    spec.timeout = std::chrono::seconds(20);
    group_ = ProcessGroup::join(spec, CollectiveBackend::kGloo);
  }
  std::unique_ptr<ProcessGroup> group_;
};

TEST_F(SingleRank, RejectsInvalidParameterLists) {
  auto params = make_parameters();
  EXPECT_THROW(GradientBuckets({params[2], params[2]}, *group_), std::invalid_argument);
  EXPECT_THROW(GradientBuckets({params[2] * 2}, *group_), std::invalid_argument);  // not a leaf
  EXPECT_THROW(GradientBuckets({at::ones({3})}, *group_), std::invalid_argument);  // nothing to train
}

TEST_F(SingleRank, AWorldOfOneKeepsTheLocalGradientAndRejectsADoubleBackward) {
  auto params = make_parameters();
  GradientBuckets buckets(params, *group_, tiny_buckets());
  loss_of(params, inputs(), kExtraWeight).backward();
  const std::vector<float> local = flatten_grads(params);
  buckets.wait();
  const std::vector<float> synced = flatten_grads(params);
  ASSERT_EQ(local.size(), synced.size());
  for (std::size_t i = 0; i < local.size(); ++i)
    if (!std::isnan(local[i])) {
      EXPECT_EQ(local[i], synced[i]) << i;
    }
  EXPECT_TRUE(std::isnan(synced.front()));  // the unused parameter's grad stays undefined

  loss_of(params, inputs(), kExtraWeight).backward();
  try {
    loss_of(params, inputs(), kExtraWeight).backward();
    ADD_FAILURE() << "a second backward before wait() must throw";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("second gradient before wait()"), std::string::npos) << e.what();
  }
  buckets.wait();  // recovers: the next step starts clean
  for (auto& p : params) p.mutable_grad() = at::Tensor();
  loss_of(params, inputs(), kExtraWeight).backward();
  buckets.wait();
  EXPECT_EQ(buckets.last_step().launched_during_backward, 5);
}

}  // namespace
}  // namespace toda::worker
