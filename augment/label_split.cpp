#include "augment/label_split.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"
#include "augment/random_draws.h"
#include "augment/sample_seed.h"

namespace toda::augment {
namespace {

using toda::data::DatasetError;

void check_fraction(double fraction) {
  if (!(fraction > 0.0 && fraction <= 1.0)) {
    throw std::invalid_argument("label split: fraction must be in (0, 1], got " + std::to_string(fraction));
  }
}

std::vector<std::string> sorted_unique(std::vector<std::string> ids, const std::string& where) {
  std::sort(ids.begin(), ids.end());
  const auto dup = std::adjacent_find(ids.begin(), ids.end());
  if (dup != ids.end()) throw std::invalid_argument(where + ": frame id '" + *dup + "' is listed twice");
  return ids;
}

}  // namespace

std::int64_t labelled_count(double fraction, std::int64_t total) {
  check_fraction(fraction);
  if (total <= 0) throw std::invalid_argument("label split: the dataset has no frames");
  // A tolerance keeps exact products (10 % of 28130 = 2813) from rounding up.
  const double exact = fraction * static_cast<double>(total);
  const auto count = static_cast<std::int64_t>(std::ceil(exact - 1e-9));
  return std::clamp<std::int64_t>(count, 1, total);
}

std::string id_list_fingerprint(std::vector<std::string> frame_ids) {
  std::sort(frame_ids.begin(), frame_ids.end());
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const auto& id : frame_ids) {
    for (unsigned char c : id) h = (h ^ c) * 0x100000001b3ULL;
    h = (h ^ static_cast<unsigned char>('\n')) * 0x100000001b3ULL;
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

LabelSplit make_label_split(const std::vector<std::string>& frame_ids, double fraction, std::uint64_t seed) {
  check_fraction(fraction);
  if (frame_ids.empty()) throw std::invalid_argument("label split: the dataset has no frames");
  const std::vector<std::string> ids = sorted_unique(frame_ids, "label split");
  const auto n = static_cast<std::int64_t>(ids.size());
  const std::int64_t k = labelled_count(fraction, n);

  SampleRng rng(mix64(seed ^ 0x6c6162656c73ULL));  // "labels"
  std::vector<std::int64_t> order(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) order[static_cast<std::size_t>(i)] = i;
  shuffle_prefix_in_place(order, k, rng);

  std::vector<bool> is_labelled(static_cast<std::size_t>(n), false);
  for (std::int64_t i = 0; i < k; ++i) is_labelled[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])] = true;

  LabelSplit split;
  split.fraction = fraction;
  split.seed = seed;
  split.fingerprint = id_list_fingerprint(ids);
  for (std::int64_t i = 0; i < n; ++i) {
    (is_labelled[static_cast<std::size_t>(i)] ? split.labelled : split.unlabelled).push_back(ids[static_cast<std::size_t>(i)]);
  }
  return split;
}

std::string serialise_label_split(const LabelSplit& split) {
  nlohmann::json j;
  j["format"] = "toda.label_split";
  j["version"] = 1;
  j["fraction"] = split.fraction;
  j["seed"] = split.seed;
  j["total"] = split.labelled.size() + split.unlabelled.size();
  j["fingerprint"] = split.fingerprint;
  j["labelled"] = split.labelled;
  j["unlabelled"] = split.unlabelled;
  return j.dump(1) + "\n";
}

