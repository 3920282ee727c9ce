#include "augment/data/synth/yaml_fields.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>

#include "augment/data/dataset.h"

namespace toda::data::synth {

namespace {

std::string join_key(const std::string& prefix, const std::string& key) {
  if (prefix.empty()) return key;
  if (key.empty()) return prefix;
  return prefix + "." + key;
}

std::string line_of(const YAML::Node& node) {
  if (!node.IsDefined()) return "";
  const YAML::Mark mark = node.Mark();
  if (mark.is_null()) return "";
  return ":" + std::to_string(mark.line + 1);
}

std::string shown(const YAML::Node& value) {
  if (value.IsScalar()) {
    std::string s = value.Scalar();
    if (s.size() > 40) s = s.substr(0, 40) + "...";
    return "'" + s + "'";
  }
  if (value.IsSequence()) return "a sequence";
  if (value.IsMap()) return "a map";
  return "nothing";
}

}  // namespace

namespace {
bool absent(const YAML::Node& node) { return !node.IsDefined() || node.IsNull(); }
}  // namespace

// An absent node may be a "zombie" that yaml-cpp refuses to assign to, so
// the empty map replaces it at construction.
YamlFields::YamlFields(const YAML::Node& node, std::string where, std::string prefix, bool optional)
    : node_(absent(node) ? YAML::Node(YAML::NodeType::Map) : node),
      where_(std::move(where)),
      prefix_(std::move(prefix)) {
  if (absent(node)) {
    if (!optional)
      throw DatasetError(where_ + ": '" + (prefix_.empty() ? "<document>" : prefix_) + "': missing (expected a map)");
    return;
  }
  if (!node_.IsMap())
    throw DatasetError(where_ + line_of(node_) + ": '" + (prefix_.empty() ? "<document>" : prefix_) +
                       "': expected a map, got " + shown(node_));
  for (auto it = node_.begin(); it != node_.end(); ++it)
    if (!it->first.IsScalar())
      throw DatasetError(where_ + line_of(it->first) + ": '" + (prefix_.empty() ? "<document>" : prefix_) +
                         "': keys must be plain names");
}

bool YamlFields::has(const std::string& key) const {
  const YAML::Node& map = node_;
  const YAML::Node value = map[key];
  return value.IsDefined() && !value.IsNull();
}

YAML::Node YamlFields::node(const std::string& key) const {
  const YAML::Node& map = node_;
  return map[key];
}

std::string YamlFields::describe(const std::string& key) const {
  std::string line;
  if (!key.empty() && has(key)) line = line_of(node(key));
  if (line.empty()) line = line_of(node_);
  const std::string name = join_key(prefix_, key);
  return where_ + line + ": '" + (name.empty() ? "<document>" : name) + "'";
}

void YamlFields::fail(const std::string& key, const std::string& message) const {
  throw DatasetError(describe(key) + ": " + message);
}

double YamlFields::parse_number(const std::string& key, const YAML::Node& value) const {
  if (!value.IsScalar()) fail(key, "expected a finite number, got " + shown(value));
  const std::string& s = value.Scalar();
  const char* begin = s.c_str();
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(begin, &end);
  if (s.empty() || end != begin + s.size() || errno == ERANGE || !std::isfinite(v))
    fail(key, "expected a finite number, got " + shown(value));
  return v;
}

double YamlFields::number(const std::string& key) const {
  if (!has(key)) fail(key, "missing (expected a number)");
  return parse_number(key, node(key));
}

double YamlFields::number(const std::string& key, double fallback) const {
  return has(key) ? number(key) : fallback;
}

std::int64_t YamlFields::integer(const std::string& key) const {
  if (!has(key)) fail(key, "missing (expected an integer)");
  const YAML::Node value = node(key);
  if (!value.IsScalar()) fail(key, "expected an integer, got " + shown(value));
  const std::string& s = value.Scalar();
  const char* begin = s.c_str();
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(begin, &end, 10);
  if (s.empty() || end != begin + s.size() || errno == ERANGE)
    fail(key, "expected an integer, got " + shown(value));
  return static_cast<std::int64_t>(v);
}

std::int64_t YamlFields::integer(const std::string& key, std::int64_t fallback) const {
  return has(key) ? integer(key) : fallback;
}

int YamlFields::bounded_int(const std::string& key, std::int64_t fallback, std::int64_t lo, std::int64_t hi) const {
  const std::int64_t v = integer(key, fallback);
  if (v < lo || v > hi)
    fail(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(v));
  return static_cast<int>(v);
}

bool YamlFields::boolean(const std::string& key, bool fallback) const {
  if (!has(key)) return fallback;
  try {
    return node(key).as<bool>();
  } catch (const YAML::Exception&) {
    fail(key, "expected true or false");
  }
}

std::string YamlFields::text(const std::string& key) const {
  if (!has(key)) fail(key, "missing (expected a string)");
  const YAML::Node value = node(key);
  if (!value.IsScalar()) fail(key, "expected a string, got " + shown(value));
  return value.Scalar();
}

std::string YamlFields::text(const std::string& key, const std::string& fallback) const {
  return has(key) ? text(key) : fallback;
}

std::vector<double> YamlFields::numbers(const std::string& key) const {
  if (!has(key)) fail(key, "missing (expected a list of numbers)");
  const YAML::Node value = node(key);
  if (!value.IsSequence() || value.size() == 0)
    fail(key, "expected a non-empty list of numbers, got " + shown(value));
  std::vector<double> out;
  out.reserve(value.size());
  for (std::size_t i = 0; i < value.size(); ++i)
    out.push_back(parse_number(key + "[" + std::to_string(i) + "]", value[i]));
  return out;
}

std::pair<double, double> YamlFields::interval(const std::string& key) const {
  if (!has(key)) fail(key, "missing (expected [min, max])");
  const YAML::Node value = node(key);
  if (value.IsScalar()) {
    const double v = parse_number(key, value);
    return {v, v};
  }
  if (!value.IsSequence() || value.size() != 2)
    fail(key, "expected [min, max], got " + shown(value) +
                  (value.IsSequence() ? " of " + std::to_string(value.size()) + " values" : ""));
  const double lo = parse_number(key + "[0]", value[0]);
  const double hi = parse_number(key + "[1]", value[1]);
  if (lo > hi) fail(key, "min " + std::to_string(lo) + " is above max " + std::to_string(hi));
  return {lo, hi};
}

std::pair<double, double> YamlFields::interval(const std::string& key,
                                               std::pair<double, double> fallback) const {
  return has(key) ? interval(key) : fallback;
}

YamlFields YamlFields::map(const std::string& key, bool optional) const {
  if (!has(key) && !optional) fail(key, "missing (expected a map)");
  return YamlFields(node(key), where_, join_key(prefix_, key), optional);
}

std::vector<std::string> YamlFields::keys() const {
  std::vector<std::string> out;
  for (auto it = node_.begin(); it != node_.end(); ++it) out.push_back(it->first.Scalar());
  return out;
}

void YamlFields::allow_only(std::initializer_list<const char*> allowed) const {
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string& key = it->first.Scalar();
    bool known = false;
    for (const char* a : allowed) known = known || key == a;
    if (!known) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      throw DatasetError(where_ + line_of(it->first) + ": '" + join_key(prefix_, key) +
                         "': unknown key (expected one of: " + list + ")");
    }
  }
}

YAML::Node parse_yaml_text(const std::string& text, const std::string& where) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    std::string at;
    if (!e.mark.is_null()) at = ":" + std::to_string(e.mark.line + 1);
    throw DatasetError(where + at + ": malformed YAML: " + e.msg);
  }
}

YAML::Node load_yaml_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError(path + ": cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw DatasetError(path + ": read error");
  return parse_yaml_text(text.str(), path);
}

}  // namespace toda::data::synth
