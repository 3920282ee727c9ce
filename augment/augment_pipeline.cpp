#include "augment/augment_pipeline.h"

#include <spdlog/spdlog.h>

#include <stdexcept>

#include "augment/data/dataset.h"

namespace toda::augment {

namespace {

std::uint64_t keyed_seed(const SampleKey& key, SeedPurpose purpose, std::uint64_t stream, InputSlot slot) {
  const std::uint64_t base = sample_seed(key.experiment_seed, key.epoch, key.index, purpose);
  return mix64(mix64(base ^ stream) ^ static_cast<std::uint64_t>(slot));
}

std::string op_label(const PipelineConfig& config, std::size_t i) {
  return config.origin + ": ops[" + std::to_string(i) + "] (" + op_spec(config.ops[i].type).name + ")";
}

// Rethrows the current exception with `prefix`, keeping its type.
[[noreturn]] void rethrow_with(const std::string& prefix) {
  try {
    throw;
  } catch (const toda::data::DatasetError& e) {
    throw toda::data::DatasetError(prefix + e.what());
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(prefix + e.what());
  } catch (const std::out_of_range& e) {
    throw std::out_of_range(prefix + e.what());
  } catch (const std::logic_error& e) {
    throw std::logic_error(prefix + e.what());
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(prefix + e.what());
  }
}

}  // namespace

AugmentPipeline::AugmentPipeline(PipelineConfig config, const std::vector<toda::data::Frame>& database_frames)
    : config_(std::move(config)), resources_(config_.ops.size()) {
  for (std::size_t i = 0; i < config_.ops.size(); ++i) {
    const OpConfig& op = config_.ops[i];
    OpResources& res = resources_[i];
    try {
      if (const auto* p = std::get_if<LdmParams>(&op.params)) {
        res.ldm_source = toda::data::load_sensor_model(config_.sensor_path(p->source));
        res.ldm_target = toda::data::load_sensor_model(config_.sensor_path(p->target));
      } else if (const auto* p = std::get_if<GtSamplingParams>(&op.params)) {
        if (database_frames.empty())
          throw std::invalid_argument("needs labelled frames to build its database, and none were given");
        auto db = std::make_shared<GtDatabase>(p->min_points);
        for (const auto& frame : database_frames) db->add_frame(frame);
        if (db->indices_of(p->cls).empty())
          spdlog::warn("{}: the database of {} labelled frames holds no {} with at least {} points; "
                       "the op will paste nothing",
                       op_label(config_, i), database_frames.size(), toda::data::to_string(p->cls), p->min_points);
        res.database = std::move(db);
      }
    } catch (const std::exception&) {
      rethrow_with(op_label(config_, i) + ": ");
    }
  }
}

AugmentPipeline AugmentPipeline::from_file(const std::string& yaml_path,
                                           const std::vector<toda::data::Frame>& database_frames) {
  return AugmentPipeline(load_pipeline_config(yaml_path), database_frames);
}

bool AugmentPipeline::needs_partner() const { return reads_partner(config_); }

std::uint64_t AugmentPipeline::op_seed(std::size_t op_index, InputSlot slot, const SampleKey& key) const {
  return keyed_seed(key, op_spec(config_.ops.at(op_index).type).purpose, op_stream(config_, op_index), slot);
}

std::uint64_t AugmentPipeline::gate_seed(std::size_t op_index, InputSlot slot, const SampleKey& key) const {
  const auto purpose = static_cast<std::uint64_t>(op_spec(config_.ops.at(op_index).type).purpose);
  const auto gate = static_cast<SeedPurpose>(static_cast<std::uint64_t>(SeedPurpose::kPipelineGate) ^ (purpose << 8));
  return keyed_seed(key, gate, op_ordinal(config_, op_index), slot);
}

PipelineResult AugmentPipeline::run(SampleInputs inputs, const SampleKey& key) const {
  auto prepare = [&](Sample& s, Origin fallback, const char* name) {
    if (s.point_origin.empty()) s.point_origin.assign(static_cast<std::size_t>(s.frame.points.size()), fallback);
    if (s.box_origin.empty()) s.box_origin.assign(s.frame.boxes.size(), fallback);
    check_sample(s, config_.origin + ": " + name);
  };
  prepare(inputs.primary, Origin::kSource, "primary");
  if (inputs.partner) prepare(*inputs.partner, Origin::kTarget, "partner");

  PipelineResult result;
  for (std::size_t i = 0; i < config_.ops.size(); ++i) {
    const OpConfig& op = config_.ops[i];
    const OpSpec& spec = op_spec(op.type);
    for (InputSlot slot : op.apply_to) {
      OpTrace trace;
      trace.op_index = i;
      try {
        if (!inputs.has(slot) || (spec.two_inputs && !inputs.has(op.with)))
          throw std::invalid_argument("needs the partner frame, and none was given");
        trace.seed = spec.uses_rng ? op_seed(i, slot, key) : 0;
        trace.gate_seed = spec.has_probability ? gate_seed(i, slot, key) : 0;
        SampleRng rng(trace.seed);
        SampleRng gate(trace.gate_seed);
        apply_op(op, resources_[i], inputs, slot, rng, gate, trace);
      } catch (const std::exception&) {
        rethrow_with(op_label(config_, i) + " on " + to_string(slot) + ": ");
      }
      result.trace.push_back(std::move(trace));
    }
  }
  result.sample = std::move(inputs.primary);
  return result;
}

}  // namespace toda::augment
