#include "worker/gradient_buckets.h"

#include <ATen/ops/zeros.h>
#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/function_hook.h>
#include <torch/csrc/autograd/variable.h>

#include <chrono>
#include <mutex>
#include <stdexcept>
#include <string>
#include <unordered_set>

namespace toda::worker {

std::vector<std::vector<int>> assign_gradient_buckets(const std::vector<at::Tensor>& parameters,
                                                      const GradientBucketOptions& options) {
  if (options.bucket_bytes <= 0 || options.first_bucket_bytes <= 0)
    throw std::invalid_argument("gradient buckets: bucket_bytes and first_bucket_bytes must be > 0");
  std::vector<std::vector<int>> buckets;
  std::int64_t filled = 0;
  at::ScalarType dtype = at::kFloat;
  at::Device device = at::kCPU;
  for (int i = static_cast<int>(parameters.size()) - 1; i >= 0; --i) {
    const at::Tensor& p = parameters[static_cast<std::size_t>(i)];
    if (!p.defined()) throw std::invalid_argument("gradient buckets: parameter " + std::to_string(i) + " is undefined");
    if (!p.requires_grad()) continue;
    const std::int64_t bytes = p.numel() * static_cast<std::int64_t>(p.element_size());
    // The open bucket is buckets.back(); the first one has the smaller cap.
    const std::int64_t cap = buckets.size() == 1 ? options.first_bucket_bytes : options.bucket_bytes;
    const bool open = !buckets.empty() && !buckets.back().empty();
    const bool fits = open && filled + bytes <= cap && p.scalar_type() == dtype && p.device() == device;
    if (!fits) {
      buckets.emplace_back();
      filled = 0;
      dtype = p.scalar_type();
      device = p.device();
    }
    buckets.back().push_back(i);
    filled += bytes;
  }
  return buckets;
}

struct GradientBuckets::State {
  struct Slot {
    int bucket = -1;
    std::int64_t offset = 0;  // in elements, inside the bucket's flat buffer
    bool ready = false;       // its gradient was copied this step
  };
  struct Bucket {
    std::vector<int> parameters;
    at::Tensor flat;
    int pending = 0;  // parameters still to arrive this step
    std::unique_ptr<PendingCollective> work;
  };

  ProcessGroup* group = nullptr;
  std::vector<at::Tensor> parameters;
  std::vector<Slot> slots;  // one per parameter (bucket -1: not trained)
  std::vector<Bucket> buckets;
  std::vector<std::vector<int>> layout;
  std::vector<std::shared_ptr<torch::autograd::Node>> accumulators;
  std::vector<std::uintptr_t> hook_keys;
  at::Device device = at::kCPU;

  std::mutex mutex;
  int next_launch = 0;  // buckets [0, next_launch) are in flight
  GradientSyncStats stats;

  void launch_ready_locked() {
    while (next_launch < static_cast<int>(buckets.size()) &&
           buckets[static_cast<std::size_t>(next_launch)].pending == 0) {
      Bucket& b = buckets[static_cast<std::size_t>(next_launch)];
      b.work = group->all_reduce_sum_async({b.flat});
      ++next_launch;
    }
  }

  void mark_ready(int index) {
    std::lock_guard<std::mutex> lock(mutex);
    Slot& slot = slots[static_cast<std::size_t>(index)];
    if (slot.ready)
      throw std::logic_error("gradient buckets: parameter " + std::to_string(index) +
                             " received a second gradient before wait() (two backward passes in one step?)");
    const at::Tensor& p = parameters[static_cast<std::size_t>(index)];
    const at::Tensor& grad = p.grad();
    Bucket& bucket = buckets[static_cast<std::size_t>(slot.bucket)];
    at::Tensor view = bucket.flat.narrow(0, slot.offset, p.numel()).view(p.sizes());
    if (grad.defined()) {
      if (grad.is_sparse()) throw std::invalid_argument("gradient buckets: sparse gradients are not supported");
      view.copy_(grad);
    } else {
      view.zero_();
    }
    slot.ready = true;
    if (--bucket.pending == 0) launch_ready_locked();
  }
};

namespace {

// Runs after a parameter's AccumulateGrad node, i.e. once its .grad holds
// this backward pass's gradient.
class ReadyHook final : public torch::autograd::FunctionPostHook {
 public:
  ReadyHook(GradientBuckets::State* state, int index) : state_(state), index_(index) {}
  torch::autograd::variable_list operator()(const torch::autograd::variable_list& outputs,
                                            const torch::autograd::variable_list& /*inputs*/) override {
    state_->mark_ready(index_);
    return outputs;
  }

