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
// is stored. With ConfigCheck::stage_schema the rest of the document passes
// the stage logic's own validation too (augment/experiment_schema.h, the
// one the workers and `toda run` apply): every key and value, and with a
// config root the bases, the required keys and the files it reads.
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
  // A message that names the key itself (the stage schema's "file:line:
  // 'key': ..."); what() is `message` as given.
  static ConfigError verbatim(std::string key, const std::string& message);
  const std::string& key() const { return key_; }

 private:
  struct Verbatim {};
  ConfigError(Verbatim, std::string key, const std::string& message);
  std::string key_;
};

// What parse_experiment_config checks beyond the coordinator's own keys.
struct ConfigCheck {
  // The stage logic's schema (augment/experiment_schema.h) on the document
  // with the overrides applied.
  bool stage_schema = false;
  // The workers' --config-root. Given: `base:` files are read and merged
  // from it, every required key must be present and the files the config
  // reads (model, pipelines, dataset roots and split files) must exist.
  // Empty: the keys present are checked (unknown keys, types, ranges), but
  // not what a base the coordinator cannot read may supply.
  std::string config_root;
  // Without a config root: the absolute paths a config reads must exist
  // (the coordinator sees the shared data roots when it confines paths).
  bool absolute_files = false;
  // Names the submitted document in errors (the client's file path).
  std::string document_name = "the submitted config";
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
                                         const std::vector<std::string>& overrides,
                                         const ConfigCheck& check = {});

v1::StagePlan to_proto(const StageRequirement& requirement);
StageRequirement from_proto(const v1::StagePlan& plan);

}  // namespace toda::server
