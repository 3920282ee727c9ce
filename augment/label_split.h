// Label splits: which target frames count as labelled in a semi-supervised
// run (0.1, 0.5, 1, 5, 10 % ...), drawn once from a seed and saved, so every
// run, worker and baseline of an experiment sees the same labelled frames.
//
// The labelled count is ceil(fraction * N) (at least 1): 1 % of nuScenes'
// 28130 training frames is 282, as the paper counts. The draw permutes the
// frame ids in sorted order with the portable SampleRng, so the split is a
// pure function of (the set of ids, fraction, seed), whatever order the
// dataset lists them in. Both lists come out sorted.
//
// The file (JSON) records the fraction, the seed, the total count and a
// fingerprint of the sorted id list; load_label_split() rejects a file whose
// fingerprint does not match the dataset it is used with, so a split can
// never silently apply to other data.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace toda::augment {

struct LabelSplit {
  double fraction = 0;
  std::uint64_t seed = 0;
  std::string fingerprint;                // of the sorted full id list (hex)
  std::vector<std::string> labelled;      // sorted
  std::vector<std::string> unlabelled;    // sorted
};

// Number of labelled frames for `fraction` of `total` frames.
std::int64_t labelled_count(double fraction, std::int64_t total);

// Throws std::invalid_argument for an empty id list, duplicate ids, or a
// fraction outside (0, 1].
LabelSplit make_label_split(const std::vector<std::string>& frame_ids, double fraction, std::uint64_t seed);

// Hex fingerprint of the sorted ids (FNV-1a 64 over "id\n" ...).
std::string id_list_fingerprint(std::vector<std::string> frame_ids);

std::string serialise_label_split(const LabelSplit& split);
// Throws toda::data::DatasetError naming `where` and the bad key.
LabelSplit parse_label_split(const std::string& json_text, const std::string& where);

// Writes atomically (temp file + rename). Throws DatasetError on IO errors.
void save_label_split(const std::string& path, const LabelSplit& split);

// Reads `path` and checks it against the dataset's ids (fingerprint and
// that every listed id exists). Throws DatasetError naming the file.
LabelSplit load_label_split(const std::string& path, const std::vector<std::string>& dataset_ids);

// Loads `path` when it exists (checked against `dataset_ids`, and the
// fraction and seed must be the ones asked for), otherwise makes the split
// and saves it there. What an experiment calls.
LabelSplit load_or_make_label_split(const std::string& path, const std::vector<std::string>& dataset_ids,
                                    double fraction, std::uint64_t seed);

}  // namespace toda::augment
