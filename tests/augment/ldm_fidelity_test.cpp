// LDM fidelity on the synthetic generator. Each scene is scanned by a source
// sensor and by the target sensor mounted where the source sits (the same
// scene, the same instant, one viewpoint: only the sampling pattern
// differs); the source scan converted by LiDAR distribution matching must be
// much closer to the direct target scan than the raw source scan is, in
// per-ring point counts, the range histogram and the Chamfer distance. Pairs:
// Waymo TOP -> nuScenes HDL-32E and KITTI HDL-64E -> nuScenes HDL-32E.
//
// LDM cannot invent beams outside the source VFOV, so the reference is the
// target scan on the target beams inside the source VFOV. Also here: the
// shared-scene scanning this relies on, the fidelity metrics themselves
// (hand-computed cases, brute force, errors), LDM's target range gate, and
// the fast azimuth paths of LDM and TargetMix against atan2 at every edge.
// The full table over more scenes is bench/augment/ldm_fidelity_bench.cpp.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "augment/data/geometry.h"
#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/scan_fidelity.h"
#include "augment/data/synth/shared_scene_scanner.h"
#include "augment/data/synth/synth_config.h"
#include "augment/azimuth_sectors.h"
#include "augment/distribution_matching.h"
#include "augment/target_mix.h"
#include "augment/sample_seed.h"

