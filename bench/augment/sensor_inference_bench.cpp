// sensor_inference_bench: how well `toda sensor infer` (augment/data/sensor_inference.h)
// recovers a LiDAR from its unlabelled scans, and what LiDAR distribution
// matching loses or gains when it is fed the inferred target instead of the
// sensor YAML.
//
//   ./build/bench/sensor_inference_bench [--scans N] [--scenes M] [--root SOURCE_DIR]
//
// Accuracy: every configs/sensors/*.yaml model and four variants (the
// HDL-32E with its datasheet's uneven VFOV, a 40-beam sensor with uneven
// spacing pitched 2.5 deg and rolled -1.2 deg, the HDL-64E pitched -2 deg,
// Waymo TOP at its raw 2650 columns) scan N frames (default 20) of the
// synthetic benchmark's target streets, once in the vehicle frame (Waymo)
// and once in the sensor frame (nuScenes); the table gives the beam count,
// the worst inclination error against a quarter of the smallest spacing,
// the column error, the mount height and tilt errors, the dropout and the
// confidences. The criteria: beams exact, inclinations within a
// quarter spacing, columns within 1 %.
//
// LDM fidelity: as ldm_fidelity_bench (augment/data/synth/scan_fidelity.h,
// the target mounted where the source sits, the reference = the target's own
// scan on its beams inside the source VFOV), Waymo TOP -> target, with LDM
// (beam matching + range gate) given (a) the target's sensor YAML and (b) the
// sensor inferred from N scans of the target's streets, for the target the
// YAML describes (nuscenes_hdl32e) and for a target whose real beams differ
// from its YAML (the HDL-32E's datasheet VFOV [-30.67, 10.67] deg against
// the YAML's [-30, 10]).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "augment/data/sensor_inference.h"
#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/scan_fidelity.h"
#include "augment/data/synth/shared_scene_scanner.h"
#include "augment/data/synth/synth_config.h"
#include "augment/distribution_matching.h"

using namespace toda;
namespace synth = toda::data::synth;

