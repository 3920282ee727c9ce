#include "worker/stages/targetmix_sampler.h"

#include <algorithm>
#include <stdexcept>
#include <utility>

#include "augment/pipeline_sample.h"
#include "augment/sample_seed.h"
#include "worker/stages/nonempty_sample.h"

namespace toda::stages {
namespace {

using toda::augment::InputSlot;
using toda::augment::OpConfig;
using toda::augment::OpType;
using toda::augment::PipelineConfig;


bool is_mixing_op(const OpConfig& op) { return op.type == OpType::kTargetMix || op.type == OpType::kPointCutMix; }

std::ptrdiff_t find_mixing_op(const PipelineConfig& config) {
  std::ptrdiff_t found = -1;
  for (std::size_t i = 0; i < config.ops.size(); ++i) {
    if (!is_mixing_op(config.ops[i])) continue;
    if (found >= 0) {
      throw std::invalid_argument(config.origin + ": a stage-1 pipeline may hold one mixing op (target_mix or "
                                                  "point_cutmix); ops[" + std::to_string(found) + "] and ops[" +
                                  std::to_string(i) + "] both mix");
    }
    found = static_cast<std::ptrdiff_t>(i);
  }
  return found;
}

double mixing_probability(const OpConfig& op) {
  if (op.type == OpType::kTargetMix) return std::get<toda::augment::TargetMixParams>(op.params).p_tm;
  return std::get<toda::augment::PointCutMixParams>(op.params).probability;
}

void force_mixing(OpConfig& op) {
  if (op.type == OpType::kTargetMix) {
    std::get<toda::augment::TargetMixParams>(op.params).p_tm = 1.0;
  } else {
    std::get<toda::augment::PointCutMixParams>(op.params).probability = 1.0;
  }
}

// The pipeline for one unmixed scan: no mixing op, every op on the primary
// only, and (for a target scan) no ldm.
PipelineConfig single_input(PipelineConfig config, bool keep_ldm) {
  std::vector<OpConfig> ops;
  for (auto& op : config.ops) {
    if (is_mixing_op(op)) continue;
    if (op.type == OpType::kLdm && !keep_ldm) continue;
    if (toda::augment::op_spec(op.type).two_inputs) {
      throw std::invalid_argument(config.origin + ": line " + std::to_string(op.line) + ": op " +
                                  toda::augment::op_spec(op.type).name +
                                  " reads a second frame; a stage-1 pipeline mixes only with target_mix or "
                                  "point_cutmix");
    }
    std::vector<InputSlot> slots;
    for (InputSlot s : op.apply_to)
      if (s == InputSlot::kPrimary) slots.push_back(s);
    if (slots.empty()) continue;  // a partner-only op has nothing to do here
    op.apply_to = std::move(slots);
    ops.push_back(std::move(op));
  }
  config.ops = std::move(ops);
  return config;
}

toda::augment::Sample as_sample(const toda::data::Frame& frame, toda::augment::Origin origin) {
  return toda::augment::make_sample(frame, origin);
}

}  // namespace

const char* to_string(Stage1Variant variant) {
  switch (variant) {
    case Stage1Variant::kSourceOnly: return "source_only";
    case Stage1Variant::kTargetOnly: return "target_only";
    case Stage1Variant::kCoTraining: return "co_training";
    case Stage1Variant::kMix: return "mix";
  }
  return "?";
}

Stage1Variant parse_stage1_variant(const std::string& name) {
  for (Stage1Variant v : {Stage1Variant::kSourceOnly, Stage1Variant::kTargetOnly, Stage1Variant::kCoTraining,
                          Stage1Variant::kMix}) {
    if (name == to_string(v)) return v;
  }
  throw std::invalid_argument("unknown stage-1 variant '" + name +
                              "' (expected source_only, target_only, co_training or mix)");
}

PipelineConfig apply_stage1_switches(PipelineConfig config, const Stage1PipelineSwitches& switches) {
  if (switches.ldm) {
    const bool has_ldm = std::any_of(config.ops.begin(), config.ops.end(),
                                     [](const OpConfig& op) { return op.type == OpType::kLdm; });
    if (*switches.ldm && !has_ldm) {
      throw std::invalid_argument(config.origin + ": ldm: true asks for LiDAR distribution matching, but the "
                                                  "pipeline has no ldm op");
    }
    if (!*switches.ldm) {
      config.ops.erase(std::remove_if(config.ops.begin(), config.ops.end(),
                                      [](const OpConfig& op) { return op.type == OpType::kLdm; }),
                       config.ops.end());
    }
  }
  if (switches.enhanced || switches.polar_mix) {
    bool found = false;
    for (auto& op : config.ops) {
      if (op.type != OpType::kTargetMix) continue;
      found = true;
      auto& p = std::get<toda::augment::TargetMixParams>(op.params);
      if (switches.enhanced) p.enhanced = *switches.enhanced;
      if (switches.polar_mix) p.polar_mix = *switches.polar_mix;
    }
    if (!found) {
      throw std::invalid_argument(config.origin + ": enhanced / polar_mix switch a target_mix op, and the "
                                                  "pipeline has none");
    }
  }
  return config;
}

TargetMixSampler::TargetMixSampler(PipelineConfig pipeline, FrameList source, FrameList labelled_target,
                                   TargetMixSamplerOptions options)
    : options_(options), source_(std::move(source)), target_(std::move(labelled_target)), origin_(pipeline.origin) {
  const bool has_source = source_ && !source_->empty();
  const bool has_target = target_ && !target_->empty();
  const std::string where = "stage-1 sampler (" + std::string(to_string(options_.variant)) + ", " + origin_ + ")";
  const bool needs_source = options_.variant != Stage1Variant::kTargetOnly;
  const bool needs_target = options_.variant != Stage1Variant::kSourceOnly;
  if (needs_source && !has_source) throw std::invalid_argument(where + ": no labelled source frames");
  if (needs_target && !has_target) throw std::invalid_argument(where + ": no labelled target frames");

  const std::ptrdiff_t mix_index = find_mixing_op(pipeline);
  if (options_.variant == Stage1Variant::kMix) {
    if (mix_index < 0) {
      throw std::invalid_argument(where + ": variant mix needs a target_mix or point_cutmix op in the pipeline");
    }
    p_mix_ = options_.p_mix ? *options_.p_mix : mixing_probability(pipeline.ops[mix_index]);
    if (!(p_mix_ >= 0.0 && p_mix_ <= 1.0)) {
      throw std::invalid_argument(where + ": the mix probability must be in [0, 1], got " + std::to_string(p_mix_));
    }
    PipelineConfig mixed = pipeline;
    force_mixing(mixed.ops[mix_index]);
    mixed_ = std::make_unique<toda::augment::AugmentPipeline>(std::move(mixed));
  } else if (options_.p_mix) {
    throw std::invalid_argument(where + ": p_mix is set, but variant " + to_string(options_.variant) +
                                " never mixes");
  }
  if (needs_source) {
    source_one_ = std::make_unique<toda::augment::AugmentPipeline>(single_input(pipeline, /*keep_ldm=*/true));
  }
  if (needs_target) {
    target_one_ = std::make_unique<toda::augment::AugmentPipeline>(single_input(pipeline, /*keep_ldm=*/false));
  }
}

std::size_t TargetMixSampler::size() const {
  switch (options_.variant) {
    case Stage1Variant::kSourceOnly: return source_->size();
    case Stage1Variant::kTargetOnly: return target_->size();
    case Stage1Variant::kCoTraining:
    case Stage1Variant::kMix: return source_->size() + target_->size();
  }
  return 0;
}

Stage1SampleKind TargetMixSampler::kind(std::uint64_t epoch, std::uint64_t index) const {
  if (index >= size()) {
    throw std::out_of_range("stage-1 sample index " + std::to_string(index) + " >= size " + std::to_string(size()));
  }
  switch (options_.variant) {
    case Stage1Variant::kSourceOnly: return Stage1SampleKind::kSource;
    case Stage1Variant::kTargetOnly: return Stage1SampleKind::kTarget;
    case Stage1Variant::kCoTraining:
      return index < source_->size() ? Stage1SampleKind::kSource : Stage1SampleKind::kTarget;
    case Stage1Variant::kMix: break;
  }
  toda::augment::SampleRng rng(toda::augment::sample_seed(options_.seed, epoch, index,
                                                          toda::augment::SeedPurpose::kTargetMix) ^
                               kStage1MixSalt);
  if (toda::augment::uniform01(rng) < p_mix_) return Stage1SampleKind::kMixed;
  if (!options_.unmixed_by_index || index < source_->size()) return Stage1SampleKind::kSource;
  return Stage1SampleKind::kTarget;
}

toda::data::Frame TargetMixSampler::build(Stage1SampleKind kind, std::uint64_t epoch, std::uint64_t index,
                                          std::uint64_t key_index) const {
  const toda::augment::SampleKey key{options_.seed, epoch, key_index};
  const std::size_t n_s = source_count();
  const std::size_t n_t = target_count();
  toda::augment::SampleInputs inputs;
  const toda::augment::AugmentPipeline* pipeline = nullptr;
  switch (kind) {
    case Stage1SampleKind::kMixed:
      inputs.primary = as_sample((*source_)[index % n_s], toda::augment::Origin::kSource);
      inputs.partner = as_sample((*target_)[index % n_t], toda::augment::Origin::kTarget);
      pipeline = mixed_.get();
      break;
    case Stage1SampleKind::kSource: {
      const std::size_t i = options_.variant == Stage1Variant::kMix ? index % n_s : index;
      inputs.primary = as_sample((*source_)[i], toda::augment::Origin::kSource);
      pipeline = source_one_.get();
      break;
    }
    case Stage1SampleKind::kTarget: {
      const std::size_t i = options_.variant == Stage1Variant::kTargetOnly ? index : (index - n_s) % n_t;
      inputs.primary = as_sample((*target_)[i], toda::augment::Origin::kTarget);
      pipeline = target_one_.get();
      break;
    }
  }
  return pipeline->run(std::move(inputs), key).sample.frame;
}

toda::data::Frame TargetMixSampler::sample(std::uint64_t epoch, std::uint64_t index) const {
  const Stage1SampleKind k = kind(epoch, index);
  return redraw_until_nonempty("stage-1", origin_, epoch, index, size(),
                               [&](std::uint64_t draw) { return build(k, epoch, index, draw); });
}

}  // namespace toda::stages
