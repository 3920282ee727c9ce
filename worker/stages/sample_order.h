// The sample-order contract of every training stage: which samples each
// global step and each rank of a data-parallel group trains on. The
// single-process trainer and the distributed trainer workers both follow it,
// so that W ranks of a global batch G see exactly the samples one process
// would see with batch G.
//
// Guarantees:
//  - epoch_permutation(seed, epoch, n) is a permutation of [0, n), a pure,
//    portable function of (seed, epoch, n) (a Fisher-Yates shuffle driven by
//    augment/random_draws.h from a seed of augment/sample_seed.h), the same
//    on every platform and build.
//  - Global step s of an epoch takes permutation entries [s*G, (s+1)*G);
//    rank r of W takes the contiguous slice [r*G/W, (r+1)*G/W) of those.
//    The last incomplete global batch of an epoch is dropped, so an epoch
//    has floor(n / G) steps and a run epochs * floor(n / G).
//  - Every argument is checked: G > 0, W > 0, 0 <= r < W, G % W == 0, and
//    at least one full global batch (std::invalid_argument naming them).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace toda::stages {

struct SampleOrder {
  std::size_t dataset_size = 0;  // samples per epoch (SampleSource::size())
  int global_batch = 1;          // G, summed over ranks
  int rank = 0;                  // r
  int world_size = 1;            // W
};

// Throws std::invalid_argument unless the order is usable (see above).
void validate_sample_order(const SampleOrder& order);

// floor(dataset_size / global_batch).
std::int64_t steps_per_epoch(const SampleOrder& order);

// A seeded permutation of [0, size).
std::vector<std::uint64_t> epoch_permutation(std::uint64_t seed, std::uint64_t epoch, std::size_t size);

// The sample indices rank `order.rank` trains on at step `step_in_epoch`
// (0-based within the epoch) of `permutation` (that epoch's permutation):
// G / W indices, in permutation order.
std::vector<std::uint64_t> rank_batch_indices(const std::vector<std::uint64_t>& permutation, std::int64_t step_in_epoch,
                                              const SampleOrder& order);

// The same, building the epoch's permutation itself.
std::vector<std::uint64_t> rank_batch_indices(std::uint64_t seed, std::uint64_t epoch, std::int64_t step_in_epoch,
                                              const SampleOrder& order);

}  // namespace toda::stages
