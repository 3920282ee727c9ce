// Deterministic per-sample random streams.
//
// Distributed augmenters must produce bit-identical batches no matter which
// worker builds a sample, or in which order. Every random draw for a sample
// therefore comes from a generator seeded by (experiment seed, epoch, sample
// index, purpose) alone, never from a worker-local or time-based source.
#pragma once

#include <cstdint>
#include <random>

namespace toda::augment {

// What a random stream is used for. Separate purposes get independent
// streams, so adding draws to one augmentation does not shift another's.
enum class SeedPurpose : std::uint64_t {
  kSampleOrder = 1,
  kGlobalAugment = 2,
  kTargetMix = 3,
  kPointMixUp = 4,
  kAdversarial = 5,
  kCutMix = 6,
  kSynthetic = 7,
  // The YAML augmentation pipeline's ops (augment/augment_pipeline.h); each
  // op's stream is further keyed by its stream number and input.
  kGtSampling = 8,
  kShuffle = 9,
  kRandomFlip = 10,
  kRandomRotation = 11,
  kRandomScaling = 12,
  kRandomTranslation = 13,
  kPipelineGate = 14,  // an op's apply-or-skip draw (its probability)
};

// SplitMix64's finaliser: a bijective 64-bit mix with full avalanche.
constexpr std::uint64_t mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// The seed of one sample's stream for one purpose.
constexpr std::uint64_t sample_seed(std::uint64_t experiment_seed, std::uint64_t epoch,
                                    std::uint64_t sample_index, SeedPurpose purpose) {
  std::uint64_t h = mix64(experiment_seed);
  h = mix64(h ^ epoch);
  h = mix64(h ^ sample_index);
  return mix64(h ^ static_cast<std::uint64_t>(purpose));
}

// The generator augmentations draw from. std::mt19937_64's output sequence is
// fixed by the C++ standard, so streams agree across compilers and machines.
using SampleRng = std::mt19937_64;

inline SampleRng make_sample_rng(std::uint64_t experiment_seed, std::uint64_t epoch,
                                 std::uint64_t sample_index, SeedPurpose purpose) {
  return SampleRng(sample_seed(experiment_seed, epoch, sample_index, purpose));
}

// Uniform double in [0, 1) from 53 random bits. std::uniform_real_distribution
// is implementation-defined; this is not, so every platform draws the same.
inline double uniform01(SampleRng& rng) {
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
}

}  // namespace toda::augment