 private:
  GradientBuckets::State* state_;
  int index_;
};

}  // namespace

GradientBuckets::GradientBuckets(const std::vector<at::Tensor>& parameters, ProcessGroup& group,
                                 GradientBucketOptions options)
    : state_(std::make_unique<State>()) {
  State& s = *state_;
  s.group = &group;
  s.parameters = parameters;
  s.layout = assign_gradient_buckets(parameters, options);
  if (s.layout.empty()) throw std::invalid_argument("gradient buckets: no parameter requires grad");
  std::unordered_set<const void*> seen;
  for (std::size_t i = 0; i < parameters.size(); ++i) {
    const at::Tensor& p = parameters[i];
    if (!p.requires_grad()) continue;
    if (!seen.insert(p.unsafeGetTensorImpl()).second)
      throw std::invalid_argument("gradient buckets: parameter " + std::to_string(i) + " is listed twice");
    if (!p.is_leaf()) throw std::invalid_argument("gradient buckets: parameter " + std::to_string(i) + " is not a leaf");
    if (p.layout() != at::kStrided)
      throw std::invalid_argument("gradient buckets: parameter " + std::to_string(i) + " is not dense");
    if (group.backend() == CollectiveBackend::kNccl && !p.is_cuda())
      throw std::invalid_argument("gradient buckets: nccl needs CUDA parameters; parameter " +
                                  std::to_string(i) + " is on " + p.device().str());
  }
  s.device = parameters[static_cast<std::size_t>(s.layout.front().front())].device();
  s.slots.resize(parameters.size());
  for (std::size_t b = 0; b < s.layout.size(); ++b) {
    State::Bucket bucket;
    bucket.parameters = s.layout[b];
    std::int64_t elements = 0;
    for (int index : bucket.parameters) {
      auto& slot = s.slots[static_cast<std::size_t>(index)];
      slot.bucket = static_cast<int>(b);
      slot.offset = elements;
      elements += parameters[static_cast<std::size_t>(index)].numel();
    }
    const at::Tensor& first = parameters[static_cast<std::size_t>(bucket.parameters.front())];
    bucket.flat = at::zeros({elements}, first.options().requires_grad(false));
    bucket.pending = static_cast<int>(bucket.parameters.size());
    s.buckets.push_back(std::move(bucket));
  }
  for (std::size_t i = 0; i < parameters.size(); ++i) {
    if (s.slots[i].bucket < 0) continue;
    auto accumulator = torch::autograd::impl::grad_accumulator(parameters[i]);
    if (!accumulator) throw std::invalid_argument("gradient buckets: parameter " + std::to_string(i) + " has no grad accumulator");
    s.hook_keys.push_back(accumulator->add_post_hook(std::make_unique<ReadyHook>(&s, static_cast<int>(i))));
    s.accumulators.push_back(std::move(accumulator));
  }
}

GradientBuckets::~GradientBuckets() {
  for (std::size_t i = 0; i < state_->accumulators.size(); ++i)
    state_->accumulators[i]->del_post_hook(state_->hook_keys[i]);
  // Collectives still in flight write into the flat buffers: let them end.
  for (auto& b : state_->buckets) {
    if (!b.work) continue;
    try {
      b.work->wait();
    } catch (...) {
    }
  }
}

void GradientBuckets::wait() {
  State& s = *state_;
  const auto start = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(s.mutex);
  GradientSyncStats stats;
  stats.buckets = static_cast<int>(s.buckets.size());
  stats.launched_during_backward = s.next_launch;

  // Usage counts: 1 where this rank produced the gradient. Reduced with the
  // buckets so every rank decides the same way about unused parameters.
  std::vector<float> used_local(s.parameters.size(), 0.f);
  for (std::size_t i = 0; i < s.slots.size(); ++i)
    if (s.slots[i].bucket >= 0 && s.slots[i].ready) used_local[i] = 1.f;

  std::exception_ptr failure;
  try {
    for (auto& bucket : s.buckets) {  // the rest, zero-filling what did not arrive
      if (bucket.pending == 0) continue;
      for (int index : bucket.parameters) {
        auto& slot = s.slots[static_cast<std::size_t>(index)];
        if (slot.ready) continue;
        bucket.flat.narrow(0, slot.offset, s.parameters[static_cast<std::size_t>(index)].numel()).zero_();
      }
      bucket.pending = 0;
    }
    s.launch_ready_locked();
    at::Tensor used = at::zeros({static_cast<std::int64_t>(used_local.size())}, at::kFloat);
    std::copy(used_local.begin(), used_local.end(), used.data_ptr<float>());
    used = used.to(s.device);
    s.group->all_reduce_sum({used});
    const at::Tensor used_cpu = used.cpu();
    const float* used_by = used_cpu.data_ptr<float>();

    const double world = static_cast<double>(s.group->world_size());
    for (auto& bucket : s.buckets) {
      bucket.work->wait();
      bucket.work.reset();
      bucket.flat.div_(world);
      stats.bytes += bucket.flat.numel() * static_cast<std::int64_t>(bucket.flat.element_size());
      for (int index : bucket.parameters) {
        at::Tensor& p = s.parameters[static_cast<std::size_t>(index)];
        if (used_by[index] == 0.f) {
          ++stats.parameters_without_gradient;
          continue;
        }
        const auto& slot = s.slots[static_cast<std::size_t>(index)];
        const at::Tensor averaged = bucket.flat.narrow(0, slot.offset, p.numel()).view(p.sizes());
        at::Tensor& grad = p.mutable_grad();
        if (grad.defined())
          grad.copy_(averaged);
        else
          grad = averaged.clone();
      }
    }
  } catch (...) {
    failure = std::current_exception();
  }
  // Reset for the next step, whatever happened.
  for (auto& bucket : s.buckets) {
    if (bucket.work) {
      try {
        bucket.work->wait();
      } catch (...) {
      }
      bucket.work.reset();
    }
    bucket.pending = static_cast<int>(bucket.parameters.size());
  }
  for (auto& slot : s.slots) slot.ready = false;
  s.next_launch = 0;
  stats.wait_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  s.stats = stats;
  if (failure) {
    try {
      std::rethrow_exception(failure);
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("gradient buckets: all-reduce failed: ") + e.what());
    }
  }
}

const GradientSyncStats& GradientBuckets::last_step() const { return state_->stats; }

const std::vector<std::vector<int>>& GradientBuckets::layout() const { return state_->layout; }

}  // namespace toda::worker