LabelSplit parse_label_split(const std::string& json_text, const std::string& where) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::exception& e) {
    throw DatasetError(where + ": not valid JSON: " + e.what());
  }
  auto field = [&](const char* key) -> const nlohmann::json& {
    if (!j.is_object() || !j.contains(key)) throw DatasetError(where + ": missing key '" + key + "'");
    return j.at(key);
  };
  if (field("format") != "toda.label_split") throw DatasetError(where + ": 'format' is not toda.label_split");
  if (!field("version").is_number_integer() || field("version").get<int>() != 1) {
    throw DatasetError(where + ": unsupported 'version' (this build reads version 1)");
  }
  LabelSplit s;
  try {
    if (!field("fraction").is_number()) throw DatasetError(where + ": 'fraction' must be a number");
    s.fraction = field("fraction").get<double>();
    if (!field("seed").is_number_unsigned()) throw DatasetError(where + ": 'seed' must be a non-negative integer");
    s.seed = field("seed").get<std::uint64_t>();
    if (!field("fingerprint").is_string()) throw DatasetError(where + ": 'fingerprint' must be a string");
    s.fingerprint = field("fingerprint").get<std::string>();
    for (const char* key : {"labelled", "unlabelled"}) {
      const auto& list = field(key);
      if (!list.is_array()) throw DatasetError(where + ": '" + key + "' must be a list of frame ids");
      auto& out = std::string(key) == "labelled" ? s.labelled : s.unlabelled;
      for (std::size_t i = 0; i < list.size(); ++i) {
        if (!list[i].is_string()) throw DatasetError(where + ": '" + key + "'[" + std::to_string(i) + "] is not a string");
        out.push_back(list[i].get<std::string>());
      }
    }
    if (!field("total").is_number_unsigned() || field("total").get<std::size_t>() != s.labelled.size() + s.unlabelled.size()) {
      throw DatasetError(where + ": 'total' does not equal the number of listed frames");
    }
  } catch (const nlohmann::json::exception& e) {
    throw DatasetError(where + ": " + e.what());
  }
  if (!(s.fraction > 0.0 && s.fraction <= 1.0)) throw DatasetError(where + ": 'fraction' must be in (0, 1]");
  if (s.labelled.empty()) throw DatasetError(where + ": 'labelled' is empty");
  std::vector<std::string> all = s.labelled;
  all.insert(all.end(), s.unlabelled.begin(), s.unlabelled.end());
  try {
    sorted_unique(all, where);
  } catch (const std::invalid_argument& e) {
    throw DatasetError(e.what());
  }
  if (id_list_fingerprint(all) != s.fingerprint) {
    throw DatasetError(where + ": 'fingerprint' does not match the listed frames (the file was edited)");
  }
  return s;
}

void save_label_split(const std::string& path, const LabelSplit& split) {
  const std::filesystem::path target(path);
  if (target.has_parent_path()) std::filesystem::create_directories(target.parent_path());
  // Every augmenter of a stage may make the same (deterministic) split at
  // once; the atomic write lets each of them succeed.
  toda::data::write_file_atomically(path, serialise_label_split(split));
}

LabelSplit load_label_split(const std::string& path, const std::vector<std::string>& dataset_ids) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError(path + ": cannot open the label split");
  std::stringstream text;
  text << in.rdbuf();
  LabelSplit s = parse_label_split(text.str(), path);
  if (s.fingerprint != id_list_fingerprint(dataset_ids)) {
    throw DatasetError(path + ": the split was made for another frame list (fingerprint " + s.fingerprint +
                       ", this dataset " + id_list_fingerprint(dataset_ids) + ")");
  }
  return s;
}

LabelSplit load_or_make_label_split(const std::string& path, const std::vector<std::string>& dataset_ids,
                                    double fraction, std::uint64_t seed) {
  if (std::filesystem::exists(path)) {
    LabelSplit s = load_label_split(path, dataset_ids);
    if (s.fraction != fraction || s.seed != seed) {
      throw DatasetError(path + ": holds the split for fraction " + std::to_string(s.fraction) + " seed " +
                         std::to_string(s.seed) + ", not fraction " + std::to_string(fraction) + " seed " +
                         std::to_string(seed));
    }
    return s;
  }
  LabelSplit s = make_label_split(dataset_ids, fraction, seed);
  save_label_split(path, s);
  return s;
}

}  // namespace toda::augment
