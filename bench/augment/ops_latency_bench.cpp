// ops_latency_bench: p50 / p99 latency of every augmentation op on one core,
// for a Waymo-size scan (~177k points) and a nuScenes-size scan (~31k), both
// from the synthetic generator (bench_scans.h).
//
//   taskset -c 0 ./build/bench/ops_latency_bench [--runs N] [--root SOURCE_DIR] [--size nuscenes|waymo|both]
//
// Each run draws its randomness from a seed of its own (so sectors, flips,
// lambda ... vary from run to run, as in training). Latency is the thread's
// CPU time per run (bench_scans.h); wall time is printed beside it. Inputs an op modifies in
// place are copied before the timer starts; ops that return a new frame are
// timed with that copy, as the pipeline pays for it. Two-scan ops (mixes)
// take two different scenes of the same size. Prints a Markdown table.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "augment/adversarial_points.h"
#include "augment/data/geometry.h"
#include "augment/distribution_matching.h"
#include "augment/global_augment.h"
#include "augment/gt_database.h"
#include "augment/intensity_normalization.h"
#include "augment/point_cutmix.h"
#include "augment/point_mixup.h"
#include "augment/range_crop.h"
#include "augment/sample_seed.h"
#include "augment/target_mix.h"
#include "bench_scans.h"

using namespace toda;
using augment::SampleRng;
using bench::ScanSize;

