// ldm_fidelity_bench: how close LiDAR distribution matching brings a source
// scan to what the target sensor records, on the synthetic generator.
//
//   ./build/bench/ldm_fidelity_bench [--scenes N] [--root SOURCE_DIR]
//
// For Waymo TOP -> nuScenes HDL-32E and KITTI HDL-64E -> nuScenes HDL-32E:
// N scenes of the synthetic benchmark's source streets (val split), each
// scanned by the source sensor and by the target sensor mounted where the
// source sits (synth::SharedSceneScanner: same scene, same instant, one
// viewpoint). The reference is the target scan on the target beams inside
// the source VFOV (no conversion can create the others). Each candidate is
// compared with it (augment/data/synth/scan_fidelity.h): per-ring count L1
// and range-histogram L1 (both relative to the reference's point count),
// the range histogram's total variation (shape only, 1 m bins to 80 m), and
// the Chamfer distance (mean nearest-neighbour distance candidate ->
// reference, reference -> candidate, and their sum). Prints means over the
// scenes, and the per-range-band forward distance of the raw and the
// default-converted scans (where the remaining gap comes from).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "augment/data/synth/scan_fidelity.h"
#include "augment/data/synth/shared_scene_scanner.h"
#include "augment/data/synth/synth_config.h"
#include "augment/distribution_matching.h"

using namespace toda;
namespace synth = toda::data::synth;

namespace {

struct Candidate {
  std::string name;
  bool raw = false;
  bool raw_range = false;  // the raw scan with the target's range gate only (what the gate alone buys)
  augment::LdmOptions options;
};

struct Sum {
  double points = 0, ring_l1 = 0, range_l1 = 0, range_tv = 0, forward = 0, backward = 0;
};

// Mean distance from each point of `a` to the nearest point of `b`, in range bands of 10 m.
std::vector<std::pair<double, int>> forward_by_range(const data::PointMatrix& a, const data::PointMatrix& b,
                                                     const Eigen::Vector3d& origin) {
  std::vector<std::pair<double, int>> bands(12, {0.0, 0});
  const std::vector<double> d = synth::nearest_distances(a, b);
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    const double r = (a.row(i).head<3>().cast<double>().transpose() - origin).norm();
    const std::size_t band = static_cast<std::size_t>(std::min(11.0, r / 10.0));
    bands[band].first += d[static_cast<std::size_t>(i)];
    ++bands[band].second;
  }
  return bands;
}

