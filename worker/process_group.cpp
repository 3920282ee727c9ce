#include "worker/process_group.h"

#include <spdlog/spdlog.h>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#ifdef TODA_WITH_CUDA
#include <c10/cuda/CUDAFunctions.h>
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

#include <atomic>
#include <condition_variable>
#include <future>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>

namespace toda::worker {

namespace {
std::atomic<int> g_wedged_groups{0};
constexpr auto kInterruptPoll = std::chrono::milliseconds(100);
// How long a wait goes on after the interrupt turned true: healthy peers
// that leave an aborted attempt close their connections, and the
// collective then fails on its own without wedging the group.
constexpr auto kInterruptGrace = std::chrono::seconds(3);

// Whether `interrupt` has been true for kInterruptGrace.
class InterruptClock {
 public:
  explicit InterruptClock(const std::function<bool()>& interrupt) : interrupt_(interrupt) {}
  bool expired() {
    if (!since_) {
      if (!interrupt_()) return false;
      since_ = std::chrono::steady_clock::now();
    }
    return std::chrono::steady_clock::now() - *since_ >= kInterruptGrace;
  }

 private:
  const std::function<bool()>& interrupt_;
  std::optional<std::chrono::steady_clock::time_point> since_;
};
}  // namespace

bool process_has_wedged_group() { return g_wedged_groups.load() > 0; }

CollectiveBackend parse_collective_backend(const std::string& name) {
  if (name == "gloo") return CollectiveBackend::kGloo;
  if (name == "nccl") return CollectiveBackend::kNccl;
  throw std::invalid_argument("unknown collective backend '" + name + "' (expected gloo or nccl)");
}

const char* to_string(CollectiveBackend backend) {
  return backend == CollectiveBackend::kGloo ? "gloo" : "nccl";
}

namespace {

// Counts one more wedged group of this process, and says so.
void count_wedged_group(int rank, const char* what) {
  ++g_wedged_groups;
  spdlog::warn("process group: rank {} left a blocked {} (interrupted); the group is wedged and will not be reused",
               rank, what);
}

// Set by the first interrupted wait of a group; the group is then wedged.
struct WedgeState {
  std::atomic<bool> wedged{false};
  void mark(int rank, const char* what) {
    if (!wedged.exchange(true)) count_wedged_group(rank, what);
  }
};

struct CompletionSignal {
  std::mutex mutex;
  std::condition_variable done_cv;
  bool done = false;
};

class C10dPending final : public PendingCollective {
 public:
  C10dPending(c10::intrusive_ptr<c10d::Work> work, std::function<bool()> interrupt, std::shared_ptr<WedgeState> wedge,
              int rank)
      : work_(std::move(work)), interrupt_(std::move(interrupt)), wedge_(std::move(wedge)), rank_(rank) {}
  void wait() override {
    if (interrupt_) wait_interruptibly();
    if (!work_->wait()) throw std::runtime_error("collective did not complete");
  }

 private:
  // Until the work's future completes (also with an error) or interrupt_ has
  // said stop for kInterruptGrace; a completion wakes the wait at once.
  void wait_interruptibly() {
    auto signal = std::make_shared<CompletionSignal>();
    work_->getFuture()->addCallback([signal](c10::ivalue::Future&) {
      {
        const std::lock_guard<std::mutex> lock(signal->mutex);
        signal->done = true;
      }
      signal->done_cv.notify_all();
    });
    InterruptClock clock(interrupt_);
    std::unique_lock<std::mutex> lock(signal->mutex);
    while (!signal->done_cv.wait_for(lock, kInterruptPoll, [&] { return signal->done; })) {
      if (clock.expired()) {
        wedge_->mark(rank_, "collective");
        throw CollectiveInterrupted("collective interrupted while waiting for the other ranks (attempt aborted or worker stopping)");
      }
    }
  }

  c10::intrusive_ptr<c10d::Work> work_;
  std::function<bool()> interrupt_;
  std::shared_ptr<WedgeState> wedge_;
  int rank_;
};

class C10dProcessGroup final : public ProcessGroup {
 public:
  C10dProcessGroup(c10::intrusive_ptr<c10d::Backend> backend, CollectiveBackend kind, int rank,
                   int world_size, std::function<bool()> interrupt)
      : backend_(std::move(backend)),
        kind_(kind),
        rank_(rank),
        world_size_(world_size),
        // NCCL's collectives do not block the host: nothing to interrupt.
        interrupt_(kind == CollectiveBackend::kGloo ? std::move(interrupt) : std::function<bool()>{}) {}

  ~C10dProcessGroup() override {
    if (wedge_->wedged) {
      // A Gloo thread is still blocked on a peer; destroying the backend
      // would wait for it until the timeout. Left to the process's exit.
      (void)backend_.release();
      return;
    }
    try {
      backend_->shutdown();  // NCCL: tears communicators down cleanly
    } catch (const std::exception& e) {
      spdlog::warn("process group: shutdown of rank {} failed: {}", rank_, e.what());
    }
  }

  int rank() const override { return rank_; }
  int world_size() const override { return world_size_; }
  CollectiveBackend backend() const override { return kind_; }

  std::unique_ptr<PendingCollective> all_reduce_sum_async(std::vector<at::Tensor> tensors) override {
    if (tensors.empty()) throw std::invalid_argument("all_reduce_sum: no tensors");
    if (tensors.size() == 1) {
      c10d::AllreduceOptions options;
      options.reduceOp = c10d::ReduceOp::SUM;
      return pending(backend_->allreduce(tensors, options));
    }
    // Several tensors of one dtype travel as one coalesced collective.
    for (const auto& t : tensors)
      if (t.scalar_type() != tensors.front().scalar_type() || t.device() != tensors.front().device())
        throw std::invalid_argument("all_reduce_sum: tensors must share dtype and device");
    c10d::AllreduceCoalescedOptions options;
    options.reduceOp = c10d::ReduceOp::SUM;
    return pending(backend_->allreduce_coalesced(tensors, options));
  }