namespace {

constexpr double kDeg = M_PI / 180.0;

std::string g_root = ".";

data::SensorModel sensor(const std::string& name) {
  return data::load_sensor_model(g_root + "/configs/sensors/" + name + ".yaml");
}

synth::SynthDomain target_streets() {
  return synth::load_synth_config(g_root + "/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml").target;
}

// The HDL-32E as its datasheet gives it (+10.67 to -30.67 deg, 1.33 deg apart), not as the YAML rounds it.
data::SensorModel hdl32e_datasheet() {
  data::SensorModel m = sensor("nuscenes_hdl32e");
  m.name = "hdl32e_datasheet";
  for (int b = 0; b < 32; ++b) m.inclinations[static_cast<std::size_t>(b)] = (10.67 - 41.34 * b / 31.0) * kDeg;
  return m;
}

std::vector<data::SensorModel> accuracy_sensors() {
  std::vector<data::SensorModel> out;
  for (const char* name : {"kitti_hdl64e", "nuscenes_hdl32e", "vlp16", "waymo_top"}) out.push_back(sensor(name));
  out.push_back(hdl32e_datasheet());
  data::SensorModel uneven = sensor("nuscenes_hdl32e");
  uneven.name = "uneven40_pitch2.5_roll-1.2";
  uneven.inclinations = {10.0 * kDeg};
  for (int b = 1; b < 40; ++b) {
    const double u = b / 39.0;
    uneven.inclinations.push_back(uneven.inclinations.back() - (0.33 + 1.2 * u * u) * kDeg);
  }
  uneven.columns = 1024;
  uneven.mount.linear() = (Eigen::AngleAxisd(2.5 * kDeg, Eigen::Vector3d::UnitY()) *
                           Eigen::AngleAxisd(-1.2 * kDeg, Eigen::Vector3d::UnitX()))
                              .toRotationMatrix();
  out.push_back(uneven);
  data::SensorModel kitti = sensor("kitti_hdl64e");
  kitti.name = "kitti_hdl64e_pitch-2";
  kitti.mount.linear() = Eigen::AngleAxisd(-2.0 * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
  out.push_back(kitti);
  data::SensorModel waymo = sensor("waymo_top");
  waymo.name = "waymo_top_2650";
  waymo.columns = 2650;
  out.push_back(waymo);
  return out;
}

std::vector<data::Frame> scans_of(const data::SensorModel& s, data::DatasetKind format, int count) {
  synth::SynthDomain domain = target_streets();
  domain.sensor = s;
  domain.format = format;
  domain.vehicle_frame = format == data::DatasetKind::kWaymo;
  domain.sequence_length = 1;
  synth::FrameSynthesizer synthesizer(domain);
  std::vector<data::Frame> scans;
  for (int i = 0; i < count; ++i) scans.push_back(synthesizer.generate("train", 3 * i));
  return scans;
}

double tilt_between(const data::SensorModel& a, const data::SensorModel& b) {
  return std::acos(std::min(1.0, a.mount.linear().col(2).dot(b.mount.linear().col(2))));
}

void accuracy_table(int scans) {
  std::printf("\nAccuracy from %d scans of the synthetic target streets\n", scans);
  std::printf("| sensor | frame | beams true/inferred | worst inclination error deg | quarter spacing deg | columns "
              "true/inferred | height error m | tilt error deg | dropout true/inferred | confidence beams/incl/cols/mount "
              "| criteria | s |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const data::SensorModel& truth : accuracy_sensors()) {
    for (const data::DatasetKind format : {data::DatasetKind::kWaymo, data::DatasetKind::kNuScenes}) {
      const std::vector<data::Frame> frames = scans_of(truth, format, scans);
      const auto t0 = std::chrono::steady_clock::now();
      std::string error;
      data::SensorInference r;
      try {
        r = data::infer_sensor(frames);
      } catch (const std::exception& e) {
        error = e.what();
      }
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const char* frame = format == data::DatasetKind::kWaymo ? "vehicle" : "sensor";
      if (!error.empty()) {
        std::printf("| %s | %s | failed: %s |\n", truth.name.c_str(), frame, error.c_str());
        continue;
      }
      const data::SensorModel& m = r.model;
      double spacing = 1e9, worst = -1;
      for (int b = 1; b < truth.beams(); ++b) spacing = std::min(spacing, truth.inclination(b - 1) - truth.inclination(b));
      if (m.beams() == truth.beams()) {
        worst = 0;
        for (int b = 0; b < truth.beams(); ++b) worst = std::max(worst, std::abs(m.inclination(b) - truth.inclination(b)));
      }
      const double column_error = std::abs(m.columns - truth.columns) / static_cast<double>(truth.columns);
      const bool pass = worst >= 0 && worst < spacing / 4 && column_error < 0.01;
      std::printf("| %s | %s | %d/%d | %s | %.3f | %d/%d | %.3f | %.3f | %.3f/%.3f | %.2f/%.2f/%.2f/%.2f | %s | %.1f |\n",
                  truth.name.c_str(), frame, truth.beams(), m.beams(),
                  worst >= 0 ? (std::to_string(worst / kDeg).substr(0, 7)).c_str() : "-", spacing / 4 / kDeg,
                  truth.columns, m.columns, m.mount_height() - truth.mount_height(), tilt_between(m, truth) / kDeg,
                  truth.dropout_probability, m.dropout_probability, r.confidence.beams, r.confidence.inclinations,
                  r.confidence.columns, r.confidence.mount, pass ? "met" : "MISSED", seconds);
    }
  }
}

struct Fidelity {
  double points = 0, ring_l1 = 0, range_l1 = 0, range_tv = 0, chamfer = 0;
};

// Waymo TOP -> `truth` over `scenes` shared scenes, LDM given each of `targets`.
void fidelity_rows(const data::SensorModel& truth, const std::vector<std::pair<std::string, data::SensorModel>>& targets,
                   int scenes) {
  const data::SensorModel source = sensor("waymo_top");
  data::SensorModel recorder = truth;
  recorder.mount = source.mount;
  synth::SynthDomain domain = synth::load_synth_config(g_root + "/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml").source;
  domain.sensor = source;
  domain.format = data::DatasetKind::kWaymo;
  domain.vehicle_frame = true;
  domain.sequence_length = 1;
  synth::SharedSceneScanner scanner(domain, {source, recorder});
  synth::ScanFidelityOptions opt;
  opt.rings = truth.beams();
  opt.origin = source.mount.translation();
  augment::LdmOptions ldm;
  ldm.apply_target_range = true;
  std::vector<Fidelity> sums(targets.size());
  for (int s = 0; s < scenes; ++s) {
    const std::vector<data::Frame> scans = scanner.scan("val", 7 * s + 1);
    std::vector<bool> inside(static_cast<std::size_t>(scans[1].points.size()));
    for (std::size_t i = 0; i < inside.size(); ++i) {
      const double incl = truth.inclination(scans[1].points.ring[i]);
      inside[i] = incl <= source.vfov_max() + 1e-9 && incl >= source.vfov_min() - 1e-9;
    }
    const data::PointCloud reference = scans[1].points.select(inside);
    for (std::size_t t = 0; t < targets.size(); ++t) {
      data::SensorModel target = targets[t].second;
      target.mount = source.mount;
      data::PointCloud converted = augment::convert_to_target_sensor(scans[0], source, target, ldm).points;
      // Rings of the converted scan are the given target's beams; the reference counts the true beams.
      for (auto& ring : converted.ring)
        ring = static_cast<std::int16_t>(data::beam_index_for_inclination(truth, target.inclination(ring)));
      const synth::ScanFidelity f = synth::compare_scans(converted, reference, opt);
      sums[t].points += static_cast<double>(converted.size()) / scenes;
      sums[t].ring_l1 += f.ring_l1 / scenes;
      sums[t].range_l1 += f.range_l1 / scenes;
      sums[t].range_tv += f.range_tv / scenes;
      sums[t].chamfer += f.chamfer.symmetric() / scenes;
    }
  }
  std::printf("\nwaymo_top -> %s (LDM beam matching + range), %d scenes\n", truth.name.c_str(), scenes);
  std::printf("| LDM target | points | ring L1 | range L1 | range TV | Chamfer m |\n|---|---|---|---|---|---|\n");
  for (std::size_t t = 0; t < targets.size(); ++t)
    std::printf("| %s | %.0f | %.3f | %.3f | %.3f | %.3f |\n", targets[t].first.c_str(), sums[t].points, sums[t].ring_l1,
                sums[t].range_l1, sums[t].range_tv, sums[t].chamfer);
}

void fidelity_tables(int scans, int scenes) {
  for (const data::SensorModel& truth : {sensor("nuscenes_hdl32e"), hdl32e_datasheet()}) {
    const data::SensorInference inferred = data::infer_sensor(scans_of(truth, data::DatasetKind::kNuScenes, scans));
    fidelity_rows(truth,
                  {{"the sensor YAML (nuscenes_hdl32e)", sensor("nuscenes_hdl32e")},
                   {"inferred from " + std::to_string(scans) + " scans (" + std::to_string(inferred.model.beams()) +
                        " beams, " + std::to_string(inferred.model.columns) + " columns)",
                    inferred.model}},
                  scenes);
  }
}

}  // namespace

int main(int argc, char** argv) {
  int scans = 20, scenes = 10;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--scans") && i + 1 < argc) scans = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--scenes") && i + 1 < argc) scenes = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--root") && i + 1 < argc) g_root = argv[++i];
    else {
      std::fprintf(stderr, "usage: %s [--scans N] [--scenes M] [--root SOURCE_DIR]\n", argv[0]);
      return 2;
    }
  }
  accuracy_table(scans);
  fidelity_tables(scans, scenes);
  return 0;
}
