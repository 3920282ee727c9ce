#include "augment/data/kitti_calib.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "augment/data/dataset.h"

namespace toda::data {
namespace {

// A calibration file in KITTI's layout (values of the kind KITTI ships).
const char* const kCalibText =
    "P0: 7.215377000000e+02 0.000000000000e+00 6.095593000000e+02 0.000000000000e+00 0.000000000000e+00 "
    "7.215377000000e+02 1.728540000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 0.000000000000e+00\n"
    "P1: 7.215377000000e+02 0.000000000000e+00 6.095593000000e+02 -3.875744000000e+02 0.000000000000e+00 "
    "7.215377000000e+02 1.728540000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 0.000000000000e+00\n"
    "P2: 7.215377000000e+02 0.000000000000e+00 6.095593000000e+02 4.485728000000e+01 0.000000000000e+00 "
    "7.215377000000e+02 1.728540000000e+02 2.163791000000e-01 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 2.745884000000e-03\n"
    "P3: 7.215377000000e+02 0.000000000000e+00 6.095593000000e+02 -3.395242000000e+02 0.000000000000e+00 "
    "7.215377000000e+02 1.728540000000e+02 2.199936000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 2.729905000000e-03\n"
    "R0_rect: 9.999239000000e-01 9.837760000000e-03 -7.445048000000e-03 -9.869795000000e-03 "
    "9.999421000000e-01 -4.278459000000e-03 7.402527000000e-03 4.351614000000e-03 9.999631000000e-01\n"
    "Tr_velo_to_cam: 7.533745000000e-03 -9.999714000000e-01 -6.166020000000e-04 -4.069766000000e-03 "
    "1.480249000000e-02 7.280733000000e-04 -9.998902000000e-01 -7.631618000000e-02 9.998621000000e-01 "
    "7.523790000000e-03 1.480755000000e-02 -2.717806000000e-01\n"
    "Tr_imu_to_velo: 9.999976000000e-01 7.553071000000e-04 -2.035826000000e-03 -8.086759000000e-01 "
    "-7.854027000000e-04 9.998898000000e-01 -1.482298000000e-02 3.195559000000e-01 2.024406000000e-03 "
    "1.482454000000e-02 9.998881000000e-01 -7.997231000000e-01\n"
    "\n";

std::string error_of(const std::string& text) {
  try {
    parse_kitti_calib(text, "calib/000007.txt");
  } catch (const DatasetError& e) {
    return e.what();
  }
  return "";
}

TEST(KittiCalib, ParsesEveryMatrixRowMajor) {
  const KittiCalib c = parse_kitti_calib(kCalibText, "calib/000000.txt");
  ASSERT_TRUE(c.P0 && c.P1 && c.P3 && c.Tr_imu_to_velo);
  EXPECT_DOUBLE_EQ(c.P2(0, 0), 721.5377);
  EXPECT_DOUBLE_EQ(c.P2(0, 3), 44.85728);
  EXPECT_DOUBLE_EQ(c.P2(1, 3), 0.2163791);
  EXPECT_DOUBLE_EQ(c.P2(2, 3), 2.745884e-3);
  EXPECT_DOUBLE_EQ((*c.P1)(0, 3), -387.5744);
  EXPECT_DOUBLE_EQ(c.R0_rect(0, 1), 9.837760e-3);
  EXPECT_DOUBLE_EQ(c.R0_rect(1, 0), -9.869795e-3);
  EXPECT_DOUBLE_EQ(c.Tr_velo_to_cam(1, 3), -7.631618e-2);
  EXPECT_DOUBLE_EQ(c.Tr_velo_to_cam(2, 0), 9.998621e-1);
  EXPECT_DOUBLE_EQ((*c.Tr_imu_to_velo)(2, 3), -7.997231e-1);
}

TEST(KittiCalib, LidarAndRectifiedCameraAreInverse) {
  const KittiCalib c = parse_kitti_calib(kCalibText, "calib/000000.txt");
  const Eigen::Vector3d p(12.5, -3.25, -0.7);
  const Eigen::Vector3d rect = c.lidar_to_rect(p);
  // Hand check: T = R0_rect * Tr_velo_to_cam applied to p.
  const Eigen::Vector3d expected = c.R0_rect * (c.Tr_velo_to_cam.leftCols<3>() * p + c.Tr_velo_to_cam.col(3));
  EXPECT_NEAR((rect - expected).norm(), 0, 1e-12);
  EXPECT_NEAR((c.rect_to_lidar(rect) - p).norm(), 0, 1e-12);
  // KITTI's LiDAR looks along the camera's z: forward 12.5 m is ~12.2 m deep.
  EXPECT_NEAR(rect.z(), 12.2, 0.1);
}

TEST(KittiCalib, FormatRoundTripAndDefault) {
  const KittiCalib c = parse_kitti_calib(kCalibText, "a");
  const KittiCalib back = parse_kitti_calib(format_kitti_calib(c), "b");
  EXPECT_EQ(back.P2, c.P2);  // 13 significant digits hold these values exactly
  EXPECT_EQ(back.R0_rect, c.R0_rect);
  EXPECT_EQ(back.Tr_velo_to_cam, c.Tr_velo_to_cam);
  EXPECT_EQ(*back.Tr_imu_to_velo, *c.Tr_imu_to_velo);
  EXPECT_EQ(format_kitti_calib(c).substr(0, 24), "P0: 7.215377000000e+02 0");

  const KittiCalib d = default_kitti_calib();
  EXPECT_FALSE(d.Tr_imu_to_velo.has_value());
  // x_cam = -y, y_cam = -z - 0.08, z_cam = x - 0.27.
  const Eigen::Vector3d r = d.lidar_to_rect({10, 2, -1});
  EXPECT_NEAR(r.x(), -2, 1e-12);
  EXPECT_NEAR(r.y(), 1 - 0.08, 1e-12);
  EXPECT_NEAR(r.z(), 10 - 0.27, 1e-12);
  const KittiCalib d2 = parse_kitti_calib(format_kitti_calib(d), "default");
  EXPECT_NEAR((d2.P2 - d.P2).norm(), 0, 1e-9);
}

TEST(KittiCalib, OptionalKeysAliasesAndUnknownKeys) {
  const std::string minimal =
      "P2: 1 0 0 0 0 1 0 0 0 0 1 0\r\n"
      "calib_time: 09-Jan-2012 13:57:47\r\n"
      "R_rect: 1 0 0 0 1 0 0 0 1\r\n"
      "Tr_velo_cam: 0 -1 0 0 0 0 -1 0 1 0 0 0\r\n";
  const KittiCalib c = parse_kitti_calib(minimal, "tracking.txt");
  EXPECT_FALSE(c.P0.has_value());
  EXPECT_FALSE(c.P3.has_value());
  EXPECT_EQ(c.Tr_velo_to_cam(2, 0), 1);
  EXPECT_EQ(format_kitti_calib(c).substr(0, 3), "P2:");
}

TEST(KittiCalib, ErrorsNameFileLineAndKey) {
  const std::string good_p2 = "P2: 1 0 0 0 0 1 0 0 0 0 1 0\n";
  const std::string good_r0 = "R0_rect: 1 0 0 0 1 0 0 0 1\n";
  const std::string good_tr = "Tr_velo_to_cam: 0 -1 0 0 0 0 -1 0 1 0 0 0\n";
  EXPECT_EQ(error_of(good_r0 + good_tr), "calib/000007.txt: missing P2");
  EXPECT_EQ(error_of(good_p2 + good_tr), "calib/000007.txt: missing R0_rect");
  EXPECT_EQ(error_of(good_p2 + good_r0), "calib/000007.txt: missing Tr_velo_to_cam");
  EXPECT_EQ(error_of(good_p2 + "R0_rect: 1 0 0 0 1 0 0 0\n" + good_tr),
            "calib/000007.txt:2: R0_rect: expected 9 values, found 8");
  EXPECT_EQ(error_of(good_p2 + good_r0 + "Tr_velo_to_cam: 0 -1 0 0 0 0 -1 0 1 0 0 x7\n"),
            "calib/000007.txt:3: Tr_velo_to_cam value 11: 'x7' is not a number");
  EXPECT_EQ(error_of(good_p2 + good_r0 + "Tr_velo_to_cam: 0 -1 0 0 0 0 -1 0 1 nan 0 0\n"),
            "calib/000007.txt:3: Tr_velo_to_cam value 9: 'nan' is not a finite number");
  EXPECT_EQ(error_of(good_p2 + good_r0 + "Tr_velo_to_cam: 0 -1 0 0 0 0 -1 0 1 0 0 1e999\n"),
            "calib/000007.txt:3: Tr_velo_to_cam value 11: '1e999' is not a finite number");
  EXPECT_EQ(error_of(good_p2 + good_p2 + good_r0 + good_tr), "calib/000007.txt:2: P2: repeated (first on line 1)");
  EXPECT_EQ(error_of(good_p2 + "R0_rect: 1 0 0 0 0 0 0 0 1\n" + good_tr), "calib/000007.txt:2: R0_rect: singular matrix");
  EXPECT_EQ(error_of(good_p2 + good_r0 + "Tr_velo_to_cam: 0 0 0 0 0 0 -1 0 1 0 0 0\n"),
            "calib/000007.txt:3: Tr_velo_to_cam: singular rotation part");
  EXPECT_EQ(error_of("P2 1 0 0 0 0 1 0 0 0 0 1 0\n"),
            "calib/000007.txt:1: expected 'KEY:' at the start of the line, found 'P2'");
  EXPECT_EQ(error_of(std::string("P2:\x01\xff 1\n")),
            "calib/000007.txt:1: expected 'KEY:' at the start of the line, found 'P2:\\x01\\xff'");
}

TEST(KittiCalib, ReadsAndWritesFiles) {
  const std::string dir = (std::filesystem::temp_directory_path() / "toda_kitti_calib_test").string();
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/000001.txt";
  write_kitti_calib(path, default_kitti_calib());
  for (const auto& entry : std::filesystem::directory_iterator(dir))  // no temporary file left behind
    EXPECT_EQ(entry.path().filename().string().find("000001.txt.tmp"), std::string::npos) << entry.path();
  EXPECT_NEAR((read_kitti_calib(path).Tr_velo_to_cam - default_kitti_calib().Tr_velo_to_cam).norm(), 0, 1e-12);
  try {
    read_kitti_calib(dir + "/missing.txt");
    ADD_FAILURE() << "no error for a missing file";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/missing.txt: cannot open"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace toda::data