namespace toda::augment {
namespace {

using toda::data::DatasetKind;
using toda::data::Frame;
using toda::data::PointCloud;
using toda::data::PointMatrix;
using toda::data::SensorModel;
namespace synth = toda::data::synth;

const std::string kRoot = TODA_SOURCE_DIR;

SensorModel sensor(const std::string& name) {
  return toda::data::load_sensor_model(kRoot + "/configs/sensors/" + name + ".yaml");
}

synth::SynthDomain benchmark_source() {
  return synth::load_synth_config(kRoot + "/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml").source;
}

// The benchmark's source scenes in `format`, scanned by `source`.
synth::SynthDomain domain_for(const SensorModel& source, DatasetKind format) {
  synth::SynthDomain d = benchmark_source();
  d.sensor = source;
  d.format = format;
  d.vehicle_frame = format == DatasetKind::kWaymo;
  d.sequence_length = 1;
  return d;
}

PointMatrix cloud(std::initializer_list<std::array<float, 3>> points) {
  PointMatrix m(static_cast<Eigen::Index>(points.size()), 4);
  Eigen::Index i = 0;
  for (const auto& p : points) m.row(i++) << p[0], p[1], p[2], 0.f;
  return m;
}

// ---------------------------------------------------------------------------
// Metrics.

TEST(ScanFidelityMetrics, HandComputedHistograms) {
  PointCloud pc;
  pc.xyzi = cloud({{1, 0, 0}, {0, 2.5, 0}, {0, 0, -7}, {30, 40, 0}});
  pc.ring = {0, 2, 2, 1};
  EXPECT_EQ(synth::ring_histogram(pc, 4), (std::vector<double>{1, 1, 2, 0}));
  // Distances from (0, 0, 1): sqrt(2), sqrt(7.25), 8, sqrt(2501): bins of 2 m, 4 bins (the last open).
  EXPECT_EQ(synth::range_histogram(pc.xyzi, Eigen::Vector3d(0, 0, 1), 2.0, 4), (std::vector<double>{1, 1, 0, 2}));
  EXPECT_DOUBLE_EQ(synth::relative_l1({1, 1, 2, 0}, {2, 0, 2, 0}), 0.5);  // (1 + 1) / 4
  EXPECT_DOUBLE_EQ(synth::relative_l1({4, 0}, {4, 0}), 0.0);
  // Shapes (1/4, 3/4) and (1/2, 1/2): TV = 1/4; scaling a histogram leaves TV unchanged.
  EXPECT_DOUBLE_EQ(synth::total_variation({1, 3}, {5, 5}), 0.25);
  EXPECT_DOUBLE_EQ(synth::total_variation({10, 30}, {1, 1}), 0.25);
  EXPECT_DOUBLE_EQ(synth::total_variation({1, 0}, {0, 1}), 1.0);
}

TEST(ScanFidelityMetrics, HandComputedChamfer) {
  const PointMatrix a = cloud({{0, 0, 0}, {1, 0, 0}});
  const PointMatrix b = cloud({{0, 0, 0}, {0, 0, 3}});
  const synth::ChamferDistance d = synth::chamfer_distance(a, b);
  EXPECT_DOUBLE_EQ(d.forward, 0.5);   // (0 + 1) / 2
  EXPECT_DOUBLE_EQ(d.backward, 1.5);  // (0 + 3) / 2
  EXPECT_DOUBLE_EQ(d.symmetric(), 2.0);
  const synth::ChamferDistance same = synth::chamfer_distance(a, a);
  EXPECT_EQ(same.symmetric(), 0.0);
}

TEST(ScanFidelityMetrics, ChamferMatchesBruteForce) {
  SampleRng rng(7);
  auto random_cloud = [&](int n, double spread) {
    PointMatrix m(n, 4);
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < 4; ++k) m(i, k) = static_cast<float>(spread * (uniform01(rng) - 0.5));
    // Clusters and exact duplicates stress the tree's ties.
    for (int i = 0; i + 1 < n; i += 17) m.row(i + 1) = m.row(i);
    return m;
  };
  for (const auto& [na, nb] : {std::pair<int, int>{1, 1}, {9, 3}, {500, 700}, {1200, 40}}) {
    const PointMatrix a = random_cloud(na, 50.0), b = random_cloud(nb, 20.0);
    auto brute = [](const PointMatrix& from, const PointMatrix& to) {
      double sum = 0;
      for (Eigen::Index i = 0; i < from.rows(); ++i) {
        double best = std::numeric_limits<double>::infinity();
        for (Eigen::Index j = 0; j < to.rows(); ++j) {
          const double dx = double(from(i, 0)) - to(j, 0), dy = double(from(i, 1)) - to(j, 1),
                       dz = double(from(i, 2)) - to(j, 2);
          best = std::min(best, dx * dx + dy * dy + dz * dz);
        }
        sum += std::sqrt(best);
      }
      return sum / static_cast<double>(from.rows());
    };
    const synth::ChamferDistance d = synth::chamfer_distance(a, b);
    EXPECT_NEAR(d.forward, brute(a, b), 1e-9) << na << " x " << nb;
    EXPECT_NEAR(d.backward, brute(b, a), 1e-9) << na << " x " << nb;
  }
}

TEST(ScanFidelityMetrics, BadInputIsRefusedWithAReason) {
  PointCloud no_ring;
  no_ring.xyzi = cloud({{1, 0, 0}});
  auto message_of = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_NE(message_of([&] { synth::ring_histogram(no_ring, 4); }).find("no ring channel"), std::string::npos);
  PointCloud bad_ring = no_ring;
  bad_ring.ring = {4};
  EXPECT_NE(message_of([&] { synth::ring_histogram(bad_ring, 4); }).find("ring 4 outside"), std::string::npos);
  EXPECT_THROW(synth::ring_histogram(bad_ring, 0), std::invalid_argument);

  PointMatrix nan = cloud({{1, 0, 0}, {0, 0, 0}});
  nan(1, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(message_of([&] { synth::range_histogram(nan, Eigen::Vector3d::Zero(), 1.0, 4); }).find("point 1"),
            std::string::npos);
  EXPECT_THROW(synth::range_histogram(no_ring.xyzi, Eigen::Vector3d::Zero(), 0.0, 4), std::invalid_argument);
  EXPECT_THROW(synth::range_histogram(no_ring.xyzi, Eigen::Vector3d::Zero(), 1.0, 0), std::invalid_argument);
  EXPECT_NE(message_of([&] { synth::chamfer_distance(no_ring.xyzi, nan); }).find("second cloud"), std::string::npos);
  EXPECT_NE(message_of([&] { synth::chamfer_distance(PointMatrix(0, 4), no_ring.xyzi); }).find("non-empty"),
            std::string::npos);
  EXPECT_NE(message_of([&] { synth::relative_l1({1, 2}, {1}); }).find("2 and 1 bins"), std::string::npos);
  EXPECT_NE(message_of([&] { synth::relative_l1({1}, {0}); }).find("no counts"), std::string::npos);
  EXPECT_THROW(synth::total_variation({0, 0}, {1, 1}), std::invalid_argument);
}

// ---------------------------------------------------------------------------
// The fast azimuth paths (diamond-angle bins) that LDM's column lookup and
// TargetMix's sector test use must give exactly the atan2 answers, also for
// points a hair's breadth from a column edge or a sector boundary.

// Directions at each of `angles`, offset by 0, +-1e-12, +-1e-9, +-1e-7 and
// +-1e-4 rad, at ranges 0.5 to 60 m.
std::vector<Eigen::Vector2d> near_directions(const std::vector<double>& angles) {
  std::vector<Eigen::Vector2d> out;
  const double offsets[] = {0.0, 1e-12, -1e-12, 1e-9, -1e-9, 1e-7, -1e-7, 1e-4, -1e-4};
  const double ranges[] = {0.5, 7.0, 60.0};
  for (const double a : angles)
    for (const double d : offsets)
      for (const double r : ranges) out.emplace_back(r * std::cos(a + d), r * std::sin(a + d));
  return out;
}

TEST(FastAzimuthPaths, DiamondAngleIsMonotonicAndInvertible) {
  double previous = -1;
  for (int k = 0; k < 20000; ++k) {
    const double a = 2 * M_PI * k / 20000.0;  // [0, 2 pi)
    const double d = diamond_angle(std::cos(a), std::sin(a));
    EXPECT_GT(d, previous) << "azimuth " << a;
    EXPECT_GE(d, 0.0);
    EXPECT_LT(d, 4.0);
    EXPECT_NEAR(azimuth_of_diamond(d), a, 1e-12) << "azimuth " << a;
    previous = d;
  }
  EXPECT_EQ(diamond_angle(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(diamond_angle(0, 1), 1.0);
  EXPECT_DOUBLE_EQ(diamond_angle(-1, 0), 2.0);
  EXPECT_DOUBLE_EQ(diamond_angle(0, -1), 3.0);
}

TEST(FastAzimuthPaths, LdmColumnsEqualTheAtan2ColumnsAtEveryEdge) {
  const SensorModel waymo = sensor("waymo_top"), nuscenes = sensor("nuscenes_hdl32e");
  std::vector<double> edges;
  for (int k = 0; k <= waymo.columns; k += 7) edges.push_back(M_PI - k * waymo.azimuth_resolution());
  edges.push_back(M_PI);
  edges.push_back(-M_PI);
  const std::vector<Eigen::Vector2d> dirs = near_directions(edges);
  // Every point on a kept row (row 0 is nuScenes beam 6's), in the sensor frame.
  Frame scan;
  scan.dataset = DatasetKind::kKitti;
  scan.points.xyzi.resize(static_cast<Eigen::Index>(dirs.size()), 4);
  scan.points.ring.assign(dirs.size(), 0);
  const double z = toda::data::ground_shift_z(DatasetKind::kKitti);
  for (std::size_t i = 0; i < dirs.size(); ++i)
    scan.points.xyzi.row(static_cast<Eigen::Index>(i)) << static_cast<float>(dirs[i].x()),
        static_cast<float>(dirs[i].y()), static_cast<float>(z), static_cast<float>(i);
  LdmOptions options;
  options.min_points = 0;
  const Frame out = convert_to_target_sensor(scan, waymo, nuscenes, options);
  // The exact path: atan2 of the float point in the sensor frame, then the column.
  const std::vector<bool> kept_columns = kept_source_columns(waymo, nuscenes);
  std::vector<std::int64_t> expected;
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    const double x = scan.points.xyzi(static_cast<Eigen::Index>(i), 0), y = scan.points.xyzi(static_cast<Eigen::Index>(i), 1);
    double u = M_PI - std::atan2(y, x);
    if (u >= 2 * M_PI) u -= 2 * M_PI;
    const int c = std::min(static_cast<int>(u * (1.0 / waymo.azimuth_resolution())), waymo.columns - 1);
    if (kept_columns[static_cast<std::size_t>(c)]) expected.push_back(static_cast<std::int64_t>(i));
  }
  ASSERT_EQ(out.points.size(), static_cast<std::int64_t>(expected.size()));
  for (std::size_t k = 0; k < expected.size(); ++k)
    EXPECT_EQ(static_cast<std::int64_t>(out.points.xyzi(static_cast<Eigen::Index>(k), 3)), expected[k]);
  EXPECT_GT(expected.size(), dirs.size() / 4);
  EXPECT_LT(expected.size(), dirs.size());
}

TEST(FastAzimuthPaths, TargetMixSectorsEqualTheExactTestAtEveryBoundary) {
  const std::vector<AzimuthSector> sectors = {{-M_PI, 0.7}, {0.3, M_PI / 2}, {2.9, 0.5}};  // the last wraps past pi
  std::vector<double> boundaries = {0.0, M_PI / 2, -M_PI / 2};
  for (const AzimuthSector& s : sectors) {
    boundaries.push_back(s.start);
    boundaries.push_back(s.start + s.width);
  }
  const std::vector<Eigen::Vector2d> dirs = near_directions(boundaries);
  Frame source, target;
  source.frame_id = "s";
  target.frame_id = "t";
  for (Frame* f : {&source, &target}) {
    f->points.xyzi.resize(static_cast<Eigen::Index>(dirs.size()) + 1, 4);
    for (std::size_t i = 0; i < dirs.size(); ++i)
      f->points.xyzi.row(static_cast<Eigen::Index>(i)) << static_cast<float>(dirs[i].x()),
          static_cast<float>(dirs[i].y()), 0.f, 0.f;
    f->points.xyzi.row(static_cast<Eigen::Index>(dirs.size())) << 0.f, 0.f, 1.f, 0.f;  // the origin
  }
  TargetMixInfo info;
  target_mix_in_sectors(source, target, sectors, TargetMixOptions{}, &info);
  std::vector<std::int64_t> want_source, want_target, got_source, got_target;
  for (Eigen::Index i = 0; i < source.points.xyzi.rows(); ++i) {
    const double az = point_azimuth(source.points.xyzi(i, 0), source.points.xyzi(i, 1));
    bool in = false;
    for (const AzimuthSector& s : sectors) in = in || s.contains(az);
    (in ? want_target : want_source).push_back(i);
  }
  for (std::size_t k = 0; k < info.point_index.size(); ++k)
    (info.point_from_target[k] ? got_target : got_source).push_back(info.point_index[k]);
  EXPECT_EQ(got_source, want_source);
  EXPECT_EQ(got_target, want_target);
  EXPECT_GT(want_source.size(), 50u);
  EXPECT_GT(want_target.size(), 50u);
}

// ---------------------------------------------------------------------------
// One scene, several sensors.

TEST(SharedScene, TwoSensorsScanTheSameScene) {
  const SensorModel waymo = sensor("waymo_top");
  SensorModel nuscenes = sensor("nuscenes_hdl32e");
  nuscenes.mount = waymo.mount;
  const synth::SynthDomain d = domain_for(waymo, DatasetKind::kWaymo);
  synth::SynthDomain dn = d;
  dn.sensor = nuscenes;
  // The scene depends on the set of sensors, not on their order or on which one scans.
  synth::FrameSynthesizer a(d, {waymo, nuscenes}), b(dn, {nuscenes, waymo});
  const Frame fa = a.generate("val", 3), fb = b.generate("val", 3);
  ASSERT_EQ(a.scene().objects.size(), b.scene().objects.size());
  ASSERT_EQ(a.scene().primitives.size(), b.scene().primitives.size());
  for (std::size_t k = 0; k < a.scene().objects.size(); ++k) {
    EXPECT_EQ(a.scene().objects[k].uid, b.scene().objects[k].uid);
    EXPECT_EQ(a.scene().objects[k].center, b.scene().objects[k].center);
  }
  for (std::size_t k = 0; k < a.scene().primitives.size(); ++k)
    EXPECT_EQ(a.scene().primitives[k].center, b.scene().primitives[k].center);

  // Same viewpoint, vehicle frame: a shared box id has the same pose in both frames.
  std::map<std::string, const toda::data::Box3D*> by_id;
  for (const auto& box : fb.boxes) by_id[box.id] = &box;
  int shared = 0;
  for (const auto& box : fa.boxes) {
    const auto it = by_id.find(box.id);
    if (it == by_id.end()) continue;  // beyond the nuScenes sensor's 70 m
    ++shared;
    EXPECT_EQ(box.center, it->second->center);
    EXPECT_EQ(box.heading, it->second->heading);
  }
  EXPECT_GT(shared, 10);
  // Point counts stay exact for both sensors.
  for (const Frame* f : {&fa, &fb}) {
    const std::vector<int> counts = toda::data::count_points_in_boxes(f->points.xyzi, f->boxes);
    for (std::size_t k = 0; k < f->boxes.size(); ++k) EXPECT_EQ(counts[k], f->boxes[k].num_points) << f->sensor;
  }
  // SharedSceneScanner gives the same frames.
  synth::SharedSceneScanner scanner(d, {waymo, nuscenes});
  const std::vector<Frame> frames = scanner.scan("val", 3);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_TRUE(frames[0].points.xyzi == fa.points.xyzi);
  EXPECT_TRUE(frames[1].points.xyzi == fb.points.xyzi);
  EXPECT_THROW(synth::SharedSceneScanner(d, {}), std::invalid_argument);
}

TEST(SharedScene, ASingleSensorScansAsBefore) {
  // scene_sensors naming only the domain's own sensor is the plain synthesizer (what `toda synth` writes).
  const synth::SynthDomain d = benchmark_source();
  synth::FrameSynthesizer plain(d), listed(d, {d.sensor});
  const Frame a = plain.generate("train", 5), b = listed.generate("train", 5);
  EXPECT_TRUE(a.points.xyzi == b.points.xyzi);
  EXPECT_EQ(a.boxes.size(), b.boxes.size());
  // A second sensor with more noise and range changes the scene (larger margins and extent).
  SensorModel noisy = sensor("kitti_hdl64e");
  noisy.range_noise_sigma = 0.05;
  synth::FrameSynthesizer shared(d, {noisy});
  shared.generate("train", 5);
  EXPECT_NE(shared.scene().primitives.size(), plain.scene().primitives.size());
}

// ---------------------------------------------------------------------------
// Fidelity.

struct Measured {
  synth::ScanFidelity raw, converted;
  std::int64_t converted_points = 0, reference_points = 0;
};

// Scenes 1, 8, 15, ... of the val split, each scanned by `source` and by
// `target` mounted at the source's mount; the raw and the converted source
// scans against the target scan on the beams inside the source VFOV.
std::vector<Measured> measure(const SensorModel& source, SensorModel target, DatasetKind format, int scenes) {
  target.mount = source.mount;
  synth::SharedSceneScanner scanner(domain_for(source, format), {source, target});
  synth::ScanFidelityOptions opt;
  opt.rings = target.beams();
  opt.origin = frame_to_sensor_transform(format, source).inverse().translation();
  LdmOptions ldm;
  ldm.apply_target_range = true;  // the target returns nothing beyond its range (KITTI reaches 120 m, nuScenes 70 m)
  std::vector<Measured> out;
  for (int s = 0; s < scenes; ++s) {
    const std::vector<Frame> scans = scanner.scan("val", 7 * s + 1);
    const Frame& raw = scans[0];
    const Frame converted = convert_to_target_sensor(raw, source, target, ldm);
    std::vector<bool> overlap(static_cast<std::size_t>(scans[1].points.size()));
    for (std::size_t i = 0; i < overlap.size(); ++i) {
      const double incl = target.inclination(scans[1].points.ring[i]);
      overlap[i] = incl <= source.vfov_max() + 1e-9 && incl >= source.vfov_min() - 1e-9;
    }
    const PointCloud reference = scans[1].points.select(overlap);
    PointCloud raw_rings = raw.points;  // raw rings named by the target beam nearest each source beam
    for (auto& r : raw_rings.ring)
      r = static_cast<std::int16_t>(toda::data::beam_index_for_inclination(target, source.inclination(r)));
    Measured m;
    m.raw = synth::compare_scans(raw_rings, reference, opt);
    m.converted = synth::compare_scans(converted.points, reference, opt);
    m.converted_points = converted.points.size();
    m.reference_points = reference.size();
    std::printf("%s -> %s, scene %d: points raw %lld, converted %lld, target on overlapping beams %lld; raw / converted:"
                " ring L1 %.3f / %.3f, range L1 %.3f / %.3f, range TV %.3f / %.3f, Chamfer %.3f / %.3f m\n",
                source.name.c_str(), target.name.c_str(), s, static_cast<long long>(raw.points.size()),
                static_cast<long long>(m.converted_points), static_cast<long long>(m.reference_points),
                m.raw.ring_l1, m.converted.ring_l1, m.raw.range_l1, m.converted.range_l1, m.raw.range_tv,
                m.converted.range_tv, m.raw.chamfer.symmetric(), m.converted.chamfer.symmetric());
    out.push_back(m);
  }
  return out;
}

// Measured on 10 scenes (bench/RESULTS.md): counts come 100x closer and
// Chamfer about 2x; the bounds leave clear room under both.
void expect_much_closer(const std::vector<Measured>& scenes) {
  double raw_chamfer = 0, converted_chamfer = 0, raw_tv = 0, converted_tv = 0;
  for (std::size_t s = 0; s < scenes.size(); ++s) {
    const Measured& m = scenes[s];
    EXPECT_LT(m.converted.ring_l1, 0.05 * m.raw.ring_l1) << "scene " << s;
    EXPECT_LT(m.converted.range_l1, 0.05 * m.raw.range_l1) << "scene " << s;
    EXPECT_LT(m.converted.chamfer.symmetric(), m.raw.chamfer.symmetric()) << "scene " << s;
    // The converted scan has the target's density: within 10% of its point count.
    EXPECT_NEAR(static_cast<double>(m.converted_points), static_cast<double>(m.reference_points),
                0.1 * static_cast<double>(m.reference_points))
        << "scene " << s;
    raw_chamfer += m.raw.chamfer.symmetric();
    converted_chamfer += m.converted.chamfer.symmetric();
    raw_tv += m.raw.range_tv;
    converted_tv += m.converted.range_tv;
  }
  EXPECT_LT(converted_chamfer, 0.65 * raw_chamfer);
  EXPECT_LT(converted_tv, raw_tv);  // the range profile's shape improves too
}

TEST(LdmFidelity, WaymoToNuScenes) {
  expect_much_closer(measure(sensor("waymo_top"), sensor("nuscenes_hdl32e"), DatasetKind::kWaymo, 3));
}

TEST(LdmFidelity, KittiToNuScenes) {
  expect_much_closer(measure(sensor("kitti_hdl64e"), sensor("nuscenes_hdl32e"), DatasetKind::kKitti, 3));
}

TEST(LdmFidelity, TargetRangeGateDropsOnlyWhatTheTargetCannotSee) {
  const SensorModel kitti = sensor("kitti_hdl64e");
  SensorModel nuscenes = sensor("nuscenes_hdl32e");
  nuscenes.mount = kitti.mount;
  nuscenes.min_range = 3.0;  // exercise the near gate too
  synth::FrameSynthesizer synthesizer(domain_for(kitti, DatasetKind::kKitti));
  const Frame scan = synthesizer.generate("val", 2);
  LdmOptions gated;
  gated.apply_target_range = true;
  gated.min_points = 0;
  LdmOptions plain = gated;
  plain.apply_target_range = false;
  const Frame a = convert_to_target_sensor(scan, kitti, nuscenes, gated);
  const Frame b = convert_to_target_sensor(scan, kitti, nuscenes, plain);
  // a == b restricted to [3, 70] m from the sensor (0, 0, 1.6 in the KITTI frame), in order.
  const Eigen::Vector3d origin(0, 0, toda::data::ground_shift_z(DatasetKind::kKitti));
  std::vector<bool> inside(static_cast<std::size_t>(b.points.size()));
  std::int64_t far = 0, near = 0;
  for (std::size_t i = 0; i < inside.size(); ++i) {
    const double r = (b.points.xyzi.row(static_cast<Eigen::Index>(i)).head<3>().cast<double>().transpose() - origin).norm();
    inside[i] = r >= 3.0 && r <= 70.0;
    far += r > 70.0;
    near += r < 3.0;
  }
  const PointCloud expected = b.points.select(inside);
  EXPECT_TRUE(a.points.xyzi == expected.xyzi);
  EXPECT_EQ(a.points.ring, expected.ring);
  EXPECT_GT(far, 50);  // the 120 m HDL-64E scan reaches beyond the HDL-32E's 70 m
  EXPECT_GT(near, 0);
  ASSERT_EQ(a.boxes.size(), b.boxes.size());
  const std::vector<int> counts = toda::data::count_points_in_boxes(a.points.xyzi, a.boxes);
  for (std::size_t k = 0; k < a.boxes.size(); ++k) EXPECT_EQ(a.boxes[k].num_points, counts[k]);
}

}  // namespace
}  // namespace toda::augment
