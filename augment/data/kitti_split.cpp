#include "augment/data/kitti_split.h"

#include <unordered_map>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"
#include "augment/data/kitti_text.h"

namespace toda::data {

bool is_valid_kitti_frame_id(std::string_view id) {
  if (id.empty()) return false;
  for (const char c : id) {
    const bool ok = (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::vector<std::string> parse_kitti_split(std::string_view text, const std::string& name) {
  std::vector<std::string> ids;
  std::unordered_map<std::string, int> first_line;
  for (const kitti::TextLine& line : kitti::split_lines(text)) {
    const std::vector<std::string_view> tokens = kitti::split_blanks(line.text);
    if (tokens.empty()) continue;
    const std::string at = kitti::where(name, line.number);
    if (tokens.size() != 1)
      throw DatasetError(at + ": expected one frame id, found " + std::to_string(tokens.size()) + " tokens");
    if (!is_valid_kitti_frame_id(tokens[0]))
      throw DatasetError(at + ": " + kitti::quote_token(tokens[0]) + " is not a frame id ([A-Za-z0-9_-]+)");
    std::string id(tokens[0]);
    const auto [it, inserted] = first_line.emplace(id, line.number);
    if (!inserted)
      throw DatasetError(at + ": frame id " + kitti::quote_token(id) + " is listed twice (first on line " +
                         std::to_string(it->second) + ")");
    ids.push_back(std::move(id));
  }
  return ids;
}

std::vector<std::string> read_kitti_split(const std::string& path) {
  return parse_kitti_split(read_whole_file(path), path);
}

std::string format_kitti_split(const std::vector<std::string>& ids) {
  std::string out;
  for (const std::string& id : ids) {
    out += id;
    out += '\n';
  }
  return out;
}

}  // namespace toda::data
