#include "augment/data/kitti_label.h"

#include <cmath>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"
#include "augment/data/kitti_text.h"

namespace toda::data {

namespace {

constexpr const char* kTypes[] = {"Car", "Van", "Truck", "Pedestrian", "Person_sitting",
                                  "Cyclist", "Tram", "Misc", "DontCare"};

constexpr const char* kFieldNames[] = {"type", "truncated", "occluded", "alpha", "bbox left",
                                       "bbox top", "bbox right", "bbox bottom", "height", "width",
                                       "length", "location x", "location y", "location z",
                                       "rotation_y", "score"};

KittiObject parse_object(const std::vector<std::string_view>& tokens, const std::string& at) {
  if (tokens.size() != 15 && tokens.size() != 16)
    throw DatasetError(at + ": expected 15 values (16 with a score), found " + std::to_string(tokens.size()));
  KittiObject o;
  if (!is_kitti_type(tokens[0]))
    throw DatasetError(at + ": type: " + kitti::quote_token(tokens[0]) + " is not a KITTI object type");
  o.type = std::string(tokens[0]);
  double v[16];
  for (std::size_t i = 1; i < tokens.size(); ++i) v[i] = kitti::parse_finite(tokens[i], at, kFieldNames[i]);
  o.truncated = v[1];
  o.alpha = v[3];
  o.bbox << v[4], v[5], v[6], v[7];
  o.dimensions << v[8], v[9], v[10];
  o.location << v[11], v[12], v[13];
  o.rotation_y = v[14];
  if (tokens.size() == 16) o.score = v[15];
  if (o.is_dont_care()) {
    o.occluded = (v[2] >= -1 && v[2] <= 3 && v[2] == std::floor(v[2])) ? int(v[2]) : -1;
    return o;
  }
  if (!(v[1] >= -1 && v[1] <= 1))
    throw DatasetError(at + ": truncated: " + kitti::quote_token(tokens[1]) + " is outside [-1, 1]");
  if (!(v[2] >= -1 && v[2] <= 3 && v[2] == std::floor(v[2])))
    throw DatasetError(at + ": occluded: " + kitti::quote_token(tokens[2]) + " is not one of -1, 0, 1, 2, 3");
  o.occluded = int(v[2]);
  for (std::size_t i = 8; i <= 10; ++i)
    if (v[i] < 0)
      throw DatasetError(at + ": " + kFieldNames[i] + ": " + kitti::quote_token(tokens[i]) + " is negative");
  return o;
}

}  // namespace

bool is_kitti_type(std::string_view type) {
  for (const char* t : kTypes)
    if (type == t) return true;
  return false;
}

std::vector<KittiObject> parse_kitti_labels(std::string_view text, const std::string& name) {
  std::vector<KittiObject> objects;
  for (const kitti::TextLine& line : kitti::split_lines(text)) {
    const std::vector<std::string_view> tokens = kitti::split_blanks(line.text);
    if (tokens.empty()) continue;
    objects.push_back(parse_object(tokens, kitti::where(name, line.number)));
    objects.back().line = line.number;
  }
  return objects;
}

std::vector<KittiObject> read_kitti_labels(const std::string& path) {
  return parse_kitti_labels(read_whole_file(path), path);
}

std::string format_kitti_object(const KittiObject& o) {
  using kitti::format_fixed;
  std::string s = o.type;
  auto add = [&](const std::string& field) {
    s += ' ';
    s += field;
  };
  add(format_fixed(o.truncated, 2));
  add(std::to_string(o.occluded));
  add(format_fixed(o.alpha, 6));
  for (int i = 0; i < 4; ++i) add(format_fixed(o.bbox[i], 2));
  for (int i = 0; i < 3; ++i) add(format_fixed(o.dimensions[i], 6));
  for (int i = 0; i < 3; ++i) add(format_fixed(o.location[i], 6));
  add(format_fixed(o.rotation_y, 6));
  if (o.score) add(format_fixed(*o.score, 6));
  return s;
}

std::string format_kitti_labels(const std::vector<KittiObject>& objects) {
  std::string out;
  for (const KittiObject& o : objects) {
    out += format_kitti_object(o);
    out += '\n';
  }
  return out;
}

void write_kitti_labels(const std::string& path, const std::vector<KittiObject>& objects) {
  write_file_atomically(path, format_kitti_labels(objects));
}

}  // namespace toda::data