namespace {

struct Row {
  std::string op;
  std::string size;
  std::int64_t points;
  bench::Latency latency;
};

volatile std::int64_t g_sink = 0;  // keeps results alive

void run_size(const std::string& root, ScanSize size, int runs, std::vector<Row>* rows) {
  const bench::BenchDomain bd = bench::bench_domain(root, size);
  const std::vector<data::Frame> scans = bench::bench_scans(bd, 6);
  const data::Frame& a = scans[0];
  const data::Frame& b = scans[1];
  const std::string label = bench::to_string(size);
  const data::SensorModel& source = bd.sensor;
  const data::SensorModel ldm_target =
      data::load_sensor_model(root + "/configs/sensors/" +
                              std::string(size == ScanSize::kWaymo ? "nuscenes_hdl32e" : "vlp16") + ".yaml");
  const std::string ldm_pair = " (" + source.name + " -> " + ldm_target.name + ")";
  auto add = [&](const std::string& op, std::int64_t points, const std::function<void(int)>& setup,
                 const std::function<void(int)>& fn) {
    rows->push_back({op, label, points, bench::time_runs(runs, setup, fn)});
    std::fprintf(stderr, "  %s, %s: p50 %.2f ms\n", label.c_str(), op.c_str(), rows->back().latency.p50_ms);
  };
  const auto none = [](int) {};
  const auto rng_for = [](int run, augment::SeedPurpose purpose) {
    return augment::make_sample_rng(2024, 0, static_cast<std::uint64_t>(run), purpose);
  };

  // LDM.
  data::Frame no_ring = a;
  no_ring.points.ring.clear();
  add("LDM beam matching, ring known" + ldm_pair, a.points.size(), none,
      [&](int) { g_sink = g_sink + augment::convert_to_target_sensor(a, source, ldm_target).points.size(); });
  add("LDM beam matching, beam inferred" + ldm_pair, a.points.size(), none, [&](int) {
    g_sink = g_sink + augment::convert_to_target_sensor(no_ring, source, ldm_target).points.size();
  });
  augment::LdmOptions ratio;
  ratio.mode = augment::LdmMode::kRatio;
  const auto ratios = augment::derived_ratios(source, ldm_target);
  add("LDM ratio " + std::to_string(ratios.first) + "x" + std::to_string(ratios.second) + ldm_pair, a.points.size(),
      none, [&](int) { g_sink = g_sink + augment::convert_to_target_sensor(a, source, ldm_target, ratio).points.size(); });

  // Intensity normalisation, in place.
  data::Frame work;
  const auto copy_a = [&](int) { work = a; };
  add(std::string("intensity normalisation (") + (a.dataset == data::DatasetKind::kWaymo ? "tanh + " : "") +
          "per-scan max)",
      a.points.size(), copy_a, [&](int) { g_sink = g_sink + static_cast<std::int64_t>(augment::normalize_intensity(work)); });

  // Mixing.
  const std::int64_t pair_points = a.points.size() + b.points.size();
  augment::TargetMixOptions tm;
  add("TargetMix K=3, enhanced + paste", pair_points, none, [&](int r) {
    auto rng = rng_for(r, augment::SeedPurpose::kTargetMix);
    g_sink = g_sink + augment::target_mix(a, b, tm, rng).points.size();
  });
  augment::TargetMixOptions tm_plain = tm;
  tm_plain.enhanced = false;
  tm_plain.instance_paste = false;
  add("TargetMix K=3, no enhanced, no paste", pair_points, none, [&](int r) {
    auto rng = rng_for(r, augment::SeedPurpose::kTargetMix);
    g_sink = g_sink + augment::target_mix(a, b, tm_plain, rng).points.size();
  });
  augment::TargetMixOptions polar = tm;
  polar.polar_mix = true;
  polar.enhanced = false;
  polar.instance_paste = false;
  add("PolarMix (one sector of width pi)", pair_points, none, [&](int r) {
    auto rng = rng_for(r, augment::SeedPurpose::kTargetMix);
    g_sink = g_sink + augment::target_mix(a, b, polar, rng).points.size();
  });
  augment::PointCutMixOptions cm;
  if (b.points.size() <= cm.min_target_points) cm.min_target_points = b.points.size() / 3;
  add("Point-CutMix", pair_points, none, [&](int r) {
    auto rng = rng_for(r, augment::SeedPurpose::kCutMix);
    g_sink = g_sink + augment::point_cutmix(a, b, cm, rng).points.size();
  });
  augment::PointMixUpOptions mu;
  add("Point-MixUp", pair_points, none, [&](int r) {
    auto rng = rng_for(r, augment::SeedPurpose::kPointMixUp);
    g_sink = g_sink + augment::point_mixup(a, b, mu, rng).points.size();
  });

  // Adversarial points: a fixed per-point gradient, the labels as pseudo-boxes with scores in [0, 1).
  augment::PointGradient grad(a.points.size(), 3);
  {
    SampleRng g(11);
    for (Eigen::Index i = 0; i < grad.rows(); ++i)
      for (int k = 0; k < 3; ++k) grad(i, k) = static_cast<float>(augment::uniform01(g) - 0.5);
  }
  std::vector<data::Box3D> pseudo = a.boxes;
  {
    SampleRng g(12);
    for (auto& box : pseudo) box.score = static_cast<float>(augment::uniform01(g));
  }
  augment::AdversarialOptions adv;
  add("adversarial points (" + std::to_string(pseudo.size()) + " pseudo-boxes)", a.points.size(), none, [&](int r) {
    auto rng = rng_for(r, augment::SeedPurpose::kAdversarial);
    g_sink = g_sink + augment::perturb(a, grad, pseudo, adv, rng).points.size();
  });

  // Global augmentations, in place on a copy.
  struct GlobalCase {
    const char* name;
    augment::GlobalAugmentOptions options;
  };
  augment::GlobalAugmentOptions off;
  off.flip_x = off.flip_y = false;
  off.rotation_min = off.rotation_max = 0;
  off.scale_min = off.scale_max = 1;
  std::vector<GlobalCase> globals;
  {
    GlobalCase flip{"random flip x and y (p = 1)", off};
    flip.options.flip_x = flip.options.flip_y = true;
    flip.options.flip_probability = 1.0;
    GlobalCase rot{"random rotation U(-pi/4, pi/4)", off};
    rot.options.rotation_min = -M_PI / 4;
    rot.options.rotation_max = M_PI / 4;
    GlobalCase scale{"random scaling U(0.9, 1.1)", off};
    scale.options.scale_min = 0.9;
    scale.options.scale_max = 1.1;
    GlobalCase trans{"random translation N(0, 0.2^2)", off};
    trans.options.translation_std = Eigen::Vector3d::Constant(0.2);
    GlobalCase all{"flip + rotation + scaling + translation", rot.options};
    all.options.flip_x = all.options.flip_y = true;
    all.options.scale_min = 0.9;
    all.options.scale_max = 1.1;
    all.options.translation_std = Eigen::Vector3d::Constant(0.2);
    globals = {flip, rot, scale, trans, all};
  }
  for (const GlobalCase& g : globals)
    add(g.name, a.points.size(), copy_a, [&](int r) {
      auto rng = rng_for(r, augment::SeedPurpose::kGlobalAugment);
      augment::apply_to_frame(work, augment::draw_global_transform(g.options, rng));
      g_sink = g_sink + work.points.size();
    });

  // GT sampling: a database of the other scans' labelled objects.
  augment::GtDatabase database;
  for (std::size_t k = 2; k < scans.size(); ++k) database.add_frame(scans[k]);
  for (const int count : {2, 15}) {
    augment::GtSampleOptions gs;
    gs.count = count;
    gs.max_candidates = 4 * count;
    add("GT sampling paste, " + std::to_string(count) + " cars (db " +
            std::to_string(database.indices_of(data::ObjectClass::kCar).size()) + ")",
        a.points.size(), none, [&](int r) {
          auto rng = rng_for(r, augment::SeedPurpose::kGtSampling);
          g_sink = g_sink + augment::paste_gt_samples(a, database, gs, rng).points.size();
        });
  }

  // Range crop and shuffle.
  const augment::PointCloudRange range;
  add("range crop [-54, 54] x [-54, 54] x [-5, 3]", a.points.size(), none,
      [&](int) { g_sink = g_sink + augment::crop_to_range(a, range).points.size(); });
  add("shuffle", a.points.size(), copy_a, [&](int r) {
    auto rng = rng_for(r, augment::SeedPurpose::kShuffle);
    augment::shuffle_points(work, rng);
    g_sink = g_sink + work.points.size();
  });
  add("range crop + shuffle", a.points.size(), none, [&](int r) {
    auto rng = rng_for(r, augment::SeedPurpose::kShuffle);
    data::Frame out = augment::crop_to_range(a, range);
    augment::shuffle_points(out, rng);
    g_sink = g_sink + out.points.size();
  });
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 100;
  std::string root = ".", sizes = "both";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--root") && i + 1 < argc) root = argv[++i];
    else if (!std::strcmp(argv[i], "--size") && i + 1 < argc) sizes = argv[++i];
    else {
      std::fprintf(stderr, "usage: %s [--runs N] [--root SOURCE_DIR] [--size nuscenes|waymo|both]\n", argv[0]);
      return 2;
    }
  }
  std::vector<Row> rows;
  if (sizes == "both" || sizes == "nuscenes") run_size(root, ScanSize::kNuScenes, runs, &rows);
  if (sizes == "both" || sizes == "waymo") run_size(root, ScanSize::kWaymo, runs, &rows);
  std::printf("%d runs per op, one thread; CPU time of the thread per run (wall time in the last columns)\n\n", runs);
  std::printf("| op | scan | input points | p50 ms | p99 ms | wall p50 ms | wall p99 ms |\n|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows)
    std::printf("| %s | %s | %lld | %.2f | %.2f | %.2f | %.2f |\n", r.op.c_str(), r.size.c_str(),
                static_cast<long long>(r.points), r.latency.p50_ms, r.latency.p99_ms, r.latency.wall_p50_ms,
                r.latency.wall_p99_ms);
  return 0;
}
