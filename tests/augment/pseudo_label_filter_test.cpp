// Pseudo-label filtering: thresholds, NMS, the box cap and the keep rule.
#include "augment/pseudo_label_filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace toda::augment {
namespace {

using toda::data::Box3D;

Box3D car(double x, double y, float score, double heading = 0) {
  Box3D b;
  b.center = {x, y, 1.0};
  b.size = {4.0, 2.0, 1.5};
  b.heading = heading;
  b.score = score;
  b.id = std::to_string(x) + "," + std::to_string(y);
  return b;
}

TEST(PseudoLabelFilter, ThresholdsNmsAndKeep) {
  // Two overlapping boxes (IoU 0.6 > 0.2): the lower one goes. A 0.25 box
  // survives NMS but is under the 0.3 keep threshold; a 0.05 box is under
  // the detection threshold.
  std::vector<Box3D> dets = {car(10, 0, 0.5f), car(10.5, 0, 0.9f), car(30, 5, 0.25f), car(-20, 0, 0.05f),
                             car(0, 20, 0.3f)};
  const auto kept = filter_pseudo_labels(dets);
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_FLOAT_EQ(kept[0].score, 0.9f);
  EXPECT_DOUBLE_EQ(kept[0].center.x(), 10.5);
  EXPECT_FLOAT_EQ(kept[1].score, 0.3f);  // >= keep threshold is kept
}

TEST(PseudoLabelFilter, LowOverlapSurvivesNms) {
  // Shifted by 3.5 m along x: intersection 0.5 x 2 = 1, IoU = 1 / 15 < 0.2.
  const auto kept = filter_pseudo_labels({car(0, 0, 0.8f), car(3.5, 0, 0.7f)});
  EXPECT_EQ(kept.size(), 2u);
  // A rotated copy on top is suppressed.
  EXPECT_EQ(filter_pseudo_labels({car(0, 0, 0.8f), car(0, 0, 0.7f, 0.3)}).size(), 1u);
}

TEST(PseudoLabelFilter, CapsAtMaxBoxesBeforeTheKeepRule) {
  std::vector<Box3D> dets;
  for (int i = 0; i < 100; ++i) dets.push_back(car(10.0 * i, 0, 0.2f + 0.005f * static_cast<float>(i)));
  const auto kept = filter_pseudo_labels(dets);
  // The 83 highest (scores 0.285 .. 0.695) pass the cap; of those, scores >= 0.3 stay.
  int expected = 0;
  for (int i = 17; i < 100; ++i) expected += (0.2f + 0.005f * static_cast<float>(i)) >= 0.3f;
  EXPECT_EQ(static_cast<int>(kept.size()), expected);
  for (std::size_t i = 1; i < kept.size(); ++i) EXPECT_GE(kept[i - 1].score, kept[i].score);
}

TEST(PseudoLabelFilter, TiesKeepInputOrder) {
  auto kept = filter_pseudo_labels({car(0, 0, 0.5f), car(0.2, 0, 0.5f)});
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_DOUBLE_EQ(kept[0].center.x(), 0.0);
}

TEST(PseudoLabelFilter, RejectsNonFinite) {
  auto bad = car(0, 0, 0.5f);
  bad.center.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(filter_pseudo_labels({car(1, 1, 0.4f), bad}), std::invalid_argument);
}

}  // namespace
}  // namespace toda::augment
