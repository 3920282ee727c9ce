#include "augment/data/nuscenes_dataset.h"

#include <gtest/gtest.h>

#include "tests/data/test_support.h"
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "augment/data/nuscenes_box_transform.h"
#include "augment/data/nuscenes_database.h"
#include "augment/data/nuscenes_pointcloud.h"
#include "augment/data/nuscenes_reader.h"
#include "augment/data/nuscenes_writer.h"

namespace toda::data {
namespace {

namespace fs = std::filesystem;
using namespace nuscenes;

using testing_support::ScratchDir;

Eigen::Quaterniond yaw_quaternion(double degrees) {
  const double half = degrees * M_PI / 360.0;
  return Eigen::Quaterniond(std::cos(half), 0, 0, std::sin(half));
}

Eigen::Isometry3d pose_of(double x, double y, double yaw_degrees) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(x, y, 0.3);
  t.linear() = yaw_quaternion(yaw_degrees).toRotationMatrix();
  return t;
}

// Independent points-in-box count in the box's own axes, faces inclusive.
int brute_force_count(const PointCloud& pc, const Box3D& b) {
  int n = 0;
  const double c = std::cos(b.heading), s = std::sin(b.heading);
  for (Eigen::Index i = 0; i < pc.size(); ++i) {
    const Eigen::Vector3d d = pc.xyzi.row(i).head<3>().cast<double>().transpose() - b.center;
    const double lx = c * d.x() + s * d.y(), ly = -s * d.x() + c * d.y();
    if (std::abs(lx) <= b.size.x() / 2 && std::abs(ly) <= b.size.y() / 2 && std::abs(d.z()) <= b.size.z() / 2) ++n;
  }
  return n;
}

Box3D make_box(ObjectClass cls, Eigen::Vector3d center, Eigen::Vector3d size, double heading, std::string id) {
  Box3D b;
  b.cls = cls;
  b.center = center;
  b.size = size;
  b.heading = heading;
  b.id = std::move(id);
  return b;
}

// A frame of a car moving along global +x at 4 m/s, seen from an ego that
// drives and turns, plus a pedestrian (no id) and an empty box.
Frame make_frame(int k, const std::string& id, const std::string& sequence, bool with_ring) {
  Frame f;
  f.frame_id = id;
  f.sequence_id = sequence;
  f.timestamp_us = 1533151603547590 + 500000LL * k;
  f.pose = pose_of(300 + 2.0 * k, 900 - 0.5 * k, 20 + 5 * k);
  const Eigen::Vector3d car_global(310 + 2.0 * k, 905, 1.0);  // 4 m/s in 0.5 s steps
  Eigen::Vector3d car = f.pose.inverse() * car_global;
  car.z() += 1.8;
  const double car_heading = wrap_angle(-(20 + 5 * k) * M_PI / 180);  // facing global +x
  f.boxes.push_back(make_box(ObjectClass::kCar, car, {4.4, 1.9, 1.6}, car_heading, "car-1"));
  f.boxes.back().label = "vehicle.car";
  f.boxes.push_back(make_box(ObjectClass::kPedestrian, {-3, 4, 1.9}, {0.7, 0.6, 1.75}, 0.3, ""));
  f.boxes.push_back(make_box(ObjectClass::kCyclist, {20, -20, 1.8}, {1.8, 0.6, 1.5}, 1.0, "empty-" + std::to_string(k)));
  // A grid of ground points plus a cluster in the car and the pedestrian.
  std::vector<Eigen::Vector4f> pts;
  for (int i = 0; i < 30; ++i)
    for (int j = 0; j < 30; ++j) pts.emplace_back(-15.f + i, -15.f + j, 0.05f * ((i + j) % 7), float((i * j) % 256));
  for (int i = 0; i < 40; ++i) {
    const double t = i / 40.0;
    pts.emplace_back(float(car.x() + 0.8 * std::cos(7 * t)), float(car.y() + 0.3 * std::sin(11 * t)),
                     float(car.z() - 0.6 + 1.2 * t), 80.f);
    pts.emplace_back(float(-3 + 0.2 * std::cos(5 * t)), float(4 + 0.2 * std::sin(5 * t)), float(1.2 + 1.2 * t), 30.f);
  }
  f.points.xyzi.resize(static_cast<Eigen::Index>(pts.size()), 4);
  for (std::size_t i = 0; i < pts.size(); ++i) f.points.xyzi.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  if (with_ring)
    for (std::size_t i = 0; i < pts.size(); ++i) f.points.ring.push_back(static_cast<std::int16_t>(i % 32));
  return f;
}

void expect_near(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  EXPECT_LT((a.matrix() - b.matrix()).cwiseAbs().maxCoeff(), 1e-9) << a.matrix() << "\n vs \n" << b.matrix();
}

TEST(NuScenesDataset, WriterThenReaderRoundTrip) {
  const ScratchDir dir("nuscenes_round_trip");
  const std::string& root = dir.path;
  std::vector<Frame> written = {make_frame(0, "sampleA0", "seqA", true), make_frame(1, "", "seqA", true),
                                make_frame(2, "sampleB", "", false), make_frame(3, "sampleA2", "seqA", true)};
  {
    auto writer = open_nuscenes_writer(root, "v1.0-toda");
    for (const Frame& f : written) writer->write(f);
    writer->finish();
  }
  EXPECT_TRUE(fs::exists(root + "/v1.0-toda/sample_annotation.json"));
  NuScenesReaderOptions options;
  options.min_lidar_points = 0;
  const NuScenesReader reader(root, "v1.0-toda", "all", options);
  // Scene by scene: seqA's three frames, then sampleB's own scene.
  const std::vector<std::string>& ids = reader.frame_ids();
  ASSERT_EQ(ids.size(), 4u);
  EXPECT_EQ(ids[0], "sampleA0");
  EXPECT_EQ(ids[1].size(), 32u);  // a generated token for the frame without id
  EXPECT_EQ(ids[2], "sampleA2");
  EXPECT_EQ(ids[3], "sampleB");
  const Frame* expected[4] = {&written[0], &written[1], &written[3], &written[2]};

  for (std::size_t k = 0; k < 4; ++k) {
    SCOPED_TRACE("frame " + std::to_string(k));
    const Frame& want = *expected[k];
    const Frame got = reader.read(ids[k]);
    EXPECT_EQ(got.dataset, DatasetKind::kNuScenes);
    EXPECT_EQ(got.frame_id, ids[k]);
    EXPECT_EQ(got.timestamp_us, want.timestamp_us);
    if (!want.sequence_id.empty()) {
      EXPECT_EQ(got.sequence_id, want.sequence_id);
    }
    expect_near(got.pose, want.pose);
    ASSERT_EQ(got.points.size(), want.points.size());
    EXPECT_LT((got.points.xyzi - want.points.xyzi).cwiseAbs().maxCoeff(), 2e-6f);
    EXPECT_EQ(got.points.ring, want.points.ring);
    EXPECT_FALSE(got.points.has_time());
    ASSERT_EQ(got.boxes.size(), want.boxes.size());
    for (std::size_t b = 0; b < want.boxes.size(); ++b) {
      SCOPED_TRACE("box " + std::to_string(b));
      const Box3D& w = want.boxes[b];
      const Box3D& g = got.boxes[b];
      EXPECT_LT((g.center - w.center).norm(), 1e-9);
      EXPECT_LT((g.size - w.size).norm(), 1e-12);
      EXPECT_NEAR(wrap_angle(g.heading - w.heading), 0, 1e-12);
      EXPECT_EQ(g.cls, w.cls);
      EXPECT_EQ(g.num_points, brute_force_count(want.points, w));
      // Instances belong to one scene: sampleB's "car-1" is another instance.
      if (!w.id.empty()) {
        EXPECT_EQ(g.id == w.id, !(b == 0 && want.frame_id == "sampleB"));
      }
    }
    EXPECT_GE(got.boxes[0].num_points, 40);  // the car's cluster
    EXPECT_EQ(got.boxes[2].num_points, 0);   // the empty box
    EXPECT_EQ(got.boxes[0].label, "vehicle.car");
    EXPECT_EQ(got.boxes[1].label, "human.pedestrian.adult");
    EXPECT_EQ(got.boxes[2].label, "vehicle.bicycle");
  }

  // The car's velocity, from the neighbouring annotations: 4 m/s along global
  // +x, seen in the middle frame's LiDAR frame.
  const Frame middle = reader.read(ids[1]);
  ASSERT_TRUE(middle.boxes[0].velocity.has_value());
  const Eigen::Vector2d v_expected = (middle.pose.linear().transpose() * Eigen::Vector3d(4, 0, 0)).head<2>();
  EXPECT_LT((*middle.boxes[0].velocity - v_expected).norm(), 1e-6);
  // A box seen once (the pedestrian has no id, so each is its own instance) has none.
  EXPECT_FALSE(middle.boxes[1].velocity.has_value());

  // Default options drop the empty box.
  const auto plain = open_nuscenes_reader(root, "v1.0-toda", "all");
  EXPECT_EQ(plain->read(ids[0]).boxes.size(), 2u);

  // What the tables say about the layout.
  const Database& db = reader.database();
  EXPECT_EQ(db.tables().scene.size(), 2u);
  EXPECT_EQ(db.tables().scene[0].name, "scene-0001");
  EXPECT_EQ(db.tables().scene[0].nbr_samples, 3);
  EXPECT_EQ(db.tables().visibility.size(), 4u);
  EXPECT_TRUE(db.tables().attribute.empty());
  ASSERT_EQ(db.tables().map.size(), 1u);
  EXPECT_EQ(db.tables().map[0].log_tokens.size(), 2u);
  EXPECT_TRUE(fs::exists(root + "/" + db.tables().map[0].filename));
  ASSERT_EQ(db.tables().calibrated_sensor.size(), 1u);
  EXPECT_EQ(db.tables().calibrated_sensor[0].translation, Eigen::Vector3d(0.9, 0, 1.84));
  const Instance& car = db.get<Instance>("car-1");
  EXPECT_EQ(car.nbr_annotations, 3);
  EXPECT_EQ(db.get<Category>(car.category_token).name, "vehicle.car");
  // The ego pose is the frame pose without the mounting.
  const SampleData& key = *db.lidar_top("sampleA0");
  const EgoPose& ego = db.get<EgoPose>(key.ego_pose_token);
  EXPECT_EQ(ego.token, key.token);
  expect_near(to_isometry(ego.translation, ego.rotation),
              written[0].pose * NuScenesWriterOptions::default_lidar_to_ego().inverse());
}

TEST(NuScenesDataset, SplitFileSelectsScenes) {
  const ScratchDir dir("nuscenes_split");
  const std::string& root = dir.path;
  {
    NuScenesWriter writer(root, "v1.0-mini");
    writer.write(make_frame(0, "a0", "seqA", true));
    writer.write(make_frame(1, "a1", "seqA", true));
    writer.write(make_frame(2, "b0", "seqB", true));
    writer.finish();
  }
  const std::string split = root + "/val.txt";
  std::ofstream(split) << "# validation scenes\n\n  scene-0002  \r\n";
  const auto reader = open_nuscenes_reader(root, "v1.0-mini", split);
  EXPECT_EQ(reader->frame_ids(), std::vector<std::string>{"b0"});
  EXPECT_THROW(reader->read("a0"), DatasetError);  // not in the opened split

  std::ofstream(split) << "scene-0001\nscene-0009\n";
  try {
    open_nuscenes_reader(root, "v1.0-mini", split);
    FAIL() << "no error";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("val.txt: line 2: no scene named 'scene-0009'"), std::string::npos)
        << e.what();
  }
  std::ofstream(split) << "scene-0001\nscene-0001\n";
  EXPECT_THROW(open_nuscenes_reader(root, "v1.0-mini", split), DatasetError);
  EXPECT_THROW(open_nuscenes_reader(root, "v1.0-mini", root + "/missing.txt"), DatasetError);
  EXPECT_THROW(open_nuscenes_reader(root, "v9.9", "all"), DatasetError);
  // A split file over its limit is refused before it is read (sparse: no disk used).
  std::filesystem::resize_file(split, kMaxSplitBytes + 1);
  try {
    open_nuscenes_reader(root, "v1.0-mini", split);
    FAIL() << "read a split file over the limit";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("val.txt: " + std::to_string(kMaxSplitBytes + 1) + " bytes, more than the " +
                                         std::to_string(kMaxSplitBytes)),
              std::string::npos)
        << e.what();
  }
}

