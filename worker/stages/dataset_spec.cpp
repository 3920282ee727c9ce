#include "worker/stages/dataset_spec.h"

#include <cstdint>
#include <filesystem>
#include <stdexcept>

#include "augment/data/dataset.h"

namespace toda::stages {

std::string resolve_config_path(const std::string& base_dir, const std::string& path) {
  if (path.empty()) return path;
  const std::filesystem::path p(path);
  if (p.is_absolute() || base_dir.empty()) return path;
  return (std::filesystem::path(base_dir) / p).lexically_normal().string();
}

DatasetSpec parse_dataset_spec(const toda::data::synth::YamlFields& parent, const std::string& key,
                               const std::string& base_dir) {
  const toda::data::synth::YamlFields f = parent.map(key);
  f.allow_only({"format", "root", "split", "version", "limit"});
  DatasetSpec spec;
  try {
    spec.location.kind = toda::data::parse_dataset_kind(f.text("format"));
  } catch (const std::invalid_argument&) {
    f.fail("format", "expected kitti, nuscenes or waymo, got '" + f.text("format") + "'");
  }
  spec.location.root = resolve_config_path(base_dir, f.text("root"));
  if (spec.location.root.empty()) f.fail("root", "must not be empty");
  spec.split_as_written = f.text("split", "");
  set_dataset_root(spec, spec.location.root);
  spec.location.version = f.text("version", "");
  const std::int64_t limit = f.integer("limit", 0);
  if (limit < 0) f.fail("limit", "must not be negative");
  spec.limit = static_cast<std::size_t>(limit);
  return spec;
}

void set_dataset_root(DatasetSpec& spec, const std::string& root) {
  spec.location.root = root;
  spec.location.split = spec.split_as_written;
  if (spec.location.kind == toda::data::DatasetKind::kNuScenes && !spec.location.split.empty() &&
      spec.location.split != "all") {
    spec.location.split = resolve_config_path(root, spec.location.split);
  }
}

}  // namespace toda::stages
