#include "model/eval/closed_gap.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace toda::eval {
namespace {

TEST(ClosedGap, FractionOfTheGapToTheOracle) {
  // The paper's Waymo -> nuScenes, 1% labels: TODA 75.6 AP, source only 42.6, oracle 78.4.
  EXPECT_NEAR(closed_gap(75.6, 42.6, 78.4), 33.0 / 35.8, 1e-12);
  EXPECT_DOUBLE_EQ(closed_gap(42.6, 42.6, 78.4), 0.0);
  EXPECT_DOUBLE_EQ(closed_gap(78.4, 42.6, 78.4), 1.0);
  EXPECT_GT(closed_gap(79.0, 42.6, 78.4), 1.0);  // surpassing the oracle, as at 5% labels
  EXPECT_LT(closed_gap(40.0, 42.6, 78.4), 0.0);
}

TEST(ClosedGap, RejectsAGapThatIsNotPositiveOrNotFinite) {
  EXPECT_THROW(closed_gap(50, 60, 60), std::invalid_argument);
  EXPECT_THROW(closed_gap(50, 60, 55), std::invalid_argument);
  EXPECT_THROW(closed_gap(NAN, 40, 60), std::invalid_argument);
  EXPECT_THROW(closed_gap(50, 40, INFINITY), std::invalid_argument);
}

}  // namespace
}  // namespace toda::eval
