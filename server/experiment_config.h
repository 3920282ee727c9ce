// The coordinator's reading of an experiment config: which stages it runs and
// what workers each stage needs, after the submitter's key=value overrides.
//
// The coordinator owns two top-level keys of the experiment YAML; everything
// else belongs to the stage logic and reaches the workers untouched:
//
//   name: toda_w2n_1pct                  # optional display name
//   stages: [targetmix, pseudo_label, advmix, evaluate]   # the default
//   service:
//     trainers: 2            # ranks per stage group (default 1)
//     augmenters: 2          # augmentation workers per group (default: trainers)
//     gpus_per_trainer: 0    # GPUs each trainer must have (default 0)
//     max_attempts: 3        # attempts per stage before the experiment fails
//
// A `stages:` entry may also be a map that overrides the service defaults for
// one stage: `- {stage: evaluate, trainers: 1, augmenters: 0, steps: 0}`.
//
// Guarantees: a config that parses here has a valid stage order (see
// validate_stage_order) and in-range worker counts; anything else throws
// ConfigError naming the key, so a bad submission is refused before anything
// is stored.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "toda/v1/experiments.pb.h"

namespace toda::server {

// A config or override that cannot be used. key() is the dotted key that
// failed ("service.trainers", "stages[2]", or "config" for the document).
class ConfigError : public std::invalid_argument {
 public:
  ConfigError(std::string key, const std::string& message);
  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

struct StageRequirement {
  v1::Stage stage = v1::STAGE_UNSPECIFIED;
  int trainers = 1;          // [1, 1024]
  int augmenters = 1;        // [0, 4096]
  int gpus_per_trainer = 0;  // [0, 64]
  std::int64_t steps = 0;    // >= 0; 0: the stage's schedule decides
};

struct ExperimentConfig {
  std::string name;                      // `name:`, may be empty
  std::vector<StageRequirement> stages;  // in run order
  int max_attempts = 3;                  // [1, 100]
  std::string effective_yaml;            // the text the workers get
};

// Parses `yaml_text`, applies `overrides` in order and validates the result.
// Each override is "dotted.key=value"; the value is parsed as YAML, keys of
// missing maps are created, and a numeric key indexes an existing list
// ("stages.1=advmix"). With no overrides the effective YAML is the submitted
// text byte for byte; otherwise it is the re-emitted document.
ExperimentConfig parse_experiment_config(const std::string& yaml_text,
                                         const std::vector<std::string>& overrides);

v1::StagePlan to_proto(const StageRequirement& requirement);
StageRequirement from_proto(const v1::StagePlan& plan);

}  // namespace toda::server
