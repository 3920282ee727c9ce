// Hand-computed cases of the nuScenes detection metrics (the devkit's
// definitions; the devkit cross-check ctest compares random cases).
#include "model/eval/nuscenes_detection_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "augment/data/dataset.h"
#include "tests/data/test_support.h"

namespace toda::eval::nuscenes {
namespace {

using data::testing_support::contains;
using data::testing_support::error_of;

Eigen::Vector4d yaw_quaternion(double yaw) { return {std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)}; }

// A box with the ego vehicle at the global origin (ego_translation = translation).
EvalBox box(const std::string& token, double x, double y, const std::string& name = "car", double score = -1) {
  EvalBox b;
  b.sample_token = token;
  b.translation = {x, y, 1};
  b.size = {2, 4, 1.5};
  b.rotation = yaw_quaternion(0);
  b.velocity = {1, 0};
  b.ego_translation = b.translation;
  b.num_pts = score < 0 ? 5 : -1;
  b.detection_name = name;
  b.detection_score = score;
  b.attribute_name = name == "car" ? "vehicle.moving" : "";
  return b;
}

DetectionConfig car_only() { return detection_cvpr_2019().restricted_to({"car"}); }

// Three samples with four cars each; predictions equal to the ground truth.
void perfect_case(EvalBoxes& gt, EvalBoxes& pred, double shift_x = 0) {
  int k = 0;
  for (const std::string token : {"s0", "s1", "s2"}) {
    std::vector<EvalBox> g, p;
    for (int i = 0; i < 4; ++i) {
      g.push_back(box(token, 10.0 + 8 * i, 2.0 * k, "car"));
      EvalBox q = g.back();
      q.translation.x() += shift_x;
      q.ego_translation = q.translation;
      q.detection_score = 0.9 - 0.01 * k++;
      q.num_pts = -1;
      p.push_back(q);
    }
    gt.add_boxes(token, g);
    pred.add_boxes(token, p);
  }
}

TEST(NuScenesDetectionMetrics, PerfectPredictionsGiveApOneAndZeroErrors) {
  EvalBoxes gt, pred;
  perfect_case(gt, pred);
  const DetectionMetrics m = evaluate_detection(gt, pred, car_only());
  for (double ap : m.label_aps[0]) EXPECT_DOUBLE_EQ(ap, 1.0);
  EXPECT_DOUBLE_EQ(m.mean_ap(), 1.0);
  for (double e : m.label_tp_errors[0]) EXPECT_NEAR(e, 0.0, 1e-12);
  EXPECT_NEAR(m.nd_score(), 1.0, 1e-12);
}

TEST(NuScenesDetectionMetrics, NdsOverTheTenOfficialClassesByHand) {
  // Only cars exist: every other class has AP 0 and TP errors 1, except the
  // errors the devkit leaves undefined (NaN) for traffic cones and barriers.
  EvalBoxes gt, pred;
  perfect_case(gt, pred);
  const DetectionMetrics m = evaluate_detection(gt, pred, detection_cvpr_2019());
  ASSERT_EQ(m.label_aps.size(), 10u);
  EXPECT_DOUBLE_EQ(m.mean_ap(), 0.1);
  const auto e = m.tp_errors();  // trans, scale, orient, vel, attr
  EXPECT_NEAR(e[0], 9.0 / 10, 1e-12);
  EXPECT_NEAR(e[1], 9.0 / 10, 1e-12);
  EXPECT_NEAR(e[2], 8.0 / 9, 1e-12);  // traffic_cone excluded
  EXPECT_NEAR(e[3], 7.0 / 8, 1e-12);  // traffic_cone and barrier excluded
  EXPECT_NEAR(e[4], 7.0 / 8, 1e-12);
  const double nds = (5 * 0.1 + (0.1 + 0.1 + 1.0 / 9 + 1.0 / 8 + 1.0 / 8)) / 10;
  EXPECT_NEAR(m.nd_score(), nds, 1e-12);
  const auto cone = m.label_tp_errors[8];
  EXPECT_EQ(m.config.class_range[8].first, "traffic_cone");
  EXPECT_DOUBLE_EQ(cone[0], 1.0);
  EXPECT_DOUBLE_EQ(cone[1], 1.0);
  EXPECT_TRUE(std::isnan(cone[2]) && std::isnan(cone[3]) && std::isnan(cone[4]));
  const auto barrier = m.label_tp_errors[9];
  EXPECT_DOUBLE_EQ(barrier[2], 1.0);
  EXPECT_TRUE(std::isnan(barrier[3]) && std::isnan(barrier[4]));
}

TEST(NuScenesDetectionMetrics, NdsFormulaClipsErrorsAboveOne) {
  DetectionMetrics m;
  m.config = detection_cvpr_2019().restricted_to({"car", "truck"});
  m.label_aps = {{0.2, 0.4, 0.6, 0.8}, {0.0, 0.1, 0.2, 0.3}};
  m.label_tp_errors = {{0.3, 0.2, 2.5, 1.4, 0.1}, {0.5, 0.4, 0.1, 1.0, 0.3}};
  EXPECT_DOUBLE_EQ(m.mean_dist_ap(0), 0.5);
  EXPECT_DOUBLE_EQ(m.mean_dist_ap(1), 0.15);
  EXPECT_DOUBLE_EQ(m.mean_ap(), 0.325);
  // Mean errors: 0.4, 0.3, 1.3, 1.2, 0.2 -> scores 0.6, 0.7, 0, 0, 0.8.
  const double nds = (5 * 0.325 + 0.6 + 0.7 + 0 + 0 + 0.8) / 10;
  EXPECT_NEAR(m.nd_score(), nds, 1e-12);
}

TEST(NuScenesDetectionMetrics, ShiftOfThreeQuartersOfAMetreLosesOnlyTheHalfMetreThreshold) {
  EvalBoxes gt, pred;
  perfect_case(gt, pred, 0.75);
  const DetectionMetrics m = evaluate_detection(gt, pred, car_only());
  ASSERT_EQ(m.config.dist_ths[0], 0.5);
  EXPECT_DOUBLE_EQ(m.label_aps[0][0], 0.0);
  EXPECT_DOUBLE_EQ(m.label_aps[0][1], 1.0);
  EXPECT_DOUBLE_EQ(m.label_aps[0][2], 1.0);
  EXPECT_DOUBLE_EQ(m.label_aps[0][3], 1.0);
  EXPECT_DOUBLE_EQ(m.mean_ap(), 0.75);
  EXPECT_NEAR(m.label_tp_errors[0][0], 0.75, 1e-12);  // ATE at 2 m
  EXPECT_NEAR(m.label_tp_errors[0][1], 0.0, 1e-12);
}

TEST(NuScenesDetectionMetrics, EmptyPredictionsGiveApZeroAndErrorsOne) {
  EvalBoxes gt, pred, none;
  perfect_case(gt, pred);
  for (const std::string& token : gt.sample_tokens()) none.add_boxes(token, {});
  const DetectionMetrics m = evaluate_detection(gt, none, car_only());
  for (double ap : m.label_aps[0]) EXPECT_DOUBLE_EQ(ap, 0.0);
  for (double e : m.label_tp_errors[0]) EXPECT_DOUBLE_EQ(e, 1.0);
  EXPECT_DOUBLE_EQ(m.nd_score(), 0.0);
}

// GT: one car in sample "a". Predictions: one in "a" (a true positive) and
// one in "b" (a false positive), both with score 0.5.
void tie_case(EvalBoxes& gt, EvalBoxes& pred, bool fp_sample_last) {
  const std::vector<std::string> order =
      fp_sample_last ? std::vector<std::string>{"a", "b"} : std::vector<std::string>{"b", "a"};
  for (const std::string& token : order) {
    gt.add_boxes(token, token == "a" ? std::vector<EvalBox>{box("a", 10, 0)} : std::vector<EvalBox>{});
    pred.add_boxes(token, {box(token, 10, 0, "car", 0.5)});
  }
}

TEST(NuScenesDetectionMetrics, ScoreTiesGoToTheLaterBoxAsInTheDevkit) {
  {
    // "b" comes later, so its false positive is ranked first: precision
    // rises linearly from 0 at recall 0 to 0.5 at recall 1, and
    // AP = sum_{i=20..100} (0.005 i - 0.1) / 90 / 0.9 = 16.2 / 81.
    EvalBoxes gt, pred;
    tie_case(gt, pred, true);
    const auto md = accumulate(gt, pred, "car", 2.0);
    EXPECT_NEAR(md.precision[50], 0.25, 1e-15);
    EXPECT_NEAR(calc_ap(md, 0.1, 0.1), 16.2 / 81, 1e-12);
  }
  {
    // The true positive first: precision 1 up to recall 1, where it is 0.5
    // (numpy.interp takes the last of equal recalls).
    EvalBoxes gt, pred;
    tie_case(gt, pred, false);
    const auto md = accumulate(gt, pred, "car", 2.0);
    EXPECT_DOUBLE_EQ(md.precision[99], 1.0);
    EXPECT_DOUBLE_EQ(md.precision[100], 0.5);
    EXPECT_NEAR(calc_ap(md, 0.1, 0.1), (89 * 0.9 + 0.4) / 90 / 0.9, 1e-12);
  }
}

TEST(NuScenesDetectionMetrics, TiedPredictionsInOneSampleMatchInReverseOrder) {
  // Two tied predictions near one ground-truth car: the later one (0.2 m
  // away) is matched, the earlier one (0.3 m) is a false positive.
  EvalBoxes gt, pred;
  gt.add_boxes("s", {box("s", 10, 0), box("s", 30, 0)});
  pred.add_boxes("s", {box("s", 10.3, 0, "car", 0.5), box("s", 10.2, 0, "car", 0.5)});
  const auto md = accumulate(gt, pred, "car", 2.0);
  EXPECT_NEAR(calc_tp(md, 0.1, TpMetric::kTrans), 0.2, 1e-12);
  // Precision 1 below recall 0.5, 0.5 exactly at recall 0.5, then 0.
  EXPECT_DOUBLE_EQ(md.precision[49], 1.0);
  EXPECT_DOUBLE_EQ(md.precision[50], 0.5);
  EXPECT_DOUBLE_EQ(md.precision[51], 0.0);
  EXPECT_EQ(md.max_recall_ind(), 50);
  EXPECT_NEAR(calc_ap(md, 0.1, 0.1), (39 * 0.9 + 0.4) / 90 / 0.9, 1e-12);
}

TEST(NuScenesDetectionMetrics, TpErrorsByHand) {
  EvalBoxes gt, pred;
  EvalBox g = box("s", 10, 0);
  g.attribute_name = "vehicle.parked";
  EvalBox p = box("s", 10.3, 0.4, "car", 0.8);  // 0.5 m away
  p.size = {2, 2, 1.5};                         // scale IoU 1/2
  p.rotation = yaw_quaternion(0.25);
  p.velocity = {4, 4};                  // |(3, 4)| = 5
  p.attribute_name = "vehicle.moving";  // wrong attribute
  gt.add_boxes("s", {g});
  pred.add_boxes("s", {p});
  const DetectionMetrics m = evaluate_detection(gt, pred, car_only());
  const auto e = m.label_tp_errors[0];
  EXPECT_NEAR(e[0], 0.5, 1e-12);
  EXPECT_NEAR(e[1], 0.5, 1e-12);
  EXPECT_NEAR(e[2], 0.25, 1e-12);
  EXPECT_NEAR(e[3], 5.0, 1e-12);
  EXPECT_NEAR(e[4], 1.0, 1e-12);
  // One of one found at full precision: AP 1 at 1, 2, 4 m; 0.5 m misses.
  EXPECT_DOUBLE_EQ(m.label_aps[0][0], 0.0);
  EXPECT_DOUBLE_EQ(m.label_aps[0][1], 1.0);
}

TEST(NuScenesDetectionMetrics, NanErrorsAreSkippedByTheCumulativeMean) {
  EXPECT_EQ(cummean({std::nan(""), 2, std::nan(""), 4}), (std::vector<double>{0, 2, 2, 3}));
  EXPECT_EQ(cummean({std::nan(""), std::nan("")}), (std::vector<double>{1, 1}));
  // A ground truth without attribute gives NaN accuracy; all NaN -> error 1.
  EvalBoxes gt, pred;
  EvalBox g = box("s", 10, 0);
  g.attribute_name = "";
  gt.add_boxes("s", {g});
  pred.add_boxes("s", {box("s", 10, 0, "car", 0.5)});
  const DetectionMetrics m = evaluate_detection(gt, pred, car_only());
  EXPECT_DOUBLE_EQ(m.label_tp_errors[0][4], 1.0);
}

TEST(NuScenesDetectionMetrics, BarrierOrientationHasPeriodPi) {
  EXPECT_NEAR(angle_diff(0.1, -0.1, 2 * M_PI), 0.2, 1e-15);
  EXPECT_NEAR(angle_diff(3.1, -3.1, 2 * M_PI), 6.2 - 2 * M_PI, 1e-12);
  EXPECT_NEAR(angle_diff(M_PI, 0, M_PI), 0.0, 1e-12);
  EvalBoxes gt, pred;
  gt.add_boxes("s", {box("s", 10, 0, "barrier")});
  EvalBox p = box("s", 10, 0, "barrier", 0.5);
  p.rotation = yaw_quaternion(M_PI - 0.1);
  pred.add_boxes("s", {p});
  const auto md = accumulate(gt, pred, "barrier", 2.0);
  EXPECT_NEAR(calc_tp(md, 0.1, TpMetric::kOrient), 0.1, 1e-9);
}

TEST(NuScenesDetectionMetrics, ClassRangesAndEmptyBoxesAreFiltered) {
  EvalBoxes gt, pred;
  EvalBox far_car = box("s", 50, 0);  // at the range: dropped (strict)
  EvalBox empty = box("s", 20, 0);
  empty.num_pts = 0;                            // no point inside: dropped
  EvalBox ped = box("s", 45, 0, "pedestrian");  // pedestrians end at 40 m
  gt.add_boxes("s", {box("s", 49.5, 0), far_car, empty, ped});
  pred.add_boxes("s", {box("s", 49.5, 0, "car", 0.9), box("s", 60, 0, "car", 0.95)});
  EvalBoxes filtered = gt;
  filter_eval_boxes(filtered, detection_cvpr_2019());
  ASSERT_EQ(filtered.boxes(0).size(), 1u);
  EXPECT_EQ(filtered.boxes(0)[0].translation.x(), 49.5);
  // The prediction beyond 50 m is not a false positive either.
  const DetectionMetrics m = evaluate_detection(gt, pred, car_only());
  EXPECT_DOUBLE_EQ(m.label_aps[0][0], 1.0);
}

TEST(NuScenesDetectionMetrics, BicyclesInBikeRacksAreIgnored) {
  EvalBoxes gt, pred;
  gt.add_boxes("s", {box("s", 10, 0, "bicycle"), box("s", 20, 0, "bicycle")});
  pred.add_boxes("s", {box("s", 10, 0, "bicycle", 0.9), box("s", 20, 0, "bicycle", 0.8)});
  BikeRacks racks;
  racks["s"].push_back({Eigen::Vector3d(10.5, 0, 1), Eigen::Vector3d(2, 3, 2), Eigen::Quaterniond::Identity()});
  EvalBoxes filtered = gt;
  filter_eval_boxes(filtered, detection_cvpr_2019(), &racks);
  ASSERT_EQ(filtered.boxes(0).size(), 1u);
  EXPECT_EQ(filtered.boxes(0)[0].translation.x(), 20);
  // Rack faces are inclusive: length 3 along x from 9 to 12.
  EXPECT_TRUE(contains_point(racks["s"][0], {9, 1, 1}));
  EXPECT_FALSE(contains_point(racks["s"][0], {8.99, 0, 1}));
  const DetectionMetrics m = evaluate_detection(gt, pred, detection_cvpr_2019().restricted_to({"bicycle"}), &racks);
  EXPECT_DOUBLE_EQ(m.label_aps[0][0], 1.0);
}

TEST(NuScenesDetectionMetrics, SummaryJsonHasTheDevkitLayout) {
  EvalBoxes gt, pred;
  perfect_case(gt, pred);
  pred.meta = {{"use_lidar", true}};
  const auto j = evaluate_detection(gt, pred, detection_cvpr_2019()).summary_json();
  std::vector<std::string> keys;
  for (const auto& [k, v] : j.items()) keys.push_back(k);
  EXPECT_EQ(keys, (std::vector<std::string>{"label_aps", "mean_dist_aps", "mean_ap", "label_tp_errors", "tp_errors",
                                            "tp_scores", "nd_score", "eval_time", "cfg", "meta"}));
  EXPECT_DOUBLE_EQ(j["label_aps"]["car"]["0.5"].get<double>(), 1.0);
  EXPECT_TRUE(j["label_aps"]["car"].contains("4.0"));
  EXPECT_TRUE(j["label_tp_errors"]["traffic_cone"]["attr_err"].is_null());  // NaN
  EXPECT_DOUBLE_EQ(j["mean_ap"].get<double>(), 0.1);
  EXPECT_EQ(j["cfg"]["class_range"]["car"].get<double>(), 50);
  EXPECT_EQ(j["meta"]["use_lidar"], true);
}

TEST(NuScenesDetectionMetrics, BadInputsAreNamed) {
  EvalBoxes gt, pred;
  perfect_case(gt, pred);
  gt.source = "gt.json";
  pred.source = "pred.json";
  EvalBoxes missing = pred;
  missing = EvalBoxes{};
  missing.source = "pred.json";
  missing.add_boxes("s0", pred.boxes(0));
  EXPECT_TRUE(contains(error_of([&] { evaluate_detection(gt, missing, car_only()); }), "'s1'"));
  EvalBoxes extra = pred;
  extra.add_boxes("ghost", {});
  EXPECT_TRUE(contains(error_of([&] { evaluate_detection(gt, extra, car_only()); }), "'ghost'"));
  EvalBoxes crowded = pred;
  crowded.boxes(0).resize(501, pred.boxes(0)[0]);
  EXPECT_TRUE(contains(error_of([&] { evaluate_detection(gt, crowded, car_only()); }), "501 boxes"));
  EvalBoxes no_ego = pred;
  no_ego.boxes(1)[2].ego_translation.reset();
  const std::string e = error_of([&] { evaluate_detection(gt, no_ego, car_only()); });
  EXPECT_TRUE(contains(e, "pred.json: results['s1'][2]") && contains(e, "ego_translation")) << e;
  DetectionConfig bad = car_only();
  bad.dist_th_tp = 3;
  EXPECT_THROW(evaluate_detection(gt, pred, bad), std::invalid_argument);
  EXPECT_THROW(detection_cvpr_2019().restricted_to({"tram"}), std::invalid_argument);
}

TEST(NuScenesDetectionConfig, ParsesTheDevkitFileAndRejectsBadOnes) {
  const std::string text = R"({"class_range": {"car": 50, "pedestrian": 40}, "dist_fcn": "center_distance",
    "dist_ths": [0.5, 1.0, 2.0, 4.0], "dist_th_tp": 2.0, "min_recall": 0.1, "min_precision": 0.1,
    "max_boxes_per_sample": 500, "mean_ap_weight": 5})";
  const DetectionConfig c = parse_detection_config(text, "cfg.json");
  EXPECT_EQ(c.class_names(), (std::vector<std::string>{"car", "pedestrian"}));
  EXPECT_EQ(c.range_of("pedestrian"), 40);
  EXPECT_EQ(detection_config_json(c)["dist_ths"].size(), 4u);
  std::string bad = text;
  bad.replace(bad.find("center_distance"), 15, "iou");
  EXPECT_TRUE(contains(error_of([&] { parse_detection_config(bad, "cfg.json"); }), "dist_fcn"));
  bad = text;
  bad.replace(bad.find("\"dist_th_tp\": 2.0"), 17, "\"dist_th_tp\": 3.0");
  EXPECT_TRUE(contains(error_of([&] { parse_detection_config(bad, "cfg.json"); }), "dist_th_tp"));
  EXPECT_TRUE(contains(error_of([&] { parse_detection_config("{", "cfg.json"); }), "cfg.json: invalid JSON"));
  bad = text;
  bad.replace(bad.find("\"car\""), 5, "\"tram\"");
  EXPECT_TRUE(contains(error_of([&] { parse_detection_config(bad, "cfg.json"); }), "tram"));
}

}  // namespace
}  // namespace toda::eval::nuscenes
