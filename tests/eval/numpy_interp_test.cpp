// numpy.interp's semantics, with values computed by numpy 1.26.
#include "model/eval/numpy_interp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace toda::eval {
namespace {

TEST(NumpyInterp, LinearBetweenPointsAndConstantOutside) {
  // np.interp([-1, 0, 0.25, 1, 1.5, 2, 3], [0, 1, 2], [10, 20, 40]) = [10, 10, 12.5, 20, 30, 40, 40]
  EXPECT_EQ(numpy_interp({-1, 0, 0.25, 1, 1.5, 2, 3}, {0, 1, 2}, {10, 20, 40}),
            (std::vector<double>{10, 10, 12.5, 20, 30, 40, 40}));
  // left/right given: right=0 as the devkit uses it.
  EXPECT_EQ(numpy_interp({-1, 3}, {0, 1, 2}, {10, 20, 40}, -5, 0), (std::vector<double>{-5, 0}));
}

TEST(NumpyInterp, RepeatedXpTakesTheLastOfTheEqualPoints) {
  // np.interp([0.5, 0.75, 1.0], [0.5, 0.5, 1.0], [1.0, 0.5, 0.25]) = [0.5, 0.375, 0.25]
  EXPECT_EQ(numpy_interp({0.5, 0.75, 1.0}, {0.5, 0.5, 1.0}, {1.0, 0.5, 0.25}), (std::vector<double>{0.5, 0.375, 0.25}));
  // Below the first of equal points it interpolates towards the first one:
  // np.interp([0.25], [0, 0.5, 0.5], [0, 1, 0]) = [0.5]
  EXPECT_EQ(numpy_interp({0.25}, {0, 0.5, 0.5}, {0, 1, 0}), (std::vector<double>{0.5}));
  // ... and at the end point it is the last value: np.interp([1], [0, 1, 1], [3, 2, 1]) = [1]
  EXPECT_EQ(numpy_interp({1}, {0, 1, 1}, {3, 2, 1}), (std::vector<double>{1}));
}

TEST(NumpyInterp, SinglePointAndNan) {
  EXPECT_EQ(numpy_interp({0, 1, 2}, {1}, {7}, -1, 9), (std::vector<double>{-1, 7, 9}));
  EXPECT_TRUE(std::isnan(numpy_interp({std::nan("")}, {0, 1}, {0, 1})[0]));
  EXPECT_THROW(numpy_interp({0}, {}, {}), std::invalid_argument);
  EXPECT_THROW(numpy_interp({0}, {0, 1}, {0}), std::invalid_argument);
}

}  // namespace
}  // namespace toda::eval
