#include "augment/data/kitti_results.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"
#include "augment/data/kitti_label.h"
#include "augment/data/kitti_text.h"

namespace toda::data {
namespace {

TEST(KittiResults, LinesHaveSixteenValuesAndReadBack) {
  const KittiCalib calib = default_kitti_calib();
  Box3D car;
  car.center << 10, 0, 0.9;  // unified frame: 1.6 m ground shift included
  car.size << 4, 1.8, 1.6;
  car.heading = 0;
  car.score = 0.75f;
  Box3D ped = car;
  ped.cls = ObjectClass::kPedestrian;
  ped.center << 15, -3, 0.9;
  ped.size << 0.8, 0.6, 1.7;
  ped.score = 0.125f;
  const std::string text = format_kitti_results({car, ped}, calib, "results/000004.txt");
  const std::vector<kitti::TextLine> lines = kitti::split_lines(text);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(kitti::split_blanks(lines[0].text).size(), 16u);
  // Car: ry = -0 - pi/2; bottom centre z = 0.9 - 1.6 - 0.8 = -1.5 (LiDAR)
  // -> y_cam = 1.5 - 0.08; z_cam = 10 - 0.27.
  const std::vector<KittiObject> objects = parse_kitti_labels(text, "results/000004.txt");
  EXPECT_EQ(objects[0].type, "Car");
  EXPECT_EQ(objects[0].truncated, -1);
  EXPECT_EQ(objects[0].occluded, -1);
  EXPECT_NEAR(objects[0].location.y(), 1.42, 1e-6);
  EXPECT_NEAR(objects[0].location.z(), 9.73, 1e-6);
  EXPECT_NEAR(objects[0].rotation_y, -M_PI / 2, 1e-6);
  EXPECT_NEAR(*objects[0].score, 0.75, 1e-6);
  EXPECT_EQ(objects[1].type, "Pedestrian");
  EXPECT_NEAR(*objects[1].score, 0.125, 1e-6);
}

TEST(KittiResults, WritesAFilePerFrameAndRejectsBadBoxes) {
  const std::string dir = (std::filesystem::temp_directory_path() / "toda_kitti_results_test/data").string();
  std::filesystem::remove_all(dir);
  Box3D b;
  b.center << 10, 2, 1;
  b.size << 4, 2, 1.5;
  b.score = 0.5f;
  write_kitti_results(dir, "000123", {b, b}, default_kitti_calib());
  EXPECT_EQ(read_kitti_labels(dir + "/000123.txt").size(), 2u);
  write_kitti_results(dir, "000124", {}, default_kitti_calib());
  EXPECT_EQ(read_whole_file(dir + "/000124.txt"), "");
  b.score = std::nanf("");
  try {
    write_kitti_results(dir, "000125", {b}, default_kitti_calib());
    ADD_FAILURE() << "wrote a NaN score";
  } catch (const DatasetError& e) {
    EXPECT_EQ(std::string(e.what()), dir + "/000125.txt: box 0: non-finite score");
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/000125.txt"));
  EXPECT_THROW(write_kitti_results(dir, "../x", {}, default_kitti_calib()), DatasetError);
  std::filesystem::remove_all(dir + "/..");
}

}  // namespace
}  // namespace toda::data
