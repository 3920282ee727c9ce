// Detector evaluation on frames: hand-computed cases of the nuScenes-style
// and KITTI-style numbers (perfect boxes, a 0.75 m shift that loses exactly
// the 0.5 m threshold but keeps IoU 3.75 / 5.25 > 0.7, empty predictions,
// the 0-point and 50 m ground-truth rules), the JSON form, batching that
// changes no box, and the errors.
#include "worker/stages/detector_evaluation.h"

#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "../model/small_detector_config.h"
#include "model/centerpoint.h"

namespace toda::stages {
namespace {

// 3 frames x 15 cars on a grid (45 > 41 ground-truth boxes, so KITTI's
// R40 reaches 1 for perfect detections), heading 0 (length along x).
std::vector<data::Frame> grid_frames() {
  std::vector<data::Frame> frames;
  for (int f = 0; f < 3; ++f) {
    data::Frame frame;
    frame.frame_id = "f" + std::to_string(f);
    for (int k = 0; k < 15; ++k) {
      data::Box3D b;
      b.center = {-30.0 + 8.0 * (k % 5) + f, -12.0 + 10.0 * (k / 5), 0.8};
      b.size = {4.5, 1.9, 1.6};
      b.cls = data::ObjectClass::kCar;
      b.label = "Car";
      b.num_points = 40;
      frame.boxes.push_back(b);
    }
    frames.push_back(frame);
  }
  return frames;
}

std::vector<std::vector<data::Box3D>> as_predictions(const std::vector<data::Frame>& frames, double dx) {
  std::vector<std::vector<data::Box3D>> out;
  float score = 0.99f;
  for (const data::Frame& f : frames) {
    std::vector<data::Box3D> boxes;
    for (data::Box3D b : f.boxes) {
      b.center.x() += dx;
      b.score = score;
      score -= 0.01f;
      b.label = "car";
      b.num_points = -1;
      boxes.push_back(b);
    }
    out.push_back(boxes);
  }
  return out;
}

TEST(DetectorEvaluation, PerfectBoxesScoreOne) {
  const std::vector<data::Frame> frames = grid_frames();
  const DetectionEvaluation e = evaluate_predictions(frames, as_predictions(frames, 0), {"car"});
  EXPECT_EQ(e.num_frames, 3u);
  EXPECT_EQ(e.distance_thresholds, (std::vector<double>{0.5, 1.0, 2.0, 4.0}));
  const ClassEvaluation& car = e.at("car");
  for (double ap : car.ap_by_distance) EXPECT_NEAR(ap, 1.0, 1e-9);
  EXPECT_NEAR(car.mean_distance_ap, 1.0, 1e-9);
  EXPECT_NEAR(e.mean_ap, 1.0, 1e-9);
  EXPECT_NEAR(car.ate, 0.0, 1e-9);
  EXPECT_NEAR(car.ase, 0.0, 1e-9);
  EXPECT_NEAR(car.aoe, 0.0, 1e-9);
  EXPECT_NEAR(e.nd_score, 1.0, 1e-9);  // (5 * 1 + 5 * (1 - 0)) / 10
  EXPECT_NEAR(car.kitti_ap3d_r40, 1.0, 1e-9);
  EXPECT_NEAR(car.kitti_apbev_r40, 1.0, 1e-9);
  EXPECT_NEAR(car.kitti_ap3d_r11, 1.0, 1e-9);
  EXPECT_EQ(car.num_ground_truth, 45u);
  EXPECT_EQ(car.num_predictions, 45u);
  EXPECT_NEAR(car.max_recall, 1.0, 1e-9);
  EXPECT_NEAR(car.precision_at_max_recall, 1.0, 1e-9);
}

// The operating point at 2 m: a frame's boxes 3 m off are 15 false
// positives ranked first, so the 30 true ones reach recall 30 / 45 at
// precision 30 / 45.
TEST(DetectorEvaluation, OperatingPointAtTwoMetres) {
  const std::vector<data::Frame> frames = grid_frames();
  std::vector<std::vector<data::Box3D>> predictions = as_predictions(frames, 0);
  for (data::Box3D& b : predictions[2]) {
    b.center.x() += 3.0;
    b.score += 0.5f;
  }
  const ClassEvaluation car = evaluate_predictions(frames, predictions, {"car"}).at("car");
  EXPECT_NEAR(car.max_recall, 0.66, 1e-9);  // the last of the 101 recall points below 30 / 45
  EXPECT_NEAR(car.precision_at_max_recall, 30.0 / 45.0, 0.01);
  const ClassEvaluation none =
      evaluate_predictions(frames, std::vector<std::vector<data::Box3D>>(frames.size()), {"car"}).at("car");
  EXPECT_EQ(none.max_recall, 0.0);
  EXPECT_EQ(none.precision_at_max_recall, 0.0);
}

TEST(DetectorEvaluation, AShiftOfThreeQuartersOfAMetreLosesOnlyTheHalfMetreThreshold) {
  const std::vector<data::Frame> frames = grid_frames();
  const DetectionEvaluation e = evaluate_predictions(frames, as_predictions(frames, 0.75), {"car"});
  const ClassEvaluation& car = e.at("car");
  EXPECT_NEAR(car.ap_by_distance[0], 0.0, 1e-9);
  EXPECT_NEAR(car.ap_by_distance[1], 1.0, 1e-9);
  EXPECT_NEAR(car.ap_by_distance[2], 1.0, 1e-9);
  EXPECT_NEAR(car.ap_by_distance[3], 1.0, 1e-9);
  EXPECT_NEAR(car.mean_distance_ap, 0.75, 1e-9);
  EXPECT_NEAR(car.ate, 0.75, 1e-6);
  // IoU along the length: 3.75 / 5.25 = 0.714 > 0.7, so KITTI still matches all.
  EXPECT_NEAR(car.kitti_ap3d_r40, 1.0, 1e-9);
  // A 1.2 m shift: IoU 3.3 / 5.7 = 0.58, no KITTI match; nuScenes keeps 2 and 4 m.
  const DetectionEvaluation far = evaluate_predictions(frames, as_predictions(frames, 1.2), {"car"});
  EXPECT_NEAR(far.at("car").kitti_ap3d_r40, 0.0, 1e-9);
  EXPECT_NEAR(far.at("car").kitti_apbev_r40, 0.0, 1e-9);
  EXPECT_NEAR(far.at("car").mean_distance_ap, 0.5, 1e-9);
}

TEST(DetectorEvaluation, EmptyPredictionsScoreZero) {
  const std::vector<data::Frame> frames = grid_frames();
  const DetectionEvaluation e =
      evaluate_predictions(frames, std::vector<std::vector<data::Box3D>>(frames.size()), {"car"});
  EXPECT_NEAR(e.at("car").mean_distance_ap, 0.0, 1e-12);
  EXPECT_NEAR(e.at("car").kitti_ap3d_r40, 0.0, 1e-12);
  EXPECT_EQ(e.at("car").num_predictions, 0u);
}

TEST(DetectorEvaluation, IgnoresGroundTruthWithoutPointsOrBeyondTheClassRange) {
  std::vector<data::Frame> frames = grid_frames();
  const std::vector<std::vector<data::Box3D>> predictions = as_predictions(frames, 0);
  data::Box3D empty = frames[0].boxes[0];
  empty.center = {20, 20, 0.8};
  empty.num_points = 0;  // never seen by the sensor: the devkit drops it
  data::Box3D far = frames[1].boxes[0];
  far.center = {45, 30, 0.8};  // 54 m away, beyond car's 50 m
  frames[0].boxes.push_back(empty);
  frames[1].boxes.push_back(far);
  const DetectionEvaluation e = evaluate_predictions(frames, predictions, {"car"});
  EXPECT_NEAR(e.at("car").mean_distance_ap, 1.0, 1e-9);
  EXPECT_NEAR(e.at("car").kitti_ap3d_r40, 1.0, 1e-9);
  EXPECT_EQ(e.at("car").num_ground_truth, 45u);
  // A ground-truth car with points and no detection costs recall.
  data::Box3D missed = frames[2].boxes[0];
  missed.center = {15, 25, 0.8};
  frames[2].boxes.push_back(missed);
  EXPECT_LT(evaluate_predictions(frames, predictions, {"car"}).at("car").mean_distance_ap, 1.0);
}

TEST(DetectorEvaluation, JsonHasTheThresholdsAndNullForUndefinedNumbers) {
  const std::vector<data::Frame> frames = grid_frames();
  const DetectionEvaluation e = evaluate_predictions(frames, as_predictions(frames, 0), {"car", "bus"});
  const nlohmann::ordered_json j = e.to_json();
  EXPECT_EQ(j["num_frames"], 3);
  EXPECT_NEAR(j["classes"]["car"]["ap"]["0.5"].get<double>(), 1.0, 1e-9);
  EXPECT_TRUE(j["classes"]["car"]["ap"].contains("4.0"));
  EXPECT_TRUE(j["classes"]["bus"]["kitti_ap3d_r40"].is_null());  // KITTI has no bus
  EXPECT_NEAR(j["classes"]["bus"]["mean_distance_ap"].get<double>(), 0.0, 1e-12);  // no bus GT nor detection
  EXPECT_NEAR(j["mean_ap"].get<double>(), 0.5, 1e-9);  // mean over car (1) and bus (0)
  EXPECT_NE(e.format().find("car"), std::string::npos);
  EXPECT_THROW(e.at("truck"), std::out_of_range);
}

TEST(DetectorEvaluation, RejectsBadInput) {
  std::vector<data::Frame> frames = grid_frames();
  EXPECT_THROW(evaluate_predictions({}, {}, {"car"}), std::invalid_argument);
  EXPECT_THROW(evaluate_predictions(frames, as_predictions(frames, 0), {}), std::invalid_argument);
  std::vector<std::vector<data::Box3D>> short_list = as_predictions(frames, 0);
  short_list.pop_back();
  EXPECT_THROW(evaluate_predictions(frames, short_list, {"car"}), std::invalid_argument);
  frames[1].frame_id = "f0";
  EXPECT_THROW(evaluate_predictions(frames, as_predictions(frames, 0), {"car"}), std::invalid_argument);
  frames[1].frame_id = "";
  EXPECT_THROW(evaluate_predictions(frames, as_predictions(frames, 0), {"car"}), std::invalid_argument);
}

TEST(DetectorEvaluation, BatchingChangesNoPrediction) {
  at::set_num_threads(1);
  model::DetectorConfig c = model::testing::small_detector_config("eval_test", {});
  c.post_process.score_threshold = 0.0;  // an untrained head: keep whatever it scores
  at::manual_seed(3);
  model::CenterPoint net(c);
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(-12.f, 12.f);
  std::vector<data::Frame> frames(5);
  for (int f = 0; f < 5; ++f) {
    frames[static_cast<std::size_t>(f)].frame_id = "s" + std::to_string(f);
    data::PointMatrix& p = frames[static_cast<std::size_t>(f)].points.xyzi;
    p.resize(300 + 50 * f, 4);
    for (int i = 0; i < p.rows(); ++i) p.row(i) << u(rng), u(rng), 0.1f * std::abs(u(rng)), 0.5f;
  }
  // Boxes of equal score may come in either order: compare them sorted.
  const auto sorted = [](std::vector<std::vector<data::Box3D>> all) {
    for (auto& boxes : all)
      std::sort(boxes.begin(), boxes.end(), [](const data::Box3D& a, const data::Box3D& b) {
        const double sa = std::round(a.score * 1e4), sb = std::round(b.score * 1e4);
        if (sa != sb) return sa > sb;
        if (std::abs(a.center.x() - b.center.x()) > 1e-3) return a.center.x() < b.center.x();
        return a.center.y() < b.center.y();
      });
    return all;
  };
  const auto one = sorted(predict_frames(*net, frames, {1, false}));
  const auto three = sorted(predict_frames(*net, frames, {3, false}));
  ASSERT_EQ(one.size(), 5u);
  ASSERT_EQ(three.size(), 5u);
  std::size_t boxes = 0;
  for (std::size_t f = 0; f < 5; ++f) {
    ASSERT_EQ(one[f].size(), three[f].size()) << "frame " << f;
    boxes += one[f].size();
    for (std::size_t k = 0; k < one[f].size(); ++k) {
      EXPECT_NEAR(one[f][k].score, three[f][k].score, 1e-5);
      EXPECT_NEAR((one[f][k].center - three[f][k].center).norm(), 0.0, 1e-4);
    }
  }
  EXPECT_GT(boxes, 0u);
  EXPECT_THROW(predict_frames(*net, frames, {0, false}), std::invalid_argument);
  EXPECT_THROW(evaluate_detector(*net, {}), std::invalid_argument);
}

}  // namespace
}  // namespace toda::stages
