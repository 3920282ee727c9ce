// The artifact registry's rules: where each stage attempt writes, what a
// reported artifact URI may be, and which artifacts the next attempt reads.
//
// Artifacts live under one root, a local directory or a shared filesystem
// path that every worker mounts at the same place. The coordinator never
// reads them; it records (kind, path, stage, generation, step, final) in its
// database (CoordinatorStore::add_artifact) and hands the paths on.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "toda/v1/workers.pb.h"

namespace toda::server {

class ArtifactRegistry {
 public:
  // Creates `root` if needed. Throws std::runtime_error naming it when it
  // cannot be created or is not a directory.
  explicit ArtifactRegistry(const std::filesystem::path& root);

  const std::filesystem::path& root() const { return root_; }

  // "<root>/<experiment>/<stage>/g<generation>", created on the way.
  std::filesystem::path prepare_attempt_dir(const std::string& experiment_id, v1::Stage stage,
                                            int generation) const;

  // A worker-reported URI as an absolute, normalised path: "file://" is
  // stripped and a relative path is taken against the root. Throws
  // std::invalid_argument for an empty URI, another scheme, a NUL byte or
  // ".." components.
  std::string normalise_uri(const std::string& uri) const;

 private:
  std::filesystem::path root_;
};

// What an attempt of `stage` reads, from all of an experiment's `artifacts`:
// every artifact of the successful attempt (`succeeded_generation[s]`, -1 for
// none) of each stage before `stage`, then this stage's checkpoints from
// earlier generations. `resume_step` receives the newest such checkpoint's
// step (0 when there is none), the step a retried attempt resumes from.
std::vector<v1::Artifact> select_stage_inputs(const std::vector<v1::Artifact>& artifacts,
                                              const std::vector<v1::Stage>& plan,
                                              const std::vector<int>& succeeded_generation, v1::Stage stage,
                                              int generation, std::int64_t* resume_step);

}  // namespace toda::server
