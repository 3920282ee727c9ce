// AugmentPipeline: the augmentation list of one training stage, composed
// from YAML (pipeline_config.h; examples in configs/augment/), as
// OpenPCDet's DATA_AUGMENTOR list. Ops run in file order on SampleInputs
// (primary, optional partner); the result is the primary Sample.
//
// Determinism: a sample is a pure function of (config, inputs, SampleKey).
// Every op draws from its own stream, seeded by
//   op_seed = mix64(mix64(sample_seed(seed, epoch, index, purpose) ^ stream) ^ slot)
// where purpose is the op type's SeedPurpose, stream the op's `stream` key
// or else its ordinal among ops of the same type (0 for the first
// random_flip, 1 for the second, ...), and slot the input it runs on (0
// primary, 1 partner). So inserting, removing or re-parameterising an op
// never shifts another op's draws, and the same op on primary and partner
// draws independently. An op with a probability decides to run with one
// uniform01 from a gate stream, seeded like op_seed with purpose
// kPipelineGate ^ the op's purpose and the ordinal (never the `stream`
// key): two views of one sample that differ only in an op's `stream` (the
// D_AM and D_PM views of AdvMix) share the decision to mix and draw
// independent mixes. Nothing depends on threads, call order or the process.
//
// Thread safety: run() is const and may be called concurrently.
//
// Errors: the constructor throws toda::data::DatasetError for a sensor YAML
// that cannot be read and std::invalid_argument for gt_sampling without
// labelled frames, each naming the file and the op;
// run() throws toda::data::DatasetError for a bad input sample (see
// check_sample) and rethrows an op's error prefixed by the pipeline's file
// and the op ("<file>: ops[3] (target_mix) on primary: ..."), keeping its
// type. An op that needs the partner when none was given throws
// std::invalid_argument. Nothing is returned on error.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "augment/data/frame.h"
#include "augment/pipeline_config.h"
#include "augment/pipeline_ops.h"
#include "augment/pipeline_sample.h"

namespace toda::augment {

struct SampleKey {
  std::uint64_t experiment_seed = 0;
  std::uint64_t epoch = 0;
  std::uint64_t index = 0;
};

struct PipelineResult {
  Sample sample;               // the primary after every op
  std::vector<OpTrace> trace;  // one entry per (op, input) it ran on, in run order
};

class AugmentPipeline {
 public:
  // `database_frames`: the labelled frames every gt_sampling op builds its
  // database from (each with its own min_points); needed only by them.
  explicit AugmentPipeline(PipelineConfig config, const std::vector<toda::data::Frame>& database_frames = {});

  // load_pipeline_config, then the constructor.
  static AugmentPipeline from_file(const std::string& yaml_path,
                                   const std::vector<toda::data::Frame>& database_frames = {});

  // Runs every op. A sample with an empty point_origin / box_origin gets
  // kSource (primary) or kTarget (partner) for all its points and boxes.
  PipelineResult run(SampleInputs inputs, const SampleKey& key) const;

  const PipelineConfig& config() const { return config_; }
  // Whether any op reads the partner.
  bool needs_partner() const;

  // The seeds described above.
  std::uint64_t op_seed(std::size_t op_index, InputSlot slot, const SampleKey& key) const;
  std::uint64_t gate_seed(std::size_t op_index, InputSlot slot, const SampleKey& key) const;

 private:
  PipelineConfig config_;
  std::vector<OpResources> resources_;  // per op
};

}  // namespace toda::augment
