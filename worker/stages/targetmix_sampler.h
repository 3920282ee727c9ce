// The stage-1 sample source of TODA (TargetMix) and of its stage-1
// baselines: the teacher's training set built from labelled source scans
// (D_S) and the labelled target scans (D_TL).
//
//   kSourceOnly:  N = N_s; sample i is source[i] through the pipeline.
//   kTargetOnly:  N = N_tl; sample i is target[i] through the pipeline.
//   kCoTraining:  N = N_s + N_tl; index i < N_s is source[i], else
//                 target[i - N_s]; never mixed.
//   kMix:         N = N_s + N_tl (the reference's dataset length). With
//                 probability p_mix, sample i is the pipeline's mixing op
//                 (target_mix, or point_cutmix for the SSDA3D baseline) on
//                 primary = source[i mod N_s] (LDM-converted when the
//                 pipeline has an ldm op) and partner = target[i mod N_tl];
//                 otherwise it is the unmixed sample of index i, chosen as
//                 kCoTraining does (or always the converted source, the
//                 paper's reading, with unmixed_by_index = false).
//
// The pipelines are derived from one stage-1 YAML (configs/augment/
// stage1_*.yaml): the mixed sample runs it with the mixing op's probability
// forced to 1 (the decision is the sampler's, so the rate is exactly
// p_mix); an unmixed sample runs it without the mixing op and without the
// partner; a target scan additionally skips ldm (it already is in the
// target's geometry). Table V's variants are switches on that YAML
// (Stage1PipelineSwitches): ldm on/off (Matching), enhanced (Enhanced Mix
// Strategy) and polar_mix (PolarMix's single 180-degree sector).
//
// Guarantees:
//  - sample(epoch, index) is a pure function of (construction arguments,
//    epoch, index): the mix decision is one uniform01 from the stream
//    sample_seed(seed, epoch, index, kTargetMix) ^ kStage1MixSalt, and the
//    pipeline runs with SampleKey{seed, epoch, index}. Thread-safe.
//  - A sample whose pipeline output holds no points is rebuilt from the
//    next key (index + attempt * size(), up to 8 attempts) and otherwise
//    throws std::runtime_error naming the index: an empty scan never
//    reaches the trainer.
//  - Construction validates everything: empty frame lists a variant needs,
//    p_mix outside [0, 1], kMix without a mixing op, two mixing ops
//    (std::invalid_argument naming the pipeline file).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "augment/augment_pipeline.h"
#include "augment/data/frame.h"
#include "augment/pipeline_config.h"
#include "worker/stages/sample_source.h"

namespace toda::stages {

enum class Stage1Variant { kSourceOnly, kTargetOnly, kCoTraining, kMix };
const char* to_string(Stage1Variant variant);  // "source_only", "target_only", "co_training", "mix"
// Inverse of to_string; throws std::invalid_argument listing the names.
Stage1Variant parse_stage1_variant(const std::string& name);

// Salt of the mix-decision stream, so that it never coincides with an op's.
constexpr std::uint64_t kStage1MixSalt = 0x5354414745314d58ULL;  // "STAGE1MX"

// Edits of a stage-1 pipeline for the ablations; unset means as written.
struct Stage1PipelineSwitches {
  std::optional<bool> ldm;        // false: drop the ldm op (Table V without Matching)
  std::optional<bool> enhanced;   // target_mix's Enhanced Mix Strategy
  std::optional<bool> polar_mix;  // target_mix as the original PolarMix
};

// The pipeline with the switches applied. Throws std::invalid_argument when
// a switch names an op the pipeline lacks (enhanced without target_mix,
// ldm: true without an ldm op).
toda::augment::PipelineConfig apply_stage1_switches(toda::augment::PipelineConfig config,
                                                    const Stage1PipelineSwitches& switches);

struct TargetMixSamplerOptions {
  Stage1Variant variant = Stage1Variant::kMix;
  std::uint64_t seed = 0;
  // The mix probability (P_tm, or the CutMix probability); unset takes the
  // mixing op's own probability from the YAML.
  std::optional<double> p_mix;
  bool unmixed_by_index = true;
};

enum class Stage1SampleKind { kMixed, kSource, kTarget };

using FrameList = std::shared_ptr<const std::vector<toda::data::Frame>>;

class TargetMixSampler : public SampleSource {
 public:
  // `source`: labelled source scans as loaded (not yet converted);
  // `labelled_target`: the labelled target scans. Either may be null or
  // empty when the variant does not read it.
  TargetMixSampler(toda::augment::PipelineConfig pipeline, FrameList source, FrameList labelled_target,
                   TargetMixSamplerOptions options);

  std::size_t size() const override;
  toda::data::Frame sample(std::uint64_t epoch, std::uint64_t index) const override;

  // What sample(epoch, index) is, without building it.
  Stage1SampleKind kind(std::uint64_t epoch, std::uint64_t index) const;
  double mix_probability() const { return p_mix_; }
  std::size_t source_count() const { return source_ ? source_->size() : 0; }
  std::size_t target_count() const { return target_ ? target_->size() : 0; }

 private:
  toda::data::Frame build(Stage1SampleKind kind, std::uint64_t epoch, std::uint64_t index,
                          std::uint64_t key_index) const;

  TargetMixSamplerOptions options_;
  FrameList source_;
  FrameList target_;
  double p_mix_ = 0;
  std::string origin_;
  std::unique_ptr<toda::augment::AugmentPipeline> mixed_;      // mixing op forced on
  std::unique_ptr<toda::augment::AugmentPipeline> source_one_;  // no mixing op, no partner
  std::unique_ptr<toda::augment::AugmentPipeline> target_one_;  // ... and no ldm
};

}  // namespace toda::stages
