// YamlFields: typed, validated reads of one YAML map, for the sensor-model
// and synthetic-benchmark configs.
//
// Every failure throws toda::data::DatasetError whose message names the
// file, the line and the dotted key ("configs/sensors/x.yaml:7: 'mount.z':
// expected a finite number, got 'abc'"). Numbers must be finite; a key the
// reader does not know is an error (allow_only), so typos never pass
// silently.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <initializer_list>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace toda::data::synth {

class YamlFields {
 public:
  // `node` must be a map (or null / absent, read as an empty map when
  // `optional`). `where` names the file; `prefix` the dotted path of `node`.
  YamlFields(const YAML::Node& node, std::string where, std::string prefix = "",
             bool optional = false);

  const std::string& where() const { return where_; }
  bool has(const std::string& key) const;
  YAML::Node node(const std::string& key) const;  // absent key: undefined node

  double number(const std::string& key) const;
  double number(const std::string& key, double fallback) const;
  std::int64_t integer(const std::string& key) const;
  std::int64_t integer(const std::string& key, std::int64_t fallback) const;
  // An integer in [lo, hi] (fallback when absent); outside it fails.
  int bounded_int(const std::string& key, std::int64_t fallback, std::int64_t lo,
                  std::int64_t hi = std::numeric_limits<int>::max()) const;
  // true or false (fallback when absent).
  bool boolean(const std::string& key, bool fallback) const;
  std::string text(const std::string& key) const;
  std::string text(const std::string& key, const std::string& fallback) const;
  // A sequence of finite numbers (at least one).
  std::vector<double> numbers(const std::string& key) const;
  // [lo, hi] with lo <= hi; a single number n is read as [n, n].
  std::pair<double, double> interval(const std::string& key) const;
  std::pair<double, double> interval(const std::string& key, std::pair<double, double> fallback) const;
  // A nested map; with `optional`, an absent key reads as an empty map.
  YamlFields map(const std::string& key, bool optional = false) const;
  // Keys of the map, in document order.
  std::vector<std::string> keys() const;

  // Throws if the map holds any key outside `allowed`.
  void allow_only(std::initializer_list<const char*> allowed) const;

  // "file:line: 'prefix.key'" for messages about `key` (or the map itself
  // when `key` is empty).
  std::string describe(const std::string& key = "") const;
  [[noreturn]] void fail(const std::string& key, const std::string& message) const;

 private:
  double parse_number(const std::string& key, const YAML::Node& value) const;

  YAML::Node node_;
  std::string where_;
  std::string prefix_;
};

// Parses YAML text; syntax errors become DatasetError naming `where` and the line.
YAML::Node parse_yaml_text(const std::string& text, const std::string& where);
// Reads and parses a YAML file; a missing or unreadable file is a DatasetError.
YAML::Node load_yaml_file(const std::string& path);

}  // namespace toda::data::synth
