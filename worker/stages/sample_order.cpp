#include "worker/stages/sample_order.h"

#include <stdexcept>
#include <string>

#include "augment/random_draws.h"
#include "augment/sample_seed.h"

namespace toda::stages {

void validate_sample_order(const SampleOrder& order) {
  if (order.global_batch <= 0)
    throw std::invalid_argument("sample order: batch_size must be positive, got " +
                                std::to_string(order.global_batch));
  if (order.world_size <= 0)
    throw std::invalid_argument("sample order: world_size must be positive, got " + std::to_string(order.world_size));
  if (order.rank < 0 || order.rank >= order.world_size)
    throw std::invalid_argument("sample order: rank " + std::to_string(order.rank) + " is outside [0, " +
                                std::to_string(order.world_size) + ")");
  if (order.global_batch % order.world_size != 0)
    throw std::invalid_argument("sample order: the global batch_size " + std::to_string(order.global_batch) +
                                " is not a multiple of the world size " + std::to_string(order.world_size));
  if (order.dataset_size < static_cast<std::size_t>(order.global_batch))
    throw std::invalid_argument("sample order: " + std::to_string(order.dataset_size) +
                                " samples per epoch are fewer than one global batch of " +
                                std::to_string(order.global_batch));
}

std::int64_t steps_per_epoch(const SampleOrder& order) {
  validate_sample_order(order);
  return static_cast<std::int64_t>(order.dataset_size / static_cast<std::size_t>(order.global_batch));
}

std::vector<std::uint64_t> epoch_permutation(std::uint64_t seed, std::uint64_t epoch, std::size_t size) {
  // One stream per (seed, epoch); the sample index slot is unused (0).
  augment::SampleRng rng = augment::make_sample_rng(seed, epoch, 0, augment::SeedPurpose::kSampleOrder);
  const std::vector<std::int64_t> perm = augment::random_permutation(static_cast<std::int64_t>(size), rng);
  return {perm.begin(), perm.end()};
}

std::vector<std::uint64_t> rank_batch_indices(const std::vector<std::uint64_t>& permutation, std::int64_t step_in_epoch,
                                              const SampleOrder& order) {
  validate_sample_order(order);
  if (permutation.size() != order.dataset_size)
    throw std::invalid_argument("sample order: the permutation has " + std::to_string(permutation.size()) +
                                " entries for a dataset of " + std::to_string(order.dataset_size));
  const std::int64_t steps = steps_per_epoch(order);
  if (step_in_epoch < 0 || step_in_epoch >= steps)
    throw std::invalid_argument("sample order: step " + std::to_string(step_in_epoch) + " is outside the epoch's " +
                                std::to_string(steps) + " steps");
  const std::size_t g = static_cast<std::size_t>(order.global_batch);
  const std::size_t per_rank = g / static_cast<std::size_t>(order.world_size);
  const std::size_t begin = static_cast<std::size_t>(step_in_epoch) * g + static_cast<std::size_t>(order.rank) * per_rank;
  return {permutation.begin() + static_cast<std::ptrdiff_t>(begin),
          permutation.begin() + static_cast<std::ptrdiff_t>(begin + per_rank)};
}

std::vector<std::uint64_t> rank_batch_indices(std::uint64_t seed, std::uint64_t epoch, std::int64_t step_in_epoch,
                                              const SampleOrder& order) {
  validate_sample_order(order);
  return rank_batch_indices(epoch_permutation(seed, epoch, order.dataset_size), step_in_epoch, order);
}

}  // namespace toda::stages
