// Whole-file reads and crash-safe writes: every file the project writes in
// place (KITTI files, label splits, checkpoints, training state, results)
// goes through write_file_atomically.
//
// Guarantees: failures throw DatasetError naming the path and the OS reason;
// a write goes to "<path>.tmp.<pid>.<n>" first (a name of its own per write)
// and is renamed over `path` only once complete, so a reader never sees a
// half-written file, concurrent writers of one path all succeed (the last
// rename wins), and a failed write leaves no temporary file behind.
// Durability::kSynced also fsyncs the file before the rename and the folder
// after it, so the new file survives a power loss (checkpoints).
#pragma once

#include <string>
#include <string_view>

namespace toda::data {

enum class Durability {
  kAtomic,  // readers see the old file or the new one
  kSynced,  // and the new one is on disk when the call returns
};

// The file's bytes. Throws DatasetError when it cannot be opened or read.
std::string read_whole_file(const std::string& path);

// Writes `bytes` to `path` atomically (see above), creating no directories.
void write_file_atomically(const std::string& path, std::string_view bytes,
                           Durability durability = Durability::kAtomic);

// Copies `from` over `to` atomically (a reader of `to` sees the old file or
// the whole copy): a hard link renamed over `to` where the filesystem
// allows, which is sound because no file is ever rewritten in place; a
// byte copy otherwise.
void copy_file_atomically(const std::string& from, const std::string& to);

// A name beside `path` that no other write of this process or any other
// uses: "<path>.<tag>.<pid>.<n>". For writers that stream a large file (the
// pseudo-label artifact) and rename it over `path` once complete.
std::string temporary_path_for(const std::string& path, std::string_view tag = "tmp");

// Moves the finished file `from` over `to` by a rename, first flushing it to
// disk and afterwards its folder (as Durability::kSynced does), for files
// streamed into a temporary_path_for name. Throws DatasetError naming both
// (a failed rename removes `from`).
void rename_durably(const std::string& from, const std::string& to);

// Creates `dir` and its parents. Throws DatasetError on failure.
void make_directories(const std::string& dir);

}  // namespace toda::data