void run_pair(const std::string& root, const std::string& source_name, const std::string& target_name,
              data::DatasetKind format, int scenes) {
  const data::SensorModel source = data::load_sensor_model(root + "/configs/sensors/" + source_name + ".yaml");
  data::SensorModel target = data::load_sensor_model(root + "/configs/sensors/" + target_name + ".yaml");
  target.mount = source.mount;
  synth::SynthDomain domain =
      synth::load_synth_config(root + "/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml").source;
  domain.sensor = source;
  domain.format = format;
  domain.vehicle_frame = format == data::DatasetKind::kWaymo;
  domain.sequence_length = 1;
  synth::SharedSceneScanner scanner(domain, {source, target});

  std::vector<Candidate> candidates(6);
  candidates[0].name = "raw source";
  candidates[0].raw = true;
  candidates[1].name = "raw source, target range gate only";
  candidates[1].raw = true;
  candidates[1].raw_range = true;
  candidates[2].name = "LDM beam matching";
  candidates[3].name = "LDM beam matching + range";
  candidates[3].options.apply_target_range = true;
  candidates[4].name = "LDM ratio";
  candidates[4].options.mode = augment::LdmMode::kRatio;
  candidates[5].name = "LDM ratio + range";
  candidates[5].options.mode = augment::LdmMode::kRatio;
  candidates[5].options.apply_target_range = true;
  const auto ratios = augment::derived_ratios(source, target);

  synth::ScanFidelityOptions opt;
  opt.rings = target.beams();
  opt.origin = augment::frame_to_sensor_transform(format, source).inverse().translation();
  std::vector<Sum> sums(candidates.size());
  double reference_points = 0, target_points = 0;
  std::vector<std::pair<double, int>> raw_bands(12, {0.0, 0}), ldm_bands(12, {0.0, 0});
  for (int s = 0; s < scenes; ++s) {
    const std::vector<data::Frame> scans = scanner.scan("val", 7 * s + 1);
    std::vector<bool> overlap(static_cast<std::size_t>(scans[1].points.size()));
    for (std::size_t i = 0; i < overlap.size(); ++i) {
      const double incl = target.inclination(scans[1].points.ring[i]);
      overlap[i] = incl <= source.vfov_max() + 1e-9 && incl >= source.vfov_min() - 1e-9;
    }
    const data::PointCloud reference = scans[1].points.select(overlap);
    reference_points += static_cast<double>(reference.size()) / scenes;
    target_points += static_cast<double>(scans[1].points.size()) / scenes;
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      data::PointCloud points;
      if (candidates[c].raw) {
        points = scans[0].points;
        for (auto& r : points.ring)
          r = static_cast<std::int16_t>(data::beam_index_for_inclination(target, source.inclination(r)));
        if (candidates[c].raw_range) {
          std::vector<bool> in_range(static_cast<std::size_t>(points.size()));
          for (std::size_t i = 0; i < in_range.size(); ++i) {
            const double r =
                (points.xyzi.row(static_cast<Eigen::Index>(i)).head<3>().cast<double>().transpose() - opt.origin).norm();
            in_range[i] = r >= target.min_range && r <= target.max_range;
          }
          points = points.select(in_range);
        }
      } else {
        points = augment::convert_to_target_sensor(scans[0], source, target, candidates[c].options).points;
      }
      const synth::ScanFidelity f = synth::compare_scans(points, reference, opt);
      Sum& sum = sums[c];
      sum.points += static_cast<double>(points.size()) / scenes;
      sum.ring_l1 += f.ring_l1 / scenes;
      sum.range_l1 += f.range_l1 / scenes;
      sum.range_tv += f.range_tv / scenes;
      sum.forward += f.chamfer.forward / scenes;
      sum.backward += f.chamfer.backward / scenes;
      if (s == 0 && (c == 0 || c == 3)) {
        const auto bands = forward_by_range(points.xyzi, reference.xyzi, opt.origin);
        auto& acc = c == 0 ? raw_bands : ldm_bands;
        for (std::size_t b = 0; b < bands.size(); ++b) {
          acc[b].first += bands[b].first;
          acc[b].second += bands[b].second;
        }
      }
    }
  }

  std::printf("\n%s -> %s (%s frames, target at the source mount), %d scenes; target %.0f points, %.0f on beams "
              "inside the source VFOV (the reference); ratio mode %d x %d\n",
              source.name.c_str(), target.name.c_str(), data::to_string(format), scenes, target_points,
              reference_points, ratios.first, ratios.second);
  std::printf("| scan | points | ring L1 | range L1 | range TV | Chamfer fwd m | Chamfer bwd m | Chamfer m |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    const Sum& m = sums[c];
    std::printf("| %s | %.0f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n", candidates[c].name.c_str(), m.points,
                m.ring_l1, m.range_l1, m.range_tv, m.forward, m.backward, m.forward + m.backward);
  }
  std::printf("forward distance by range band (scene 0): band | raw points, mean m | LDM + range points, mean m\n");
  for (std::size_t b = 0; b < raw_bands.size(); ++b) {
    if (raw_bands[b].second == 0 && ldm_bands[b].second == 0) continue;
    std::printf("  %3zu-%3zu m | %6d %.3f | %6d %.3f\n", 10 * b, 10 * b + 10, raw_bands[b].second,
                raw_bands[b].second ? raw_bands[b].first / raw_bands[b].second : 0.0, ldm_bands[b].second,
                ldm_bands[b].second ? ldm_bands[b].first / ldm_bands[b].second : 0.0);
  }
}

}  // namespace

int main(int argc, char** argv) {
  int scenes = 10;
  std::string root = ".";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--scenes") && i + 1 < argc) scenes = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--root") && i + 1 < argc) root = argv[++i];
    else {
      std::fprintf(stderr, "usage: %s [--scenes N] [--root SOURCE_DIR]\n", argv[0]);
      return 2;
    }
  }
  run_pair(root, "waymo_top", "nuscenes_hdl32e", data::DatasetKind::kWaymo, scenes);
  run_pair(root, "kitti_hdl64e", "nuscenes_hdl32e", data::DatasetKind::kKitti, scenes);
  return 0;
}
