// Sensor inference (augment/data/sensor_inference.h) on scans the synthetic
// generator raycast with known sensors: every configs/sensors/*.yaml model,
// sensors with uneven beams and a pitched or rolled mount, and the same
// scans written in KITTI, nuScenes and Waymo format and read back. The
// accuracy criteria of issue 23: beam count exact, every inclination within
// a quarter of the smallest beam spacing, columns within 1 %. Also the
// sensor YAML writer's round trip and the two failures the docs name.
#include "augment/data/sensor_inference.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "augment/data/dataset_registry.h"
#include "augment/data/kitti_dataset.h"
#include "augment/data/nuscenes_writer.h"
#include "augment/data/sensor_model_writer.h"
#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/synth_config.h"
#include "augment/data/waymo_dataset.h"
#include "tests/data/test_support.h"

namespace toda::data {
namespace {

constexpr double kDeg = M_PI / 180.0;
using testing_support::ScratchDir;

std::string source_path(const std::string& relative) { return std::string(TODA_SOURCE_DIR) + "/" + relative; }

SensorModel configured(const std::string& name) { return load_sensor_model(source_path("configs/sensors/" + name + ".yaml")); }

// The benchmark's streets scanned by `sensor`, frames in `format`'s convention.
std::vector<Frame> scans_of(const SensorModel& sensor, DatasetKind format, int count) {
  synth::SynthDomain domain =
      synth::load_synth_config(source_path("configs/benchmarks/synthetic_waymo_to_nuscenes.yaml")).target;
  domain.sensor = sensor;
  domain.format = format;
  domain.vehicle_frame = format == DatasetKind::kWaymo;
  domain.sequence_length = 1;
  synth::FrameSynthesizer synthesizer(domain);
  std::vector<Frame> scans;
  for (int i = 0; i < count; ++i) scans.push_back(synthesizer.generate("train", 5 * i));
  return scans;
}

double smallest_spacing(const SensorModel& m) {
  double s = 1e9;
  for (int b = 1; b < m.beams(); ++b) s = std::min(s, m.inclination(b - 1) - m.inclination(b));
  return s;
}

// Fewer sampled returns than the defaults, to keep the test fast.
SensorInference infer(const std::vector<Frame>& scans) {
  SensorInferenceOptions options;
  options.pose_points = 15000;
  options.refine_points = 40000;
  return infer_sensor(scans, options);
}

// The criteria, and the written YAML parsing back. Vehicle-frame scans (Waymo) give the mount
// exactly; sensor-frame scans only against their ground, which the synthetic streets slope by
// up to 3 deg under a level car (so the height is good to the slope times the mount's x, the
// tilt to the slopes' mean).
void expect_inferred(const SensorModel& truth, const SensorInference& got, DatasetKind format) {
  const bool vehicle_frame = format == DatasetKind::kWaymo;
  const SensorModel& m = got.model;
  ASSERT_EQ(m.beams(), truth.beams()) << truth.name;
  double worst = 0;
  for (int b = 0; b < truth.beams(); ++b) worst = std::max(worst, std::abs(m.inclination(b) - truth.inclination(b)));
  EXPECT_LT(worst, smallest_spacing(truth) / 4) << truth.name << ": worst inclination error " << worst / kDeg << " deg";
  EXPECT_LT(std::abs(m.columns - truth.columns), 0.01 * truth.columns) << truth.name << ": " << m.columns << " columns";
  EXPECT_NEAR(m.mount_height(), truth.mount_height(), vehicle_frame ? 0.01 : 0.08) << truth.name;
  const Eigen::Vector3d z_true = truth.mount.linear().col(2), z_got = m.mount.linear().col(2);
  EXPECT_LT(std::acos(std::min(1.0, z_true.dot(z_got))) / kDeg, vehicle_frame ? 0.05 : 3.0) << truth.name << ": tilt";
  EXPECT_GT(got.confidence.beams, 0.9) << truth.name;
  EXPECT_GT(got.confidence.columns, 0.5) << truth.name;
  const SensorModel back = parse_sensor_model_text(sensor_model_yaml(m), "inferred.yaml");
  EXPECT_EQ(back.beams(), m.beams());
  EXPECT_EQ(back.columns, m.columns);
}

TEST(SensorModelWriter, RoundTripsEveryConfiguredSensor) {
  for (const char* name : {"kitti_hdl64e", "nuscenes_hdl32e", "vlp16", "waymo_top"}) {
    SensorModel m = configured(name);
    m.mount.linear() = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()) *
                        Eigen::AngleAxisd(-0.02, Eigen::Vector3d::UnitX()))
                           .toRotationMatrix();
    const SensorModel back = parse_sensor_model_text(sensor_model_yaml(m, "a comment\nover two lines"), "rt.yaml");
    ASSERT_EQ(back.beams(), m.beams()) << name;
    for (int b = 0; b < m.beams(); ++b) EXPECT_NEAR(back.inclination(b), m.inclination(b), 1e-9) << name;
    EXPECT_EQ(back.columns, m.columns);
    EXPECT_TRUE(back.mount.isApprox(m.mount, 1e-9)) << name;
    EXPECT_DOUBLE_EQ(back.max_range, m.max_range);
    EXPECT_DOUBLE_EQ(back.dropout_probability, m.dropout_probability);
    EXPECT_EQ(back.intensity.scale_kind, m.intensity.scale_kind);
  }
}

