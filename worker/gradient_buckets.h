// GradientBuckets: data-parallel gradient averaging that overlaps the
// all-reduce with the backward pass, as PyTorch's DistributedDataParallel
// reducer does.
//
// The trainable parameters are grouped, in reverse registration order (the
// order backward roughly produces their gradients in), into flat buckets of
// at most `bucket_bytes` (the first one `first_bucket_bytes`, so that
// communication starts early). An autograd hook on each parameter's
// gradient accumulator copies the accumulated .grad into its bucket slot; as
// soon as a bucket is complete its flat buffer is all-reduced asynchronously
// on the process group while backward continues.
//
// Guarantees:
// - Buckets are launched strictly in bucket order on every rank (a complete
//   bucket waits for its predecessors), so the collectives of all ranks
//   match one to one whatever order the gradients arrive in.
// - wait() (call it after backward, before clipping and the optimizer step)
//   launches what backward left, waits for every bucket, divides by the world
//   size and writes the averaged gradient into every parameter's .grad.
// - A parameter that received no gradient on a rank (unused this step)
//   contributes zeros there. A small all-reduced usage count decides, the
//   same way on every rank: if any rank produced its gradient, every rank's
//   .grad becomes the average; if none did, .grad is left as it is on every
//   rank (untouched, as DistributedDataParallel does).
// - Exposed communication (time spent blocked in wait()) is measured per
//   step in last_step().
//
// Not thread-safe against concurrent backward passes through the same
// parameters; the hooks are removed when the object is destroyed, which
// must not happen during a backward pass.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "worker/process_group.h"

namespace toda::worker {

struct GradientBucketOptions {
  std::int64_t bucket_bytes = 25 << 20;       // cap of every bucket after the first (DDP's 25 MiB)
  std::int64_t first_bucket_bytes = 1 << 20;  // cap of the first bucket (DDP's 1 MiB)
};

// What one step's synchronisation did.
struct GradientSyncStats {
  int buckets = 0;                    // buckets all-reduced
  int launched_during_backward = 0;   // of those, launched by the hooks before wait()
  std::int64_t bytes = 0;             // gradient bytes all-reduced (per rank)
  int parameters_without_gradient = 0;  // no rank produced a gradient for them this step
  double wait_seconds = 0;            // exposed all-reduce time: spent inside wait()
};

// The bucket layout: for each bucket, the indices (into `parameters`) it
// holds, in slot order. Parameters are taken in reverse order; a bucket is
// closed when the next parameter would exceed its cap (a parameter larger
// than the cap gets a bucket of its own) or changes dtype or device.
// Parameters that do not require grad are left out. Throws
// std::invalid_argument for non-positive caps or undefined tensors.
std::vector<std::vector<int>> assign_gradient_buckets(const std::vector<at::Tensor>& parameters,
                                                      const GradientBucketOptions& options);

class GradientBuckets {
 public:
  // Installs the hooks. `group` must outlive this object. Throws
  // std::invalid_argument when no parameter requires grad, a parameter
  // appears twice, is not a dense leaf, or (NCCL) is not on a CUDA device.
  GradientBuckets(const std::vector<at::Tensor>& parameters, ProcessGroup& group,
                  GradientBucketOptions options = {});
  ~GradientBuckets();
  GradientBuckets(const GradientBuckets&) = delete;
  GradientBuckets& operator=(const GradientBuckets&) = delete;

  // Completes this step's averaging (see the header comment). Throws
  // std::runtime_error when a collective fails; the buckets are reset for
  // the next step either way.
  void wait();

  const GradientSyncStats& last_step() const;
  const std::vector<std::vector<int>>& layout() const;

  struct State;

 private:
  std::unique_ptr<State> state_;
};

}  // namespace toda::worker
