// Label splits: counts, determinism, independence from listing order, and
// the file's validation.
#include "augment/label_split.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <thread>
#include <fstream>
#include <set>

#include "../data/test_support.h"

namespace toda::augment {
namespace {

using toda::data::testing_support::contains;
using toda::data::testing_support::error_of;
using toda::data::testing_support::ScratchDir;

std::vector<std::string> ids(int n) {
  std::vector<std::string> v;
  for (int i = 0; i < n; ++i) v.push_back("frame_" + std::to_string(1000 + i));
  return v;
}

TEST(LabelSplit, CountsAsThePaperDoes) {
  // nuScenes train: 28130 frames -> 141, 282, 1407, 2813 at 0.5, 1, 5, 10 %.
  EXPECT_EQ(labelled_count(0.005, 28130), 141);
  EXPECT_EQ(labelled_count(0.01, 28130), 282);
  EXPECT_EQ(labelled_count(0.05, 28130), 1407);
  EXPECT_EQ(labelled_count(0.10, 28130), 2813);
  EXPECT_EQ(labelled_count(0.001, 100), 1);  // never zero
  EXPECT_EQ(labelled_count(1.0, 7), 7);
  EXPECT_THROW(labelled_count(0.0, 10), std::invalid_argument);
  EXPECT_THROW(labelled_count(1.5, 10), std::invalid_argument);
}

TEST(LabelSplit, PartitionsTheFramesAndIsDeterministic) {
  const auto all = ids(500);
  const LabelSplit a = make_label_split(all, 0.05, 7);
  EXPECT_EQ(a.labelled.size(), 25u);
  EXPECT_EQ(a.labelled.size() + a.unlabelled.size(), all.size());
  std::set<std::string> seen(a.labelled.begin(), a.labelled.end());
  for (const auto& id : a.unlabelled) EXPECT_TRUE(seen.insert(id).second) << id;
  EXPECT_EQ(seen.size(), all.size());
  EXPECT_TRUE(std::is_sorted(a.labelled.begin(), a.labelled.end()));

  // Same seed, ids listed in another order: the same split.
  auto shuffled = all;
  std::reverse(shuffled.begin(), shuffled.end());
  const LabelSplit b = make_label_split(shuffled, 0.05, 7);
  EXPECT_EQ(a.labelled, b.labelled);
  // Another seed: another split.
  EXPECT_NE(a.labelled, make_label_split(all, 0.05, 8).labelled);
}

TEST(LabelSplit, SmallerFractionsAreNotNested_ButEachIsReproducible) {
  const auto all = ids(300);
  EXPECT_EQ(make_label_split(all, 0.01, 3).labelled, make_label_split(all, 0.01, 3).labelled);
  EXPECT_EQ(make_label_split(all, 0.01, 3).labelled.size(), 3u);
}

TEST(LabelSplit, RejectsBadInput) {
  EXPECT_THROW(make_label_split({}, 0.1, 1), std::invalid_argument);
  EXPECT_THROW(make_label_split({"a", "b", "a"}, 0.5, 1), std::invalid_argument);
}

TEST(LabelSplit, FileRoundTripAndValidation) {
  ScratchDir dir("label_split");
  const auto all = ids(50);
  const std::string path = dir.path + "/splits/target_1pct.json";
  const LabelSplit made = load_or_make_label_split(path, all, 0.1, 11);
  const LabelSplit again = load_or_make_label_split(path, all, 0.1, 11);
  EXPECT_EQ(made.labelled, again.labelled);
  EXPECT_EQ(made.unlabelled, again.unlabelled);

  // Another dataset, another fraction, or an edited file are refused.
  auto other = all;
  other.back() = "frame_x";
  EXPECT_TRUE(contains(error_of([&] { load_label_split(path, other); }), "another frame list"));
  EXPECT_TRUE(contains(error_of([&] { load_or_make_label_split(path, all, 0.2, 11); }), "fraction"));

  std::string text = serialise_label_split(made);
  const std::string edited = text.replace(text.find(made.labelled[0]), made.labelled[0].size(), "frame_zzz");
  EXPECT_TRUE(contains(error_of([&] { parse_label_split(edited, "x.json"); }), "fingerprint"));
  EXPECT_TRUE(contains(error_of([&] { parse_label_split("{", "x.json"); }), "not valid JSON"));
  EXPECT_TRUE(contains(error_of([&] { parse_label_split("{\"format\": \"toda.label_split\", \"version\": 1}", "x.json"); }),
                       "missing key 'fraction'"));
  EXPECT_TRUE(contains(error_of([&] { load_label_split(dir.path + "/none.json", all); }), "cannot open"));
}

TEST(LabelSplit, WritersOfTheSameSplitAtOnceAllSucceed) {
  // The augmenters of a stage make the experiment's split concurrently; a
  // shared temporary file name made all but one of them fail.
  ScratchDir dir("label_split_race");
  const auto all = ids(200);
  const std::string path = dir.path + "/splits/target_10pct_seed0.json";
  const LabelSplit expected = make_label_split(all, 0.1, 0);
  std::atomic<int> failures{0};
  std::vector<std::thread> writers;
  for (int t = 0; t < 8; ++t) {
    writers.emplace_back([&] {
      for (int i = 0; i < 25; ++i) {
        try {
          save_label_split(path, expected);
          if (load_label_split(path, all).labelled != expected.labelled) ++failures;
        } catch (const std::exception&) {
          ++failures;
        }
      }
    });
  }
  for (auto& w : writers) w.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(load_or_make_label_split(path, all, 0.1, 0).labelled, expected.labelled);
  // No temporary file is left behind.
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path + "/splits")) files += entry.is_regular_file();
  EXPECT_EQ(files, 1);
}

}  // namespace
}  // namespace toda::augment