  void broadcast(std::vector<at::Tensor> tensors, int root) override {
    c10d::BroadcastOptions options;
    options.rootRank = root;
    pending(backend_->broadcast(tensors, options))->wait();
  }

  void barrier() override { pending(backend_->barrier())->wait(); }

 private:
  std::unique_ptr<PendingCollective> pending(c10::intrusive_ptr<c10d::Work> work) {
    if (wedge_->wedged) throw CollectiveInterrupted("the process group is wedged by an interrupted collective");
    return std::make_unique<C10dPending>(std::move(work), interrupt_, wedge_, rank_);
  }

  c10::intrusive_ptr<c10d::Backend> backend_;
  CollectiveBackend kind_;
  int rank_;
  int world_size_;
  std::function<bool()> interrupt_;
  std::shared_ptr<WedgeState> wedge_ = std::make_shared<WedgeState>();
};

void validate(const RendezvousSpec& spec) {
  if (spec.world_size < 1) throw std::invalid_argument("rendezvous: world_size must be >= 1");
  if (spec.rank < 0 || spec.rank >= spec.world_size)
    throw std::invalid_argument("rendezvous: rank " + std::to_string(spec.rank) +
                                " outside [0, " + std::to_string(spec.world_size) + ")");
  if (spec.port < 1 || spec.port > 65535)
    throw std::invalid_argument("rendezvous: port " + std::to_string(spec.port) + " outside 1..65535");
  if (spec.host.empty()) throw std::invalid_argument("rendezvous: empty host");
}

// The rendezvous itself: rank 0's store, every rank's connection to it, and
// the backend's connections to the other ranks; blocks until all arrive.
c10::intrusive_ptr<c10d::Backend> connect(const RendezvousSpec& spec, CollectiveBackend backend, int cuda_device) {
  c10d::TCPStoreOptions store_options;
  store_options.port = static_cast<std::uint16_t>(spec.port);
  store_options.isServer = spec.rank == 0;
  store_options.numWorkers = static_cast<std::size_t>(spec.world_size);
  store_options.waitWorkers = true;
  store_options.timeout = spec.timeout;
  auto tcp_store = c10::make_intrusive<c10d::TCPStore>(spec.host, store_options);
  c10::intrusive_ptr<c10d::Store> store =
      c10::make_intrusive<c10d::PrefixStore>(spec.prefix, tcp_store);

  c10::intrusive_ptr<c10d::Backend> pg;
  if (backend == CollectiveBackend::kGloo) {
    auto options = c10d::ProcessGroupGloo::Options::create(spec.timeout);
    options->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(spec.host));
    pg = c10::make_intrusive<c10d::ProcessGroupGloo>(store, spec.rank, spec.world_size, options);
  } else {
#ifdef TODA_WITH_CUDA
    if (cuda_device < 0) throw std::invalid_argument("nccl process group needs a CUDA device");
    c10::cuda::set_device(static_cast<c10::DeviceIndex>(cuda_device));
    auto options = c10d::ProcessGroupNCCL::Options::create();
    options->timeout = spec.timeout;
    pg = c10::make_intrusive<c10d::ProcessGroupNCCL>(store, spec.rank, spec.world_size, options);
#else
    throw std::runtime_error("toda was built without CUDA: the nccl backend is unavailable");
#endif
  }
  return pg;
}

// connect() on its own thread, asked `interrupt` every 100 ms. An interrupt
// that lasts kInterruptGrace
// leaves that thread behind (it ends at the store's timeout) and counts as a
// wedged group: rank 0's store may be holding the port.
c10::intrusive_ptr<c10d::Backend> connect_interruptibly(const RendezvousSpec& spec, CollectiveBackend backend,
                                                        int cuda_device) {
  auto task = std::make_shared<std::packaged_task<c10::intrusive_ptr<c10d::Backend>()>>(
      [spec, backend, cuda_device] { return connect(spec, backend, cuda_device); });
  std::future<c10::intrusive_ptr<c10d::Backend>> joined = task->get_future();
  std::thread([task] { (*task)(); }).detach();
  InterruptClock clock(spec.interrupt);
  while (joined.wait_for(kInterruptPoll) != std::future_status::ready) {
    if (clock.expired()) {
      count_wedged_group(spec.rank, "rendezvous");  // no group object exists yet
      throw CollectiveInterrupted("rendezvous interrupted while waiting for the other ranks (attempt aborted or worker stopping)");
    }
  }
  return joined.get();
}

}  // namespace

std::unique_ptr<ProcessGroup> ProcessGroup::join(const RendezvousSpec& spec, CollectiveBackend backend,
                                                 int cuda_device) {
  validate(spec);
  // NCCL groups rendezvous on the caller's thread, as before (connect()
  // sets the caller's CUDA device); only Gloo's wait is interruptible.
  const bool interruptible = spec.interrupt && backend == CollectiveBackend::kGloo;
  c10::intrusive_ptr<c10d::Backend> pg =
      interruptible ? connect_interruptibly(spec, backend, cuda_device) : connect(spec, backend, cuda_device);
  spdlog::info("process group: rank {}/{} joined via {} ({}:{} prefix '{}')", spec.rank,
               spec.world_size, to_string(backend), spec.host, spec.port, spec.prefix);
  return std::make_unique<C10dProcessGroup>(std::move(pg), backend, spec.rank, spec.world_size, spec.interrupt);
}

}  // namespace toda::worker
