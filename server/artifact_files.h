// The files of one experiment's folder on the artifact root, as the
// coordinator lists, sends and removes them (toda artifacts, toda delete).
//
// Guarantees:
// - list_experiment_files walks "<root>/<experiment>" without following
//   symbolic links and returns its regular files by relative path, each
//   with the kind, stage, generation and step of the registration that
//   covers it (the artifact itself, or the registered folder it lies in).
// - resolve_experiment_file accepts only a relative path without "..",
//   NUL bytes or empty components that names a regular file inside the
//   folder once every link is resolved; anything else throws
//   std::invalid_argument (a path that is not there: std::out_of_range).
// - read_file_chunks reads a file in order, in chunks of at most
//   `chunk_bytes`, and returns the SHA-256 of every byte it passed on.
// - remove_experiment_folder first renames the folder aside, so a failure
//   halfway leaves no half-deleted folder under the experiment's name.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "server/sha256.h"
#include "toda/v1/experiments.pb.h"
#include "toda/v1/workers.pb.h"

namespace toda::server {

// The experiment's files; `registered` are its artifact registrations
// (absolute, normalised URIs, as ArtifactRegistry::normalise_uri gives).
std::vector<v1::ArtifactFile> list_experiment_files(const std::filesystem::path& experiment_dir,
                                                    const std::vector<v1::Artifact>& registered);

// The absolute path of `relative` inside `experiment_dir` (see above).
std::filesystem::path resolve_experiment_file(const std::filesystem::path& experiment_dir,
                                              const std::string& relative);

// Calls `sink(offset, bytes)` for each chunk; stops early (returning the
// digest so far) when it returns false. Throws std::runtime_error naming
// the file when it cannot be read.
std::string read_file_chunks(const std::filesystem::path& file, std::size_t chunk_bytes,
                             const std::function<bool(std::int64_t offset, const std::string& bytes)>& sink);

struct RemovedFiles {
  std::int64_t files = 0;
  std::int64_t bytes = 0;
};

// Renames `experiment_dir` aside (a hidden name next to it) and returns
// that name, or an empty path when there is no folder. Throws
// std::runtime_error when it cannot be renamed.
std::filesystem::path set_experiment_folder_aside(const std::filesystem::path& experiment_dir);
// Deletes a folder set aside; what it removed. Throws std::runtime_error.
RemovedFiles remove_folder(const std::filesystem::path& dir);

}  // namespace toda::server