TEST(SensorInference, InfersEveryConfiguredSensor) {
  for (const char* name : {"kitti_hdl64e", "nuscenes_hdl32e", "vlp16", "waymo_top"}) {
    const SensorModel truth = configured(name);
    const SensorInference got = infer(scans_of(truth, DatasetKind::kWaymo, 2));
    expect_inferred(truth, got, DatasetKind::kWaymo);
    EXPECT_NEAR(got.model.mount.translation().x(), truth.mount.translation().x(), 0.05) << name;
    EXPECT_NEAR(got.model.dropout_probability, truth.dropout_probability, 0.02) << name;
    EXPECT_NEAR(got.model.sweep_hz, truth.sweep_hz, 0.05 * truth.sweep_hz) << name;
    ASSERT_TRUE(got.ring.has_value());
    EXPECT_GT(got.ring->agreement, 0.999) << name;
    EXPECT_TRUE(got.ring->ordered) << name;
  }
}

TEST(SensorInference, UnevenBeamsAndATiltedMount) {
  // A 40-beam sensor, dense near the top (0.33 deg steps), sparse below (1.5 deg), from +10
  // deg down to about -19; pitched 2.5 deg and rolled -1.2 deg; 1024 columns.
  SensorModel uneven = configured("nuscenes_hdl32e");
  uneven.name = "uneven40";
  uneven.inclinations = {10.0 * kDeg};
  for (int b = 1; b < 40; ++b) {
    const double u = b / 39.0;
    uneven.inclinations.push_back(uneven.inclinations.back() - (0.33 + 1.2 * u * u) * kDeg);
  }
  uneven.columns = 1024;
  uneven.mount.linear() =
      (Eigen::AngleAxisd(2.5 * kDeg, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(-1.2 * kDeg, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  expect_inferred(uneven, infer(scans_of(uneven, DatasetKind::kWaymo, 3)), DatasetKind::kWaymo);
  // The same in the sensor frame (KITTI's convention): the tilt shows as a tilted ground.
  expect_inferred(uneven, infer(scans_of(uneven, DatasetKind::kKitti, 3)), DatasetKind::kKitti);
}

TEST(SensorInference, ReadsTheRealFormats) {
  ScratchDir dir("sensor_inference");
  SensorModel kitti = configured("kitti_hdl64e");
  kitti.mount.linear() = Eigen::AngleAxisd(-2.0 * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
  {
    auto writer = open_kitti_writer(dir.path + "/kitti", "train");
    for (const Frame& f : scans_of(kitti, DatasetKind::kKitti, 2)) writer->write(f);
    writer->finish();
  }
  const SensorModel nus = configured("nuscenes_hdl32e");
  {
    NuScenesWriterOptions options;
    options.lidar_to_ego = nus.mount;
    NuScenesWriter writer(dir.path + "/nuscenes", "v1.0-trainval", options);
    for (const Frame& f : scans_of(nus, DatasetKind::kNuScenes, 3)) writer.write(f);
    writer.finish();
  }
  const SensorModel waymo = configured("waymo_top");
  {
    WaymoWriterOptions options;
    options.beam_inclinations = waymo.inclinations;
    options.columns = waymo.columns;
    options.extrinsic = waymo.mount.matrix();
    auto writer = open_waymo_writer(dir.path + "/waymo", options);
    for (const Frame& f : scans_of(waymo, DatasetKind::kWaymo, 2)) writer->write(f);
    writer->finish();
  }
  const std::vector<std::pair<DatasetLocation, SensorModel>> cases{
      {{DatasetKind::kKitti, dir.path + "/kitti", "train", ""}, kitti},
      {{DatasetKind::kNuScenes, dir.path + "/nuscenes", "all", ""}, nus},
      {{DatasetKind::kWaymo, dir.path + "/waymo", "", ""}, waymo}};
  for (const auto& [location, truth] : cases) {
    const auto reader = open_dataset_reader(location);
    std::vector<Frame> scans;
    for (const auto& id : reader->frame_ids()) scans.push_back(reader->read(id));
    SCOPED_TRACE(to_string(location.kind));
    expect_inferred(truth, infer(scans), location.kind);
  }
}

TEST(SensorInference, TooFewReturnsSayHowManyAreNeeded) {
  std::vector<Frame> scans = scans_of(configured("vlp16"), DatasetKind::kKitti, 1);
  scans[0].points = scans[0].points.gather({0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  try {
    infer_sensor(scans);
    FAIL() << "accepted 10 returns";
  } catch (const SensorInferenceError& e) {
    EXPECT_TRUE(testing_support::contains(e.what(), "too few scans")) << e.what();
    EXPECT_TRUE(testing_support::contains(e.what(), "20000")) << e.what();
  }
}

TEST(SensorInference, ASolidStatePatternHasNoBeams) {
  // Every return moved along its own cone's surface to a random elevation offset: a
  // non-repetitive scan pattern (no beam table), the same scene.
  std::vector<Frame> scans = scans_of(configured("nuscenes_hdl32e"), DatasetKind::kKitti, 2);
  std::uint64_t s = 12345;
  for (Frame& f : scans)
    for (Eigen::Index i = 0; i < f.points.xyzi.rows(); ++i) {
      s = s * 6364136223846793005ULL + 1442695040888963407ULL;
      const double jitter = ((s >> 11) * 0x1.0p-53 - 0.5) * 1.4 * kDeg;
      Eigen::Vector3d p = f.points.xyzi.row(i).head<3>().cast<double>().transpose();
      p.z() -= ground_shift_z(DatasetKind::kKitti);
      const double rho = p.head<2>().norm(), r = p.norm(), e = std::atan2(p.z(), rho) + jitter;
      const Eigen::Vector2d dir = p.head<2>() / std::max(rho, 1e-9);
      f.points.xyzi(i, 0) = static_cast<float>(r * std::cos(e) * dir.x());
      f.points.xyzi(i, 1) = static_cast<float>(r * std::cos(e) * dir.y());
      f.points.xyzi(i, 2) = static_cast<float>(r * std::sin(e) + ground_shift_z(DatasetKind::kKitti));
    }
  try {
    infer(scans);
    FAIL() << "found beams in a pattern without any";
  } catch (const SensorInferenceError& e) {
    EXPECT_TRUE(testing_support::contains(e.what(), "no separate beams")) << e.what();
    EXPECT_TRUE(testing_support::contains(e.what(), "solid-state")) << e.what();
  }
}

}  // namespace
}  // namespace toda::data
