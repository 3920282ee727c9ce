#include "worker/stages/seed_summary.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace toda::stages {
namespace {

ResultRow row(const std::string& name, std::uint64_t seed, double ap, double nds) {
  ResultRow r;
  r.name = name;
  r.seed = seed;
  r.ap = ap;
  r.nds = nds;
  r.kitti_ap = 0.1;
  r.label_fraction = 0.01;
  r.total_seconds = 10.0 * static_cast<double>(seed + 1);
  return r;
}

TEST(SeedSummary, SpreadIsTheMeanAndSampleDeviationOfTheFiniteValues) {
  const Spread s = spread_of({0.2, 0.4, 0.9, std::nan("")});
  EXPECT_EQ(s.n, 3u);
  EXPECT_NEAR(s.mean, 0.5, 1e-12);
  // deviations -0.3, -0.1, 0.4: squares 0.26 over n - 1 = 2
  EXPECT_NEAR(s.sd, std::sqrt(0.13), 1e-12);
  EXPECT_DOUBLE_EQ(s.min, 0.2);
  EXPECT_DOUBLE_EQ(s.max, 0.9);
  const Spread one = spread_of({0.7});
  EXPECT_EQ(one.n, 1u);
  EXPECT_DOUBLE_EQ(one.mean, 0.7);
  EXPECT_TRUE(std::isnan(one.sd));
  const Spread none = spread_of({std::nan("")});
  EXPECT_EQ(none.n, 0u);
  EXPECT_TRUE(std::isnan(none.mean));
}

TEST(SeedSummary, GroupsRunsByNameOrdersSeedsAndTakesTheGapOfTheMeans) {
  std::vector<ResultRow> rows = {row("source_only", 1, 0.30, 0.40), row("toda", 2, 0.80, 0.60),
                                 row("source_only", 0, 0.20, 0.40), row("oracle", 0, 0.90, 0.70),
                                 row("toda", 0, 0.40, 0.50),        row("oracle", 1, 0.70, 0.70)};
  rows[1].pseudo_boxes_per_frame = 4.0;
  rows[4].pseudo_boxes_per_frame = 2.0;
  EXPECT_TRUE(has_repeated_runs(rows));
  std::vector<SeedSummaryRow> s = summarise_seeds(rows);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[0].name, "source_only");
  EXPECT_EQ(s[1].name, "toda");
  EXPECT_EQ(s[2].name, "oracle");
  EXPECT_EQ(s[1].seeds, (std::vector<std::uint64_t>{0, 2}));
  EXPECT_EQ(s[1].ap_per_seed, (std::vector<double>{0.40, 0.80}));
  EXPECT_NEAR(s[1].ap.mean, 0.60, 1e-12);
  ASSERT_TRUE(s[1].pseudo_boxes_per_frame);
  EXPECT_DOUBLE_EQ(s[1].pseudo_boxes_per_frame->mean, 3.0);
  EXPECT_FALSE(s[0].pseudo_boxes_per_frame);

  ASSERT_TRUE(set_closed_gaps_of_means(s, "source_only", "oracle"));
  // AP means: source_only 0.25, oracle 0.80, toda 0.60 -> (0.60 - 0.25) / 0.55
  ASSERT_TRUE(s[1].closed_gap_ap);
  EXPECT_NEAR(*s[1].closed_gap_ap, 0.35 / 0.55, 1e-12);
  // NDS means: 0.40, 0.70, 0.55 -> 0.5
  EXPECT_NEAR(*s[1].closed_gap_nds, 0.5, 1e-12);
  EXPECT_NEAR(*s[0].closed_gap_ap, 0.0, 1e-12);

  const std::string table = format_seed_summary_table(s);
  EXPECT_NE(table.find("| toda | 1% | 0,2 | 60.0 ± 28.3 | 55.0 ± 7.1 | 10.0 ± 0.0 | 63.6% | 50.0% | 3.00 | 20 | "
                       "40.0 / 80.0 |"),
            std::string::npos)
      << table;
  const auto j = to_json(s[1]);
  EXPECT_EQ(j["seeds"].size(), 2u);
  EXPECT_DOUBLE_EQ(j["ap"]["mean"].get<double>(), 0.6);
  EXPECT_EQ(j["ap_per_seed"][1]["seed"].get<std::uint64_t>(), 2u);
}

TEST(SeedSummary, MissingReferencesLeaveTheGapsUnset) {
  std::vector<SeedSummaryRow> s = summarise_seeds({row("toda", 0, 0.4, 0.5), row("toda", 1, 0.6, 0.5)});
  EXPECT_FALSE(set_closed_gaps_of_means(s, "source_only", "oracle"));
  EXPECT_FALSE(s[0].closed_gap_ap);
  EXPECT_FALSE(has_repeated_runs({row("a", 0, 0.1, 0.1), row("b", 0, 0.1, 0.1)}));
}

TEST(SeedSummary, TheSameSeedOfARunTwiceIsAnError) {
  try {
    summarise_seeds({row("toda", 1, 0.4, 0.5), row("toda", 1, 0.6, 0.5)});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'toda' have seed 1"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace toda::stages
