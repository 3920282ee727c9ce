// One dataset entry of a run's YAML, as both `toda train` configs and
// experiment configs write it:
//
//   {format: nuscenes, root: ../../data/synth/w2n/target, split: splits/train.txt, limit: 40}
//
// `root` resolves against the YAML file's folder. A nuScenes split other
// than `all` is a file of scene names and resolves against the dataroot;
// KITTI and Waymo splits are names (KITTI's ImageSets/<split>.txt, Waymo's
// sub-folder of the root) and are kept as written.
#pragma once

#include <cstddef>
#include <string>

#include "augment/data/dataset_registry.h"
#include "augment/data/synth/yaml_fields.h"

namespace toda::stages {

struct DatasetSpec {
  toda::data::DatasetLocation location;
  std::size_t limit = 0;  // frames read (0: all)
  std::string split_as_written;  // the YAML's `split`, before any resolution
};

// `path` against `base_dir` unless it is empty, absolute, or base_dir is empty.
std::string resolve_config_path(const std::string& base_dir, const std::string& path);

// Reads `parent[key]`; errors name the file, line and key (DatasetError).
DatasetSpec parse_dataset_spec(const toda::data::synth::YamlFields& parent, const std::string& key,
                               const std::string& base_dir);

// Points `spec` at another root (a command-line override), resolving a
// relative nuScenes split file against the new root as the YAML would have.
void set_dataset_root(DatasetSpec& spec, const std::string& root);

}  // namespace toda::stages
