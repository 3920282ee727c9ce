#include "augment/data/kitti_dataset.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "augment/data/geometry.h"
#include "augment/data/file_io.h"
#include "augment/data/kitti_split.h"
#include "augment/data/kitti_velodyne.h"

namespace toda::data {
namespace {

namespace fs = std::filesystem;

bool starts_with(const std::string& text, const std::string& prefix) {
  return text.compare(0, prefix.size(), prefix) == 0;
}

class KittiDatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = (fs::temp_directory_path() /
             ("toda_kitti_dataset_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name())))
                .string();
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  static void write_text(const std::string& path, const std::string& text) {
    fs::create_directories(fs::path(path).parent_path());
    std::ofstream(path, std::ios::binary) << text;
  }
  std::string error_of_read(const std::string& split, const std::string& id) const {
    try {
      KittiReader(root_, split).read(id);
    } catch (const DatasetError& e) {
      return e.what();
    }
    return "";
  }

  std::string root_;
};

// A frame in the unified frame (ground shift applied): points on a ground at
// z ~ 0 plus points inside each box, so that num_points is non-trivial.
Frame random_frame(std::mt19937& rng, const std::string& id) {
  std::uniform_real_distribution<double> u(-1, 1);
  Frame f;
  f.dataset = DatasetKind::kKitti;
  f.frame_id = id;
  const ObjectClass classes[] = {ObjectClass::kCar, ObjectClass::kTruck, ObjectClass::kPedestrian,
                                 ObjectClass::kCyclist, ObjectClass::kOther};
  const char* labels[] = {"Car", "Van", "Pedestrian", "Cyclist", "Misc"};
  for (int i = 0; i < 6; ++i) {
    Box3D b;
    b.center << 8 + 30 * (u(rng) + 1), 20 * u(rng), 0.8 + 0.1 * u(rng);
    b.size << 3.5 + u(rng), 1.7 + 0.2 * u(rng), 1.5 + 0.2 * u(rng);
    b.heading = M_PI * u(rng);
    b.cls = classes[i % 5];
    b.label = labels[i % 5];
    f.boxes.push_back(b);
  }
  const int n = 3000;
  f.points.xyzi.resize(n, 4);
  for (int i = 0; i < n; ++i) {
    if (i < 1200) {  // inside box i % 6 (roughly)
      const Box3D& b = f.boxes[std::size_t(i % 6)];
      const double lx = 0.45 * b.size.x() * u(rng), ly = 0.45 * b.size.y() * u(rng);
      const double c = std::cos(b.heading), s = std::sin(b.heading);
      f.points.xyzi.row(i) << float(b.center.x() + c * lx - s * ly), float(b.center.y() + s * lx + c * ly),
          float(b.center.z() + 0.45 * b.size.z() * u(rng)), float(0.5 + 0.5 * u(rng));
    } else {
      f.points.xyzi.row(i) << float(60 * u(rng)), float(60 * u(rng)), float(0.05 * u(rng)), float(0.5 + 0.5 * u(rng));
    }
  }
  return f;
}

TEST_F(KittiDatasetTest, WriteThenReadRoundTrips) {
  std::mt19937 rng(2024);
  std::vector<Frame> frames;
  for (const char* id : {"000000", "000001", "000005"}) frames.push_back(random_frame(rng, id));
  {
    auto writer = open_kitti_writer(root_, "train");
    for (const Frame& f : frames) writer->write(f);
    writer->finish();
  }
  // The layout KITTI tools expect.
  EXPECT_TRUE(fs::exists(root_ + "/training/velodyne/000005.bin"));
  EXPECT_TRUE(fs::exists(root_ + "/training/label_2/000005.txt"));
  EXPECT_TRUE(fs::exists(root_ + "/training/calib/000005.txt"));
  EXPECT_EQ(read_whole_file(root_ + "/ImageSets/train.txt"), "000000\n000001\n000005\n");
  // On disk the ground shift is undone: z is back in KITTI's LiDAR frame.
  const PointCloud raw = read_kitti_velodyne(root_ + "/training/velodyne/000000.bin");
  EXPECT_EQ(raw.xyzi(0, 2), frames[0].points.xyzi(0, 2) - 1.6f);

  auto reader = open_kitti_reader(root_, "train");
  ASSERT_EQ(reader->frame_ids(), (std::vector<std::string>{"000000", "000001", "000005"}));
  for (const Frame& f : frames) {
    const Frame r = reader->read(f.frame_id);
    EXPECT_EQ(r.dataset, DatasetKind::kKitti);
    EXPECT_EQ(r.frame_id, f.frame_id);
    ASSERT_EQ(r.points.size(), f.points.size());
    for (Eigen::Index i = 0; i < f.points.size(); ++i) {
      // x, y, intensity are stored as given; z goes through the float shift
      // (z - 1.6f) + 1.6f.
      ASSERT_EQ(r.points.xyzi(i, 0), f.points.xyzi(i, 0));
      ASSERT_EQ(r.points.xyzi(i, 1), f.points.xyzi(i, 1));
      ASSERT_EQ(r.points.xyzi(i, 2), (f.points.xyzi(i, 2) - 1.6f) + 1.6f);
      ASSERT_EQ(r.points.xyzi(i, 3), f.points.xyzi(i, 3));
    }
    ASSERT_EQ(r.boxes.size(), f.boxes.size());
    const std::vector<int> counts = count_points_in_boxes(r.points.xyzi, r.boxes);
    for (std::size_t k = 0; k < f.boxes.size(); ++k) {
      const Box3D& a = f.boxes[k];
      const Box3D& b = r.boxes[k];
      EXPECT_NEAR((a.center - b.center).norm(), 0, 1e-4) << f.frame_id << " box " << k;
      EXPECT_NEAR((a.size - b.size).norm(), 0, 1e-5) << f.frame_id << " box " << k;
      EXPECT_NEAR(wrap_angle(a.heading - b.heading), 0, 1e-5) << f.frame_id << " box " << k;
      EXPECT_EQ(b.cls, a.cls);
      EXPECT_EQ(b.label, a.label);
      EXPECT_EQ(b.num_points, counts[k]);
      EXPECT_GT(b.num_points, 150);  // the points put inside it (about 200)
    }
  }
}

TEST_F(KittiDatasetTest, OwnCalibrationIsWrittenAndUsed) {
  std::mt19937 rng(1);
  Frame f = random_frame(rng, "000042");
  KittiCalib calib = default_kitti_calib();
  const double t = 0.02;
  calib.R0_rect << std::cos(t), 0, std::sin(t), 0, 1, 0, -std::sin(t), 0, std::cos(t);
  calib.Tr_velo_to_cam(1, 3) = -0.1;
  KittiWriter writer(root_, "val");
  writer.write(f, calib);
  writer.finish();
  KittiReader reader(root_, "val");
  const KittiCalib back = reader.read_calib("000042");
  EXPECT_NEAR((back.R0_rect - calib.R0_rect).norm(), 0, 1e-11);
  const Frame r = reader.read("000042");
  ASSERT_EQ(r.boxes.size(), f.boxes.size());
  for (std::size_t k = 0; k < f.boxes.size(); ++k)
    EXPECT_NEAR((r.boxes[k].center - f.boxes[k].center).norm(), 0, 1e-4);
  // The labels really are in that calibration's camera frame.
  const std::vector<KittiObject> objects = reader.read_objects("000042");
  Eigen::Vector3d bottom = f.boxes[0].center;
  bottom.z() -= 1.6 + f.boxes[0].size.z() / 2;
  EXPECT_NEAR((objects[0].location - calib.lidar_to_rect(bottom)).norm(), 0, 1e-5);
}

TEST_F(KittiDatasetTest, DontCareIsKeptOutAndTestSplitHasNoLabels) {
  write_text(root_ + "/ImageSets/train.txt", "000007\n");
  for (const char* dir : {"/training/velodyne", "/training/calib", "/testing/velodyne"})
    fs::create_directories(root_ + dir);
  PointMatrix pts(2, 4);
  pts << 10, 0, -1, 0.5, 20, 1, -1.2, 0.3;
  write_kitti_velodyne(root_ + "/training/velodyne/000007.bin", pts);
  write_kitti_calib(root_ + "/training/calib/000007.txt", default_kitti_calib());
  write_text(root_ + "/training/label_2/000007.txt",
             "DontCare -1 -1 -10 503.89 169.71 590.61 190.13 -1 -1 -1 -1000 -1000 -1000 -10\n"
             "Car 0.00 0 -1.58 587.01 173.33 614.12 200.12 1.65 1.67 3.64 0.00 1.65 9.73 -1.5707963267948966\n");
  const Frame f = KittiReader(root_, "train").read("000007");
  ASSERT_EQ(f.boxes.size(), 1u);
  EXPECT_EQ(f.boxes[0].label, "Car");
  // Bottom centre (0, 1.65, 9.73) in the camera -> LiDAR (10, 0, -1.57);
  // +h/2 = -0.745; +1.6 ground shift = 0.855. Heading pi/2 - pi/2 = 0.
  EXPECT_NEAR(f.boxes[0].center.x(), 10, 1e-9);
  EXPECT_NEAR(f.boxes[0].center.y(), 0, 1e-9);
  EXPECT_NEAR(f.boxes[0].center.z(), -1.65 - 0.08 + 0.825 + 1.6, 1e-9);
  EXPECT_NEAR(f.boxes[0].heading, 0, 1e-12);
  EXPECT_EQ(f.boxes[0].num_points, 1);  // (10, 0, -1 + 1.6) is inside; (20, 1, ...) is not
  EXPECT_FLOAT_EQ(f.points.xyzi(0, 2), -1 + 1.6f);

  write_text(root_ + "/ImageSets/test.txt", "000003\n");
  write_kitti_velodyne(root_ + "/testing/velodyne/000003.bin", pts);
  KittiReader test(root_, "test");
  EXPECT_EQ(test.data_dir(), root_ + "/testing");
  const Frame t = test.read("000003");
  EXPECT_TRUE(t.boxes.empty());
  EXPECT_EQ(t.points.size(), 2);
}

TEST_F(KittiDatasetTest, ReadErrorsNameTheFileAndRecord) {
  EXPECT_THROW(KittiReader(root_, "train"), DatasetError);  // no ImageSets/train.txt
  write_text(root_ + "/ImageSets/train.txt", "000001\n000002\n000003\n000004\n");
  try {
    KittiReader reader(root_, "train");
    ADD_FAILURE() << "opened a split without velodyne/";
  } catch (const DatasetError& e) {
    EXPECT_TRUE(starts_with(e.what(), root_ + "/training/velodyne: not a directory")) << e.what();
  }
  PointMatrix pts(1, 4);
  pts << 1, 2, 3, 0.5;
  const std::string d = root_ + "/training";
  fs::create_directories(d + "/velodyne");
  fs::create_directories(d + "/calib");
  write_kitti_velodyne(d + "/velodyne/000001.bin", pts);
  write_kitti_velodyne(d + "/velodyne/000002.bin", pts);
  write_kitti_velodyne(d + "/velodyne/000003.bin", pts);
  write_text(d + "/velodyne/000004.bin", std::string(20, '\0'));
  write_kitti_calib(d + "/calib/000001.txt", default_kitti_calib());
  write_kitti_calib(d + "/calib/000003.txt", default_kitti_calib());
  write_text(d + "/label_2/000001.txt", "Car 0 0 0 0 0 10 10 1.5 1.6 3.9 1 1.5 10 0\nCar 0 0 0 0 0 10 10 1.5 1.6 3.9 1 1.5 10\n");
  write_text(d + "/label_2/000002.txt", "Car 0 0 0 0 0 10 10 1.5 1.6 3.9 1 1.5 10 0\n");
  write_text(d + "/label_2/000003.txt", "Car 0 0 0 0 0 10 10 1.7e308 1.6 3.9 1 -1.7e308 10 0\n");
  EXPECT_EQ(error_of_read("train", "000001"),
            d + "/label_2/000001.txt:2: expected 15 values (16 with a score), found 14");
  EXPECT_TRUE(starts_with(error_of_read("train", "000002"), d + "/calib/000002.txt: cannot open"));
  EXPECT_EQ(error_of_read("train", "000003"),
            d + "/label_2/000003.txt:1: the object converts to a non-finite LiDAR box");
  EXPECT_TRUE(starts_with(error_of_read("train", "000004"), d + "/velodyne/000004.bin: 20 bytes is not"));
  EXPECT_EQ(error_of_read("train", "000009"), root_ + "/ImageSets/train.txt: frame '000009' is not in this split");
  fs::remove(d + "/label_2/000002.txt");
  EXPECT_TRUE(starts_with(error_of_read("train", "000002"), d + "/label_2/000002.txt: cannot open"));
  EXPECT_THROW(KittiReader(root_, "../x"), DatasetError);
}

TEST_F(KittiDatasetTest, WriterRefusesBadFramesAndWritesNothingForThem) {
  std::mt19937 rng(9);
  KittiWriter writer(root_, "train");
  Frame f = random_frame(rng, "000011");
  f.boxes[2].size.x() = std::nan("");
  try {
    writer.write(f);
    ADD_FAILURE() << "wrote a NaN box";
  } catch (const DatasetError& e) {
    EXPECT_EQ(std::string(e.what()),
              root_ + "/training/label_2/000011.txt: box 2: non-finite centre, size or heading");
  }
  f = random_frame(rng, "000011");
  f.points.xyzi(17, 1) = std::numeric_limits<float>::infinity();
  EXPECT_THROW(writer.write(f), DatasetError);
  EXPECT_FALSE(fs::exists(root_ + "/training/velodyne/000011.bin"));
  EXPECT_FALSE(fs::exists(root_ + "/training/label_2/000011.txt"));
  EXPECT_FALSE(fs::exists(root_ + "/training/calib/000011.txt"));
  f = random_frame(rng, "00/11");
  EXPECT_THROW(writer.write(f), DatasetError);
  KittiCalib singular = default_kitti_calib();
  singular.R0_rect.setZero();
  f = random_frame(rng, "000012");
  EXPECT_THROW(writer.write(f, singular), DatasetError);
  writer.write(f);
  EXPECT_THROW(writer.write(f), DatasetError);  // same id twice
  writer.finish();
  EXPECT_THROW(writer.write(random_frame(rng, "000013")), DatasetError);  // after finish
  EXPECT_EQ(KittiReader(root_, "train").frame_ids(), std::vector<std::string>{"000012"});
}

TEST_F(KittiDatasetTest, TestSplitGoesToTestingAndDropsExtraChannels) {
  std::mt19937 rng(4);
  Frame f = random_frame(rng, "000000");
  f.points.ring.assign(std::size_t(f.points.size()), 3);
  f.boxes.clear();
  auto writer = open_kitti_writer(root_, "test");
  writer->write(f);
  writer->finish();
  EXPECT_TRUE(fs::exists(root_ + "/testing/velodyne/000000.bin"));
  const Frame r = open_kitti_reader(root_, "test")->read("000000");
  EXPECT_EQ(r.points.size(), f.points.size());
  EXPECT_FALSE(r.points.has_ring());
  EXPECT_TRUE(r.boxes.empty());
}

}  // namespace
}  // namespace toda::data
