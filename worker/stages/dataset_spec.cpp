#include "worker/stages/dataset_spec.h"

#include "augment/experiment_schema.h"

namespace toda::stages {

// The entry's schema is augment/experiment_schema.h's, which the
// coordinator's submission check applies too.

std::string resolve_config_path(const std::string& base_dir, const std::string& path) {
  return toda::augment::resolve_config_path(base_dir, path);
}

DatasetSpec parse_dataset_spec(const toda::data::synth::YamlFields& parent, const std::string& key,
                               const std::string& base_dir) {
  const toda::augment::DatasetEntry entry = toda::augment::read_dataset_entry(parent, key, base_dir);
  DatasetSpec spec;
  spec.location = entry.location;
  spec.limit = entry.limit;
  spec.split_as_written = entry.split_as_written;
  return spec;
}

void set_dataset_root(DatasetSpec& spec, const std::string& root) {
  toda::augment::DatasetEntry entry;
  entry.location = spec.location;
  entry.split_as_written = spec.split_as_written;
  toda::augment::set_dataset_entry_root(entry, root);
  spec.location = entry.location;
}

}  // namespace toda::stages