TEST(NuScenesDataset, WriterRejectsBadFramesAndKeepsGoing) {
  const ScratchDir dir("nuscenes_writer_errors");
  const std::string& root = dir.path;
  NuScenesWriter writer(root, "v1.0-mini");
  writer.write(make_frame(0, "a0", "seq", true));
  const auto error_of = [&](const Frame& f) -> std::string {
    try {
      writer.write(f);
    } catch (const DatasetError& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_NE(error_of(make_frame(1, "a0", "seq", true)).find("frame id already written"), std::string::npos);
  Frame twin = make_frame(1, "a1", "seq", true);
  twin.boxes[1].id = "car-1";
  EXPECT_NE(error_of(twin).find("box 1: id 'car-1' already used by box 0"), std::string::npos) << error_of(twin);
  Frame nan_point = make_frame(1, "a1", "seq", true);
  nan_point.points.xyzi(5, 1) = std::nanf("");
  EXPECT_NE(error_of(nan_point).find("point 5: y is NaN"), std::string::npos);
  Frame bad_box = make_frame(1, "a1", "seq", true);
  bad_box.boxes[2].size.x() = -1;
  EXPECT_NE(error_of(bad_box).find("box 2: negative size"), std::string::npos);
  Frame bad_ring = make_frame(1, "a1", "seq", true);
  bad_ring.points.ring.pop_back();
  EXPECT_NE(error_of(bad_ring).find("ring values"), std::string::npos);
  // None of the failures left anything behind: the dataset is still whole.
  writer.write(make_frame(1, "a1", "seq", true));
  writer.finish();
  EXPECT_NE(error_of(make_frame(2, "a2", "seq", true)).find("after finish"), std::string::npos);
  EXPECT_THROW(writer.finish(), DatasetError);
  const auto reader = open_nuscenes_reader(root, "v1.0-mini", "all");
  EXPECT_EQ(reader->frame_ids(), (std::vector<std::string>{"a0", "a1"}));
  EXPECT_EQ(std::distance(fs::directory_iterator(root + "/samples/LIDAR_TOP"), fs::directory_iterator()), 2);
}

// ---- a hand-built dataset: hand-computed frame transforms and sweeps ----

void write_points(const std::string& path, std::initializer_list<Eigen::Vector4f> pts) {
  PointCloud pc;
  pc.xyzi.resize(static_cast<Eigen::Index>(pts.size()), 4);
  Eigen::Index i = 0;
  for (const auto& p : pts) {
    pc.xyzi.row(i++) = p.transpose();
    pc.ring.push_back(static_cast<std::int16_t>(i));
  }
  write_pcd_bin(path, pc);
}

// Ego at (100, 200, 0) turned +90 deg; LIDAR_TOP at (1, 0.5, 2) turned +30 deg.
// One earlier sweep, 50 ms before, with the ego 1 m further back (global -y).
std::string hand_dataset(const std::string& root, bool with_sweep = true) {
  Tables t;
  t.sensor = {{"lidar", "LIDAR_TOP", "lidar"}};
  t.calibrated_sensor = {{"cs", "lidar", {1, 0.5, 2}, yaw_quaternion(30), std::nullopt}};
  t.ego_pose = {{"e_key", {100, 200, 0}, yaw_quaternion(90), 1000000},
                {"e_sweep", {100, 199, 0}, yaw_quaternion(90), 950000}};
  t.log = {{"log", "f", "v", "2018-01-01", "x"}};
  t.map = {{"map", {"log"}, "semantic_prior", "maps/m.png"}};
  t.scene = {{"scene", "scene-0001", "", "log", 2, "s1", "s2"}};
  t.sample = {{"s1", 1000000, "scene", "s2", ""}, {"s2", 1500000, "scene", "", "s1"}};  // s2 has no LiDAR data
  t.sample_data = {{"d_sweep", "s1", "e_sweep", "cs", "sweeps/LIDAR_TOP/sweep.pcd.bin", "pcd", 0, 0, 950000, false,
                    "d_key", ""},
                   {"d_key", "s1", "e_key", "cs", "samples/LIDAR_TOP/key.pcd.bin", "pcd", 0, 0, 1000000, true, "",
                    "d_sweep"}};
  t.category = {{"c_car", "vehicle.car", "", std::nullopt}, {"c_cone", "movable_object.trafficcone", "", std::nullopt}};
  t.instance = {{"i_car", "c_car", 1, "a_car", "a_car"}, {"i_cone", "c_cone", 1, "a_cone", "a_cone"}};
  SampleAnnotation car;
  car.token = "a_car";
  car.sample_token = "s1";
  car.instance_token = "i_car";
  car.translation = {95, 210, 1};
  car.size = {2, 4, 1.5};
  car.rotation = yaw_quaternion(150);
  car.num_lidar_pts = 12;
  SampleAnnotation cone = car;
  cone.token = "a_cone";
  cone.instance_token = "i_cone";
  cone.num_lidar_pts = 0;
  t.sample_annotation = {car, cone};
  if (!with_sweep) {
    t.sample_data.erase(t.sample_data.begin());
    t.sample_data[0].prev = "";
  }
  write_tables(root + "/v1.0-hand", t);
  write_points(root + "/samples/LIDAR_TOP/key.pcd.bin", {{2, 0, 0, 10}});
  write_points(root + "/sweeps/LIDAR_TOP/sweep.pcd.bin", {{2, 0, 0, 20}, {0.5f, 0.5f, 0, 30}, {0.5f, 3, 0, 40}});
  return root;
}

TEST(NuScenesDataset, AnnotationComesOutWhereComputedByHand) {
  const ScratchDir dir("nuscenes_hand_0");
  const std::string root = hand_dataset(dir.path);
  // The hand computation is in the raw LIDAR_TOP axes (the calibration's 30 deg
  // turn kept); EgoAlignedAxesTurnTheFrameToTheEgoHeading covers the aligned default.
  NuScenesReaderOptions raw_axes;
  raw_axes.ego_aligned_axes = false;
  const auto reader = std::make_unique<NuScenesReader>(root, "v1.0-hand", "all", raw_axes);
  ASSERT_EQ(reader->frame_ids(), (std::vector<std::string>{"s1", "s2"}));
  const Frame f = reader->read("s1");
  ASSERT_EQ(f.boxes.size(), 1u);  // the cone has no LiDAR points
  const Box3D& car = f.boxes[0];
  // Ego frame: (95 - 100, 210 - 200, 1) turned -90 deg = (10, 5, 1); LiDAR frame:
  // (9, 4.5, -1) turned -30 deg; then +1.8 m. Heading 150 - 90 - 30 = 30 deg.
  const double c30 = std::sqrt(3.0) / 2;
  EXPECT_NEAR(car.center.x(), 9 * c30 + 2.25, 1e-9);
  EXPECT_NEAR(car.center.y(), -4.5 + 4.5 * c30, 1e-9);
  EXPECT_NEAR(car.center.z(), 0.8, 1e-9);
  EXPECT_EQ(car.size, Eigen::Vector3d(4, 2, 1.5));
  EXPECT_NEAR(car.heading, M_PI / 6, 1e-9);
  EXPECT_EQ(car.cls, ObjectClass::kCar);
  EXPECT_EQ(car.label, "vehicle.car");
  EXPECT_EQ(car.id, "i_car");
  EXPECT_EQ(car.num_points, 12);
  EXPECT_FALSE(car.velocity.has_value());
  ASSERT_EQ(f.points.size(), 1);
  EXPECT_FLOAT_EQ(f.points.xyzi(0, 0), 2.f);
  EXPECT_FLOAT_EQ(f.points.xyzi(0, 2), 1.8f);
  EXPECT_EQ(f.points.ring, std::vector<std::int16_t>{1});

  NuScenesReaderOptions all_boxes = raw_axes;
  all_boxes.min_lidar_points = 0;
  const NuScenesReader keep(root, "v1.0-hand", "all", all_boxes);
  const Frame k = keep.read("s1");
  ASSERT_EQ(k.boxes.size(), 2u);
  EXPECT_EQ(k.boxes[1].cls, ObjectClass::kOther);
  EXPECT_EQ(k.boxes[1].label, "movable_object.trafficcone");

  try {
    reader->read("s2");
    FAIL() << "no error";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("sample 's2' has no LIDAR_TOP key frame"), std::string::npos) << e.what();
  }
  EXPECT_THROW(reader->read("nope"), DatasetError);
}

TEST(NuScenesDataset, SweepsAreMovedIntoTheKeyFrame) {
  const ScratchDir dir("nuscenes_hand_1");
  const std::string root = hand_dataset(dir.path);
  NuScenesReaderOptions options;
  options.ego_aligned_axes = false;  // hand computation in the raw LIDAR_TOP axes
  options.num_sweeps = 10;  // only one exists
  const NuScenesReader reader(root, "v1.0-hand", "all", options);
  const Frame f = reader.read("s1");
  // Key point, then the sweep's (2, 0, 0) and (0.5, 3, 0); (0.5, 0.5, 0) is an
  // ego return (|x|, |y| < 1 m) and is dropped.
  ASSERT_EQ(f.points.size(), 3);
  ASSERT_TRUE(f.points.has_time());
  EXPECT_EQ(f.points.time, (std::vector<float>{0.f, 0.05f, 0.05f}));
  EXPECT_EQ(f.points.ring, (std::vector<std::int16_t>{1, 1, 3}));
  EXPECT_EQ(f.points.xyzi(1, 3), 20.f);
  // The ego moved 1 m forward; forward in the LiDAR frame is (cos30, -sin30),
  // so the sweep's (2, 0, 0) is at (2 - cos30, sin30, 0) + 1.8 m.
  const double c30 = std::sqrt(3.0) / 2;
  EXPECT_NEAR(f.points.xyzi(1, 0), 2 - c30, 1e-5);
  EXPECT_NEAR(f.points.xyzi(1, 1), 0.5, 1e-5);
  EXPECT_NEAR(f.points.xyzi(1, 2), 1.8, 1e-5);
  EXPECT_NEAR(f.points.xyzi(2, 0), 0.5 - c30, 1e-5);
  EXPECT_NEAR(f.points.xyzi(2, 1), 3.5, 1e-5);

  NuScenesReaderOptions no_sweeps;
  no_sweeps.ego_aligned_axes = false;
  no_sweeps.num_sweeps = 0;
  EXPECT_FALSE(NuScenesReader(root, "v1.0-hand", "all", no_sweeps).read("s1").points.has_time());
  fs::remove(root + "/sweeps/LIDAR_TOP/sweep.pcd.bin");
  EXPECT_THROW(reader.read("s1"), DatasetError);  // sample_data names the sweep file
}

TEST(NuScenesDataset, FirstScanOfALogStillHasTimes) {
  const ScratchDir dir("nuscenes_hand_first");
  const std::string root = hand_dataset(dir.path, /*with_sweep=*/false);
  NuScenesReaderOptions options;
  options.num_sweeps = 10;
  const Frame f = NuScenesReader(root, "v1.0-hand", "all", options).read("s1");
  ASSERT_EQ(f.points.size(), 1);
  EXPECT_EQ(f.points.time, std::vector<float>{0.f});
}

TEST(NuScenesDataset, EgoAlignedAxesTurnTheFrameToTheEgoHeading) {
  const ScratchDir dir("nuscenes_hand_2");
  const std::string root = hand_dataset(dir.path);
  NuScenesReaderOptions options;
  options.ego_aligned_axes = true;
  const NuScenesReader reader(root, "v1.0-hand", "all", options);
  const Frame f = reader.read("s1");
  // LIDAR_TOP is turned 30 deg on the ego: its (2, 0, 0) is (2 cos30, 2 sin30, 0)
  // in the ego-aligned frame, and the car's heading becomes 60 deg.
  EXPECT_NEAR(f.points.xyzi(0, 0), std::sqrt(3.0), 1e-6);
  EXPECT_NEAR(f.points.xyzi(0, 1), 1.0, 1e-6);
  EXPECT_NEAR(f.boxes[0].heading, M_PI / 3, 1e-9);
  EXPECT_NEAR((f.pose * Eigen::Vector3d(0, 0, 0) - Eigen::Vector3d(99.5, 201, 2)).norm(), 0, 1e-9);
}

TEST(NuScenesDataset, MissingOrCorruptScanIsNamed) {
  const ScratchDir dir("nuscenes_hand_3");
  const std::string root = hand_dataset(dir.path);
  const auto reader = open_nuscenes_reader(root, "v1.0-hand", "all");
  fs::resize_file(root + "/samples/LIDAR_TOP/key.pcd.bin", 19);
  try {
    reader->read("s1");
    FAIL() << "no error";
  } catch (const DatasetError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("samples/LIDAR_TOP/key.pcd.bin: 19 bytes"), std::string::npos) << msg;
    EXPECT_NE(msg.find("(sample 's1')"), std::string::npos) << msg;
  }
  fs::remove(root + "/samples/LIDAR_TOP/key.pcd.bin");
  EXPECT_THROW(reader->read("s1"), DatasetError);
}

}  // namespace
}  // namespace toda::data
