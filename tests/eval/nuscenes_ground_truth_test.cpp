// Ground truth from a nuScenes database, as the devkit's load_gt,
// add_center_dist and filter_eval_boxes build it.
#include "model/eval/nuscenes_ground_truth.h"

#include <gtest/gtest.h>

#include <cmath>

#include "augment/data/dataset.h"
#include "model/eval/nuscenes_detection_metrics.h"
#include "tests/data/test_support.h"

namespace toda::eval::nuscenes {
namespace {

using namespace data::nuscenes;
using data::testing_support::contains;
using data::testing_support::error_of;

SampleAnnotation annotation(const std::string& token, const std::string& sample, const std::string& instance,
                            Eigen::Vector3d translation) {
  SampleAnnotation a;
  a.token = token;
  a.sample_token = sample;
  a.instance_token = instance;
  a.translation = translation;
  a.size = {2, 4, 1.5};
  a.num_lidar_pts = 3;
  a.num_radar_pts = 2;
  return a;
}

// Three samples 0.5 s apart. A car seen in all three, a lone pedestrian, a
// bicycle inside a bike rack, and an animal (no detection name).
Tables tables() {
  Tables t;
  t.attribute = {{"at_moving", "vehicle.moving", ""}, {"at_standing", "pedestrian.standing", ""}};
  t.sensor = {{"lidar", "LIDAR_TOP", "lidar"}};
  t.calibrated_sensor = {{"cs", "lidar", {1, 0, 2}, Eigen::Quaterniond::Identity(), std::nullopt}};
  t.category = {{"c_car", "vehicle.car", "", std::nullopt},
                {"c_ped", "human.pedestrian.adult", "", std::nullopt},
                {"c_bike", "vehicle.bicycle", "", std::nullopt},
                {"c_rack", "static_object.bicycle_rack", "", std::nullopt},
                {"c_animal", "animal", "", std::nullopt}};
  t.ego_pose = {{"e1", {100, 200, 0}, Eigen::Quaterniond::Identity(), 1000000},
                {"e2", {101, 200, 0}, Eigen::Quaterniond::Identity(), 1500000},
                {"e3", {102, 200, 0}, Eigen::Quaterniond::Identity(), 2000000}};
  t.log = {{"log", "logfile", "n000", "2018-01-01", "boston-seaport"}};
  t.map = {{"map", {"log"}, "semantic_prior", "maps/map.png"}};
  t.scene = {{"scene", "scene-0001", "", "log", 3, "s1", "s3"}};
  t.sample = {
      {"s1", 1000000, "scene", "s2", ""}, {"s2", 1500000, "scene", "s3", "s1"}, {"s3", 2000000, "scene", "", "s2"}};
  t.sample_data = {{"d1", "s1", "e1", "cs", "samples/LIDAR_TOP/1.pcd.bin", "pcd", 0, 0, 1000000, true, "d2", ""},
                   {"d2", "s2", "e2", "cs", "samples/LIDAR_TOP/2.pcd.bin", "pcd", 0, 0, 1500000, true, "d3", "d1"},
                   {"d3", "s3", "e3", "cs", "samples/LIDAR_TOP/3.pcd.bin", "pcd", 0, 0, 2000000, true, "", "d2"}};
  t.instance = {{"i_car", "c_car", 3, "car1", "car3"},
                {"i_ped", "c_ped", 1, "ped", "ped"},
                {"i_bike", "c_bike", 1, "bike", "bike"},
                {"i_rack", "c_rack", 1, "rack", "rack"},
                {"i_animal", "c_animal", 1, "animal", "animal"}};
  SampleAnnotation car1 = annotation("car1", "s1", "i_car", {110, 200, 1});
  SampleAnnotation car2 = annotation("car2", "s2", "i_car", {111, 201, 1});
  SampleAnnotation car3 = annotation("car3", "s3", "i_car", {113, 202, 1});
  car1.next = "car2";
  car2.prev = "car1";
  car2.next = "car3";
  car3.prev = "car2";
  car2.attribute_tokens = {"at_moving"};
  SampleAnnotation ped = annotation("ped", "s2", "i_ped", {101, 210, 1});
  ped.attribute_tokens = {"at_standing"};
  ped.num_lidar_pts = 0;
  ped.num_radar_pts = 0;
  SampleAnnotation bike = annotation("bike", "s2", "i_bike", {121, 200, 1});
  SampleAnnotation rack = annotation("rack", "s2", "i_rack", {121.5, 200, 1});
  rack.size = {3, 3, 2};
  SampleAnnotation animal = annotation("animal", "s2", "i_animal", {105, 200, 1});
  t.sample_annotation = {car1, car2, car3, ped, bike, rack, animal};
  return t;
}

TEST(NuScenesGroundTruth, BoxesAsTheDevkitLoadsThem) {
  const Database db(tables(), "v1.0-test");
  const EvalBoxes gt = load_ground_truth(db, {"s2", "s1"});
  EXPECT_EQ(gt.sample_tokens(), (std::vector<std::string>{"s2", "s1"}));
  const auto& s2 = gt.boxes(0);
  ASSERT_EQ(s2.size(), 3u);  // car, pedestrian, bicycle; no rack, no animal
  const EvalBox& car = s2[0];
  EXPECT_EQ(car.detection_name, "car");
  EXPECT_EQ(car.attribute_name, "vehicle.moving");
  EXPECT_EQ(car.num_pts, 5);
  EXPECT_EQ(*car.ego_translation, Eigen::Vector3d(10, 1, 1));  // minus the LIDAR_TOP ego pose (101, 200, 0)
  EXPECT_NEAR(car.velocity.x(), 3.0, 1e-12);                   // centred: (113 - 110) / 1 s
  EXPECT_NEAR(car.velocity.y(), 2.0, 1e-12);
  EXPECT_EQ(car.detection_score, -1);
  EXPECT_TRUE(std::isnan(s2[1].velocity.x()));  // a lone annotation
  EXPECT_EQ(s2[1].attribute_name, "pedestrian.standing");
  EXPECT_EQ(s2[1].num_pts, 0);
  EXPECT_EQ(s2[2].attribute_name, "");
  const EvalBox& first_car = gt.boxes(1)[0];
  EXPECT_NEAR(first_car.velocity.x(), 2.0, 1e-12);  // forward difference to car2 over 0.5 s
  EXPECT_NEAR(first_car.velocity.y(), 2.0, 1e-12);
}

TEST(NuScenesGroundTruth, FilteringDropsEmptyBoxesAndBikesInRacks) {
  const Database db(tables(), "v1.0-test");
  const std::vector<std::string> samples = {"s1", "s2", "s3"};
  EvalBoxes gt = load_ground_truth(db, samples);
  const BikeRacks racks = load_bike_racks(db, samples);
  ASSERT_EQ(racks.at("s2").size(), 1u);
  filter_eval_boxes(gt, detection_cvpr_2019(), &racks);
  ASSERT_EQ(gt.boxes(1).size(), 1u);  // the pedestrian has no point, the bicycle is in the rack
  EXPECT_EQ(gt.boxes(1)[0].detection_name, "car");
}

TEST(NuScenesGroundTruth, CenterDistancesOfPredictions) {
  const Database db(tables(), "v1.0-test");
  EvalBoxes pred;
  EvalBox p;
  p.sample_token = "s3";
  p.translation = {150, 190, 1};
  pred.add_boxes("s3", {p});
  add_center_dist(db, pred);
  EXPECT_EQ(*pred.boxes(0)[0].ego_translation, Eigen::Vector3d(48, -10, 1));
  EvalBoxes ghost;
  ghost.add_boxes("ghost", {});
  EXPECT_TRUE(contains(error_of([&] { add_center_dist(db, ghost); }), "'ghost'"));
  EXPECT_TRUE(contains(error_of([&] { load_ground_truth(db, {"ghost"}); }), "'ghost'"));
}

TEST(NuScenesGroundTruth, TwoAttributesAreAnError) {
  Tables t = tables();
  t.sample_annotation[1].attribute_tokens = {"at_moving", "at_standing"};
  const Database db(std::move(t), "v1.0-test");
  const std::string e = error_of([&] { load_ground_truth(db, {"s2"}); });
  EXPECT_TRUE(contains(e, "'car2'") && contains(e, "at most one attribute")) << e;
}

}  // namespace
}  // namespace toda::eval::nuscenes
