// The schema of an experiment config (configs/experiments/*.yaml; every key
// in configs/experiments/README.md): the one reading and validation of the
// document, shared by the stage logic (worker/stages/experiment_config.h,
// which `toda run` and the service's trainers and augmenters use, turns it
// into its ExperimentConfig) and the coordinator (server/experiment_config.h,
// which refuses a submission that fails it, so that nothing bad is queued).
// yaml-cpp only: no LibTorch, no gRPC.
//
// Errors: bad YAML, an unknown or missing key, a wrong type or an
// out-of-range value, and with `check_files` a file the config reads that
// does not exist, throw toda::data::DatasetError naming the file, the line
// and the dotted key ("exp.yaml:12: 'stage1.epochs': must be an integer in
// [1, 100000], got '-1'"); a base cycle or a bad override throw
// std::invalid_argument naming them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "augment/data/dataset_registry.h"
#include "augment/data/synth/yaml_fields.h"

namespace toda::augment {

// `path` against `base_dir` unless it is empty, absolute, or base_dir is empty.
std::string resolve_config_path(const std::string& base_dir, const std::string& path);

// One dataset entry: {format, root, split, version, limit}. `root` resolves
// against base_dir; a nuScenes split other than `all` is a file of scene
// names and resolves against the root; KITTI and Waymo splits are names.
struct DatasetEntry {
  toda::data::DatasetLocation location;
  std::size_t limit = 0;         // frames read (0: all)
  std::string split_as_written;  // the YAML's `split`, before any resolution
};
DatasetEntry read_dataset_entry(const toda::data::synth::YamlFields& parent, const std::string& key,
                                const std::string& base_dir);
// Points `entry` at another root, resolving a relative nuScenes split file
// against it as the YAML would have.
void set_dataset_entry_root(DatasetEntry& entry, const std::string& root);

struct ExperimentSchemaOptions {
  // Where relative paths resolve (the folder of the file, or the workers'
  // --config-root).
  std::string base_dir;
  // True: the document is the whole config (bases merged): every required
  // key must be there and the rules between keys hold. False: only the keys
  // present are checked (their names, types and ranges), for a reader that
  // cannot see the bases that may supply the rest.
  bool complete = true;
  // Every file the config reads must exist: the model, the pipelines, each
  // dataset's root and nuScenes split file. In an incomplete document only
  // the absolute paths present are checked (a relative one resolves where
  // the reader may not know).
  bool check_files = false;
};

struct ExperimentSchemaTraining {
  int epochs = 1;
  int batch_size = 4;
  std::optional<double> lr;
};

struct ExperimentSchema {
  std::string name;
  std::string description;
  // "targetmix", "pseudo_label", "advmix", "evaluate", in run order.
  std::vector<std::string> stages;
  std::string model_config;  // resolved
  std::optional<DatasetEntry> source_data;
  DatasetEntry target_train;
  DatasetEntry target_val;
  double label_fraction = 0.01;
  std::uint64_t label_seed = 0;
  std::string label_split_file;  // resolved; see the default in experiment_config.h
  struct Stage1 {
    std::string variant = "mix";  // source_only, target_only, co_training, mix
    std::string pipeline;         // resolved
    std::optional<double> p_mix;
    std::optional<bool> ldm, enhanced, polar_mix;
    bool unmixed_by_index = true;
    ExperimentSchemaTraining training;
    std::string checkpoint;  // resolved
  } stage1;
  struct PseudoLabels {
    double detection_threshold = 0.1;
    double nms_iou = 0.2;
    int max_boxes = 83;
    double keep_threshold = 0.3;
  } pseudo_labels;
  struct Stage2 {
    std::string am_pipeline, pm_pipeline;  // resolved
    bool adversarial = true, consistency = true, mixup = true;
    double lambda = 1.0;
    std::optional<double> p_am;
    double labelled_probability = 0.3;
    std::string consistency_term = "paper_l2";  // paper_l2, reference_l1_sq
    double match_gate_m2 = 1.0;
    ExperimentSchemaTraining training;
  };
  std::optional<Stage2> stage2;
  std::uint64_t seed = 0;
  std::string device = "cpu";
  bool bf16 = true;
  bool sync_batchnorm = true;
  int loader_threads = 1;
  int eval_batch_size = 4;
  int checkpoint_every_steps = 0;
  int eval_every_epochs = 0;
  int min_box_points = 1;
  std::string output_dir;  // resolved
  std::string compare_source_only, compare_oracle;  // resolved; empty: none
};

// The stage-1 variants' names, as `stage1.variant` spells them.
const std::vector<std::string>& stage1_variant_names();

// `doc` with its `base:` chain merged under it (maps merge key by key, the
// file's keys win, lists replace whole; bases resolve against base_dir and
// then their own folders), then `overrides` ("a.b=v"; "?a.b=v" only when
// the map a exists) applied.
YAML::Node merge_experiment_document(YAML::Node doc, const std::string& where, const std::string& base_dir,
                                     const std::vector<std::string>& overrides = {});

// Reads and validates a merged document (see ExperimentSchemaOptions).
ExperimentSchema read_experiment_schema(const YAML::Node& root, const std::string& where,
                                        const ExperimentSchemaOptions& options);

}  // namespace toda::augment
