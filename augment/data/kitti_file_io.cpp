#include "augment/data/kitti_file_io.h"

#include <cerrno>
#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <system_error>

#include "augment/data/dataset.h"

namespace toda::data::kitti {

namespace {
struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

std::string os_reason() { return std::strerror(errno); }
}  // namespace

std::string read_whole_file(const std::string& path) {
  File f(std::fopen(path.c_str(), "rb"));
  if (!f) throw DatasetError(path + ": cannot open: " + os_reason());
  std::string bytes;
  char buf[1 << 16];
  while (true) {
    const std::size_t got = std::fread(buf, 1, sizeof buf, f.get());
    bytes.append(buf, got);
    if (got < sizeof buf) break;
  }
  if (std::ferror(f.get())) throw DatasetError(path + ": read error: " + os_reason());
  return bytes;
}

void write_file_atomically(const std::string& path, std::string_view bytes) {
  // A temporary name of its own per write (process and counter), so writers
  // of the same file at once each rename a whole file and none fails.
  static std::atomic<std::uint64_t> writes{0};
  const std::string tmp = path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(writes.fetch_add(1));
  {
    File f(std::fopen(tmp.c_str(), "wb"));
    if (!f) throw DatasetError(path + ": cannot create: " + os_reason());
    if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f.get()) != bytes.size()) {
      const std::string reason = os_reason();
      f.reset();
      std::remove(tmp.c_str());
      throw DatasetError(path + ": write error: " + reason);
    }
    if (std::fclose(f.release()) != 0) {
      const std::string reason = os_reason();
      std::remove(tmp.c_str());
      throw DatasetError(path + ": write error: " + reason);
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw DatasetError(path + ": cannot rename from " + tmp + ": " + ec.message());
  }
}

void make_directories(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw DatasetError(dir + ": cannot create directory: " + ec.message());
}

}  // namespace toda::data::kitti
