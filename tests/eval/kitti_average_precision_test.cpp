// KITTI AP by hand: the official threshold sampling, R40 against R11,
// difficulties, neighbouring classes and the every-object-easy mode.
#include "model/eval/kitti_average_precision.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "augment/data/dataset.h"
#include "augment/data/geometry.h"
#include "model/eval/kitti_eval_frames.h"
#include "tests/data/test_support.h"

namespace toda::eval::kitti {
namespace {

using data::KittiObject;
using data::testing_support::contains;
using data::testing_support::error_of;
using data::testing_support::ScratchDir;

// A car 4 x 1.6 x 1.5 m, `depth` metres ahead, easy unless told otherwise.
KittiObject car(double x, double depth, double height_px = 60, int occluded = 0, double truncated = 0) {
  KittiObject o;
  o.type = "Car";
  o.truncated = truncated;
  o.occluded = occluded;
  o.bbox = Eigen::Vector4d(100, 100, 200, 100 + height_px);
  o.dimensions = Eigen::Vector3d(1.5, 1.6, 4.0);  // h, w, l
  o.location = Eigen::Vector3d(x, 1.7, depth);
  return o;
}

KittiObject detection(KittiObject o, double score) {
  o.score = score;
  return o;
}

const MetricResult& bev_of(const EvalResult& r, const std::string& name) {
  for (const auto& c : r.classes)
    if (c.name == name) return c.bev;
  ADD_FAILURE() << "no class " << name;
  return r.classes.at(0).bev;
}

TEST(KittiAveragePrecision, ThresholdsFollowTheOfficialSampling) {
  // 2 ground-truth objects, 1 found: one threshold. 2 of 2: two.
  EXPECT_EQ(get_thresholds({0.9}, 2), (std::vector<double>{0.9}));
  EXPECT_EQ(get_thresholds({0.4, 0.9}, 2), (std::vector<double>{0.9, 0.4}));
  // 80 of 80: recall steps of 1/80 against targets of 1/40 pick 41 scores
  // (indices 0, 1, 3, 5, ..., 79 of the sorted list).
  std::vector<double> scores;
  for (int i = 0; i < 80; ++i) scores.push_back(1.0 - i / 100.0);
  const auto t = get_thresholds(scores, 80);
  ASSERT_EQ(t.size(), 41u);
  EXPECT_EQ(t[0], scores[0]);
  EXPECT_EQ(t[1], scores[1]);
  EXPECT_EQ(t[2], scores[3]);
  EXPECT_EQ(t[40], scores[79]);
  EXPECT_TRUE(get_thresholds({}, 0).empty());
  EXPECT_THROW(get_thresholds({0.5}, 0), std::invalid_argument);
}

TEST(KittiAveragePrecision, OneOfTwoFoundR40AgainstR11ByHand) {
  // One threshold with precision 1: the envelope is [1, 0, ..., 0], so
  // R40 (points 1..40) is 0 and R11 (points 0, 4, ..., 40) is 1/11.
  std::vector<EvalFrame> frames(1);
  frames[0].ground_truth = {car(-4, 20), car(4, 30)};
  frames[0].detections = {detection(car(-4, 20), 0.9)};
  const EvalResult r = evaluate_kitti(frames);
  ASSERT_EQ(r.classes.size(), 1u);
  EXPECT_EQ(r.classes[0].name, "car");
  EXPECT_DOUBLE_EQ(r.classes[0].box3d.ap_r40[0], 0.0);
  EXPECT_DOUBLE_EQ(r.classes[0].box3d.ap_r11[0], 1.0 / 11);
  EXPECT_NEAR(r.to_json()["car"]["3d"]["easy_R11"].get<double>(), 100.0 / 11, 1e-12);
  // Both found: thresholds [s1, s2], envelope [1, 1, 0, ...]:
  // R40 = 1/40 (the "k/40" of few ground-truth boxes), R11 = 1/11.
  frames[0].detections.push_back(detection(car(4, 30), 0.8));
  const EvalResult both = evaluate_kitti(frames);
  EXPECT_DOUBLE_EQ(both.classes[0].box3d.ap_r40[0], 1.0 / 40);
  EXPECT_DOUBLE_EQ(both.classes[0].bev.ap_r11[2], 1.0 / 11);
}

std::vector<EvalFrame> many_cars(int n, bool with_moderate_miss) {
  std::vector<EvalFrame> frames(n);
  for (int i = 0; i < n; ++i) {
    frames[i].id = std::to_string(i);
    frames[i].ground_truth = {car(-3, 15 + i % 7)};
    frames[i].detections = {detection(car(-3, 15 + i % 7), 0.99 - 0.001 * i)};
    if (with_moderate_miss) frames[i].ground_truth.push_back(car(5, 25, /*height_px=*/30, /*occluded=*/1));
  }
  return frames;
}

TEST(KittiAveragePrecision, PerfectDetectionsOfEnoughObjectsGiveApOne) {
  const EvalResult r = evaluate_kitti(many_cars(80, false));
  for (const MetricResult* m : {&r.classes[0].bev, &r.classes[0].box3d})
    for (int d = 0; d < 3; ++d) {
      EXPECT_DOUBLE_EQ(m->ap_r40[d], 1.0);
      EXPECT_DOUBLE_EQ(m->ap_r11[d], 1.0);
    }
  EXPECT_EQ(r.classes[0].num_ground_truth, (std::array<int, 3>{80, 80, 80}));
}

TEST(KittiAveragePrecision, NoDetectionsGiveApZero) {
  std::vector<EvalFrame> frames = many_cars(80, false);
  for (auto& f : frames) f.detections.clear();
  const EvalResult r = evaluate_kitti(frames);
  ASSERT_EQ(r.classes.size(), 1u);
  for (int d = 0; d < 3; ++d) {
    EXPECT_EQ(r.classes[0].box3d.ap_r40[d], 0.0);
    EXPECT_EQ(r.classes[0].bev.ap_r11[d], 0.0);
  }
  // False positives only: still 0, and no ground truth at all is 0 too.
  for (auto& f : frames) f.detections = {detection(car(8, 40), 0.5)};
  EXPECT_EQ(evaluate_kitti(frames).classes[0].bev.ap_r40[0], 0.0);
  for (auto& f : frames) f.ground_truth.clear();
  EXPECT_EQ(evaluate_kitti(frames).classes[0].bev.ap_r40[0], 0.0);
}

TEST(KittiAveragePrecision, DifficultiesFilterTheGroundTruth) {
  // 80 easy cars found, 80 occluded 30-px cars missed. Easy ignores the
  // missed ones (AP 1). Moderate and hard count 160 with 80 found: 21
  // thresholds (recall 0 .. 0.5), so R40 = 20/40 and R11 = 6/11.
  const EvalResult r = evaluate_kitti(many_cars(80, true));
  const ClassResult& c = r.classes[0];
  EXPECT_EQ(r.difficulty_mode, DifficultyMode::kKitti);
  EXPECT_EQ(c.num_ground_truth, (std::array<int, 3>{80, 160, 160}));
  EXPECT_DOUBLE_EQ(c.box3d.ap_r40[0], 1.0);
  EXPECT_DOUBLE_EQ(c.box3d.ap_r40[1], 0.5);
  EXPECT_DOUBLE_EQ(c.box3d.ap_r40[2], 0.5);
  EXPECT_DOUBLE_EQ(c.bev.ap_r11[1], 6.0 / 11);
  // Every object easy: the same numbers for all three difficulties.
  EvalOptions all_easy;
  all_easy.difficulty_mode = DifficultyMode::kAllEasy;
  const EvalResult e = evaluate_kitti(many_cars(80, true), all_easy);
  EXPECT_EQ(e.classes[0].num_ground_truth, (std::array<int, 3>{160, 160, 160}));
  for (int d = 0; d < 3; ++d) EXPECT_DOUBLE_EQ(e.classes[0].box3d.ap_r40[d], 0.5);
}

TEST(KittiAveragePrecision, TruncationAndHeightLimits) {
  const auto flag = [](const KittiObject& o, Difficulty d) {
    return ground_truth_flag(o, "car", d, DifficultyMode::kKitti);
  };
  EXPECT_EQ(flag(car(0, 10, 41), Difficulty::kEasy), 0);
  EXPECT_EQ(flag(car(0, 10, 40), Difficulty::kEasy), 1);  // height must exceed 40 px
  EXPECT_EQ(flag(car(0, 10, 60, 0, 0.2), Difficulty::kEasy), 1);
  EXPECT_EQ(flag(car(0, 10, 60, 0, 0.2), Difficulty::kModerate), 0);
  EXPECT_EQ(flag(car(0, 10, 60, 2, 0.4), Difficulty::kModerate), 1);
  EXPECT_EQ(flag(car(0, 10, 60, 2, 0.4), Difficulty::kHard), 0);
  EXPECT_EQ(flag(car(0, 10, 60, 3, 0), Difficulty::kHard), 1);
  KittiObject van = car(0, 10);
  van.type = "Van";
  EXPECT_EQ(flag(van, Difficulty::kEasy), 1);
  KittiObject dont_care = car(0, 10);
  dont_care.type = "DontCare";
  EXPECT_EQ(flag(dont_care, Difficulty::kEasy), -1);
  // Detections: ignored below the minimum height (strictly), even of another class.
  KittiObject small_ped = car(0, 10, 20);
  small_ped.type = "Pedestrian";
  EXPECT_EQ(detection_flag(small_ped, "car", Difficulty::kEasy, DifficultyMode::kKitti), 1);
  EXPECT_EQ(detection_flag(car(0, 10, 40), "car", Difficulty::kEasy, DifficultyMode::kKitti), 0);
  EXPECT_EQ(detection_flag(car(0, 10, 24.9), "car", Difficulty::kHard, DifficultyMode::kKitti), 1);
  EXPECT_EQ(detection_flag(small_ped, "car", Difficulty::kEasy, DifficultyMode::kAllEasy), -1);
}

TEST(KittiAveragePrecision, VanDetectedAsCarIsNeitherTruePositiveNorFalsePositive) {
  std::vector<EvalFrame> frames = many_cars(80, false);
  for (auto& f : frames) {
    KittiObject van = car(6, 30);
    van.type = "Van";
    f.ground_truth.push_back(van);
    f.detections.push_back(detection(car(6, 30), 0.995));  // a Car detection on the van
  }
  const EvalResult r = evaluate_kitti(frames);
  EXPECT_DOUBLE_EQ(bev_of(r, "car").ap_r40[0], 1.0);
  // Evaluated as vans, the car-labelled detections do not count.
  EXPECT_DOUBLE_EQ(bev_of(r, "van").ap_r40[0], 0.0);
}

TEST(KittiAveragePrecision, ThreeDOverlapNeedsTheHeightToo) {
  // Raised by 0.5 m: same footprint (BEV IoU 1) but 3D IoU 1 / 2 < 0.7.
  std::vector<EvalFrame> frames = many_cars(80, false);
  for (auto& f : frames) f.detections[0].location.y() -= 0.5;
  const EvalResult r = evaluate_kitti(frames);
  EXPECT_DOUBLE_EQ(r.classes[0].bev.ap_r40[0], 1.0);
  EXPECT_DOUBLE_EQ(r.classes[0].box3d.ap_r40[0], 0.0);
  // Loosen the threshold below 1/2 and 3D is perfect again.
  EvalOptions loose;
  loose.min_overlap = 0.45;
  EXPECT_DOUBLE_EQ(evaluate_kitti(frames, loose).classes[0].box3d.ap_r40[0], 1.0);
}

TEST(KittiAveragePrecision, CameraBoxGivesTheCameraFrameIoU) {
  KittiObject a = car(0, 10), b = car(0, 10);
  b.rotation_y = M_PI / 2;  // 4 x 1.6 crossing: intersection 1.6 x 1.6
  const double inter = 1.6 * 1.6, area = 4 * 1.6;
  EXPECT_NEAR(data::bev_iou(camera_box(a), camera_box(b)), inter / (2 * area - inter), 1e-9);
  KittiObject c = car(1, 10);  // 1 m to the right, along the length (rotation_y 0 lies along x)
  EXPECT_NEAR(data::bev_iou(camera_box(a), camera_box(c)), 3.0 / 5.0, 1e-9);
  const data::Box3D box = camera_box(a);
  EXPECT_DOUBLE_EQ(box.center.z(), -1.7 + 0.75);  // bottom at y = 1.7 (y points down)
}

TEST(KittiAveragePrecision, EveryObjectEasyIsDetectedFromMissingImageFields) {
  std::vector<EvalFrame> frames = many_cars(80, true);
  for (auto& f : frames)
    for (auto& g : f.ground_truth) {
      g.bbox.setZero();
      g.occluded = -1;
      g.truncated = -1;
    }
  const EvalResult r = evaluate_kitti(frames);
  EXPECT_EQ(r.difficulty_mode, DifficultyMode::kAllEasy);
  EXPECT_EQ(r.classes[0].num_ground_truth, (std::array<int, 3>{160, 160, 160}));
  frames[3].ground_truth[0] = car(-3, 15 + 3);  // one object with image fields: KITTI rules
  EXPECT_EQ(evaluate_kitti(frames).difficulty_mode, DifficultyMode::kKitti);
  EXPECT_EQ(parse_difficulty_mode("all-easy"), DifficultyMode::kAllEasy);
  EXPECT_THROW(parse_difficulty_mode("easy"), std::invalid_argument);
}

TEST(KittiAveragePrecision, JsonLayoutInPercent) {
  const auto j = evaluate_kitti(many_cars(80, false)).to_json();
  std::vector<std::string> keys;
  for (const auto& [k, v] : j["car"]["bev"].items()) keys.push_back(k);
  EXPECT_EQ(keys,
            (std::vector<std::string>{"easy_R40", "moderate_R40", "hard_R40", "easy_R11", "moderate_R11", "hard_R11"}));
  EXPECT_DOUBLE_EQ(j["car"]["3d"]["moderate_R40"].get<double>(), 100.0);
  EXPECT_FALSE(j.contains("pedestrian"));
  EvalOptions named;
  named.classes = {"Car", "pedestrian"};  // requested classes appear even without objects
  const auto k = evaluate_kitti(many_cars(80, false), named).to_json();
  EXPECT_TRUE(k.contains("car") && k.contains("pedestrian"));
  EXPECT_DOUBLE_EQ(k["pedestrian"]["bev"]["easy_R40"].get<double>(), 0.0);
}

TEST(KittiAveragePrecision, BadInputsAreNamed) {
  std::vector<EvalFrame> frames(1);
  frames[0].id = "000007";
  frames[0].ground_truth = {car(0, 10)};
  KittiObject unscored = car(0, 10);
  unscored.line = 3;
  frames[0].detections = {unscored};
  try {
    evaluate_kitti(frames);
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_TRUE(contains(e.what(), "000007:3")) << e.what();
  }
  EvalOptions o;
  o.classes = {"tram"};
  frames[0].detections.clear();
  EXPECT_THROW(evaluate_kitti(frames, o), std::invalid_argument);
}

TEST(KittiEvalFrames, MatchesFilesByNameAndNamesWhatIsMissing) {
  ScratchDir dir("kitti_eval_frames");
  const std::string gt = dir.path + "/gt", det = dir.path + "/det";
  std::filesystem::create_directories(gt);
  std::filesystem::create_directories(det);
  const auto write = [](const std::string& path, const std::string& text) { std::ofstream(path) << text; };
  write(gt + "/000001.txt",
        "Car 0.00 0 -1.5 100 100 200 160 1.5 1.6 4.0 -3 1.7 15 0\n"
        "DontCare -1 -1 -10 500 100 600 200 -1 -1 -1 -1000 -1000 -1000 -10\n");
  write(gt + "/000000.txt", "");
  write(det + "/000001.txt", "Car -1 -1 -1.5 100 100 200 160 1.5 1.6 4.0 -3 1.7 15 0 0.9\n");
  write(det + "/000000.txt", "");
  const auto frames = read_eval_frames(gt, det);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].id, "000000");
  EXPECT_EQ(frames[1].ground_truth.size(), 2u);
  EXPECT_EQ(*frames[1].detections[0].score, 0.9);
  std::filesystem::remove(det + "/000000.txt");
  EXPECT_TRUE(contains(error_of([&] { read_eval_frames(gt, det); }), "000000.txt"));
  write(det + "/000000.txt", "Car -1 -1 -1.5 100 100 200 160 1.5 1.6 4.0 -3 1.7 15 0\n");
  const std::string e = error_of([&] { read_eval_frames(gt, det); });
  EXPECT_TRUE(contains(e, "000000.txt:1") && contains(e, "score")) << e;
  write(det + "/000000.txt", "Car -1 -1 -1.5 100 100 200 oops 1.5 1.6 4.0 -3 1.7 15 0 0.5\n");
  EXPECT_TRUE(contains(error_of([&] { read_eval_frames(gt, det); }), "oops"));
  write(det + "/000000.txt", "");
  write(det + "/000099.txt", "");
  EXPECT_TRUE(contains(error_of([&] { read_eval_frames(gt, det); }), "000099.txt"));
  EXPECT_TRUE(contains(error_of([&] { read_eval_frames(gt + "/nope", det); }), "not a folder"));
}

}  // namespace
}  // namespace toda::eval::kitti
