// ProcessGroup: one trainer's membership in a data-parallel group, and the
// collectives it runs. NCCL on GPUs, Gloo on CPUs, both through LibTorch's
// c10d; the rendezvous is a c10d TCPStore hosted by rank 0.
//
// Each attempt at forming a group uses its own key prefix in the store
// (RendezvousSpec::prefix), so a group restarted after a failure never reads
// keys left by the previous attempt.
//
// Interrupts: neither c10d's Gloo backend nor its TCPStore can cancel a wait
// for a peer that stopped answering (a SIGSTOPped or partitioned rank): they
// block until RendezvousSpec::timeout. With RendezvousSpec::interrupt set,
// a Gloo group's rendezvous and its collectives wait in slices of 100 ms and ask
// it; when it has said yes (the coordinator aborted the attempt, the worker
// is stopping) for 3 s and the peers have not ended the wait themselves (a
// healthy peer leaving closes its connections, and the collective fails as
// usual), the wait ends with CollectiveInterrupted. The blocked
// Gloo thread cannot be stopped, so the group is then WEDGED: it is never
// destroyed (its destructor would block until the timeout, and rank 0's
// store keeps its port), and process_has_wedged_group() turns true; the
// worker should exit and let its supervisor (`toda up`, Kubernetes, Slurm)
// start it afresh, as torchrun's agent does with a hung group. NCCL groups
// are left as they were: their rendezvous waits until `timeout`, and NCCL's
// own watchdog handles NCCL hangs (its collectives do not block the host).
#pragma once

#include <ATen/core/Tensor.h>

#include <chrono>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace toda::worker {

enum class CollectiveBackend { kGloo, kNccl };

// "gloo" / "nccl" (case-sensitive). Throws std::invalid_argument otherwise.
CollectiveBackend parse_collective_backend(const std::string& name);
const char* to_string(CollectiveBackend backend);

struct RendezvousSpec {
  std::string host = "127.0.0.1";  // address of rank 0's TCPStore
  int port = 0;                    // TCPStore port, 1..65535
  std::string prefix;              // key namespace of this attempt, e.g. "exp-1/targetmix/g0/"
  int rank = 0;                    // in [0, world_size)
  int world_size = 1;              // >= 1
  std::chrono::milliseconds timeout{60000};  // rendezvous and collective timeout
  // Gloo only: asked every 100 ms while this rank waits for its peers (rendezvous,
  // collectives); true for 3 s ends the wait with CollectiveInterrupted.
  // Unset: wait until `timeout`. Called from the waiting thread; must not throw.
  std::function<bool()> interrupt;
};

// A rendezvous or collective wait ended by RendezvousSpec::interrupt.
class CollectiveInterrupted : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Whether an interrupted wait left a group of this process wedged (see above).
bool process_has_wedged_group();

// Completion handle of an asynchronous collective.
class PendingCollective {
 public:
  virtual ~PendingCollective() = default;
  // Blocks until the collective is done; throws if it failed or timed out.
  virtual void wait() = 0;
};

class ProcessGroup {
 public:
  // Joins the group described by `spec`; blocks until all ranks arrive or the
  // timeout passes (then throws). For kNccl, `cuda_device` is this rank's GPU.
  static std::unique_ptr<ProcessGroup> join(const RendezvousSpec& spec, CollectiveBackend backend,
                                            int cuda_device = -1);
  virtual ~ProcessGroup() = default;

  virtual int rank() const = 0;
  virtual int world_size() const = 0;
  virtual CollectiveBackend backend() const = 0;

  // Sums `tensors` element-wise across ranks, in place. The tensors must be
  // dense and contiguous, on the backend's device, and of one dtype; several
  // tensors are reduced as one coalesced collective.
  virtual std::unique_ptr<PendingCollective> all_reduce_sum_async(std::vector<at::Tensor> tensors) = 0;
  void all_reduce_sum(std::vector<at::Tensor> tensors) { all_reduce_sum_async(std::move(tensors))->wait(); }

  // Copies rank `root`'s tensors to every rank, in place.
  virtual void broadcast(std::vector<at::Tensor> tensors, int root) = 0;
  virtual void barrier() = 0;
};

}  // namespace toda::worker
