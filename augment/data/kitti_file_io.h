// Whole-file reads and crash-safe writes for the KITTI reader and writer.
//
// Guarantees: failures throw DatasetError naming the path and the OS reason;
// a write goes to "<path>.tmp.<pid>.<n>" first and is renamed over `path`
// only once complete, so a reader never sees a half-written file and
// concurrent writers of one path all succeed (the last rename wins).
#pragma once

#include <string>
#include <string_view>

namespace toda::data::kitti {

// The file's bytes. Throws DatasetError when it cannot be opened or read.
std::string read_whole_file(const std::string& path);

// Writes `bytes` to `path` atomically (see above), creating no directories.
void write_file_atomically(const std::string& path, std::string_view bytes);

// Creates `dir` and its parents. Throws DatasetError on failure.
void make_directories(const std::string& dir);

}  // namespace toda::data::kitti
