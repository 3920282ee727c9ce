// Realistic scans for the augmentation benchmarks, from the synthetic
// generator (configs/benchmarks/synthetic_waymo_to_nuscenes.yaml), and a
// p50 / p99 timer.
//
// Sizes:
//   - nuScenes-size: the benchmark's target domain as the HDL-32E records it
//     (32 x 1100 rays, about 31k points, nuScenes frame);
//   - Waymo-size: the source domain's streets scanned by the Waymo TOP model
//     with its columns raised from 2200 to 2880 (0.125 deg), so that one scan
//     holds about 177k points, as a full Waymo frame of all five LiDARs does
//     (Waymo frame, vehicle coordinates).
// Every scene is its own sequence (sequence_length 1), so frames 0, 1, 2, ...
// are different streets. Everything is a pure function of the config.
#pragma once

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "augment/data/frame.h"
#include "augment/data/sensor_model.h"
#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/synth_config.h"

namespace toda::bench {

enum class ScanSize { kNuScenes, kWaymo };

inline const char* to_string(ScanSize s) { return s == ScanSize::kWaymo ? "Waymo-size" : "nuScenes-size"; }

struct BenchDomain {
  toda::data::synth::SynthDomain domain;
  toda::data::SensorModel sensor;  // the sensor the scans come from (LDM's source)
};

inline BenchDomain bench_domain(const std::string& root, ScanSize size) {
  const auto config =
      toda::data::synth::load_synth_config(root + "/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml");
  BenchDomain b;
  b.domain = size == ScanSize::kWaymo ? config.source : config.target;
  b.domain.sequence_length = 1;
  if (size == ScanSize::kWaymo) {
    b.domain.sensor.columns = 2880;
    b.domain.sensor.name = "waymo_top_2880";
  }
  b.sensor = b.domain.sensor;
  return b;
}

// `count` scans (val frames first, first + 1, ...) of one size.
inline std::vector<toda::data::Frame> bench_scans(const BenchDomain& b, int count, std::int64_t first = 0) {
  toda::data::synth::FrameSynthesizer synthesizer(b.domain);
  std::vector<toda::data::Frame> out;
  for (int k = 0; k < count; ++k) out.push_back(synthesizer.generate("val", first + k));
  return out;
}

// Per-op latency. `ms` is the thread's CPU time per run: on a shared machine
// it leaves out the time other processes hold the core, which wall time
// (`wall_ms`) includes; on an idle core the two agree.
struct Latency {
  double p50_ms = 0, p99_ms = 0;            // of ms
  double wall_p50_ms = 0, wall_p99_ms = 0;  // of wall_ms
  std::vector<double> ms, wall_ms;          // every timed run, in run order
};

inline double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

// Nearest-rank percentile q in (0, 1] of `values`.
inline double percentile(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  const std::size_t k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(values.size())));
  return values[std::min(values.size() - 1, k == 0 ? 0 : k - 1)];
}

// Runs setup(run) untimed, then op(run) timed, for runs 0..runs-1 (after one
// untimed warm-up of run 0).
inline Latency time_runs(int runs, const std::function<void(int)>& setup, const std::function<void(int)>& op) {
  Latency l;
  setup(0);
  op(0);
  for (int r = 0; r < runs; ++r) {
    setup(r);
    const double c0 = thread_cpu_ms();
    const auto t0 = std::chrono::steady_clock::now();
    op(r);
    const auto t1 = std::chrono::steady_clock::now();
    l.ms.push_back(thread_cpu_ms() - c0);
    l.wall_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  l.p50_ms = percentile(l.ms, 0.5);
  l.p99_ms = percentile(l.ms, 0.99);
  l.wall_p50_ms = percentile(l.wall_ms, 0.5);
  l.wall_p99_ms = percentile(l.wall_ms, 0.99);
  return l;
}

}  // namespace toda::bench
