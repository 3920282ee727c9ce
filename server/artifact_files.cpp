#include "server/artifact_files.h"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <map>
#include <stdexcept>
#include <system_error>

namespace toda::server {

namespace fs = std::filesystem;

namespace {

std::int64_t modified_ms(const fs::path& p) {
  std::error_code ec;
  const auto t = fs::last_write_time(p, ec);
  if (ec) return 0;
  const auto system = std::chrono::time_point_cast<std::chrono::milliseconds>(
      t - fs::file_time_type::clock::now() + std::chrono::system_clock::now());
  return system.time_since_epoch().count();
}

// Whether `path` is `dir` or lies inside it (both normalised, absolute).
bool inside(const fs::path& path, const fs::path& dir) {
  auto p = path.begin();
  for (auto d = dir.begin(); d != dir.end(); ++d, ++p) {
    if (d->empty() && std::next(d) == dir.end()) return true;  // a trailing separator
    if (p == path.end() || *p != *d) return false;
  }
  return true;
}

}  // namespace

std::vector<v1::ArtifactFile> list_experiment_files(const fs::path& experiment_dir,
                                                    const std::vector<v1::Artifact>& registered) {
  std::vector<v1::ArtifactFile> files;
  std::error_code ec;
  if (!fs::is_directory(experiment_dir, ec)) return files;
  // The registration that covers a file: the file itself, else the deepest
  // registered folder that holds it.
  std::map<std::string, const v1::Artifact*> by_path;
  for (const auto& a : registered) by_path[fs::path(a.uri()).lexically_normal().string()] = &a;
  fs::recursive_directory_iterator it(experiment_dir, fs::directory_options::none, ec), end;
  if (ec) throw std::runtime_error("artifact folder '" + experiment_dir.string() + "': " + ec.message());
  for (; it != end; it.increment(ec)) {
    if (ec) throw std::runtime_error("artifact folder '" + experiment_dir.string() + "': " + ec.message());
    const auto status = it->symlink_status(ec);
    if (ec || !fs::is_regular_file(status)) continue;
    const fs::path path = it->path().lexically_normal();
    v1::ArtifactFile f;
    f.set_path(path.lexically_relative(experiment_dir).generic_string());
    f.set_size_bytes(static_cast<std::int64_t>(it->file_size(ec)));
    f.set_modified_unix_ms(modified_ms(path));
    f.set_kind(v1::ARTIFACT_KIND_OTHER);
    for (fs::path p = path; !p.empty() && inside(p, experiment_dir); p = p.parent_path()) {
      const auto hit = by_path.find(p.string());
      if (hit != by_path.end()) {
        f.set_kind(hit->second->kind());
        f.set_stage(hit->second->stage());
        f.set_generation(hit->second->generation());
        f.set_step(hit->second->step());
        break;
      }
      if (p == experiment_dir) break;
    }
    files.push_back(std::move(f));
  }
  std::sort(files.begin(), files.end(), [](const auto& a, const auto& b) { return a.path() < b.path(); });
  return files;
}

fs::path resolve_experiment_file(const fs::path& experiment_dir, const std::string& relative) {
  if (relative.empty()) throw std::invalid_argument("the artifact path is empty");
  if (relative.size() > 4096) throw std::invalid_argument("the artifact path is longer than 4096 characters");
  if (relative.find('\0') != std::string::npos) throw std::invalid_argument("the artifact path has a NUL byte");
  const fs::path p(relative);
  if (p.is_absolute() || relative.front() == '/') {
    throw std::invalid_argument("artifact path '" + relative + "' is absolute; give it relative to the experiment's folder");
  }
  for (const auto& part : p) {
    if (part == ".." || part == ".") {
      throw std::invalid_argument("artifact path '" + relative + "' has a '" + part.string() + "' component");
    }
  }
  std::error_code ec;
  const fs::path dir = fs::canonical(experiment_dir, ec);
  if (ec) throw std::out_of_range("the experiment has no artifact folder");
  const fs::path file = fs::canonical(experiment_dir / p, ec);
  if (ec) throw std::out_of_range("artifact '" + relative + "' does not exist");
  if (!inside(file, dir)) {
    throw std::invalid_argument("artifact path '" + relative + "' leads outside the experiment's folder");
  }
  if (!fs::is_regular_file(file, ec)) throw std::invalid_argument("artifact '" + relative + "' is not a regular file");
  return file;
}

std::string read_file_chunks(const fs::path& file, std::size_t chunk_bytes,
                             const std::function<bool(std::int64_t, const std::string&)>& sink) {
  if (chunk_bytes == 0) throw std::invalid_argument("read_file_chunks: chunk_bytes is 0");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open '" + file.string() + "' for reading");
  Sha256 digest;
  std::string buffer(chunk_bytes, '\0');
  std::int64_t offset = 0;
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(chunk_bytes));
    const auto got = static_cast<std::size_t>(in.gcount());
    if (got == 0) break;
    const std::string chunk = buffer.substr(0, got);
    digest.update(chunk.data(), chunk.size());
    if (!sink(offset, chunk)) break;
    offset += static_cast<std::int64_t>(got);
  }
  if (in.bad()) throw std::runtime_error("reading '" + file.string() + "' failed");
  return digest.hex();
}

fs::path set_experiment_folder_aside(const fs::path& experiment_dir) {
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(experiment_dir, ec))) return {};
  const auto stamp = std::chrono::steady_clock::now().time_since_epoch().count();
  const fs::path aside =
      experiment_dir.parent_path() / (".deleting-" + experiment_dir.filename().string() + "-" + std::to_string(stamp));
  fs::rename(experiment_dir, aside, ec);
  if (ec) {
    throw std::runtime_error("cannot move the artifact folder '" + experiment_dir.string() + "' aside: " + ec.message());
  }
  return aside;
}

RemovedFiles remove_folder(const fs::path& dir) {
  RemovedFiles removed;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const auto status = it->symlink_status(ec);
    if (!ec && fs::is_regular_file(status)) {
      ++removed.files;
      removed.bytes += static_cast<std::int64_t>(it->file_size(ec));
    }
  }
  fs::remove_all(dir, ec);
  if (ec) throw std::runtime_error("cannot remove '" + dir.string() + "': " + ec.message());
  return removed;
}

}  // namespace toda::server
